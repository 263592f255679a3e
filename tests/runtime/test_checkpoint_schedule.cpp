// The cosine schedule (SPEC 3) for K = 20 and K = 100 against an independent computation
// written here from the SPEC text, and the step coefficients against their formulas.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "runtime/ddpm.h"

namespace dia {
namespace {

struct RefSchedule {
  std::vector<double> betas, abar, abar_prev;
};

// SPEC 3, literally: n = K+1 points u = linspace(0, n, n), abar(u) = cos(((u/n) + 0.008) /
// 1.008 * pi/2)^2 normalised by its first value, beta = 1 - abar[1:]/abar[:-1] clipped to
// [0, 0.999], abar_t = cumprod(1 - beta), abar_prev = [1, abar_0 .. abar_{K-2}].
RefSchedule reference(int K) {
  const int n = K + 1;
  const double pi = std::acos(-1.0);
  std::vector<double> curve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double step = static_cast<double>(n) / (n - 1);  // numpy linspace spacing
    const double u = i * step;
    const double c = std::cos((u / n + 0.008) / 1.008 * pi / 2.0);
    curve[static_cast<size_t>(i)] = c * c;
  }
  const double first = curve[0];
  for (double& c : curve) c /= first;
  RefSchedule r;
  double prod = 1.0;
  for (int t = 0; t < K; ++t) {
    double beta = 1.0 - curve[static_cast<size_t>(t + 1)] / curve[static_cast<size_t>(t)];
    beta = beta < 0.0 ? 0.0 : (beta > 0.999 ? 0.999 : beta);
    r.betas.push_back(beta);
    r.abar_prev.push_back(prod);
    prod *= 1.0 - beta;
    r.abar.push_back(prod);
  }
  return r;
}

class CosineSchedule : public ::testing::TestWithParam<int> {};

TEST_P(CosineSchedule, MatchesTheIndependentComputation) {
  const int K = GetParam();
  const RefSchedule ref = reference(K);
  const dia::CosineSchedule s = cosine_beta_schedule(K);
  ASSERT_EQ(s.betas.size(), static_cast<size_t>(K));
  ASSERT_EQ(s.alphas_cumprod.size(), static_cast<size_t>(K));
  ASSERT_EQ(s.alphas_cumprod_prev.size(), static_cast<size_t>(K));
  ASSERT_EQ(s.alphas.size(), static_cast<size_t>(K));
  for (int t = 0; t < K; ++t) {
    const auto i = static_cast<size_t>(t);
    EXPECT_NEAR(s.betas[i], ref.betas[i], 1e-12 * std::max(1.0, ref.betas[i])) << t;
    EXPECT_NEAR(s.alphas[i], 1.0 - ref.betas[i], 1e-12) << t;
    EXPECT_NEAR(s.alphas_cumprod[i], ref.abar[i], 1e-12 * ref.abar[i] + 1e-300) << t;
    EXPECT_NEAR(s.alphas_cumprod_prev[i], ref.abar_prev[i], 1e-12 * ref.abar_prev[i]) << t;
  }
  // The float arrays a checkpoint stores are those values rounded once.
  DdpmConstants d;
  fill_cosine_schedule(K, d);
  EXPECT_EQ(d.denoising_steps, K);
  for (int t = 0; t < K; ++t) {
    const auto i = static_cast<size_t>(t);
    EXPECT_NEAR(d.betas[i], ref.betas[i], 1e-7 * ref.betas[i]) << t;
    EXPECT_NEAR(d.alphas_cumprod[i], ref.abar[i], 1e-7 * ref.abar[i]) << t;
    EXPECT_NEAR(d.alphas_cumprod_prev[i], ref.abar_prev[i], 1e-7 * ref.abar_prev[i]) << t;
  }
}

TEST_P(CosineSchedule, HandCheckedFacts) {
  const int K = GetParam();
  const dia::CosineSchedule s = cosine_beta_schedule(K);
  EXPECT_EQ(s.alphas_cumprod_prev[0], 1.0);
  for (int t = 0; t < K; ++t) {
    const auto i = static_cast<size_t>(t);
    EXPECT_GT(s.betas[i], 0.0) << t;
    EXPECT_LE(s.betas[i], 0.999) << t;
    if (t > 0) {
      EXPECT_LT(s.alphas_cumprod[i], s.alphas_cumprod[i - 1]) << "abar must decrease, t=" << t;
      EXPECT_GT(s.betas[i], s.betas[i - 1]) << "cosine betas increase, t=" << t;
      EXPECT_EQ(s.alphas_cumprod_prev[i], s.alphas_cumprod[i - 1]) << t;
    }
  }
  // abar(u = n) = cos(pi/2)^2 = 0, so the last beta hits the 0.999 clip.
  EXPECT_EQ(s.betas.back(), 0.999);
  // beta_0 = 1 - cos^2((1/(n-1) + 0.008)/1.008 pi/2) / cos^2(0.008/1.008 pi/2), by hand:
  // for K = 20 (n = 21) the first argument is (0.05 + 0.008)/1.008 * pi/2.
  const int n = K + 1;
  const double pi = std::acos(-1.0);
  const double c1 = std::cos((1.0 / (n - 1) + 0.008) / 1.008 * pi / 2);
  const double c0 = std::cos(0.008 / 1.008 * pi / 2);
  EXPECT_NEAR(s.betas[0], 1.0 - (c1 * c1) / (c0 * c0), 1e-14);
  // numpy with DPPO's cosine_beta_schedule code gives these first betas.
  if (K == 20) {
    EXPECT_NEAR(s.betas[0], 0.007992721315781881, 1e-15);
  } else if (K == 100) {
    EXPECT_NEAR(s.betas[0], 0.000631281598341471, 1e-15);
  }
}

// SPEC 3's step formulas (DPPO's, model/diffusion/diffusion.py) evaluated here in double
// from the stored float betas alone: abar_t = prod_{i<=t} (1 - beta_i), abar_prev_t =
// abar_{t-1}. Each coefficient may differ from that only by its one rounding to float
// (2^-24 relative). Issue 13 item 6: the coefficients were formed from the stored float
// alphas_cumprod before, which at K = 100 put them up to 2.1e-5 (K = 20: 6.5e-6) off this
// reference (mu_from_xt at t = 2, where 1 - abar_prev is small); the old tolerance was 2e-7
// against a reference built from those same float arrays.
TEST_P(CosineSchedule, StepCoefficientsFollowTheFormulasFromTheStoredBetas) {
  const int K = GetParam();
  DdpmConstants d;
  fill_cosine_schedule(K, d);
  const StepCoefficients c = step_coefficients(d);
  ASSERT_EQ(c.std.size(), static_cast<size_t>(K));
  double prev = 1.0, worst = 0.0;
  for (int t = 0; t < K; ++t) {
    const auto i = static_cast<size_t>(t);
    const double beta = d.betas[i], alpha = 1.0 - beta, abar = prev * alpha;
    const double x0_xt = std::sqrt(1.0 / abar), x0_eps = std::sqrt(1.0 / abar - 1.0);
    const double mu_x0 = beta * std::sqrt(prev) / (1.0 - abar);
    const double mu_xt = (1.0 - prev) * std::sqrt(alpha) / (1.0 - abar);
    const double var = beta * (1.0 - prev) / (1.0 - abar);
    const double sd = std::exp(0.5 * std::log(std::max(var, 1e-20)));
    const double pairs[][2] = {{c.x0_from_xt[i], x0_xt},   {c.x0_from_eps[i], x0_eps},
                               {c.mu_from_x0[i], mu_x0},   {c.mu_from_xt[i], mu_xt},
                               {c.std[i], sd},             {c.sqrt_abar[i], std::sqrt(abar)},
                               {c.sqrt_one_minus_abar[i], std::sqrt(1.0 - abar)}};
    for (const auto& p : pairs) {
      if (p[1] == 0.0) {
        EXPECT_EQ(p[0], 0.0) << t;
        continue;
      }
      const double rel = std::fabs(p[0] - p[1]) / std::fabs(p[1]);
      worst = std::max(worst, rel);
      EXPECT_LE(rel, 6.0e-8) << "t=" << t;  // one float rounding: <= 2^-24 = 5.96e-8
    }
    prev = abar;
  }
  std::printf("K=%d: max relative error of the step coefficients vs double from the betas: %.3g\n",
              K, worst);
  // At t = 0, abar_prev = 1: the posterior variance is 0, so std is the 1e-20 floor's
  // sqrt (1e-10), and the mean is x0 (mu_from_x0 = beta_0 / (1 - abar_0) = 1 in double,
  // mu_from_xt = 0).
  EXPECT_NEAR(c.std[0], 1e-10, 1e-16);
  EXPECT_NEAR(c.mu_from_x0[0], 1.0, 6e-8);
  EXPECT_EQ(c.mu_from_xt[0], 0.0f);
}

// The stored float alphas_cumprod are not what the coefficients come from: a checkpoint
// whose abar arrays are off by a few ulps (a writer that rounded differently) gives the
// same coefficients, bit for bit.
TEST_P(CosineSchedule, StepCoefficientsIgnoreTheStoredAlphasCumprod) {
  const int K = GetParam();
  DdpmConstants d;
  fill_cosine_schedule(K, d);
  DdpmConstants e = d;
  for (float& a : e.alphas_cumprod) a = std::nextafter(a, 0.0f);
  for (size_t t = 1; t < e.alphas_cumprod_prev.size(); ++t)
    e.alphas_cumprod_prev[t] = std::nextafter(e.alphas_cumprod_prev[t], 0.0f);
  const StepCoefficients a = step_coefficients(d), b = step_coefficients(e);
  EXPECT_EQ(a.x0_from_xt, b.x0_from_xt);
  EXPECT_EQ(a.x0_from_eps, b.x0_from_eps);
  EXPECT_EQ(a.mu_from_x0, b.mu_from_x0);
  EXPECT_EQ(a.mu_from_xt, b.mu_from_xt);
  EXPECT_EQ(a.std, b.std);
  EXPECT_EQ(a.sqrt_abar, b.sqrt_abar);
  EXPECT_EQ(a.sqrt_one_minus_abar, b.sqrt_one_minus_abar);
}

INSTANTIATE_TEST_SUITE_P(K, CosineSchedule, ::testing::Values(20, 100));

}  // namespace
}  // namespace dia
