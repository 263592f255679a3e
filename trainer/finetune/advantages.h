// The advantage estimators of DPPO and DIA (SPEC 5, 6): outer GAE over decisions, the
// inner GAE inside one denoising chain, scale matching and the alpha mix, and the
// ablations of the paper's appendix "Design decisions". Pure functions on flat arrays so
// each formula has a test of its own; the trainer loop only wires them together.
//
// Layouts. Per-decision arrays are time-major [n_steps x n_envs], index t * n_envs + e
// (DPPO's reward_trajs layout). Per-(decision, chain position) arrays are [B x K_ft] with
// B = n_steps * n_envs decisions, index b * K_ft + k, k in sampling order (k = 0 is the
// input of the first fine-tuned step, the paper's chain index restricted to the fine-tuned
// steps). That order is the one DPPO's get_logprobs uses, so advantage, log-prob, discount
// and clip arrays line up entry for entry.
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/rng.h"

namespace dia::finetune {

// How an episode end enters the outer GAE. DPPO (agent/finetune/train_ppo_diffusion_agent.py
// with env/gym_utils/wrapper/multi_step.py) has a single `done` = terminated OR truncated
// (MultiStep sets done at max_episode_steps) and uses nonterminal = 1 - done both to cut the
// bootstrap and to cut the GAE recursion, so a truncated episode is not bootstrapped.
// kDppo mirrors that exactly and is the default. kBootstrapTruncated is the textbook
// alternative: a truncation cuts the recursion but bootstraps with V of the final
// observation of the truncated episode (truncation_values).
enum class TruncationMode { kDppo, kBootstrapTruncated };

struct OuterGaeInput {
  int n_steps = 0, n_envs = 0;
  std::vector<float> rewards;     // [T x N] (scaled) chunk rewards
  std::vector<float> values;      // [T x N] V(s_t) from before this iteration's updates
  std::vector<float> last_values; // [N] V of the observation after the last decision
  std::vector<uint8_t> terminated;  // [T x N]
  std::vector<uint8_t> truncated;   // [T x N]
  // [T x N] V(final observation) where truncated (only read in kBootstrapTruncated).
  std::vector<float> truncation_values;
};

struct OuterGaeResult {
  std::vector<float> advantages;  // [T x N]
  std::vector<float> returns;     // advantages + values (SPEC 5)
};

// SPEC 5: delta_t = r_t + gamma V(s_{t+1}) (1 - term_t) - V(s_t),
//         A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}, V(s_T) = last_values.
OuterGaeResult outer_gae(const OuterGaeInput& in, double gamma, double gae_lambda,
                         TruncationMode mode = TruncationMode::kDppo);
// The same into out, whose vectors keep their capacity (no allocation once sized; issue 10).
// Every `_into` form below is its function's twin in that sense, with identical results.
void outer_gae_into(const OuterGaeInput& in, double gamma, double gae_lambda, TruncationMode mode,
                    OuterGaeResult& out);

// SPEC 6.3: inner TD inside one chain, no discount, no bootstrapping into the next chain.
// chain_values is [B x (K_ft + 1)]: V_k(s_t, x_{t,k}) for k < K_ft and, in the last column,
// V_{K_ft} := Qhat(s_t, a_t). Returns A_in [B x K_ft] with
//   delta_k = V_{k+1} - V_k,  A_in_k = delta_k + lambda_in A_in_{k+1},  A_in_{K_ft} = 0.
std::vector<float> inner_gae(const std::vector<float>& chain_values, int n_decisions, int k_ft,
                             double lambda_in);
void inner_gae_into(const std::vector<float>& chain_values, int n_decisions, int k_ft, double lambda_in,
                    std::vector<float>& out);

// The `inner_deltas: gaussian` control (appendix "Design decisions"): the same recursion on
// independent N(0,1) deltas drawn from `rng` in (b, k) order, B * K_ft normals.
std::vector<float> inner_gae_gaussian(int n_decisions, int k_ft, double lambda_in,
                                      PhiloxStream& rng);
void inner_gae_gaussian_into(int n_decisions, int k_ft, double lambda_in, PhiloxStream& rng,
                             std::vector<float>& out);

// Standard deviation with the n-1 denominator (torch.std's default), in double.
double sample_sd(const std::vector<float>& x);
// Standard deviation with the n denominator (numpy's np.std), in double; 0 if empty.
double population_sd(const std::vector<float>& x);

// Diagnostic (not in SPEC): the Pearson correlation over decisions between the inner
// advantage summed along each chain, sum_k A_in[b, k], and the outer A_out[b]. With
// lambda_in = 1 the sum is Qhat - V_0, an estimate of the same advantage as A_out, so a
// value near 0 or below says the inner term does not agree with the realised returns.
// NaN if either has no spread. inner_adv: [B x K_ft].
double inner_outer_correlation(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv);

// SPEC 6.4: c_B = sd(A_out) / sd(A_in) over the whole iteration batch (all t; all t,k).
// 0 when A_in has no spread (nothing to match; A_comb is then A_out). `scale_match: false`
// callers use 1 instead.
double scale_match(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv);

// SPEC 6.4 in the authors' recipe: c = (sd(A_out) + 1e-8) / (sd(A_in) + 1e-8) with numpy's
// population sd, over the whole batch (A_out over decisions, A_in over all (b, k)).
double scale_match_authors(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv);

// The authors' noise control (`inner_deltas: noise`): n independent N(0,1) draws from rng,
// rescaled to population sd target_sd (the sd of the scale-matched inner advantage they
// replace), into out.
void same_sd_noise_into(size_t n, double target_sd, PhiloxStream& rng, std::vector<float>& out);

// SPEC 6.4: A_comb[b, k] = A_out[b] + alpha c A_in[b, k]. With alpha = 0 this is A_out
// repeated over k bit for bit (0 * finite = 0 and a + 0 = a), which is how DPPO is DIA with
// alpha = 0.
std::vector<float> combine_advantages(const std::vector<float>& outer_adv,
                                      const std::vector<float>& inner_adv, int k_ft,
                                      double alpha, double c);
void combine_advantages_into(const std::vector<float>& outer_adv, const std::vector<float>& inner_adv,
                             int k_ft, double alpha, double c, std::vector<float>& out);

// Outer advantage repeated over the chain: DPPO's repeat_interleave(K_ft).
std::vector<float> repeat_over_chain(const std::vector<float>& outer_adv, int k_ft);
void repeat_over_chain_into(const std::vector<float>& outer_adv, int k_ft, std::vector<float>& out);

// The `flat_gae` ablation (appendix "Scope of the inner MDP"): one GAE over the flattened
// chain of (s_t, x_{t,k}, k) states, env reward on each chain's last step, zero elsewhere.
// flat_values is [T x N x K_ft] in (t, e, k) order, V_flat(s_t, x_{t,k}, k);
// last_values [N] is V_flat at (s_T, x_{T,0}, 0). The discount gamma applies once per
// decision (on the step from a chain's last position into the next chain), lambda on every
// flattened step, and done cuts at the chain boundary exactly as the outer GAE
// (TruncationMode kDppo). Returns advantages and returns, both [B x K_ft] in (b, k) order
// with b = t * N + e.
struct FlatGaeResult {
  std::vector<float> advantages, returns;
};
FlatGaeResult flat_gae(int n_steps, int n_envs, int k_ft, const std::vector<float>& rewards,
                       const std::vector<float>& flat_values, const std::vector<float>& last_values,
                       const std::vector<uint8_t>& dones, double gamma, double gae_lambda);
void flat_gae_into(int n_steps, int n_envs, int k_ft, const std::vector<float>& rewards,
                   const std::vector<float>& flat_values, const std::vector<float>& last_values,
                   const std::vector<uint8_t>& dones, double gamma, double gae_lambda, FlatGaeResult& out);

}  // namespace dia::finetune
