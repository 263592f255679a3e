// The DDPM schedule and the coefficients of one denoising step (SPEC 3), written once
// here and used by the sampler, the trainer's BC loss and its log-probabilities.
#pragma once

#include <vector>

#include "runtime/model.h"

namespace dia {

// DPPO's cosine schedule for K steps, in double: betas, abar, abar_prev (SPEC 3).
struct CosineSchedule {
  std::vector<double> betas, alphas, alphas_cumprod, alphas_cumprod_prev;
};
CosineSchedule cosine_beta_schedule(int denoising_steps);

// Fills ddpm.betas / alphas_cumprod / alphas_cumprod_prev (float) from the cosine schedule.
void fill_cosine_schedule(int denoising_steps, DdpmConstants& ddpm);

// Per-time-index coefficients derived in double from the stored betas alone (abar =
// cumprod(1 - beta); the stored float alphas_cumprod arrays are not used), so the sampler
// and the trainer evaluate exactly the same formulas:
//   x0   = x0_from_xt[t] * x_t - x0_from_eps[t] * eps          (then clipped)
//   mu   = mu_from_x0[t] * x0 + mu_from_xt[t] * x_t
//   std  = exp(0.5 log(max(var_t, 1e-20)))
struct StepCoefficients {
  std::vector<float> x0_from_xt, x0_from_eps, mu_from_x0, mu_from_xt, std;
  // sqrt(abar_t), sqrt(1 - abar_t): the forward (noising) process of the BC loss.
  std::vector<float> sqrt_abar, sqrt_one_minus_abar;
};
StepCoefficients step_coefficients(const DdpmConstants& ddpm);

}  // namespace dia
