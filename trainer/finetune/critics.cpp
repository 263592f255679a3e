#include "trainer/finetune/critics.h"

#include <Eigen/Core>
#include <algorithm>
#include <stdexcept>

namespace dia::finetune {

namespace {
optim::AdamWConfig adam(double lr, double wd) {
  optim::AdamWConfig c;
  c.lr = lr;
  c.weight_decay = wd;
  return c;
}
}  // namespace

std::unique_ptr<Critics> Critics::create(const FinetuneConfig& cfg, const Dimensions& dims,
                                         uint64_t seed, const CriticWeights* saved) {
  auto c = std::make_unique<Critics>();
  c->has_dia = cfg.uses_dia_critics();
  c->aggregation = cfg.q_aggregation;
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

void Critics::set_eval_widths(int v, int q, int vk_decisions, int positions) {
  if (v < 1 || q < 1 || vk_decisions < 1 || positions < 1)
    throw std::invalid_argument("Critics::set_eval_widths: widths must be >= 1");
  width_v_ = v;
  width_q_ = q;
  vk_decisions_ = vk_decisions;
  vk_positions_ = positions;
}

nn::Replicas<nn::DiffusionMlp<float>>& Critics::vk_replicas() {
  if (!has_dia) throw std::logic_error("Critics::vk_replicas: no V_k (method dppo)");
  // The V_k update's minibatch (vk_decisions_ decisions x vk_positions_ columns) in the
  // chunks chunks_for gives it; kChunks when the widths are not set.
  if (!vk_replicas_)
    vk_replicas_ = std::make_unique<nn::Replicas<nn::DiffusionMlp<float>>>(
        vk, vk_decisions_ > 0 ? nn::chunks_for(vk_decisions_, vk_positions_) : nn::kChunks);
  return *vk_replicas_;
}

namespace {
// The chunk width: the one set by set_eval_widths, else up to 4096 columns.
int width_for(int set, int n) { return set > 0 ? set : std::max(1, std::min(4096, n)); }

// Columns [s, s + m) of the sample-major array src (d floats per column) into the first m
// columns of dst (d x w), the rest filled with copies of column s + m - 1.
void gather_padded(const float* src, int d, int s, int m, MatF& dst, int row0 = 0) {
  for (Eigen::Index j = 0; j < dst.cols(); ++j) {
    const int col = s + std::min(static_cast<int>(j), m - 1);
    std::copy(src + static_cast<size_t>(col) * d, src + static_cast<size_t>(col + 1) * d, dst.col(j).data() + row0);
  }
}
}  // namespace

void Critics::value_of(const float* obs, int n, std::vector<float>& out) {
  const int d = value.in_dim(), w = width_for(width_v_, n);
  out.resize(static_cast<size_t>(n));
  xv_.resize(d, w);
  for (int s = 0; s < n; s += w) {
    const int m = std::min(w, n - s);
    gather_padded(obs, d, s, m, xv_);
    const MatF& y = value.forward(xv_);
    for (int j = 0; j < m; ++j) out[s + j] = y(0, j);
  }
}
std::vector<float> Critics::value_of(const float* obs, int n) {
  std::vector<float> out;
  value_of(obs, n, out);
  return out;
}

void Critics::q_of(const float* obs, const float* chunks, int n, bool target, std::vector<float>& out) {
  auto& heads = target ? q_target : q;
  const int a = x_dim, o = obs_size, w = width_for(width_q_, n);
  const int H = static_cast<int>(heads.size());
  out.resize(static_cast<size_t>(n));
  xq_.resize(o + a, w);
  head_out_.resize(heads.size());
  for (int s = 0; s < n; s += w) {
    const int m = std::min(w, n - s);
    gather_padded(obs, o, s, m, xq_);
    gather_padded(chunks, a, s, m, xq_, o);
    auto head = [&](int h) {
      const MatF& y = heads[static_cast<size_t>(h)].forward(xq_);
      auto& dst = head_out_[static_cast<size_t>(h)];
      dst.resize(static_cast<size_t>(m));
      for (int j = 0; j < m; ++j) dst[j] = y(0, j);
    };
    for_each_q_head(head);  // H = the heads' count either way (target copies match)
    for (int j = 0; j < m; ++j) {
      if (aggregation == QAggregation::kMin) {
        float lo = head_out_[0][j];
        for (int h = 1; h < H; ++h) lo = std::min(lo, head_out_[static_cast<size_t>(h)][j]);
        out[s + j] = lo;
        continue;
      }
      double acc = 0.0;  // the mean in head order, in double
      for (int h = 0; h < H; ++h) acc += head_out_[static_cast<size_t>(h)][j];
      out[s + j] = static_cast<float>(acc / H);
    }
  }
}
std::vector<float> Critics::q_of(const float* obs, const float* chunks, int n, bool target) {
  std::vector<float> out;
  q_of(obs, chunks, n, target, out);
  return out;
}

void Critics::vk_of(const MatF& obs, const MatF& x, const std::vector<int>& k, std::vector<float>& out) {
  const int n = static_cast<int>(x.cols());
  out.resize(static_cast<size_t>(n));
  if (vk_decisions_ == 0) {  // no training widths: plain chunks through vk
    const int w = width_for(0, n);
    vo_.resize(obs.rows(), w);
    vx_.resize(x.rows(), w);
    kk_.resize(static_cast<size_t>(w));
    for (int s = 0; s < n; s += w) {
      const int m = std::min(w, n - s);
      gather_padded(obs.data(), static_cast<int>(obs.rows()), s, m, vo_);
      gather_padded(x.data(), static_cast<int>(x.rows()), s, m, vx_);
      for (int j = 0; j < w; ++j) kk_[static_cast<size_t>(j)] = k[static_cast<size_t>(s + std::min(j, m - 1))];
      const MatF& y = vk.forward(vx_, kk_, vo_);
      for (int j = 0; j < m; ++j) out[s + j] = y(0, j);
    }
    return;
  }
  // Groups of one V_k minibatch (vk_decisions_ x P columns), each in the update's chunks,
  // chunk c through replica c: the replicas' workspaces keep the update's sizes.
  auto& reps = vk_replicas();
  reps.sync_weights();
  const int P = vk_positions_, w = vk_decisions_ * P, C = reps.size();
  vk_chunks_.resize(static_cast<size_t>(C));
  for (int s = 0; s < n; s += w) {
    const int m = std::min(w, n - s);
    auto task = [&](int c) {
      const nn::Range r = nn::chunk_range(vk_decisions_, c, C);
      VkChunk& ch = vk_chunks_[static_cast<size_t>(c)];
      const int c0 = s + r.begin * P, cols = r.size * P;
      if (cols == 0) return;
      ch.vo.resize(obs.rows(), cols);
      ch.vx.resize(x.rows(), cols);
      ch.kk.resize(static_cast<size_t>(cols));
      // Columns past the batch's end repeat its last column (their outputs are dropped).
      const int last = std::max(0, std::min(cols, s + m - c0));
      gather_padded(obs.data(), static_cast<int>(obs.rows()), c0, std::max(last, 1), ch.vo);
      gather_padded(x.data(), static_cast<int>(x.rows()), c0, std::max(last, 1), ch.vx);
      if (last == 0) {  // the whole chunk is padding: any valid column
        gather_padded(obs.data(), static_cast<int>(obs.rows()), n - 1, 1, ch.vo);
        gather_padded(x.data(), static_cast<int>(x.rows()), n - 1, 1, ch.vx);
      }
      for (int j = 0; j < cols; ++j) {
        const int src = last == 0 ? n - 1 : c0 + std::min(j, last - 1);
        ch.kk[static_cast<size_t>(j)] = k[static_cast<size_t>(src)];
      }
      const MatF& y = reps[c].forward(ch.vx, ch.kk, ch.vo);
      for (int j = 0; j < last; ++j) out[static_cast<size_t>(c0 + j)] = y(0, j);
    };
    if (pool) {
      pool->run(C, task);
    } else {
      for (int c = 0; c < C; ++c) task(c);
    }
  }
}
std::vector<float> Critics::vk_of(const MatF& obs, const MatF& x, const std::vector<int>& k) {
  std::vector<float> out;
  vk_of(obs, x, k, out);
  return out;
}

void Critics::prepare_q_targets() {
  if (q_params_.size() == q.size()) return;  // collected once: params() builds names (allocates)
  q_params_.clear();
  q_target_params_.clear();
  for (size_t h = 0; h < q.size(); ++h) {
    q_params_.push_back(q[h].params());
    q_target_params_.push_back(q_target[h].params());
  }
}

void Critics::update_q_target(int h, double tau) {
  const auto& src = q_params_.at(static_cast<size_t>(h));
  const auto& dst = q_target_params_.at(static_cast<size_t>(h));
  for (size_t p = 0; p < src.size(); ++p)
    for (Eigen::Index i = 0; i < src[p].size; ++i)
      dst[p].value[i] = static_cast<float>(tau * src[p].value[i] + (1.0 - tau) * dst[p].value[i]);
}

void Critics::update_q_targets(double tau) {
  prepare_q_targets();
  for (size_t h = 0; h < q.size(); ++h) update_q_target(static_cast<int>(h), tau);
}

}  // namespace dia::finetune
