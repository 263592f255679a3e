// The PPO pieces of DPPO's PPODiffusion.loss (SPEC 5), each on flat [B x K_ft] arrays in
// (decision b, fine-tuned step j) order, j in sampling order (j = 0 is the first, noisiest
// fine-tuned step).
#pragma once

#include <vector>

#include "runtime/rng.h"

namespace dia::finetune {

// Fisher-Yates over the existing order of v, as np.random.shuffle: the result depends on
// v's order on entry, so minibatch sequences are reproducible only with the same history.
void shuffle_indices(std::vector<int>& v, PhiloxStream& rng);

// SPEC 5.2: gamma_denoising^(K_ft - 1 - j), j = 0..K_ft-1; the earliest step is
// attenuated most (DPPO: [gamma**i for i in reversed(range(K_ft))]).
std::vector<float> denoising_discount(int k_ft, double gamma_denoising);

// SPEC 5.3: eps_j = base + (max - base) (exp(rate tau) - 1) / (exp(rate) - 1),
// tau = j / (K_ft - 1); K_ft = 1 gives max (DPPO). rate = 0 is the limit, linear in tau.
std::vector<float> clip_coefficients(int k_ft, double clip_base, double clip_max, double rate);

// SPEC 5.1: a := (a - mean) / (sd + 1e-8) over the minibatch entries, in place. sd is the
// population sd (n denominator), so a DPPO advantage repeated over the chain normalises to
// the same values as the per-decision vector: DPPO is DIA with alpha = 0 in one code path.
// torch's a.std() divides by n - 1; the two differ by the factor sqrt((n-1)/n), 0.08% at
// DPPO's Avoid minibatch of 625 decisions (docs/FINETUNE.md).
void normalize_advantages(std::vector<float>& a);

// Scale the normalised advantages by the denoising discount, entry (b, j) by disc[j].
void apply_denoising_discount(std::vector<float>& a, const std::vector<float>& disc);
// The same for a minibatch of (decision, step) pairs: entry i by disc[steps[i]].
void apply_denoising_discount(std::vector<float>& a, const std::vector<float>& disc, const std::vector<int>& steps);

struct PolicyLossStats {
  double loss = 0;       // mean(max(-A r, -A clip(r, 1 - eps_j, 1 + eps_j)))
  double approx_kl = 0;  // mean((r - 1) - log r), k3 estimator (SPEC 5.5)
  double clipfrac = 0;   // mean(|r - 1| > eps_j)
  double ratio_mean = 0;
};

// SPEC 5.4. adv, new_logprob, old_logprob: [B x K_ft]; clip: [K_ft]. If grad_new_logprob is
// given it receives d(loss)/d(new_logprob): -A r / n where the unclipped term is the max
// (or both agree), 0 where the clipped constant wins.
PolicyLossStats clipped_policy_loss(const std::vector<float>& adv,
                                    const std::vector<float>& new_logprob,
                                    const std::vector<float>& old_logprob,
                                    const std::vector<float>& clip, int k_ft,
                                    std::vector<float>* grad_new_logprob);
// The same over sampled (decision, step) pairs (SPEC 5: DPPO's and the authors' minibatch):
// entry i has fine-tuned step steps[i], its clip clip[steps[i]].
PolicyLossStats clipped_policy_loss(const std::vector<float>& adv, const std::vector<float>& new_logprob,
                                    const std::vector<float>& old_logprob, const std::vector<float>& clip,
                                    const std::vector<int>& steps, std::vector<float>* grad_new_logprob);

// 1 - Var(y - pred) / Var(y) (population variances, numpy's np.var); NaN if Var(y) = 0.
double explained_variance(const std::vector<float>& pred, const std::vector<float>& y);

}  // namespace dia::finetune
