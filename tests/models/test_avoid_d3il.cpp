// Avoid as D3IL runs it (issue 17): the step timing (observation and reward of the state
// before the substeps, collisions at step boundaries, row 3 latched at y >= 0.26), the
// options, and the tracking plant's fit to D3IL's tracking statistics.
#include <gtest/gtest.h>

#include <cmath>

#include "models/avoid/avoid_demos.h"
#include "models/avoid/avoid_env.h"
#include "models/avoid/avoid_tracking.h"

using namespace dia::models;

namespace {

// Commands a constant delta for n steps; returns the last result.
StepResult push(AvoidEnv& env, float dx, float dy, int n) {
  StepResult r;
  const float a[2] = {dx, dy};
  for (int t = 0; t < n; ++t) r = env.step(a, 2);
  return r;
}

}  // namespace

TEST(AvoidD3il, DefaultsAreTrackingPlantAndD3ilTiming) {
  AvoidEnv env;
  EXPECT_EQ(env.plant(), avoid::Plant::kTracking);
  EXPECT_EQ(env.timing(), avoid::Timing::kD3il);
  EnvOptions bad;
  bad.plant = "ideal";
  EXPECT_THROW(AvoidEnv{bad}, std::invalid_argument);
  bad = {};
  bad.timing = "pre";
  EXPECT_THROW(AvoidEnv{bad}, std::invalid_argument);
  bad = {};
  bad.collision_check = "never";
  EXPECT_THROW(AvoidEnv{bad}, std::invalid_argument);
  EXPECT_THROW(AvoidEnv(EnvOptions{}, avoid::TrackingParams{-1.0, 0.2, 0.0}),
               std::invalid_argument);
  EXPECT_THROW(AvoidEnv(EnvOptions{}, avoid::TrackingParams{500.0, 0.2, 0.0}),
               std::invalid_argument);
}

TEST(AvoidD3il, ObservationAndRewardDescribeThePreStepState) {
  AvoidEnv env;
  const auto o0 = env.reset(0);
  const float a[2] = {0.01f, 0.0125f};
  // Step 1 returns the state before its substeps: the start, desired and actual.
  StepResult r = env.step(a, 2);
  EXPECT_EQ(r.obs, o0);
  EXPECT_EQ(env.observation(), o0);
  const std::vector<float> after1 = {
      static_cast<float>(env.desired_x()), static_cast<float>(env.desired_y()),
      static_cast<float>(env.actual_x()), static_cast<float>(env.actual_y())};
  EXPECT_FLOAT_EQ(after1[0], 0.535f);
  EXPECT_GT(after1[3], -0.28f);  // the rod did move during step 1
  // Step 2 returns the state step 1 left (the state its own substeps start from).
  r = env.step(a, 2);
  EXPECT_EQ(r.obs, after1);
  EXPECT_EQ(r.info.elapsed_steps, 2);
  // The info's eef position is the post-step one (the path plots draw it).
  EXPECT_FLOAT_EQ(r.info.eef_y, static_cast<float>(env.actual_y()));
  EXPECT_NE(r.info.eef_y, r.obs[3]);
}

TEST(AvoidD3il, CollisionIsPenalisedFromTheNextStep) {
  // Straight up at x = 0.5 into row 1's obstacle.
  AvoidEnv env;
  env.reset(0);
  bool seen = false;
  for (int t = 0; t < 60 && !seen; ++t) {
    const float a[2] = {-0.0025f * (t < 10), 0.01f};
    const StepResult r = env.step(a, 2);
    if (r.info.collision) {
      seen = true;
      EXPECT_TRUE(r.info.collided);
      // The reward describes the state before this step, which had no contact yet.
      EXPECT_DOUBLE_EQ(r.reward, 0.0);
      const StepResult next = env.step(a, 2);
      EXPECT_DOUBLE_EQ(next.reward, -0.1);
      // Permanent, also after backing off.
      const StepResult back = push(env, 0.f, -0.02f, 10);
      EXPECT_FALSE(env.contact_now());
      EXPECT_DOUBLE_EQ(back.reward, -0.1);
    } else {
      EXPECT_DOUBLE_EQ(r.reward, 0.0);
    }
  }
  EXPECT_TRUE(seen);
}

TEST(AvoidD3il, SubstepCheckFindsAtLeastTheBoundaryContacts) {
  // The same fast random walk with both checks: every step with a boundary contact also
  // has a substep contact, and the substep check finds more (brief touches).
  EnvOptions sub;
  sub.collision_check = "substep";
  AvoidEnv a, b(sub);
  uint64_t state = 7;
  auto next = [&] {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return (state >> 11) * 0x1.0p-53;
  };
  int boundary = 0, substep = 0;
  for (int ep = 0; ep < 4; ++ep) {
    a.reset(0);
    b.reset(0);
    for (int t = 0; t < 100; ++t) {
      const float u[2] = {static_cast<float>(0.08 * next() - 0.04),
                          static_cast<float>(0.08 * next() - 0.025)};
      const auto ra = a.step(u, 2), rb = b.step(u, 2);
      // Same plant and actions: the same motion, only the check differs.
      ASSERT_EQ(a.actual_x(), b.actual_x());
      if (ra.info.collision) {
        EXPECT_TRUE(rb.info.collision) << ep << " " << t;
      }
      boundary += ra.info.collision;
      substep += rb.info.collision;
    }
  }
  EXPECT_GT(boundary, 0);
  EXPECT_GT(substep, boundary);
}

TEST(AvoidD3il, Row3LatchesTheFirstTimeYReaches026) {
  // A path left of row 3's left obstacle: up to y ~ 0.24 (inside the old +-0.03 window,
  // where dia's original timing already latches), then above 0.26.
  auto run_to = [](AvoidEnv& env, double y_stop) {
    env.reset(0);
    // Over to x = 0.28 well below row 1, then up (rows 1 and 2 latch 0 and 2).
    push(env, -0.0122f, 0.0f, 20);
    StepResult r;
    while (env.desired_y() < y_stop) r = push(env, 0.f, 0.0125f, 1);
    return push(env, 0.f, 0.f, 30);  // come to rest
  };
  // The stiff plant, so that the rod rests where the desired point stops (the tracking
  // plant's overshoot would carry it across 0.26).
  EnvOptions pre, post;
  pre.plant = post.plant = "stiff";
  post.timing = "post";
  AvoidEnv d3il(pre), orig(post);
  StepResult r = run_to(d3il, 0.235);
  EXPECT_LT(d3il.actual_y(), 0.26);
  EXPECT_GT(d3il.actual_y(), 0.23);
  EXPECT_EQ(r.info.modes[2], -1);
  r = run_to(orig, 0.235);
  EXPECT_EQ(r.info.modes[2], 5);  // the window latches it
  r = run_to(d3il, 0.27);
  EXPECT_GE(d3il.actual_y(), 0.26);
  EXPECT_EQ(r.info.modes[2], 5);
  EXPECT_EQ(r.info.modes[0], 0);
  EXPECT_EQ(r.info.modes[1], 2);
  // The reward counts mode 5 from the step after it latched.
  EXPECT_DOUBLE_EQ(r.reward, 1.0);
}

// The fit (issue 17): on a fixed scripted trajectory set (the default M1 demonstrations,
// seed 0), the tracking plant's statistics are within 30% of D3IL's human demonstrations'
// (TASKS.md: 1.6 cm median, 5 cm p95, about one step of lag, up to 6 cm of overshoot);
// the stiff plant's are not.
TEST(AvoidD3il, TrackingPlantMatchesD3ilStatistics) {
  const auto demos = avoid::make_demos("m1", avoid::kDefaultEpisodes, 0);
  const auto s = avoid::tracking_stats(demos, {}, {});
  EXPECT_NEAR(s.median_error, avoid::kD3ilMedianError, 0.3 * avoid::kD3ilMedianError);
  EXPECT_NEAR(s.p95_error, avoid::kD3ilP95Error, 0.3 * avoid::kD3ilP95Error);
  EXPECT_NEAR(s.lag_steps, avoid::kD3ilLagSteps, 0.3 * avoid::kD3ilLagSteps);
  EXPECT_NEAR(s.max_overshoot, avoid::kD3ilMaxOvershoot, 0.3 * avoid::kD3ilMaxOvershoot);
  EnvOptions stiff;
  stiff.plant = "stiff";
  const auto t = avoid::tracking_stats(demos, stiff, {});
  EXPECT_LT(t.median_error, 0.002);
  EXPECT_LT(t.lag_steps, 0.3);
  EXPECT_LT(t.max_overshoot, 0.005);
}
