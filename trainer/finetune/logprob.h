// Denoising log-probabilities (SPEC 4), as DPPO's get_logprobs + PPODiffusion.loss compute
// them: a Gaussian per element with std = max(std_t, min_logprob_denoising_std), each
// element's log density clamped to [-5, 2], then the MEAN over the first act_steps rows of
// the chunk and all Da columns. One scalar per (decision, denoising step).
#pragma once

#include <vector>

namespace dia::finetune {

// std used by the log density at DDPM time t: max(std_t, min_logprob_denoising_std).
float logprob_std(float std_t, float min_logprob_denoising_std);

// x_next, mu: one chunk, row-major [Ta x Da] (Ta = horizon_steps), normalised units.
// Returns the clamped mean log density over rows 0..act_steps-1. If grad_mu is given
// (Ta*Da entries, overwritten) it receives d(result)/d(mu): (x - mu) / std^2 / (act_steps Da)
// on the executed rows where the element is inside the clamp, 0 elsewhere (the clamp's
// gradient is 0 outside [-5, 2], as torch.clamp's).
float denoising_logprob(const float* x_next, const float* mu, float std, int horizon_steps,
                        int action_dim, int act_steps, float* grad_mu = nullptr);

constexpr float kLogprobClampMin = -5.0f;  // PPODiffusion.loss: clamp(min=-5, max=2)
constexpr float kLogprobClampMax = 2.0f;

}  // namespace dia::finetune
