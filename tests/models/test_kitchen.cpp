// Kitchen (models/kitchen): the scene, the observation layout and noise, each subtask's
// completion detection, the reward semantics (a subtask counts once, termination on the
// four targets, truncation at 280), the delta-position control, bad input, and the env
// state round trip (bit-identical continuation, bad buffers rejected).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include <mujoco/mujoco.h>

#include "models/env.h"
#include "models/kitchen/kitchen_demos.h"
#include "models/kitchen/kitchen_env.h"
#include "models/rng.h"

using namespace dia::models;
using namespace dia::models::kitchen;

namespace {

const float kZero[kActionDim] = {0, 0, 0, 1};

std::vector<double> goal_of(int e) {
  const auto& g = goal_values();
  return std::vector<double>(g.begin() + kSliceOffset[e],
                             g.begin() + kSliceOffset[e] + kSliceSize[e]);
}

}  // namespace

TEST(Kitchen, SceneAndLayout) {
  EnvOptions gripper;
  gripper.robot = "gripper";  // this file tests the floating-gripper Kitchen
  auto env = make_env("kitchen", gripper);
  EXPECT_EQ(env->obs_dim(), 29);
  EXPECT_EQ(env->action_dim(), 4);
  EXPECT_EQ(env->max_episode_steps(), 280);
  KitchenEnv k;
  const auto o = k.reset(3);
  ASSERT_EQ(o.size(), 29u);
  // Fixed reset: every element at its start (0; the kettle upright at (0.3, 0.12, 0.85)).
  const auto obj = k.objects();
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(obj[i], 0.0, 1e-9);
  EXPECT_NEAR(obj[5], 0.3, 1e-9);
  EXPECT_NEAR(obj[6], 0.12, 1e-9);
  EXPECT_NEAR(obj[7], 0.85, 1e-3);
  EXPECT_NEAR(obj[8], 1.0, 1e-9);
  const auto eef = k.eef();
  EXPECT_NEAR(eef[0], 0.0, 1e-9);
  EXPECT_NEAR(eef[1], 0.05, 1e-9);
  EXPECT_NEAR(eef[2], 1.1, 1e-9);
  // Every subtask starts further than the threshold from its goal.
  for (int e = 0; e < kNumElements; ++e)
    EXPECT_GT(distance_to_goal(e, obj.data()), kThreshold + 0.05) << e;
  // Robot and objects carry +-0.01 uniform noise, the goal block none.
  double max_dev = 0;
  for (int i = 0; i < 3; ++i) max_dev = std::max(max_dev, std::fabs(o[kEefPos + i] - eef[i]));
  for (int i = 0; i < kObjectDim; ++i)
    max_dev = std::max(max_dev, std::fabs(o[kObjects + i] - obj[i]));
  EXPECT_LE(max_dev, kObsNoise + 1e-6);
  EXPECT_GT(max_dev, 0.001);
  // The goal block: the four targets' goals, zero elsewhere (D4RL).
  const auto& g = goal_values();
  for (int e = 0; e < kNumElements; ++e)
    for (int j = 0; j < kSliceSize[e]; ++j) {
      const int i = kSliceOffset[e] + j;
      EXPECT_EQ(o[kGoal + i], k.is_target(e) ? static_cast<float>(g[i]) : 0.f) << e;
    }
  EXPECT_TRUE(k.is_target(kSlideCabinet));
  EXPECT_FALSE(k.is_target(kBottomBurner));
  // Another seed: the same state, other noise.
  const auto o2 = k.reset(4);
  EXPECT_NE(o, o2);
  EXPECT_EQ(k.objects(), obj);
  // Mixed: the bottom burner replaces the slide cabinet.
  KitchenEnv m("kitchen_mixed");
  const auto om = m.reset(3);
  EXPECT_EQ(om[kGoal + kSliceOffset[kBottomBurner]],
            static_cast<float>(g[kSliceOffset[kBottomBurner]]));
  EXPECT_EQ(om[kGoal + kSliceOffset[kSlideCabinet]], 0.f);
  EXPECT_THROW(KitchenEnv("kitchen_partial"), std::invalid_argument);
  EXPECT_THROW(make_env("kitchen2"), std::invalid_argument);
}

TEST(Kitchen, ThresholdIsStrictL2OverTheSlice) {
  std::array<double, kObjectDim> obj{};
  obj = goal_values();
  for (int e = 0; e < kNumElements; ++e) EXPECT_EQ(distance_to_goal(e, obj.data()), 0.0);
  obj[kSliceOffset[kMicrowave]] += 0.29;
  EXPECT_LT(distance_to_goal(kMicrowave, obj.data()), kThreshold);
  obj[kSliceOffset[kMicrowave]] += 0.02;
  EXPECT_GT(distance_to_goal(kMicrowave, obj.data()), kThreshold);
  // The kettle: position and quaternion together (0.2 and 0.25 -> 0.32).
  obj = goal_values();
  obj[kSliceOffset[kKettle]] += 0.2;
  EXPECT_LT(distance_to_goal(kKettle, obj.data()), kThreshold);
  obj[kSliceOffset[kKettle] + 3] -= 0.25;
  EXPECT_NEAR(distance_to_goal(kKettle, obj.data()), std::sqrt(0.2 * 0.2 + 0.25 * 0.25), 1e-12);
  EXPECT_GT(distance_to_goal(kKettle, obj.data()), kThreshold);
}

TEST(Kitchen, EachSubtaskIsDetected) {
  for (const char* task : {"kitchen", "kitchen_mixed"}) {
    for (int e = 0; e < kNumElements; ++e) {
      KitchenEnv k(task);
      k.reset(0);
      EXPECT_EQ(k.step(kZero, 4).reward, 0.0);  // nothing happens on its own
      k.set_element(e, goal_of(e));
      const auto r = k.step(kZero, 4);
      EXPECT_TRUE(k.completed(e)) << task << " " << element_names()[e];
      EXPECT_EQ(r.reward, k.is_target(e) ? 1.0 : 0.0) << task << " " << element_names()[e];
      ASSERT_EQ(k.completion_order().size(), 1u);
      EXPECT_EQ(k.completion_order()[0], e);
      // At rest at its goal, the element stays within the threshold (the goal is reachable).
      for (int t = 0; t < 5; ++t) k.step(kZero, 4);
      const auto obj = k.objects();
      EXPECT_LT(distance_to_goal(e, obj.data()), kThreshold) << element_names()[e];
    }
  }
}

TEST(Kitchen, ASubtaskCountsOnce) {
  KitchenEnv k;
  k.reset(0);
  k.set_element(kMicrowave, goal_of(kMicrowave));
  EXPECT_EQ(k.step(kZero, 4).reward, 1.0);
  EXPECT_EQ(k.step(kZero, 4).reward, 0.0);  // still at the goal: no second reward
  k.set_element(kMicrowave, {0.0});         // closed again ...
  EXPECT_EQ(k.step(kZero, 4).reward, 0.0);
  k.set_element(kMicrowave, goal_of(kMicrowave));  // ... and reopened: still once
  EXPECT_EQ(k.step(kZero, 4).reward, 0.0);
  EXPECT_TRUE(k.completed(kMicrowave));
  // A non-target completes (recorded) without reward; two targets in one step pay 2.
  k.set_element(kTopBurner, goal_of(kTopBurner));
  EXPECT_EQ(k.step(kZero, 4).reward, 0.0);
  k.set_element(kLightSwitch, goal_of(kLightSwitch));
  k.set_element(kSlideCabinet, goal_of(kSlideCabinet));
  const auto r = k.step(kZero, 4);
  EXPECT_EQ(r.reward, 2.0);
  EXPECT_FALSE(r.terminated);
  EXPECT_FALSE(r.info.success);
  EXPECT_EQ(k.targets_completed(), 3);
  EXPECT_EQ(k.completion_order(),
            (std::vector<int>{kMicrowave, kTopBurner, kLightSwitch, kSlideCabinet}));
  // The fourth target ends the episode with success (D4RL terminates on task completion).
  k.set_element(kKettle, goal_of(kKettle));
  const auto last = k.step(kZero, 4);
  EXPECT_EQ(last.reward, 1.0);
  EXPECT_TRUE(last.terminated);
  EXPECT_FALSE(last.truncated);
  EXPECT_TRUE(last.info.success);
  EXPECT_TRUE(k.done());
  EXPECT_THROW(k.step(kZero, 4), std::logic_error);
}

TEST(Kitchen, TruncatesAt280Steps) {
  KitchenEnv k;
  k.reset(1);
  StepResult r;
  for (int t = 0; t < 280; ++t) {
    ASSERT_FALSE(k.done());
    r = k.step(kZero, 4);
    EXPECT_EQ(r.reward, 0.0);
  }
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.info.elapsed_steps, 280);
  EXPECT_THROW(k.step(kZero, 4), std::logic_error);
  // The gripper held still on zero actions (gravity compensated servo).
  EXPECT_NEAR(k.eef()[2], 1.1, 0.002);
}

TEST(Kitchen, DeltaPositionControl) {
  KitchenEnv k;
  k.reset(0);
  const float a[4] = {1, -0.5f, 0.25f, 1};
  k.step(a, 4);
  for (int t = 0; t < 4; ++t) k.step(kZero, 4);  // settle
  const auto p = k.eef();
  EXPECT_NEAR(p[0], 0.0 + kPosScale, 0.002);
  EXPECT_NEAR(p[1], 0.05 - 0.5 * kPosScale, 0.002);
  EXPECT_NEAR(p[2], 1.1 + 0.25 * kPosScale, 0.002);
  // The fingers closed on +1 (kZero) ...
  EXPECT_LT(k.observation()[kFingerQpos], 0.005f + static_cast<float>(kObsNoise));
  // ... open on -1; actions are clipped to [-1, 1].
  const float big[4] = {-7, 0, 0, -1};
  const float open[4] = {0, 0, 0, -1};
  k.step(big, 4);
  for (int t = 0; t < 4; ++t) k.step(open, 4);
  EXPECT_NEAR(k.eef()[0], p[0] - kPosScale, 0.002);
  EXPECT_GT(k.observation()[kFingerQpos], 0.025f - static_cast<float>(kObsNoise));
}

TEST(Kitchen, BadInputAndRandomActionsStayPhysical) {
  KitchenEnv k;
  const float a[4] = {0, 0, 0, 0};
  EXPECT_THROW(k.step(a, 4), std::logic_error);  // before reset
  k.reset(0);
  EXPECT_THROW(k.step(a, 3), std::invalid_argument);
  EXPECT_THROW(k.step(nullptr, 4), std::invalid_argument);
  const float nan[4] = {0, std::nanf(""), 0, 0};
  EXPECT_THROW(k.step(nan, 4), std::invalid_argument);
  EXPECT_THROW(k.set_element(kKettle, {1.0}), std::invalid_argument);
  // Full-range random actions for a whole episode: no instability, the hand in its
  // workspace, the observation finite.
  Rng rng(9);
  while (!k.done()) {
    float r[4];
    for (float& v : r) v = static_cast<float>(rng.uniform(-1, 1));
    const auto s = k.step(r, 4);
    for (float v : s.obs) ASSERT_TRUE(std::isfinite(v));
    const auto p = k.eef();
    ASSERT_GT(p[2], 0.79);
    ASSERT_LT(p[2], 1.42);
  }
}

namespace {

template <class T>
void append_bits(std::vector<uint8_t>& out, const T& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

std::vector<uint8_t> step_bytes(Env& env, const float* a) {
  const auto r = env.step(a, kActionDim);
  std::vector<uint8_t> out;
  for (float x : r.obs) append_bits(out, x);
  append_bits(out, r.reward);
  out.push_back(r.terminated);
  out.push_back(r.truncated);
  out.push_back(r.info.success);
  append_bits(out, r.info.eef_x);
  append_bits(out, r.info.eef_y);
  append_bits(out, r.info.elapsed_steps);
  return out;
}

}  // namespace

// A complete demonstration's actions (doors, levers, a grasped and carried kettle) with a
// save at every step restored into a second env: the next step is bit-identical, and so is
// the rest of the episode from a save in the middle.
TEST(Kitchen, StateRoundTripIsBitIdentical) {
  Style s;
  const Demo d = make_demo("kitchen", {kMicrowave, kKettle, kLightSwitch, kSlideCabinet}, s, 5);
  ASSERT_TRUE(d.success);
  KitchenEnv env, other;
  env.reset(5);
  std::vector<uint8_t> mid;
  std::vector<std::vector<uint8_t>> rest;
  for (int t = 0; t < d.num_steps; ++t) {
    const auto st = env.save_state();
    other.restore_state(st);
    ASSERT_EQ(other.save_state(), st) << "step " << t;
    ASSERT_EQ(other.observation(), env.observation()) << "step " << t;
    const float* a = d.actions.data() + static_cast<std::size_t>(t) * kActionDim;
    ASSERT_EQ(step_bytes(other, a), step_bytes(env, a)) << "step " << t;
    if (t == d.num_steps / 2) mid = env.save_state();
  }
  EXPECT_TRUE(env.done());
  KitchenEnv fresh;
  fresh.restore_state(mid);
  KitchenEnv ref;
  ref.reset(5);
  for (int t = 0; t <= d.num_steps / 2; ++t)
    ref.step(d.actions.data() + static_cast<std::size_t>(t) * kActionDim, 4);
  for (int t = d.num_steps / 2 + 1; t < d.num_steps; ++t) {
    const float* a = d.actions.data() + static_cast<std::size_t>(t) * kActionDim;
    ASSERT_EQ(step_bytes(fresh, a), step_bytes(ref, a)) << "step " << t;
  }
  EXPECT_EQ(fresh.completion_order(), ref.completion_order());
}

TEST(Kitchen, RestoreRejectsBadBuffers) {
  KitchenEnv src;
  src.reset(2);
  src.set_element(kMicrowave, goal_of(kMicrowave));
  src.step(kZero, 4);
  const auto good = src.save_state();
  KitchenEnv target;
  target.reset(7);
  target.step(kZero, 4);
  const auto before = target.save_state();
  auto bad = [&](const std::vector<uint8_t>& b, const char* why) {
    EXPECT_THROW(target.restore_state(b), std::invalid_argument) << why;
    EXPECT_EQ(target.save_state(), before) << why;
  };
  bad(std::vector<uint8_t>(good.begin(),
                           good.begin() + static_cast<std::ptrdiff_t>(good.size() / 2)),
      "truncated");
  auto flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  bad(flipped, "corrupted");
  KitchenEnv mixed("kitchen_mixed");
  mixed.reset(2);
  bad(mixed.save_state(), "other target set");
  EnvOptions o;
  o.max_episode_steps = 50;
  KitchenEnv shorter("kitchen", o);
  shorter.reset(2);
  bad(shorter.save_state(), "episode length");
  target.restore_state(good);
  EXPECT_TRUE(target.completed(kMicrowave));
  EXPECT_EQ(target.observation(), src.observation());
}

TEST(Kitchen, VecEnvRoundTripThroughAutoResets) {
  EnvOptions o;
  o.max_episode_steps = 6;  // auto-resets within the trace
  o.robot = "gripper";
  VecEnv a("kitchen_mixed", 3, 2, o);
  a.reset_all(11);
  Rng rng(4);
  auto chunk = [&] {
    std::vector<float> c(3 * 4 * kActionDim);
    for (auto& v : c) v = static_cast<float>(rng.uniform(-1, 1));
    return c;
  };
  a.step_chunks(chunk(), 4);
  const auto saved = a.save_state();
  std::vector<std::vector<float>> chunks;
  for (int i = 0; i < 4; ++i) chunks.push_back(chunk());
  std::vector<float> ref;
  for (const auto& c : chunks) {
    const auto r = a.step_chunks(c, 4);
    ref.insert(ref.end(), r.obs.begin(), r.obs.end());
  }
  VecEnv b("kitchen_mixed", 3, 1, o);
  b.restore_state(saved);
  std::vector<float> got;
  for (const auto& c : chunks) {
    const auto r = b.step_chunks(c, 4);
    got.insert(got.end(), r.obs.begin(), r.obs.end());
  }
  EXPECT_TRUE(got == ref);
}

// A policy can drive the simulation to diverge (MuJoCo's bad-state warnings, after which
// MuJoCo resets the data itself). Kitchen then ends the episode: terminated, reward 0,
// StepInfo::diverged, the state from before the step (finite), and nothing of it leaks
// into the next episode or the saved state.
TEST(Kitchen, ADivergingStepEndsTheEpisodeWithThePreStepState) {
  KitchenEnv env("kitchen");
  env.reset(5);
  const float still[4] = {0.f, 0.f, 0.f, -1.f};
  for (int t = 0; t < 3; ++t) env.step(still, 4);
  const auto objects_before = env.objects();
  const auto eef_before = env.eef();
  // Force the divergence: a kettle spin beyond MuJoCo's velocity limit (mjMAXVAL = 1e10).
  const mjModel* m = env.model();
  const int kettle_dof = m->jnt_dofadr[mj_name2id(m, mjOBJ_JOINT, "kettle")];
  const_cast<mjData*>(env.data())->qvel[kettle_dof + 3] = 1e11;
  const StepResult r = env.step(still, 4);
  EXPECT_TRUE(r.info.diverged);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.reward, 0.0);
  EXPECT_FALSE(r.info.success);
  EXPECT_EQ(r.info.elapsed_steps, 4);
  EXPECT_TRUE(env.done());
  EXPECT_EQ(env.objects(), objects_before);  // the pre-step state, not MuJoCo's reset one
  EXPECT_EQ(env.eef(), eef_before);
  for (float x : r.obs) EXPECT_TRUE(std::isfinite(x));
  EXPECT_EQ(env.observation(), r.obs);
  for (const auto& w : env.data()->warning) EXPECT_EQ(w.number, 0);
  EXPECT_THROW(env.step(still, 4), std::logic_error);
  // The saved state of the ended episode round-trips, and the next episode is a fresh one.
  KitchenEnv copy("kitchen");
  copy.restore_state(env.save_state());
  EXPECT_TRUE(copy.done());
  EXPECT_EQ(copy.observation(), r.obs);
  KitchenEnv fresh("kitchen");
  EXPECT_EQ(env.reset(9), fresh.reset(9));
  for (int t = 0; t < 5; ++t) {
    const StepResult a = env.step(still, 4), b = fresh.step(still, 4);
    EXPECT_EQ(a.obs, b.obs);
    EXPECT_FALSE(a.info.diverged);
  }
}
