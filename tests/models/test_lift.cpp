// Lift physics and task semantics (TASKS.md "Robomimic-like manipulation").
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "models/lift/lift_env.h"

using namespace dia::models;

namespace {
double yaw_xyzw(const std::vector<float>& o, int off) {
  const double x = o[off], y = o[off + 1], z = o[off + 2], w = o[off + 3];
  return std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}
StepResult hold(LiftEnv& env, int steps, float grip = -1.f) {
  const float a[7] = {0, 0, 0, 0, 0, 0, grip};
  StepResult r;
  for (int t = 0; t < steps; ++t) r = env.step(a, 7);
  return r;
}
}  // namespace

TEST(LiftEnv, SizesAndObservationLayout) {
  LiftEnv env;
  EXPECT_EQ(env.obs_dim(), 19);
  EXPECT_EQ(env.action_dim(), 7);
  EXPECT_EQ(env.max_episode_steps(), 300);
  EXPECT_DOUBLE_EQ(env.best_reward_threshold_for_success(), 1.0);
  const auto o = env.reset(11);
  ASSERT_EQ(o.size(), 19u);
  // eef quaternion (x, y, z, w): pointing down = identity.
  EXPECT_FLOAT_EQ(o[lift::kEefQuat + 3], 1.f);
  EXPECT_FLOAT_EQ(o[lift::kGripperQpos], 0.04f);
  EXPECT_FLOAT_EQ(o[lift::kGripperQpos + 1], -0.04f);
  EXPECT_NEAR(o[lift::kCubePos + 2], 0.8 + env.cube_half_size(), 1e-6);
  for (int k = 0; k < 3; ++k) {
    EXPECT_FLOAT_EQ(o[lift::kGripperToCube + k], o[lift::kEefPos + k] - o[lift::kCubePos + k]);
  }
}

TEST(LiftEnv, RandomisationRangesAndSeedDeterminism) {
  LiftEnv env;
  double min_h = 1, max_h = 0, min_yaw = 10, max_yaw = -10;
  for (uint64_t s = 0; s < 60; ++s) {
    const auto o = env.reset(s);
    const double h = env.cube_half_size();
    EXPECT_GE(h, 0.020);
    EXPECT_LE(h, 0.022);
    EXPECT_LE(std::fabs(o[lift::kCubePos + 0]), 0.03 + 1e-6);
    EXPECT_LE(std::fabs(o[lift::kCubePos + 1]), 0.03 + 1e-6);
    min_h = std::min(min_h, h);
    max_h = std::max(max_h, h);
    const double yaw = yaw_xyzw(o, lift::kCubeQuat);
    min_yaw = std::min(min_yaw, yaw);
    max_yaw = std::max(max_yaw, yaw);
  }
  EXPECT_GT(max_h - min_h, 0.0015);    // sizes spread over the range
  EXPECT_GT(max_yaw - min_yaw, 5.0);   // yaw covers (nearly) the whole circle
  LiftEnv other;
  EXPECT_EQ(env.reset(5), other.reset(5));
  EXPECT_NE(env.reset(5), other.reset(6));
}

TEST(LiftEnv, CubeSettlesOnTheTable) {
  LiftEnv env;
  env.reset(2);
  const double h = env.cube_half_size();
  // Dropped from 3 cm, tilted yaw: it lands, stops, and rests on its face at z = 0.8 + h.
  env.set_cube_pose(0.01, -0.01, 0.8 + h + 0.03, 0.7);
  const StepResult r = hold(env, 30);  // 1.5 s
  EXPECT_NEAR(r.obs[lift::kCubePos + 2], 0.8 + h, 1.5e-3);
  EXPECT_NEAR(r.obs[lift::kCubePos + 0], 0.01, 5e-3);
  const StepResult r2 = hold(env, 10);
  EXPECT_NEAR(r2.obs[lift::kCubePos + 2], r.obs[lift::kCubePos + 2], 1e-4);  // at rest
  EXPECT_FALSE(r2.info.success);
  EXPECT_DOUBLE_EQ(r2.reward, 0.0);
}

TEST(LiftEnv, DeltaPoseScalingAndHolding) {
  LiftEnv env;
  auto o = env.reset(4);
  // +1 in x asks for 0.05 m: most of it happens within the 50 ms step, the rest settles.
  const float dx[7] = {1, 0, 0, 0, 0, 0, -1};
  StepResult r = env.step(dx, 7);
  EXPECT_GT(r.obs[0] - o[0], 0.03);
  r = hold(env, 4);
  EXPECT_NEAR(r.obs[0] - o[0], 0.05, 0.004);
  // Zero actions hold the pose (gravity compensated): no sag over 2 s.
  const float z0 = r.obs[2];
  r = hold(env, 40);
  EXPECT_NEAR(r.obs[2], z0, 1e-3);
  // Inputs beyond +-1 are clipped to +-1.
  LiftEnv a, b;
  a.reset(4);
  b.reset(4);
  const float big[7] = {5, 0, 0, 0, 0, 0, -1};
  EXPECT_EQ(a.step(big, 7).obs, b.step(dx, 7).obs);
  // +1 about z turns the hand by 0.5 rad.
  env.reset(4);
  const float rz[7] = {0, 0, 0, 0, 0, 1, -1};
  env.step(rz, 7);
  r = hold(env, 4);
  EXPECT_NEAR(yaw_xyzw(r.obs, lift::kEefQuat), 0.5, 0.03);
}

TEST(LiftEnv, GraspLiftAndReward) {
  LiftEnv env;
  auto o = env.reset(8);
  // Line up over the cube (yaw equivalent mod 90 degrees), descend, close, lift.
  auto move_to = [&](double x, double y, double z, float grip, int steps) {
    StepResult r;
    for (int t = 0; t < steps; ++t) {
      const auto& s = t == 0 ? o : r.obs;
      double yaw_err = yaw_xyzw(s, lift::kCubeQuat) - yaw_xyzw(s, lift::kEefQuat);
      yaw_err -= (M_PI / 2) * std::round(yaw_err / (M_PI / 2));
      const float a[7] = {static_cast<float>((x - s[0]) / 0.05), static_cast<float>((y - s[1]) / 0.05),
                          static_cast<float>((z - s[2]) / 0.05), 0, 0,
                          static_cast<float>(yaw_err / 0.5), grip};
      r = env.step(a, 7);
    }
    o = r.obs;
    return r;
  };
  const double cx = o[lift::kCubePos], cy = o[lift::kCubePos + 1], cz = o[lift::kCubePos + 2];
  move_to(cx, cy, cz + 0.06, -1, 15);
  move_to(cx, cy, cz, -1, 10);
  StepResult r = move_to(o[0], o[1], o[2], 1, 5);
  // The fingers stop on the cube's faces (half-size ~0.021), not at 0.
  EXPECT_NEAR(r.obs[lift::kGripperQpos], env.cube_half_size(), 0.003);
  EXPECT_FALSE(r.info.success);
  r = move_to(o[0], o[1], 0.8 + 0.1, 1, 15);
  EXPECT_GT(r.obs[lift::kCubePos + 2], 0.84);
  EXPECT_TRUE(r.info.success);
  EXPECT_DOUBLE_EQ(r.reward, 1.0);
  // Held for 2 s more without slipping.
  r = hold(env, 40, 1.f);
  EXPECT_GT(r.obs[lift::kCubePos + 2], 0.88);
  // Open: the cube falls back, success ends.
  r = hold(env, 20, -1.f);
  EXPECT_LT(r.obs[lift::kCubePos + 2], 0.84);
  EXPECT_DOUBLE_EQ(r.reward, 0.0);
}

TEST(LiftEnv, TruncationAndBadInput) {
  LiftEnv env;
  const float ok[7] = {0, 0, 0, 0, 0, 0, -1};
  EXPECT_THROW(env.step(ok, 7), std::logic_error);
  env.reset(0);
  float bad[7] = {0, 0, 0, 0, 0, 0, -1};
  bad[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(env.step(bad, 7), std::invalid_argument);
  EXPECT_THROW(env.step(ok, 6), std::invalid_argument);
  EnvOptions opt;
  opt.max_episode_steps = 3;
  LiftEnv short_env(opt);
  short_env.reset(0);
  EXPECT_FALSE(short_env.step(ok, 7).truncated);
  EXPECT_FALSE(short_env.step(ok, 7).truncated);
  EXPECT_TRUE(short_env.step(ok, 7).truncated);
  EXPECT_THROW(short_env.step(ok, 7), std::logic_error);
}

TEST(LiftEnv, RandomFullRangeActionsStayPhysical) {
  // A policy can command anything in [-1, 1] (and beyond, clipped): pressing the hand into
  // the table or the cube must neither blow the simulation up nor push the cube through.
  LiftEnv env;
  uint64_t state = 12345;
  auto next = [&] {  // xorshift: just some bounded noise
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return static_cast<float>((state >> 11) * 0x1.0p-53 * 2.4 - 1.2);
  };
  double lowest = 10;
  for (uint64_t ep = 0; ep < 8; ++ep) {
    env.reset(ep);
    const double h = env.cube_half_size();
    for (int t = 0; t < 150; ++t) {
      float a[7];
      for (float& v : a) v = next();
      if (t % 30 < 10) a[2] = -1.f;  // every so often drive straight down
      StepResult r;
      ASSERT_NO_THROW(r = env.step(a, 7)) << "episode " << ep << " step " << t;
      for (float v : r.obs) ASSERT_TRUE(std::isfinite(v));
      const double cx = r.obs[lift::kCubePos], cy = r.obs[lift::kCubePos + 1];
      if (std::fabs(cx) < 0.4 - 2 * h && std::fabs(cy) < 0.4 - 2 * h) {
        ASSERT_GT(r.obs[lift::kCubePos + 2], 0.8 + 0.5 * h) << "cube sank into the table";
      }
      ASSERT_GT(r.obs[lift::kEefPos + 2], 0.8 - 0.02) << "hand went through the table";
      lowest = std::min(lowest, static_cast<double>(r.obs[lift::kEefPos + 2]));
    }
  }
  EXPECT_LT(lowest, 0.83) << "the hand should have been driven onto the table";
}
