// The inner-value probe of the paper's appendix "Probing the inner value over the denoising
// chain", on the critics saved in a .dia (SPEC 7: reproducible from a checkpoint).
// - read_chains: V_k(s, x_k) for k = 0..K_ft-1 along recorded chains, and V_{K_ft}: the V_k
//   network at the executed chunk for a checkpoint of DIA's authors' recipe (its V_k is
//   trained there), Qhat(s, a) for recipe v2 (SPEC 6.2 as first written); plus V(s).
// - within_state_share: how much of a quantity's variance over (state, chain) pairs lies
//   between chains at the same state (docs/FINETUNE.md, "The inner-value probe").
// - shared_latent_chains: N chains at one state that all start from the same latent at
//   fine-tuned position 0, so all divergence comes from the fine-tuned steps' noise
//   (appendix "V_k reacts as the chain denoises").
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "runtime/model.h"
#include "runtime/policy.h"
#include "trainer/finetune/critics.h"

namespace dia::finetune {

// The saved critics (trainer/finetune/critics.h), evaluated the way fine-tuning does.
class ProbeCritics {
 public:
  // Throws std::invalid_argument if the model carries no V, Q heads or V_k.
  // The recipe comes from the checkpoint's config (metadata.config_text: dia.recipe; a
  // config without the key is v2's).
  explicit ProbeCritics(const PolicyModel& model);
  // obs_n: one normalised observation (obs_size). chains: n x (K_ft + 1) x action_size,
  // normalised, as Session::act_batch records them. Returns n x (K_ft + 1): V_0..V_{K_ft-1}
  // from the network, then V_{K_ft} (above).
  std::vector<double> read_chains(const float* obs_n, const float* chains, int n);
  // Qhat(s, x_{K_ft}) per chain: the heads' mean (or min, as the run aggregated them).
  std::vector<double> qhat(const float* obs_n, const float* chains, int n);
  double value(const float* obs_n);  // V(s)
  bool vk_at_chain_end() const { return vk_end_; }

 private:
  // The chains' executed chunks, after the final clip (as the trainer gave them to Q and V_k).
  std::vector<float> chain_ends(const float* chains, int n) const;
  int K_ = 0;
  bool vk_end_ = false;
  std::optional<float> final_clip_;
  std::unique_ptr<Critics> critics_;
};

// n chains from x_0 (normalised, action_size floats) through the K_ft fine-tuned steps of
// `session`'s policy with exploring noise drawn from Philox (seed, stream 0). Returns
// n x (K_ft + 1) x action_size, entry 0 = x_0 for every chain. session.max_batch >= n.
struct WithinStateShare {
  double total_sd = 0, within_sd = 0;  // population sds: over all pairs, and sqrt(mean_s Var(x | s))
  double share = 0;                    // mean_s Var(x | s) / Var(x); NaN when Var(x) = 0
};
// x[s * n + i] for states s < n_states and chains i < n.
WithinStateShare within_state_share(const std::vector<double>& x, int n_states, int n);

std::vector<float> shared_latent_chains(Session& session, const float* obs_n, const float* x0,
                                        int n, uint64_t seed);

}  // namespace dia::finetune
