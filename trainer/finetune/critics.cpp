#include "trainer/finetune/critics.h"

#include <Eigen/Core>
#include <stdexcept>

namespace dia::finetune {

namespace {
optim::AdamWConfig adam(double lr, double wd) {
  optim::AdamWConfig c;
  c.lr = lr;
  c.weight_decay = wd;
  return c;
}
constexpr int kEvalChunk = 4096;  // columns per forward pass when evaluating a whole batch
}  // namespace

std::unique_ptr<Critics> Critics::create(const FinetuneConfig& cfg, const Dimensions& dims,
                                         uint64_t seed, const CriticWeights* saved) {
  auto c = std::make_unique<Critics>();
  c->has_dia = cfg.uses_dia_critics();
  const int x_dim = dims.horizon_steps * dims.action_dim;
  const int obs_size = dims.cond_steps * dims.obs_dim;
  c->x_dim = x_dim;
  c->obs_size = obs_size;
  if (saved && saved->value) {
    c->value = nn::Mlp<float>::from_weights(*saved->value);
  } else {
    c->value = nn::make_value<float>(dims, cfg.critic);
    PhiloxStream rng(seed, 5);
    c->value.init_pytorch(rng);
  }
  if (c->has_dia) {
    const bool have = saved && static_cast<int>(saved->q_heads.size()) == cfg.q_heads &&
                      saved->q_target_heads.size() == saved->q_heads.size() && saved->inner_value;
    c->q.reserve(cfg.q_heads);
    c->q_target.reserve(cfg.q_heads);
    PhiloxStream rng(seed, 6);
    for (int h = 0; h < cfg.q_heads; ++h) {
      if (have) {
        c->q.push_back(nn::Mlp<float>::from_weights(saved->q_heads[h]));
        c->q_target.push_back(nn::Mlp<float>::from_weights(saved->q_target_heads[h]));
      } else {
        c->q.push_back(nn::make_q_head<float>(dims, cfg.q_network));
        c->q.back().init_pytorch(rng);  // independently initialised heads (SPEC 6.1)
        c->q_target.push_back(nn::Mlp<float>::from_weights(c->q.back().to_weights()));
      }
    }
    if (have) {
      c->vk = nn::DiffusionMlp<float>::from_weights(*saved->inner_value, x_dim, obs_size,
                                                    nn::InputOrder::kInnerValue);
    } else {
      c->vk = nn::make_inner_value<float>(dims, cfg.vk_network);
      PhiloxStream r7(seed, 7);
      c->vk.init_pytorch(r7);
    }
  }
  // Optimisers last: the networks are in their final place now.
  c->value_opt = optim::AdamW(c->value.params(), adam(cfg.critic_lr, cfg.critic_weight_decay));
  if (c->has_dia) {
    c->q_opt.reserve(cfg.q_heads);
    for (auto& h : c->q) c->q_opt.emplace_back(h.params(), adam(cfg.q_lr, cfg.q_weight_decay));
    c->vk_opt = optim::AdamW(c->vk.params(), adam(cfg.vk_lr, cfg.vk_weight_decay));
  }
  return c;
}

std::unique_ptr<Critics> Critics::for_evaluation(const CriticWeights& saved, const Dimensions& dims) {
  if (!saved.value) throw std::invalid_argument("checkpoint critics: no outer value V");
  auto c = std::make_unique<Critics>();
  c->x_dim = dims.horizon_steps * dims.action_dim;
  c->obs_size = dims.cond_steps * dims.obs_dim;
  c->value = nn::Mlp<float>::from_weights(*saved.value);
  c->has_dia = !saved.q_heads.empty() && saved.inner_value.has_value();
  if (c->has_dia) {
    for (const auto& h : saved.q_heads) c->q.push_back(nn::Mlp<float>::from_weights(h));
    for (const auto& h : saved.q_target_heads) c->q_target.push_back(nn::Mlp<float>::from_weights(h));
    c->vk = nn::DiffusionMlp<float>::from_weights(*saved.inner_value, c->x_dim, c->obs_size,
                                                  nn::InputOrder::kInnerValue);
  }
  return c;
}

CriticWeights Critics::to_weights() const {
  CriticWeights w;
  w.value = value.to_weights();
  if (has_dia) {
    for (const auto& h : q) w.q_heads.push_back(h.to_weights());
    for (const auto& h : q_target) w.q_target_heads.push_back(h.to_weights());
    w.inner_value = vk.to_weights();
  }
  return w;
}

std::vector<float> Critics::value_of(const float* obs, int n) {
  const int d = value.in_dim();
  std::vector<float> out(n);
  for (int s = 0; s < n; s += kEvalChunk) {
    const int m = std::min(kEvalChunk, n - s);
    const MatF x = Eigen::Map<const MatF>(obs + static_cast<size_t>(s) * d, d, m);
    const MatF& y = value.forward(x);
    for (int j = 0; j < m; ++j) out[s + j] = y(0, j);
  }
  return out;
}

std::vector<float> Critics::q_of(const float* obs, const float* chunks, int n, bool target) {
  auto& heads = target ? q_target : q;
  const int in = heads.front().in_dim();
  const int a = x_dim, o = obs_size;
  std::vector<float> out(n, 0.0f);
  for (int s = 0; s < n; s += kEvalChunk) {
    const int m = std::min(kEvalChunk, n - s);
    MatF x(in, m);
    x.topRows(o) = Eigen::Map<const MatF>(obs + static_cast<size_t>(s) * o, o, m);
    x.bottomRows(a) = Eigen::Map<const MatF>(chunks + static_cast<size_t>(s) * a, a, m);
    std::vector<double> acc(m, 0.0);
    for (auto& h : heads) {
      const MatF& y = h.forward(x);
      for (int j = 0; j < m; ++j) acc[j] += y(0, j);
    }
    for (int j = 0; j < m; ++j) out[s + j] = static_cast<float>(acc[j] / heads.size());
  }
  return out;
}

std::vector<float> Critics::vk_of(const MatF& obs, const MatF& x, const std::vector<int>& k) {
  const int n = static_cast<int>(x.cols());
  std::vector<float> out(n);
  for (int s = 0; s < n; s += kEvalChunk) {
    const int m = std::min(kEvalChunk, n - s);
    const std::vector<int> kk(k.begin() + s, k.begin() + s + m);
    const MatF& y = vk.forward(x.middleCols(s, m), kk, obs.middleCols(s, m));
    for (int j = 0; j < m; ++j) out[s + j] = y(0, j);
  }
  return out;
}

void Critics::update_q_targets(double tau) {
  for (size_t h = 0; h < q.size(); ++h) {
    auto src = q[h].params();
    auto dst = q_target[h].params();
    for (size_t p = 0; p < src.size(); ++p)
      for (Eigen::Index i = 0; i < src[p].size; ++i)
        dst[p].value[i] = static_cast<float>(tau * src[p].value[i] + (1.0 - tau) * dst[p].value[i]);
  }
}

}  // namespace dia::finetune
