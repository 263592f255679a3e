// The denoising discount and clip schedule values, minibatch normalisation, the clipped
// policy loss (values and gradient by finite differences), approx KL, explained variance.
#include <gtest/gtest.h>

#include <cmath>

#include "runtime/rng.h"
#include "trainer/finetune/ppo_math.h"

using namespace dia::finetune;

TEST(DenoisingDiscount, AvoidValues) {
  const auto d = denoising_discount(10, 0.95);
  ASSERT_EQ(d.size(), 10u);
  EXPECT_NEAR(d[0], 0.6302494097, 1e-7);  // 0.95^9: the earliest step, attenuated most
  EXPECT_NEAR(d[8], 0.95, 1e-7);
  EXPECT_FLOAT_EQ(d[9], 1.0f);
}

TEST(ClipSchedule, RobomimicAndAvoidValues) {
  // Robomimic: base 0.001, max 0.01, rate 3, K_ft 10. j = 5 by hand:
  // 0.001 + 0.009 (e^{5/3} - 1)/(e^3 - 1) = 0.0030251152
  const auto c = clip_coefficients(10, 0.001, 0.01, 3.0);
  EXPECT_NEAR(c[0], 0.001, 1e-9);
  EXPECT_NEAR(c[5], 0.0030251152, 1e-8);
  EXPECT_NEAR(c[9], 0.01, 1e-9);
  for (int j = 1; j < 10; ++j) EXPECT_GT(c[j], c[j - 1]);
  // Avoid: base = max = 0.1.
  for (float x : clip_coefficients(10, 0.1, 0.1, 1.0)) EXPECT_NEAR(x, 0.1, 1e-7);
  EXPECT_NEAR(clip_coefficients(1, 0.001, 0.02, 3.0)[0], 0.02, 1e-9);
  // rate 0 is the linear limit.
  EXPECT_NEAR(clip_coefficients(3, 0.0, 1.0, 0.0)[1], 0.5, 1e-7);
}

TEST(Normalize, MeanZeroSdOneAndRepetitionInvariant) {
  dia::PhiloxStream rng(1, 0);
  std::vector<float> a(100);
  for (auto& x : a) x = 3.0f * rng.normal() + 2.0f;
  std::vector<float> rep;
  for (float x : a)
    for (int k = 0; k < 10; ++k) rep.push_back(x);
  normalize_advantages(a);
  normalize_advantages(rep);
  double m = 0, s = 0;
  for (float x : a) m += x;
  m /= a.size();
  for (float x : a) s += (x - m) * (x - m);
  EXPECT_NEAR(m, 0.0, 1e-6);
  EXPECT_NEAR(std::sqrt(s / a.size()), 1.0, 1e-5);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(rep[i * 10 + 3], a[i], 1e-5);
}

TEST(PolicyLoss, HandValuesAndClipping) {
  // K_ft = 1, eps 0.02. Sample 0: A=+1, r=1.05 -> clipped term -1.02 wins, grad 0.
  // Sample 1: A=-1, r=1.05 -> unclipped 1.05 wins, grad = +1.05/2.
  const float lr = static_cast<float>(std::log(1.05));
  std::vector<float> g;
  const auto s = clipped_policy_loss({1.0f, -1.0f}, {lr, lr}, {0.0f, 0.0f}, {0.02f}, 1, &g);
  EXPECT_NEAR(s.loss, (-1.02 + 1.05) / 2, 1e-6);
  EXPECT_NEAR(s.clipfrac, 1.0, 1e-12);
  EXPECT_NEAR(s.approx_kl, 0.05 - std::log(1.05), 1e-6);
  EXPECT_EQ(g[0], 0.0f);
  EXPECT_NEAR(g[1], 1.05 / 2, 1e-6);
}

TEST(PolicyLoss, GradientMatchesFiniteDifferences) {
  dia::PhiloxStream rng(7, 0);
  const int B = 20, K = 5;
  std::vector<float> adv(B * K), nw(B * K), old(B * K);
  for (int i = 0; i < B * K; ++i) {
    adv[i] = rng.normal();
    old[i] = rng.normal();
    nw[i] = old[i] + 0.2f * rng.normal();
  }
  const auto clip = clip_coefficients(K, 0.05, 0.2, 2.0);
  std::vector<float> g;
  clipped_policy_loss(adv, nw, old, clip, K, &g);
  const float h = 1e-3f;
  int checked = 0;
  for (int i = 0; i < B * K; ++i) {
    auto p = nw, m = nw;
    p[i] += h;
    m[i] -= h;
    const double lp = clipped_policy_loss(adv, p, old, clip, K, nullptr).loss;
    const double lm = clipped_policy_loss(adv, m, old, clip, K, nullptr).loss;
    // skip points within h of a kink (r at 1 +- eps)
    const double r = std::exp(static_cast<double>(nw[i]) - old[i]);
    const double eps = clip[i % K];
    if (std::abs(r - (1 + eps)) < 3e-3 || std::abs(r - (1 - eps)) < 3e-3) continue;
    EXPECT_NEAR(g[i], (lp - lm) / (2 * h), 2e-5) << i;
    ++checked;
  }
  EXPECT_GT(checked, 80);
}

TEST(ExplainedVariance, Values) {
  EXPECT_NEAR(explained_variance({1, 2, 3}, {1, 2, 3}), 1.0, 1e-12);
  // y = {0, 2}, pred = {1, 1}: Var(y) = 1, Var(y - pred) = Var({-1, 1}) = 1 -> 0.
  EXPECT_NEAR(explained_variance({1, 1}, {0, 2}), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(explained_variance({1, 2}, {3, 3})));
}
