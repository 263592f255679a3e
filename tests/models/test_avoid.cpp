// Avoid physics and task semantics on hand-made paths (TASKS.md "Avoid").
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "models/avoid/avoid_env.h"

using namespace dia::models;

namespace {

// Moves the desired position towards (x, y) in steps of at most `max_step` per env step,
// for at most `steps` env steps, stopping early once the rod has settled there (so the
// 100-step episode is not spent waiting); returns the last result.
StepResult drive_to(AvoidEnv& env, double x, double y, int steps, double max_step = 0.01) {
  StepResult r;
  r.info = env.last_info();
  for (int t = 0; t < steps && !env.done(); ++t) {
    double dx = x - env.desired_x(), dy = y - env.desired_y();
    const double n = std::hypot(dx, dy);
    if (n < 1e-9 && std::hypot(x - env.actual_x(), y - env.actual_y()) < 2e-3) break;
    if (n > max_step) {
      dx *= max_step / n;
      dy *= max_step / n;
    }
    const float a[2] = {static_cast<float>(dx), static_cast<float>(dy)};
    r = env.step(a, 2);
  }
  return r;
}

// dia's original Avoid: stiff servo, observation and reward after the substeps,
// collisions every substep. The physics and reward tests below use it so that each
// asserts one thing; the D3IL semantics have their own tests.
EnvOptions legacy(int max_episode_steps = 0) {
  EnvOptions o;
  o.max_episode_steps = max_episode_steps;
  o.plant = "stiff";
  o.timing = "post";
  o.collision_check = "substep";
  return o;
}

}  // namespace

TEST(AvoidEnv, SizesAndInitialObservation) {
  AvoidEnv env;
  EXPECT_EQ(env.obs_dim(), 4);
  EXPECT_EQ(env.action_dim(), 2);
  EXPECT_EQ(env.max_episode_steps(), 100);
  EXPECT_DOUBLE_EQ(env.best_reward_threshold_for_success(), 2.0);
  const auto obs = env.reset(0);
  ASSERT_EQ(obs.size(), 4u);
  EXPECT_FLOAT_EQ(obs[0], 0.525f);
  EXPECT_FLOAT_EQ(obs[1], -0.28f);
  EXPECT_FLOAT_EQ(obs[2], 0.525f);
  EXPECT_FLOAT_EQ(obs[3], -0.28f);
}

TEST(AvoidEnv, TracksADeltaClosely) {
  AvoidEnv env(legacy());
  env.reset(0);
  const float a[2] = {0.01f, 0.015f};
  const StepResult r = env.step(a, 2);
  EXPECT_FLOAT_EQ(r.obs[0], 0.535f);
  EXPECT_FLOAT_EQ(r.obs[1], -0.265f);
  // Within 1 mm of the desired position after one 35 ms step, in free space.
  EXPECT_NEAR(r.obs[2], 0.535, 1e-3);
  EXPECT_NEAR(r.obs[3], -0.265, 1e-3);
  EXPECT_FALSE(r.info.collision);
  EXPECT_DOUBLE_EQ(r.reward, 0.0);
  EXPECT_EQ(r.info.elapsed_steps, 1);
}

TEST(AvoidEnv, RodStopsAtObstacleAndCollisionIsPermanent) {
  AvoidEnv env(legacy());
  env.reset(0);
  // Straight up at x = 0.5 into row 1's obstacle (centre y -0.1, radius 0.03): the rod's
  // surface touches it when its centre is at y = -0.14.
  drive_to(env, 0.5, -0.28, 10);
  StepResult r = drive_to(env, 0.5, 0.0, 40);
  EXPECT_GT(env.desired_y(), -0.05);  // the desired position went on, through the obstacle
  EXPECT_LT(env.actual_y(), -0.14 + 0.006);  // the rod did not: stopped by the contact
  EXPECT_GT(env.actual_y(), -0.16);          // and it got there
  EXPECT_TRUE(env.contact_now());
  EXPECT_TRUE(r.info.collision);
  EXPECT_TRUE(r.info.collided);
  EXPECT_DOUBLE_EQ(r.reward, -0.1);
  // Back off to free space: no contact now, the penalty stays (permanent).
  r = drive_to(env, 0.5, -0.25, 30, 0.03);
  EXPECT_FALSE(env.contact_now());
  EXPECT_FALSE(r.info.collision);
  EXPECT_TRUE(r.info.collided);
  EXPECT_DOUBLE_EQ(r.reward, -0.1);
}

TEST(AvoidEnv, FirstContactStepIsAlreadyPenalised) {
  AvoidEnv env(legacy());
  env.reset(0);
  drive_to(env, 0.5, -0.28, 10);
  bool seen = false;
  for (int t = 0; t < 40 && !seen; ++t) {
    const float a[2] = {0.f, 0.01f};
    const StepResult r = env.step(a, 2);
    if (r.info.collision) {
      seen = true;
      EXPECT_TRUE(r.info.collided);
      EXPECT_DOUBLE_EQ(r.reward, -0.1);  // the decision in models/README.md
    } else {
      EXPECT_DOUBLE_EQ(r.reward, 0.0);
    }
  }
  EXPECT_TRUE(seen);
}

TEST(AvoidEnv, OutOfBoundsPenaltyIsNotPermanent) {
  AvoidEnv env(legacy());
  env.reset(0);
  StepResult r = drive_to(env, 0.17, -0.28, 60);
  EXPECT_LT(env.actual_x(), 0.2);
  EXPECT_FALSE(r.info.collided);
  EXPECT_DOUBLE_EQ(r.reward, -0.1);
  r = drive_to(env, 0.3, -0.28, 30);
  EXPECT_GT(env.actual_x(), 0.2);
  EXPECT_DOUBLE_EQ(r.reward, 0.0);
}

TEST(AvoidEnv, ModesLatchAndMode5RewardsEachStep) {
  AvoidEnv env(legacy(200));  // this hand-made path takes its time
  env.reset(0);
  // Row 1 right of its obstacle (mode 1), row 2 left of 0.425 (mode 2), row 3 left of
  // 0.35 (mode 5), then past the goal line.
  drive_to(env, 0.6, -0.18, 30);
  StepResult r = drive_to(env, 0.6, -0.02, 30);
  EXPECT_EQ(r.info.modes[0], 1);
  EXPECT_EQ(r.info.modes[1], -1);
  drive_to(env, 0.35, 0.0, 40);
  r = drive_to(env, 0.35, 0.16, 30);
  EXPECT_EQ(r.info.modes[1], 2);
  EXPECT_EQ(r.info.modes[2], -1);
  EXPECT_DOUBLE_EQ(r.reward, 0.0);
  drive_to(env, 0.28, 0.18, 20);
  r = drive_to(env, 0.28, 0.25, 10);  // inside row 3's window: mode 5 latches
  EXPECT_EQ(r.info.modes[2], 5);
  EXPECT_DOUBLE_EQ(r.reward, 1.0);
  EXPECT_FALSE(r.info.success);
  // Leaving the window, moving right and re-entering it between 0.35 and 0.5 does not
  // change the latched mode.
  drive_to(env, 0.28, 0.19, 10);
  drive_to(env, 0.43, 0.19, 20);
  r = drive_to(env, 0.43, 0.245, 10);
  EXPECT_EQ(r.info.modes[2], 5);
  EXPECT_DOUBLE_EQ(r.reward, 1.0);
  r = drive_to(env, 0.43, 0.43, 30);
  EXPECT_GT(env.actual_y(), 0.4);
  EXPECT_FALSE(r.info.collided);
  EXPECT_DOUBLE_EQ(r.reward, 2.0);
  EXPECT_TRUE(r.info.success);
}

TEST(AvoidEnv, OtherFinalModeEarnsOnlyTheGoal) {
  AvoidEnv env(legacy());
  env.reset(0);
  drive_to(env, 0.6, -0.18, 30);
  drive_to(env, 0.6, 0.0, 30);
  drive_to(env, 0.72, 0.05, 20);
  StepResult r = drive_to(env, 0.72, 0.45, 60);
  EXPECT_EQ(r.info.modes[0], 1);
  EXPECT_EQ(r.info.modes[1], 4);
  EXPECT_EQ(r.info.modes[2], 8);
  EXPECT_FALSE(r.info.collided);
  EXPECT_DOUBLE_EQ(r.reward, 1.0);
  EXPECT_FALSE(r.info.success);
}

TEST(AvoidEnv, ModeBoundaries) {
  EXPECT_EQ(avoid::mode_of(0, 0.49), 0);
  EXPECT_EQ(avoid::mode_of(0, 0.51), 1);
  EXPECT_EQ(avoid::mode_of(1, 0.42), 2);
  EXPECT_EQ(avoid::mode_of(1, 0.5), 3);
  EXPECT_EQ(avoid::mode_of(1, 0.58), 4);
  EXPECT_EQ(avoid::mode_of(2, 0.34), 5);
  EXPECT_EQ(avoid::mode_of(2, 0.4), 6);
  EXPECT_EQ(avoid::mode_of(2, 0.6), 7);
  EXPECT_EQ(avoid::mode_of(2, 0.66), 8);
  // On a boundary: the upper mode.
  EXPECT_EQ(avoid::mode_of(0, 0.5), 1);
  EXPECT_EQ(avoid::mode_of(1, 0.425), 3);
  EXPECT_EQ(avoid::mode_of(1, 0.575), 4);
  EXPECT_EQ(avoid::mode_of(2, 0.35), 6);
  EXPECT_EQ(avoid::mode_of(2, 0.5), 7);
  EXPECT_EQ(avoid::mode_of(2, 0.65), 8);
  EXPECT_THROW(avoid::mode_of(3, 0.5), std::invalid_argument);
  EXPECT_DOUBLE_EQ(avoid::reward_of(true, 0.5, 0.5, 5), -0.1);
  EXPECT_DOUBLE_EQ(avoid::reward_of(false, 0.1, 0.5, 5), -0.1);
  EXPECT_DOUBLE_EQ(avoid::reward_of(false, 0.5, 0.5, 5), 2.0);
  EXPECT_DOUBLE_EQ(avoid::reward_of(false, 0.5, 0.3, 5), 1.0);
  EXPECT_DOUBLE_EQ(avoid::reward_of(false, 0.5, 0.41, 6), 1.0);
}

TEST(AvoidEnv, TruncatesAfter100Steps) {
  AvoidEnv env;
  env.reset(0);
  const float a[2] = {0.f, 0.f};
  StepResult r;
  for (int t = 0; t < 100; ++t) {
    ASSERT_FALSE(env.done());
    r = env.step(a, 2);
    EXPECT_EQ(r.truncated, t == 99);
    EXPECT_FALSE(r.terminated);
  }
  EXPECT_TRUE(env.done());
  EXPECT_THROW(env.step(a, 2), std::logic_error);
  env.reset(1);
  EXPECT_NO_THROW(env.step(a, 2));
}

TEST(AvoidEnv, RejectsBadInput) {
  AvoidEnv env;
  const float ok[2] = {0.f, 0.f};
  EXPECT_THROW(env.step(ok, 2), std::logic_error);  // before reset
  env.reset(0);
  const float nan[2] = {std::numeric_limits<float>::quiet_NaN(), 0.f};
  const float inf[2] = {0.f, std::numeric_limits<float>::infinity()};
  EXPECT_THROW(env.step(nan, 2), std::invalid_argument);
  EXPECT_THROW(env.step(inf, 2), std::invalid_argument);
  EXPECT_THROW(env.step(ok, 3), std::invalid_argument);
  EXPECT_THROW(env.step(nullptr, 2), std::invalid_argument);
  EXPECT_EQ(env.last_info().elapsed_steps, 0);  // nothing was stepped
  EXPECT_THROW(make_env("avoidd"), std::invalid_argument);
}

TEST(AvoidEnv, LargeRandomActionsNeverPassThroughObstacles) {
  // Deltas up to 5 cm per step (several times the demonstrations'), random walks over the
  // arena: contacts must hold the rod outside every obstacle, within a few mm.
  for (const EnvOptions& opt : {legacy(), EnvOptions{}}) {  // both plants
  AvoidEnv env(opt);
  uint64_t state = 99;
  auto next = [&] {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return (state >> 11) * 0x1.0p-53;
  };
  int contacts = 0;
  for (int ep = 0; ep < 6; ++ep) {
    env.reset(ep);
    for (int t = 0; t < 100; ++t) {
      const float a[2] = {static_cast<float>(0.1 * next() - 0.05), static_cast<float>(0.1 * next() - 0.035)};
      StepResult r;
      ASSERT_NO_THROW(r = env.step(a, 2));
      contacts += r.info.collision;
      for (const auto& o : avoid::kObstacles) {
        ASSERT_GT(std::hypot(env.actual_x() - o.x, env.actual_y() - o.y), o.r + avoid::kRodRadius - 0.004);
      }
    }
  }
  EXPECT_GT(contacts, 0) << "the walk should have hit obstacles";
  }
}
