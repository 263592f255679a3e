#include "trainer/finetune/probe.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "runtime/rng.h"
#include "trainer/config/config.h"
#include "trainer/finetune/finetune_config.h"

namespace dia::finetune {

ProbeCritics::ProbeCritics(const PolicyModel& m) {
  if (!m.critics || !m.critics->inner_value || m.critics->q_heads.empty() || !m.critics->value)
    throw std::invalid_argument("no DIA critics (V, Q heads, V_k) to probe: the checkpoint is not from a DIA run");
  K_ = m.ddpm.ft_denoising_steps;
  final_clip_ = m.ddpm.final_action_clip_value;
  critics_ = Critics::for_evaluation(*m.critics, m.dims);
  if (!m.metadata.config_text.empty()) {
    auto c = config::Config::from_string(m.metadata.config_text, {}, "the checkpoint's config");
    vk_end_ = c.has("dia.recipe") ? c.get_string("dia.recipe", "authors") == "authors" : !names_v2_only_keys(c);
    if (c.has("dia.q_aggregation") && c.get_string("dia.q_aggregation", "mean") == "min")
      critics_->aggregation = QAggregation::kMin;
  }
}

std::vector<float> ProbeCritics::chain_ends(const float* chains, int n) const {
  const int A = critics_->x_dim;
  const size_t clen = static_cast<size_t>(K_ + 1) * A;
  std::vector<float> last(static_cast<size_t>(n) * A);
  for (int i = 0; i < n; ++i)
    for (int e = 0; e < A; ++e) {
      float x = chains[i * clen + static_cast<size_t>(K_) * A + e];
      if (final_clip_) x = std::clamp(x, -*final_clip_, *final_clip_);
      last[static_cast<size_t>(i) * A + e] = x;
    }
  return last;
}

std::vector<double> ProbeCritics::qhat(const float* obs_n, const float* chains, int n) {
  const int O = critics_->obs_size;
  std::vector<float> obs_rep(static_cast<size_t>(n) * O);
  for (int i = 0; i < n; ++i) std::copy(obs_n, obs_n + O, obs_rep.begin() + static_cast<size_t>(i) * O);
  const auto last = chain_ends(chains, n);
  const auto q = critics_->q_of(obs_rep.data(), last.data(), n, false);
  return std::vector<double>(q.begin(), q.end());
}

WithinStateShare within_state_share(const std::vector<double>& x, int n_states, int n) {
  if (n_states < 1 || n < 2 || x.size() != static_cast<size_t>(n_states) * n)
    throw std::invalid_argument("within_state_share: needs n_states x n values, n >= 2");
  double mean = 0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(x.size());
  double total = 0, within = 0;
  for (double v : x) total += (v - mean) * (v - mean);
  total /= static_cast<double>(x.size());
  for (int s = 0; s < n_states; ++s) {
    double m = 0, var = 0;
    for (int i = 0; i < n; ++i) m += x[static_cast<size_t>(s) * n + i];
    m /= n;
    for (int i = 0; i < n; ++i) var += (x[static_cast<size_t>(s) * n + i] - m) * (x[static_cast<size_t>(s) * n + i] - m);
    within += var / n;
  }
  within /= n_states;
  WithinStateShare r;
  r.total_sd = std::sqrt(total);
  r.within_sd = std::sqrt(within);
  r.share = total > 0 ? within / total : std::nan("");
  return r;
}

double ProbeCritics::value(const float* obs_n) { return critics_->value_of(obs_n, 1)[0]; }

std::vector<double> ProbeCritics::read_chains(const float* obs_n, const float* chains, int n) {
  const int A = critics_->x_dim, O = critics_->obs_size;
  const size_t clen = static_cast<size_t>(K_ + 1) * A;
  const int P = vk_end_ ? K_ + 1 : K_;  // positions read from the V_k network
  const auto last = chain_ends(chains, n);
  MatF vo(O, static_cast<Eigen::Index>(n) * P), vx(A, static_cast<Eigen::Index>(n) * P);
  std::vector<int> kk(static_cast<size_t>(n) * P);
  for (int i = 0; i < n; ++i) {
    const float* c = chains + i * clen;
    for (int k = 0; k < P; ++k) {
      const int col = i * P + k;
      std::copy(obs_n, obs_n + O, vo.col(col).data());
      const float* x = k == K_ ? last.data() + static_cast<size_t>(i) * A : c + static_cast<size_t>(k) * A;
      std::copy(x, x + A, vx.col(col).data());
      kk[col] = k;
    }
  }
  std::vector<double> out(static_cast<size_t>(n) * (K_ + 1));
  if (P > 0) {
    const auto v = critics_->vk_of(vo, vx, kk);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < P; ++k) out[static_cast<size_t>(i) * (K_ + 1) + k] = v[static_cast<size_t>(i) * P + k];
  }
  if (!vk_end_) {
    const auto q = qhat(obs_n, chains, n);  // v2: V_{K_ft} := Qhat
    for (int i = 0; i < n; ++i) out[static_cast<size_t>(i) * (K_ + 1) + K_] = q[i];
  }
  return out;
}

std::vector<float> shared_latent_chains(Session& session, const float* obs_n, const float* x0,
                                        int n, uint64_t seed) {
  const Policy& p = session.policy();
  const int K = p.ft_denoising_steps(), A = p.action_size(), O = p.obs_size();
  if (n < 1 || n > session.options().max_batch)
    throw std::invalid_argument("shared_latent_chains: n must be in [1, max_batch]");
  std::vector<float> obs_rep(static_cast<size_t>(n) * O), x(static_cast<size_t>(n) * A),
      noise(static_cast<size_t>(n) * A), next(static_cast<size_t>(n) * A),
      chains(static_cast<size_t>(n) * (K + 1) * A);
  for (int i = 0; i < n; ++i) {
    std::copy(obs_n, obs_n + O, obs_rep.begin() + static_cast<size_t>(i) * O);
    std::copy(x0, x0 + A, x.begin() + static_cast<size_t>(i) * A);
  }
  PhiloxStream rng(seed, 0);
  auto record = [&](int k) {
    for (int i = 0; i < n; ++i)
      std::copy(x.begin() + static_cast<size_t>(i) * A, x.begin() + static_cast<size_t>(i + 1) * A,
                chains.begin() + (static_cast<size_t>(i) * (K + 1) + k) * A);
  };
  record(0);
  for (int k = 0; k < K; ++k) {
    const int t = K - 1 - k;  // fine-tuned position k runs denoising time t (runtime/policy.cpp)
    for (auto& z : noise) z = rng.normal();
    const char* msg = nullptr;
    if (session.denoise_step(ActorId::kFinetuned, n, x.data(), t, obs_rep.data(), noise.data(), next.data(),
                             nullptr, nullptr, /*exploring=*/true, &msg) != Status::kOk)
      throw std::runtime_error(std::string("shared_latent_chains: ") + (msg ? msg : "denoise_step failed"));
    x.swap(next);
    record(k + 1);
  }
  return chains;
}

}  // namespace dia::finetune
