// The inner-value probe of the paper's appendix "Probing the inner value over the denoising
// chain", on the critics saved in a .dia (SPEC 7: reproducible from a checkpoint).
// - read_chains: V_k(s, x_k) for k = 0..K_ft-1 along recorded chains, and V_{K_ft} :=
//   Qhat(s, a) with a the chain's last entry (SPEC 6.2), plus V(s).
// - shared_latent_chains: N chains at one state that all start from the same latent at
//   fine-tuned position 0, so all divergence comes from the fine-tuned steps' noise
//   (appendix "V_k reacts as the chain denoises").
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "runtime/model.h"
#include "runtime/policy.h"
#include "trainer/finetune/critics.h"

namespace dia::finetune {

// The saved critics (trainer/finetune/critics.h), evaluated the way fine-tuning does.
class ProbeCritics {
 public:
  // Throws std::invalid_argument if the model carries no V, Q heads or V_k.
  explicit ProbeCritics(const PolicyModel& model);
  // obs_n: one normalised observation (obs_size). chains: n x (K_ft + 1) x action_size,
  // normalised, as Session::act_batch records them. Returns n x (K_ft + 1): V_0..V_{K_ft-1}
  // from the network, then Qhat(s, x_{K_ft}).
  std::vector<double> read_chains(const float* obs_n, const float* chains, int n);
  double value(const float* obs_n);  // V(s)

 private:
  int K_ = 0;
  std::unique_ptr<Critics> critics_;
};

// n chains from x_0 (normalised, action_size floats) through the K_ft fine-tuned steps of
// `session`'s policy with exploring noise drawn from Philox (seed, stream 0). Returns
// n x (K_ft + 1) x action_size, entry 0 = x_0 for every chain. session.max_batch >= n.
std::vector<float> shared_latent_chains(Session& session, const float* obs_n, const float* x0,
                                        int n, uint64_t seed);

}  // namespace dia::finetune
