// Kitchen on the arm (models/kitchen/kitchen_arm_env.h, models/README.md "Kitchen on the
// arm"): D4RL's 60-D observation layout and noise, the 9-D joint-velocity action, `robot:
// gripper` keeping the old task, a scripted joint-space motion (DLS IK waypoints) that turns
// the bottom burner's knob and is paid 1 when it passes D4RL's 0.3 threshold, determinism
// per seed, and the state round trip of the env and of a VecEnv.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "models/arms/dls_ik.h"
#include "models/env.h"
#include "models/kitchen/kitchen_arm_env.h"
#include "models/rng.h"

using namespace dia::models;
using namespace dia::models::kitchen_arm;

namespace {

std::vector<float> random_action(Rng& rng) {
  std::vector<float> a(kActionDim);
  for (float& v : a) v = static_cast<float>(rng.uniform(-1, 1));
  return a;
}

// The joint-velocity action that moves the arm from the observed joints to `q` in about
// one step per 0.16 rad, fingers closing.
std::vector<float> towards(const std::array<double, panda::kJoints>& q, const std::vector<float>& obs) {
  std::vector<float> a(kActionDim);
  for (int j = 0; j < panda::kArmJoints; ++j)
    a[j] = static_cast<float>(std::clamp((q[j] - obs[j]) / (kActionScale * 0.08), -1.0, 1.0));
  a[7] = a[8] = -1;
  return a;
}

}  // namespace

TEST(KitchenArm, ObservationIsD4rlsSixtyValues) {
  KitchenArmEnv env("kitchen");
  EXPECT_EQ(env.obs_dim(), 60);
  EXPECT_EQ(env.action_dim(), 9);
  EXPECT_EQ(env.max_episode_steps(), 280);
  const auto o = env.reset(3);
  ASSERT_EQ(o.size(), 60u);
  const auto& amp = noise_amplitudes();
  // 0..8: the robot joints at D4RL's start pose, each within its noise half-width.
  for (int j = 0; j < kRobotDim; ++j) {
    EXPECT_NEAR(o[j], start_pose()[j], amp[j] + 1e-6) << j;
    EXPECT_NEAR(amp[j], 0.01, 1e-12);
  }
  // 9..29: the object block; the kettle (slots 14..20) at D4RL's start, upright.
  const double kettle[7] = {-0.269, 0.35, 1.62, 1, 0, 0, 0};
  for (int s = 0; s < kObjectDim; ++s) {
    const double want = s >= 14 ? kettle[s - 14] : 0.0;
    EXPECT_NEAR(o[kObjects + s], want, amp[kRobotDim + s] + 2e-3) << s;
  }
  // 30..59: the goal, indexed like robot + object block: Complete's targets only.
  std::vector<double> goal(30, 0.0);
  const auto& g = goal_values();
  for (int e : {kMicrowave, kKettle, kLightSwitch, kSlideCabinet})
    for (int k = 0; k < kSliceSize[e]; ++k) goal[9 + kSliceOffset[e] + k] = g[kSliceOffset[e] + k];
  for (int k = 0; k < 30; ++k) EXPECT_FLOAT_EQ(o[kGoal + k], static_cast<float>(goal[k])) << k;
  EXPECT_FLOAT_EQ(o[kGoal + 9 + 13], -0.75f);  // microwave
  EXPECT_FLOAT_EQ(o[kGoal + 9 + 10], 0.37f);   // slide cabinet
  EXPECT_FLOAT_EQ(o[kGoal + 9 + 2], 0.f);      // bottom burner: not a Complete target
  // Mixed's goal has the bottom burner and no slide cabinet.
  KitchenArmEnv mixed("kitchen_mixed");
  const auto om = mixed.reset(3);
  EXPECT_FLOAT_EQ(om[kGoal + 9 + 2], -0.88f);
  EXPECT_FLOAT_EQ(om[kGoal + 9 + 3], -0.01f);
  EXPECT_FLOAT_EQ(om[kGoal + 9 + 10], 0.f);
  // The noise is the seed's: another seed, other robot values; the goal never changes.
  const auto o2 = env.reset(4);
  int differ = 0;
  for (int k = 0; k < kRobotDim; ++k) differ += o2[k] != o[k];
  EXPECT_GE(differ, 8);
  for (int k = kGoal; k < kObsDim; ++k) EXPECT_EQ(o2[k], o[k]);
}

TEST(KitchenArm, RobotOptionSelectsTheArmOrTheGripper) {
  EXPECT_EQ(make_env("kitchen")->obs_dim(), 60);
  EXPECT_EQ(make_env("kitchen_mixed")->action_dim(), 9);
  EnvOptions gripper;
  gripper.robot = "gripper";
  auto old = make_env("kitchen", gripper);
  EXPECT_EQ(old->obs_dim(), 29);
  EXPECT_EQ(old->action_dim(), 4);
  EXPECT_EQ(make_env("kitchen_mixed", gripper)->obs_dim(), 29);
  EnvOptions bad;
  bad.robot = "ur5";
  EXPECT_THROW(make_env("kitchen", bad), std::invalid_argument);
  // A gripper buffer is not an arm state.
  old->reset(1);
  KitchenArmEnv arm("kitchen");
  arm.reset(1);
  EXPECT_THROW(arm.restore_state(old->save_state()), std::invalid_argument);
}

TEST(KitchenArm, ActionIsAJointVelocity) {
  KitchenArmEnv env("kitchen");
  auto o = env.reset(5);
  const auto q0 = env.robot();
  std::vector<float> a(kActionDim, 0.f);
  a[0] = 0.5f;   // joint 1 at 1 rad/s
  a[3] = -0.25f; // joint 4 at -0.5 rad/s
  env.step(a);
  const auto q1 = env.robot();
  // One 80 ms step from the observed start (noise +-0.01): 0.08 and -0.04 rad.
  EXPECT_NEAR(q1[0] - o[0], 0.08, 0.01);
  EXPECT_NEAR(q1[3] - o[3], -0.04, 0.01);
  EXPECT_GT(q1[0] - q0[0], 0.055);
  EXPECT_THROW(env.step(std::vector<float>(4, 0.f)), std::invalid_argument);
  a[2] = std::nanf("");
  EXPECT_THROW(env.step(a), std::invalid_argument);
}

TEST(KitchenArm, ScriptedJointMotionTurnsTheBottomBurner) {
  // DLS IK waypoints for the TCP (hand pointing down): above the bottom left knob's lever,
  // down to 4.5 cm above its pivot on its +x side, then pushing it in -x 1 cm at a time;
  // the arm moves between them in joint space.
  KitchenArmEnv env("kitchen_mixed");
  auto obs = env.reset(7);
  const mjModel* m = env.model();
  DataPtr scratch = make_data(m);
  mj_copyData(scratch.get(), m, env.data());
  panda::PandaArm arm(m);
  const double down[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  std::vector<std::pair<std::array<double, 3>, int>> wps = {{{-0.38, -0.15, 1.80}, 40},
                                                            {{-0.41, -0.15, 1.665}, 25}};
  for (int k = 1; k <= 10; ++k) wps.push_back({{-0.41 - 0.01 * k, -0.15, 1.665}, 4});
  auto q = env.robot();
  double total = 0;
  int paid_at = -1, steps = 0;
  for (const auto& [w, n] : wps) {
    double err = 1;
    q = panda::solve_ik(m, scratch.get(), arm, q, w, down, &err);
    ASSERT_LT(err, 0.01);
    for (int s = 0; s < n; ++s) {
      const auto r = env.step(towards(q, obs));
      obs = r.obs;
      ++steps;
      const double d = distance_to_goal(kBottomBurner, env.objects().data());
      if (r.reward > 0) {
        EXPECT_EQ(paid_at, -1);
        paid_at = steps;
        // Paid the step its observed values come within 0.3 of D4RL's goal (-0.88, -0.01).
        EXPECT_LT(d, kThreshold + 0.01);
        EXPECT_TRUE(env.completed(kBottomBurner));
      } else if (paid_at < 0) {
        EXPECT_GT(d, kThreshold - 0.01);
      }
      total += r.reward;
      ASSERT_FALSE(r.terminated);
    }
  }
  EXPECT_GT(paid_at, 65);  // not before the hand reached the lever
  EXPECT_EQ(total, 1);     // once, though the knob stays past the threshold
  EXPECT_LT(env.objects()[kSliceOffset[kBottomBurner]], -0.9);
  EXPECT_EQ(env.completion_order(), std::vector<int>{kBottomBurner});
  EXPECT_EQ(env.targets_completed(), 1);
  // The same motion in Complete (the bottom burner is no target) records it and pays 0.
  KitchenArmEnv complete("kitchen");
  obs = complete.reset(7);
  q = complete.robot();
  total = 0;
  for (const auto& [w, n] : wps) {
    double err = 1;
    q = panda::solve_ik(m, scratch.get(), arm, q, w, down, &err);
    for (int s = 0; s < n; ++s) {
      const auto r = complete.step(towards(q, obs));
      obs = r.obs;
      total += r.reward;
    }
  }
  EXPECT_EQ(total, 0);
  EXPECT_TRUE(complete.completed(kBottomBurner));
}

TEST(KitchenArm, DeterministicForASeedAndRandomActionsStayPhysical) {
  KitchenArmEnv a("kitchen"), b("kitchen");
  a.reset(9);
  b.reset(9);
  Rng rng(1);
  for (int t = 0; t < 120; ++t) {
    const auto act = random_action(rng);
    const auto ra = a.step(act), rb = b.step(act);
    ASSERT_EQ(ra.obs, rb.obs) << t;
    ASSERT_EQ(ra.reward, rb.reward);
    for (float v : ra.obs) ASSERT_TRUE(std::isfinite(v));
    const auto q = a.robot();
    for (int j = 0; j < panda::kJoints; ++j) {
      EXPECT_GE(q[j], a.arm().range_lo(j) - 0.02) << j;
      EXPECT_LE(q[j], a.arm().range_hi(j) + 0.02) << j;
    }
  }
}

TEST(KitchenArm, StateRoundTripIsBitIdentical) {
  KitchenArmEnv src("kitchen");
  src.reset(12);
  Rng rng(2);
  for (int t = 0; t < 15; ++t) src.step(random_action(rng));
  const auto saved = src.save_state();
  std::vector<std::vector<float>> actions, obs;
  for (int t = 0; t < 15; ++t) {
    actions.push_back(random_action(rng));
    obs.push_back(src.step(actions.back()).obs);
  }
  KitchenArmEnv fresh("kitchen");
  fresh.restore_state(saved);
  for (int t = 0; t < 15; ++t) ASSERT_EQ(fresh.step(actions[t]).obs, obs[t]) << t;
  // Another target set or episode length is rejected.
  KitchenArmEnv mixed("kitchen_mixed");
  EXPECT_THROW(mixed.restore_state(saved), std::invalid_argument);
  EnvOptions o;
  o.max_episode_steps = 50;
  KitchenArmEnv shorter("kitchen", o);
  EXPECT_THROW(shorter.restore_state(saved), std::invalid_argument);
}

TEST(KitchenArm, VecEnvRoundTripThroughAutoResets) {
  EnvOptions o;
  o.max_episode_steps = 6;  // auto-resets within the trace
  VecEnv a("kitchen_mixed", 2, 2, o);
  EXPECT_EQ(a.obs_dim(), 60);
  a.reset_all(11);
  Rng rng(3);
  auto chunk = [&] {
    std::vector<float> act(2 * 4 * kActionDim);
    for (float& v : act) v = static_cast<float>(rng.uniform(-1, 1));
    return act;
  };
  ChunkResults r;
  a.step_chunks(chunk().data(), 2 * 4 * kActionDim, 4, r);
  const auto saved = a.save_state();
  std::vector<std::vector<float>> acts, obs;
  for (int i = 0; i < 3; ++i) {
    acts.push_back(chunk());
    a.step_chunks(acts.back().data(), acts.back().size(), 4, r);
    obs.push_back(r.obs);
  }
  VecEnv b("kitchen_mixed", 2, 1, o);
  b.restore_state(saved);
  for (int i = 0; i < 3; ++i) {
    b.step_chunks(acts[i].data(), acts[i].size(), 4, r);
    ASSERT_EQ(r.obs, obs[i]) << i;
  }
}
