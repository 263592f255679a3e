#include "trainer/finetune/logprob.h"

#include <algorithm>
#include <cmath>

namespace dia::finetune {

float logprob_std(float std_t, float min_logprob_denoising_std) {
  return std::max(std_t, min_logprob_denoising_std);
}

float denoising_logprob(const float* x_next, const float* mu, float std, int horizon_steps,
                        int action_dim, int act_steps, float* grad_mu) {
  // torch.distributions.Normal.log_prob: -(x-mu)^2/(2 var) - log(std) - log(sqrt(2 pi)).
  const double var = static_cast<double>(std) * std;
  const double log_norm = std::log(static_cast<double>(std)) + 0.5 * std::log(2.0 * M_PI);
  const int n_exec = act_steps * action_dim;
  const double inv_count = 1.0 / n_exec;
  if (grad_mu) std::fill(grad_mu, grad_mu + horizon_steps * action_dim, 0.0f);
  double sum = 0.0;
  for (int i = 0; i < n_exec; ++i) {
    const double d = static_cast<double>(x_next[i]) - mu[i];
    const double lp = -d * d / (2.0 * var) - log_norm;
    const double clamped = std::min<double>(std::max<double>(lp, kLogprobClampMin), kLogprobClampMax);
    sum += clamped;
    if (grad_mu && lp >= kLogprobClampMin && lp <= kLogprobClampMax)
      grad_mu[i] = static_cast<float>(d / var * inv_count);
  }
  return static_cast<float>(sum * inv_count);
}

}  // namespace dia::finetune
