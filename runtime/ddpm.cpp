#include "runtime/ddpm.h"

#include <algorithm>
#include <cmath>

namespace dia {

CosineSchedule cosine_beta_schedule(int K) {
  // SPEC 3: n = K + 1 points u = linspace(0, n, n) (numpy: n values from 0 to n inclusive),
  // abar(u) = cos(((u/n) + s)/(1+s) * pi/2)^2 with s = 0.008, normalised by abar(0).
  const int n = K + 1;
  const double s = 0.008;
  std::vector<double> abar(n);
  for (int i = 0; i < n; ++i) {
    const double u = (n == 1) ? 0.0 : static_cast<double>(n) * i / (n - 1);
    const double c = std::cos(((u / n) + s) / (1.0 + s) * M_PI * 0.5);
    abar[i] = c * c;
  }
  const double a0 = abar[0];
  for (double& a : abar) a /= a0;
  CosineSchedule out;
  out.betas.resize(K);
  out.alphas.resize(K);
  out.alphas_cumprod.resize(K);
  out.alphas_cumprod_prev.resize(K);
  double prod = 1.0;
  for (int t = 0; t < K; ++t) {
    out.betas[t] = std::clamp(1.0 - abar[t + 1] / abar[t], 0.0, 0.999);
    out.alphas[t] = 1.0 - out.betas[t];
    out.alphas_cumprod_prev[t] = prod;
    prod *= out.alphas[t];
    out.alphas_cumprod[t] = prod;
  }
  return out;
}

void fill_cosine_schedule(int K, DdpmConstants& ddpm) {
  const CosineSchedule s = cosine_beta_schedule(K);
  ddpm.denoising_steps = K;
  ddpm.betas.assign(s.betas.begin(), s.betas.end());
  ddpm.alphas_cumprod.assign(s.alphas_cumprod.begin(), s.alphas_cumprod.end());
  ddpm.alphas_cumprod_prev.assign(s.alphas_cumprod_prev.begin(), s.alphas_cumprod_prev.end());
}

StepCoefficients step_coefficients(const DdpmConstants& ddpm) {
  const size_t K = ddpm.betas.size();
  StepCoefficients c;
  for (auto* v : {&c.x0_from_xt, &c.x0_from_eps, &c.mu_from_x0, &c.mu_from_xt, &c.std,
                  &c.sqrt_abar, &c.sqrt_one_minus_abar})
    v->resize(K);
  // Everything in double from the stored betas alone: abar_t = prod_{i<=t} (1 - beta_i) and
  // abar_prev_t = abar_{t-1} (1 at t = 0), each coefficient rounded to float once. The
  // stored float alphas_cumprod / alphas_cumprod_prev are not read: 1 - abar_t is small at
  // t = 0, 1 (about beta_0 = 6e-4 at K = 100), so one float ulp of abar there is a relative
  // error of up to 2e-5 in mu_from_xt and the others (issue 13 item 6).
  double abar_prev = 1.0;
  for (size_t t = 0; t < K; ++t) {
    const double beta = ddpm.betas[t];
    const double alpha = 1.0 - beta;
    const double abar = abar_prev * alpha;
    c.x0_from_xt[t] = static_cast<float>(std::sqrt(1.0 / abar));
    c.x0_from_eps[t] = static_cast<float>(std::sqrt(1.0 / abar - 1.0));
    c.mu_from_x0[t] = static_cast<float>(beta * std::sqrt(abar_prev) / (1.0 - abar));
    c.mu_from_xt[t] = static_cast<float>((1.0 - abar_prev) * std::sqrt(alpha) / (1.0 - abar));
    const double var = beta * (1.0 - abar_prev) / (1.0 - abar);
    c.std[t] = static_cast<float>(std::exp(0.5 * std::log(std::max(var, 1e-20))));
    c.sqrt_abar[t] = static_cast<float>(std::sqrt(abar));
    c.sqrt_one_minus_abar[t] = static_cast<float>(std::sqrt(1.0 - abar));
    abar_prev = abar;
  }
  return c;
}

}  // namespace dia
