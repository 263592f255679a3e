// Outer GAE against hand computations (terminations, truncations, both truncation modes),
// the inner GAE's telescoping property, scale matching, the alpha mix and the ablations.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "trainer/finetune/advantages.h"

using namespace dia::finetune;

namespace {
// 2 envs x 4 decisions, time-major. Env 0 terminates at t = 1; env 1 is truncated at t = 2.
OuterGaeInput hand_case() {
  OuterGaeInput in;
  in.n_steps = 4;
  in.n_envs = 2;
  // index t*2 + e
  in.rewards = {1, 0, 2, 1, 3, 0, 4, 1};
  in.values = {0.5f, 1, 1.0f, 1, 1.5f, 1, 2.0f, 1};
  in.last_values = {3.0f, 2.0f};
  in.terminated = {0, 0, 1, 0, 0, 0, 0, 0};
  in.truncated = {0, 0, 0, 0, 0, 1, 0, 0};
  in.truncation_values = {0, 0, 0, 0, 0, 5.0f, 0, 0};
  return in;
}
}  // namespace

TEST(OuterGae, HandComputationDppoTruncationIsDone) {
  // gamma 0.9, lambda 0.8 -> gamma lambda = 0.72. Worked by hand:
  // env 0: d3 = 4 + .9*3 - 2 = 4.7, A3 = 4.7; d2 = 3 + .9*2 - 1.5 = 3.3, A2 = 3.3 + .72*4.7
  //        = 6.684; t=1 terminal: A1 = 2 - 1 = 1; A0 = (1 + .9*1 - .5) + .72*1 = 2.12.
  // env 1 (DPPO: truncation = done, no bootstrap): A3 = 1 + 1.8 - 1 = 1.8; A2 = 0 - 1 = -1;
  //        A1 = (1 + .9 - 1) + .72*(-1) = 0.18; A0 = (0 + .9 - 1) + .72*0.18 = 0.0296.
  const auto r = outer_gae(hand_case(), 0.9, 0.8, TruncationMode::kDppo);
  const float e0[4] = {2.12f, 1.0f, 6.684f, 4.7f};
  const float e1[4] = {0.0296f, 0.18f, -1.0f, 1.8f};
  for (int t = 0; t < 4; ++t) {
    EXPECT_NEAR(r.advantages[t * 2 + 0], e0[t], 1e-5) << "t=" << t;
    EXPECT_NEAR(r.advantages[t * 2 + 1], e1[t], 1e-5) << "t=" << t;
  }
  // returns = A + V
  EXPECT_NEAR(r.returns[0], 2.12f + 0.5f, 1e-5);
  EXPECT_NEAR(r.returns[5], -1.0f + 1.0f, 1e-5);
}

TEST(OuterGae, HandComputationBootstrapTruncated) {
  // env 1 bootstraps the truncated step with V(final obs) = 5: A2 = 0 + .9*5 - 1 = 3.5,
  // A1 = 0.9 + .72*3.5 = 3.42, A0 = -0.1 + .72*3.42 = 2.3624; A3 unchanged 1.8; env 0
  // (terminated, not truncated) is unchanged.
  const auto r = outer_gae(hand_case(), 0.9, 0.8, TruncationMode::kBootstrapTruncated);
  const float e0[4] = {2.12f, 1.0f, 6.684f, 4.7f};
  const float e1[4] = {2.3624f, 3.42f, 3.5f, 1.8f};
  for (int t = 0; t < 4; ++t) {
    EXPECT_NEAR(r.advantages[t * 2 + 0], e0[t], 1e-5) << "t=" << t;
    EXPECT_NEAR(r.advantages[t * 2 + 1], e1[t], 1e-5) << "t=" << t;
  }
}

TEST(OuterGae, LambdaOneNoDoneIsDiscountedReturnMinusValue) {
  OuterGaeInput in;
  in.n_steps = 5;
  in.n_envs = 1;
  in.rewards = {0.3f, -1, 2, 0.5f, 1};
  in.values = {0.1f, 0.7f, -0.2f, 1.1f, 0.4f};
  in.last_values = {2.0f};
  in.terminated.assign(5, 0);
  in.truncated.assign(5, 0);
  const double g = 0.97;
  const auto r = outer_gae(in, g, 1.0);
  for (int t = 0; t < 5; ++t) {
    double ret = 0, disc = 1;
    for (int u = t; u < 5; ++u, disc *= g) ret += disc * in.rewards[u];
    ret += disc * 2.0;
    EXPECT_NEAR(r.advantages[t], ret - in.values[t], 1e-5);
  }
}

TEST(OuterGae, RejectsBadSizes) {
  auto in = hand_case();
  in.values.pop_back();
  EXPECT_THROW(outer_gae(in, 0.9, 0.9), std::invalid_argument);
}

TEST(InnerGae, LambdaOneTelescopesToQhatMinusVk) {
  const int B = 7, K = 10;
  dia::PhiloxStream rng(3, 1);
  std::vector<float> v(B * (K + 1));
  for (auto& x : v) x = rng.normal() * 3.0f;
  const auto a = inner_gae(v, B, K, 1.0);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < K; ++k)
      EXPECT_NEAR(a[b * K + k], v[b * (K + 1) + K] - v[b * (K + 1) + k], 1e-5);
}

TEST(InnerGae, LambdaZeroIsOneStepDeltaAndHandCase) {
  const std::vector<float> v = {1.0f, 3.0f, 2.0f, 6.0f};  // B=1, K=3, Qhat = 6
  const auto a0 = inner_gae(v, 1, 3, 0.0);
  EXPECT_FLOAT_EQ(a0[0], 2.0f);
  EXPECT_FLOAT_EQ(a0[1], -1.0f);
  EXPECT_FLOAT_EQ(a0[2], 4.0f);
  // lambda 0.5: A2 = 4, A1 = -1 + 0.5*4 = 1, A0 = 2 + 0.5*1 = 2.5
  const auto a = inner_gae(v, 1, 3, 0.5);
  EXPECT_FLOAT_EQ(a[2], 4.0f);
  EXPECT_FLOAT_EQ(a[1], 1.0f);
  EXPECT_FLOAT_EQ(a[0], 2.5f);
}

TEST(InnerGae, GaussianDeltasAreSeededAndFollowTheRecursion) {
  dia::PhiloxStream r1(11, 2), r2(11, 2);
  const auto a = inner_gae_gaussian(50, 10, 0.0, r1);  // lambda 0: A = the deltas
  for (float x : a) EXPECT_EQ(x, r2.normal());
  dia::PhiloxStream r3(11, 2);
  const auto b = inner_gae_gaussian(50, 10, 0.95, r3);
  for (int i = 0; i < 50; ++i)  // last position carries only its own delta
    EXPECT_EQ(b[i * 10 + 9], a[i * 10 + 9]);
  const double sd = sample_sd(a);
  EXPECT_NEAR(sd, 1.0, 0.1);
}

TEST(ScaleMatch, InnerContributionHasAlphaTimesOuterSd) {
  dia::PhiloxStream rng(5, 0);
  const int B = 200, K = 10;
  std::vector<float> out(B), in(B * K);
  for (auto& x : out) x = 4.0f * rng.normal() + 1.0f;
  for (auto& x : in) x = 0.03f * rng.normal() - 0.01f;
  const double c = scale_match(out, in);
  for (double alpha : {0.5, 0.25, 1.0}) {
    std::vector<float> contrib(in.size());
    for (size_t i = 0; i < in.size(); ++i) contrib[i] = static_cast<float>(alpha * c * in[i]);
    EXPECT_NEAR(sample_sd(contrib), alpha * sample_sd(out), 1e-4 * sample_sd(out));
  }
  // No spread in A_in: nothing to match.
  std::vector<float> flat(B * K, 0.7f);
  EXPECT_EQ(scale_match(out, flat), 0.0);
}

TEST(Combine, AlphaZeroIsOuterRepeatedBitForBit) {
  dia::PhiloxStream rng(9, 0);
  std::vector<float> out(31), in(31 * 4);
  for (auto& x : out) x = rng.normal();
  for (auto& x : in) x = rng.normal() * 100.0f;
  const auto comb = combine_advantages(out, in, 4, 0.0, 123.4);
  const auto rep = repeat_over_chain(out, 4);
  ASSERT_EQ(comb.size(), rep.size());
  for (size_t i = 0; i < rep.size(); ++i) EXPECT_EQ(comb[i], rep[i]);
  const auto half = combine_advantages(out, in, 4, 0.5, 2.0);
  EXPECT_FLOAT_EQ(half[4 * 3 + 2], out[3] + 1.0f * in[4 * 3 + 2]);
}

TEST(FlatGae, OneStepChainIsTheOuterGae) {
  auto in = hand_case();
  const auto outer = outer_gae(in, 0.9, 0.8, TruncationMode::kDppo);
  std::vector<uint8_t> dones(8);
  for (int i = 0; i < 8; ++i) dones[i] = in.terminated[i] | in.truncated[i];
  const auto flat = flat_gae(4, 2, 1, in.rewards, in.values, in.last_values, dones, 0.9, 0.8);
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(flat.advantages[i], outer.advantages[i], 1e-6);
}

TEST(FlatGae, RewardOnlyOnChainBoundaryAndLambdaOneTelescopes) {
  // 1 env, 2 decisions, K = 3, gamma 1, lambda 1, no dones: A(t,k) = sum of rewards from t
  // + V_last - V(t,k).
  const std::vector<float> rewards = {1.0f, 2.0f};
  const std::vector<float> v = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
  const auto r = flat_gae(2, 1, 3, rewards, v, {10.0f}, {0, 0}, 1.0, 1.0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(r.advantages[k], 1 + 2 + 10 - v[k], 1e-5);
    EXPECT_NEAR(r.advantages[3 + k], 2 + 10 - v[3 + k], 1e-5);
  }
  // lambda 0 inside a chain: pure value difference, no reward.
  const auto r0 = flat_gae(2, 1, 3, rewards, v, {10.0f}, {0, 0}, 1.0, 0.0);
  EXPECT_NEAR(r0.advantages[0], v[1] - v[0], 1e-6);
  EXPECT_NEAR(r0.advantages[2], 1.0f + v[3] - v[2], 1e-6);
}

TEST(InnerOuterCorrelation, SignAndScaleOfTheChainSum) {
  // Per decision b, an inner advantage whose chain sum is 2 A_out + 3: correlation 1; its
  // negation: -1; no spread: NaN.
  const int B = 6, K = 3;
  const std::vector<float> out = {0.5f, -1.f, 2.f, 0.f, 1.5f, -0.25f};
  std::vector<float> in(B * K), neg(B * K), flat(B * K, 0.1f);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < K; ++k) {
      in[b * K + k] = (2.f * out[b] + 3.f) / K;
      neg[b * K + k] = -in[b * K + k];
    }
  EXPECT_NEAR(inner_outer_correlation(out, in), 1.0, 1e-6);
  EXPECT_NEAR(inner_outer_correlation(out, neg), -1.0, 1e-6);
  EXPECT_TRUE(std::isnan(inner_outer_correlation(out, flat)));
  EXPECT_THROW(inner_outer_correlation(out, std::vector<float>(B * K + 1)), std::invalid_argument);
}
