// RunningRewardScaler against DPPO's util/reward_scaling.py, the expected numbers computed
// by a plain-Python transcription of it (DPPO's RunningMeanStd with M2 / (count - 1)).
#include <gtest/gtest.h>

#include <cmath>

#include "trainer/finetune/reward_scaler.h"

using namespace dia::finetune;

TEST(RewardScaler, MatchesDppoReference) {
  RunningRewardScaler s(2);
  // DPPO passes reward [n_envs x n_steps]; ours is time-major [t * n_envs + e].
  // iteration 1: env0 r = {1, 0, 2}, first = {1, 0, 0}; env1 r = {.5, .5, 0}, first = {1,0,1}
  const std::vector<float> r1 = {1.0f, 0.5f, 0.0f, 0.5f, 2.0f, 0.0f};
  const std::vector<uint8_t> f1 = {1, 1, 0, 0, 0, 1};
  const auto o1 = s(r1, f1, 3);
  EXPECT_NEAR(s.var(), 1.0269962821973542, 1e-12);
  EXPECT_NEAR(o1[0], 0.9867691472122077, 1e-6);
  EXPECT_NEAR(o1[4], 1.9735382944244153, 1e-6);
  EXPECT_NEAR(o1[1], 0.4933845736061038, 1e-6);
  // iteration 2 carries the per-env returns over (no first at t=0).
  const std::vector<float> r2 = {0.0f, 2.0f, 3.0f, 0.0f, 1.0f, 0.0f};
  const std::vector<uint8_t> f2 = {0, 0, 0, 0, 1, 0};
  const auto o2 = s(r2, f2, 3);
  EXPECT_NEAR(s.var(), 2.572548216246053, 1e-12);
  EXPECT_NEAR(o2[2], 1.8704215270012117, 1e-6);
  EXPECT_NEAR(o2[1], 1.2469476846674743, 1e-6);
  EXPECT_NEAR(o2[4], 0.6234738423337371, 1e-6);
}

TEST(RewardScaler, ClipsAtTenAndStateRoundTrips) {
  RunningRewardScaler a(1), b(1);
  // 200 decisions, each its own episode, one reward of -1000: var ~ 1e6 / 200, so the
  // scaled reward is ~ -14 before the clip.
  std::vector<float> r(200, 0.0f);
  r[7] = -1000.0f;
  const auto o = a(r, std::vector<uint8_t>(200, 1), 200);
  EXPECT_GT(1000.0 / std::sqrt(a.var()), 10.0);
  EXPECT_FLOAT_EQ(o[7], -10.0f);
  EXPECT_FLOAT_EQ(o[8], 0.0f);
  b.set_state(a.state());
  const auto oa = a({0.3f, 0.7f}, {0, 0}, 2);
  const auto ob = b({0.3f, 0.7f}, {0, 0}, 2);
  EXPECT_EQ(oa, ob);
  EXPECT_EQ(a.var(), b.var());
  RunningRewardScaler wrong(3);
  EXPECT_THROW(wrong.set_state(a.state()), std::invalid_argument);
}
