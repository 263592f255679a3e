#include "trainer/finetune/probe.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "runtime/rng.h"

namespace dia::finetune {

ProbeCritics::ProbeCritics(const PolicyModel& m) {
  if (!m.critics || !m.critics->inner_value || m.critics->q_heads.empty() || !m.critics->value)
    throw std::invalid_argument("no DIA critics (V, Q heads, V_k) to probe: the checkpoint is not from a DIA run");
  K_ = m.ddpm.ft_denoising_steps;
  critics_ = Critics::for_evaluation(*m.critics, m.dims);
}

double ProbeCritics::value(const float* obs_n) { return critics_->value_of(obs_n, 1)[0]; }

std::vector<double> ProbeCritics::read_chains(const float* obs_n, const float* chains, int n) {
  const int A = critics_->x_dim, O = critics_->obs_size;
  const size_t clen = static_cast<size_t>(K_ + 1) * A;
  MatF vo(O, static_cast<Eigen::Index>(n) * K_), vx(A, static_cast<Eigen::Index>(n) * K_);
  std::vector<int> kk(static_cast<size_t>(n) * K_);
  std::vector<float> obs_rep(static_cast<size_t>(n) * O), last(static_cast<size_t>(n) * A);
  for (int i = 0; i < n; ++i) {
    const float* c = chains + i * clen;
    for (int k = 0; k < K_; ++k) {
      const int col = i * K_ + k;
      std::copy(obs_n, obs_n + O, vo.col(col).data());
      std::copy(c + static_cast<size_t>(k) * A, c + static_cast<size_t>(k + 1) * A, vx.col(col).data());
      kk[col] = k;
    }
    std::copy(obs_n, obs_n + O, obs_rep.begin() + static_cast<size_t>(i) * O);
    std::copy(c + static_cast<size_t>(K_) * A, c + clen, last.begin() + static_cast<size_t>(i) * A);
  }
  std::vector<double> out(static_cast<size_t>(n) * (K_ + 1));
  if (K_ > 0) {
    const auto v = critics_->vk_of(vo, vx, kk);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < K_; ++k) out[static_cast<size_t>(i) * (K_ + 1) + k] = v[static_cast<size_t>(i) * K_ + k];
  }
  const auto qhat = critics_->q_of(obs_rep.data(), last.data(), n, false);  // mean over heads
  for (int i = 0; i < n; ++i) out[static_cast<size_t>(i) * (K_ + 1) + K_] = qhat[i];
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
