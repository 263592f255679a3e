// The cosine schedule (SPEC 3) for K = 20 and K = 100 against an independent computation
// written here from the SPEC text, and the step coefficients against their formulas.
#include <gtest/gtest.h>

#include <cmath>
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

// SPEC 3's step formulas evaluated here in double from the stored float arrays.
TEST_P(CosineSchedule, StepCoefficientsFollowTheFormulas) {
  const int K = GetParam();
  DdpmConstants d;
  fill_cosine_schedule(K, d);
  const StepCoefficients c = step_coefficients(d);
  ASSERT_EQ(c.std.size(), static_cast<size_t>(K));
  for (int t = 0; t < K; ++t) {
    const auto i = static_cast<size_t>(t);
    const double beta = d.betas[i], abar = d.alphas_cumprod[i], prev = d.alphas_cumprod_prev[i];
    const double alpha = 1.0 - beta;
    const double x0_xt = std::sqrt(1.0 / abar), x0_eps = std::sqrt(1.0 / abar - 1.0);
    const double mu_x0 = beta * std::sqrt(prev) / (1.0 - abar);
    const double mu_xt = (1.0 - prev) * std::sqrt(alpha) / (1.0 - abar);
    const double var = beta * (1.0 - prev) / (1.0 - abar);
    const double sd = std::exp(0.5 * std::log(std::max(var, 1e-20)));
    auto rel = [](double ref) { return 2e-7 * std::fabs(ref) + 1e-30; };
    EXPECT_NEAR(c.x0_from_xt[i], x0_xt, rel(x0_xt)) << t;
    EXPECT_NEAR(c.x0_from_eps[i], x0_eps, rel(x0_eps)) << t;
    EXPECT_NEAR(c.mu_from_x0[i], mu_x0, rel(mu_x0)) << t;
    EXPECT_NEAR(c.mu_from_xt[i], mu_xt, rel(mu_xt)) << t;
    EXPECT_NEAR(c.std[i], sd, rel(sd)) << t;
    EXPECT_NEAR(c.sqrt_abar[i], std::sqrt(abar), rel(std::sqrt(abar))) << t;
    EXPECT_NEAR(c.sqrt_one_minus_abar[i], std::sqrt(1.0 - abar), rel(std::sqrt(1.0 - abar))) << t;
  }
  // At t = 0, abar_prev = 1: the posterior variance is 0, so std is the 1e-20 floor's
  // sqrt (1e-10), and the mean is x0 (mu_from_x0 = beta_0 / (1 - abar_0) = 1, mu_from_xt =
  // 0). With abar_0 stored in float, 1 - abar_0 carries an error up to one ulp of 1 (6e-8),
  // relative to beta_0 that is ~6e-8 / beta_0.
  EXPECT_NEAR(c.std[0], 1e-10, 1e-16);
  EXPECT_NEAR(c.mu_from_x0[0], 1.0, 1.2e-7 / d.betas[0] + 1e-6);
  EXPECT_EQ(c.mu_from_xt[0], 0.0f);
}

INSTANTIATE_TEST_SUITE_P(K, CosineSchedule, ::testing::Values(20, 100));

}  // namespace
}  // namespace dia
