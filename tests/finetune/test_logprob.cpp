// SPEC 4 semantics: the Gaussian log density, the per-element clamp to [-5, 2], the mean
// over the executed rows only, and the gradient w.r.t. mu by finite differences.
#include <gtest/gtest.h>

#include <cmath>

#include "trainer/finetune/logprob.h"

using namespace dia::finetune;

TEST(Logprob, GaussianDensityMeanOverExecutedRows) {
  // Ta 4, Da 2, act_steps 2: rows 2 and 3 must not matter.
  std::vector<float> mu(8, 0.0f), x = {0.1f, -0.05f, 0.0f, 0.02f, 9, 9, 9, 9};
  const float s = 0.1f;
  double expect = 0;
  for (int i = 0; i < 4; ++i)
    expect += -0.5 * (x[i] / s) * (x[i] / s) - std::log(s) - 0.5 * std::log(2 * M_PI);
  expect /= 4;
  EXPECT_NEAR(denoising_logprob(x.data(), mu.data(), s, 4, 2, 2), expect, 1e-5);
  x[5] = -100;  // an unexecuted row
  EXPECT_NEAR(denoising_logprob(x.data(), mu.data(), s, 4, 2, 2), expect, 1e-5);
}

TEST(Logprob, PerElementClamp) {
  std::vector<float> mu(2, 0.0f), x = {0.0f, 5.0f};
  // std 0.01 at x = mu: log density 3.686 > 2 -> 2; x = 5: hugely negative -> -5.
  EXPECT_NEAR(denoising_logprob(x.data(), mu.data(), 0.01f, 1, 2, 1), (2.0 - 5.0) / 2, 1e-6);
  // std 0.1 at x = mu: 1.3836 (inside), unclamped.
  x = {0.0f, 0.0f};
  EXPECT_NEAR(denoising_logprob(x.data(), mu.data(), 0.1f, 1, 2, 1),
              -std::log(0.1) - 0.5 * std::log(2 * M_PI), 1e-5);
  EXPECT_FLOAT_EQ(logprob_std(0.02f, 0.1f), 0.1f);
  EXPECT_FLOAT_EQ(logprob_std(0.3f, 0.1f), 0.3f);
}

TEST(Logprob, GradientWrtMuByFiniteDifferencesZeroWhereClamped) {
  const int Ta = 4, Da = 3, act = 3;
  std::vector<float> x(Ta * Da), mu(Ta * Da), g(Ta * Da);
  for (int i = 0; i < Ta * Da; ++i) {
    x[i] = 0.05f * std::sin(1.3f * i);
    mu[i] = 0.04f * std::cos(0.7f * i);
  }
  mu[4] = 3.0f;  // clamped at -5 with std 0.2
  const float s = 0.2f;
  denoising_logprob(x.data(), mu.data(), s, Ta, Da, act, g.data());
  const float h = 1e-3f;
  for (int i = 0; i < Ta * Da; ++i) {
    auto p = mu, m = mu;
    p[i] += h;
    m[i] -= h;
    const double fd = (denoising_logprob(x.data(), p.data(), s, Ta, Da, act) -
                       denoising_logprob(x.data(), m.data(), s, Ta, Da, act)) /
                      (2 * h);
    EXPECT_NEAR(g[i], fd, 2e-3) << i;
  }
  EXPECT_EQ(g[4], 0.0f);
  for (int i = act * Da; i < Ta * Da; ++i) EXPECT_EQ(g[i], 0.0f);
  EXPECT_NE(g[0], 0.0f);
}
