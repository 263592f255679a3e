// The Kitchen-on-arm demonstrators (models/kitchen/kitchen_arm_demos.h): each implemented
// subtask (the two burners' knobs, light switch, slide cabinet, kettle, microwave) completes alone through
// IK-driven joint-velocity actions, the actions are in [-1, 1] and replaying them in a fresh
// env reproduces the demonstration bit for bit; the hinge cabinet (no demonstrator) throws.
#include <gtest/gtest.h>

#include "models/kitchen/kitchen_arm_demos.h"

using namespace dia::models;
using namespace dia::models::kitchen_arm;

TEST(KitchenArmDemos, EachImplementedSubtaskCompletesAlone) {
  for (int e : {kBottomBurner, kTopBurner, kLightSwitch, kSlideCabinet, kKettle, kMicrowave})
    for (uint64_t seed : {0u, 5u}) {
      const Demo d = make_arm_demo("kitchen_mixed", {e}, seed);
      EXPECT_EQ(d.subtasks, std::vector<int>{e}) << element_names()[e] << " seed " << seed;
      EXPECT_LE(d.num_steps, 200) << element_names()[e];
      ASSERT_EQ(d.actions.size(), static_cast<std::size_t>(d.num_steps) * kActionDim);
      for (float a : d.actions) {
        ASSERT_GE(a, -1.f);
        ASSERT_LE(a, 1.f);
      }
    }
}

TEST(KitchenArmDemos, CompleteAndMixedPlansSucceedAndReplay) {
  // D4RL's kitchen-complete order; its demonstrations take 182-207 steps.
  const std::vector<int> complete = {kMicrowave, kKettle, kLightSwitch, kSlideCabinet};
  const Demo d = make_arm_demo("kitchen", complete, 3);
  EXPECT_EQ(d.subtasks, complete);
  EXPECT_TRUE(d.success);
  EXPECT_EQ(d.targets_completed, 4);
  EXPECT_LE(d.num_steps, 250);
  KitchenArmEnv env("kitchen");
  auto obs = env.reset(3);
  float ret = 0;
  bool terminated = false;
  for (int t = 0; t < d.num_steps; ++t) {
    ASSERT_TRUE(std::equal(obs.begin(), obs.end(), d.obs.begin() + static_cast<std::ptrdiff_t>(t) * kObsDim)) << t;
    const auto r = env.step(d.actions.data() + static_cast<std::size_t>(t) * kActionDim, kActionDim);
    ASSERT_EQ(static_cast<float>(r.reward), d.rewards[t]) << t;
    ret += d.rewards[t];
    obs = r.obs;
    terminated = r.terminated;
  }
  EXPECT_EQ(ret, 4);
  EXPECT_TRUE(terminated);  // D4RL: the episode ends on the fourth target
  // The kettle was carried and put down upright on the counter inside the goal's 0.3 ball,
  // not dropped on the way (after the microwave the carry stops short of the goal itself:
  // models/README.md "Demonstrators on the arm").
  const auto o = env.objects();
  EXPECT_LT(distance_to_goal(kKettle, o.data()), kThreshold);
  EXPECT_NEAR(o[16], 1.62, 0.01);
  EXPECT_GT(o[17], 0.99);
  // Mixed's four targets in the paper's order fit an episode too.
  const std::vector<int> mixed = {kMicrowave, kKettle, kBottomBurner, kLightSwitch};
  const Demo m = make_arm_demo("kitchen_mixed", mixed, 4);
  EXPECT_EQ(m.subtasks, mixed);
  EXPECT_TRUE(m.success);
  EXPECT_LE(m.num_steps, 280);
}

TEST(KitchenArmDemos, TheHingeCabinetHasNoDemonstratorYet) {
  for (int e : {kHingeCabinet})
    EXPECT_THROW(make_arm_demo("kitchen", {e}, 0), std::invalid_argument);
}
