// The Kitchen demonstrators (models/kitchen/kitchen_demos.h): each subtask's controller
// succeeds over seeds and styles, the Complete / Partial / Mixed plans have D4RL's
// statistics, the demonstrations solve exactly their plans, and a replay of a
// demonstration's actions reproduces its observations and rewards.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "models/kitchen/kitchen_demos.h"
#include "models/kitchen/kitchen_env.h"

using namespace dia::models;
using namespace dia::models::kitchen;

TEST(KitchenDemos, EachSubtaskControllerSucceeds) {
  // 4 seeds x 2 styles (fast and clean; slow, wobbly and hesitant) per subtask.
  const Style styles[2] = {{1.0, 1.0, 0.02, 0.0}, {0.75, 0.7, 0.08, 0.03}};
  for (int e = 0; e < kNumElements; ++e) {
    int ok = 0, n = 0;
    for (uint64_t seed = 0; seed < 4; ++seed)
      for (const Style& s : styles) {
        const Demo d = make_demo("kitchen", {e}, s, 100 + seed);
        ok += d.subtasks == std::vector<int>{e} ? 1 : 0;
        ++n;
        EXPECT_LT(d.num_steps, 150) << element_names()[e];
      }
    EXPECT_GE(ok, n - 1) << element_names()[e] << ": " << ok << " / " << n;
  }
}

TEST(KitchenDemos, PlansHaveD4rlStatistics) {
  // The paper's appendix: Partial 17 / 215 / 237 (and 82) of 551 solve 4 / 3 / 2 (/ 1)
  // targets; Mixed none solves 4, 233 solve 3.
  for (const char* v : {"partial", "mixed"}) {
    const auto& var = variant_by_name(v);
    const auto targets = targets_of(var.task);
    const auto plans = make_plans(v, 551, 0);
    ASSERT_EQ(plans.size(), 551u);
    std::map<int, int> by_targets;
    std::map<std::string, int> orders;
    for (const auto& p : plans) {
      int t = 0;
      for (int e : p) t += std::count(targets.begin(), targets.end(), e) > 0;
      ++by_targets[t];
      EXPECT_GE(t, 1);
      EXPECT_LE(p.size(), 4u);
      std::vector<int> sorted = p;
      std::sort(sorted.begin(), sorted.end());
      EXPECT_TRUE(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end());  // no repeats
      std::string key;
      for (int e : p) key += std::to_string(e);
      ++orders[key];
    }
    if (std::string(v) == "partial") {
      EXPECT_EQ(by_targets[4], 17);
      EXPECT_EQ(by_targets[3], 215);
      EXPECT_EQ(by_targets[2], 237);
      EXPECT_EQ(by_targets[1], 82);
    } else {
      EXPECT_EQ(by_targets[4], 0);
      EXPECT_EQ(by_targets[3], 233);
      EXPECT_EQ(by_targets[2], 237);
      EXPECT_EQ(by_targets[1], 81);
    }
    EXPECT_GT(orders.size(), 100u) << v << ": play data has many orders";
  }
  // Small sets keep the proportions (largest remainder), and the plans are seeded.
  const auto p40 = make_plans("mixed", 40, 3);
  EXPECT_EQ(p40.size(), 40u);
  EXPECT_EQ(make_plans("mixed", 40, 3), p40);
  EXPECT_NE(make_plans("mixed", 40, 4), p40);
  for (const auto& p : make_plans("complete", 5, 0))
    EXPECT_EQ(p, (std::vector<int>{kMicrowave, kKettle, kLightSwitch, kSlideCabinet}));
  EXPECT_THROW(make_plans("full", 5, 0), std::invalid_argument);
  EXPECT_THROW(make_plans("partial", 0, 0), std::invalid_argument);
}

TEST(KitchenDemos, CompleteSolvesTheFourTargetsInOrder) {
  const auto demos = make_demos("complete", 4, 0);
  ASSERT_EQ(demos.size(), 4u);
  int first_try = 0;
  for (const auto& d : demos) {
    EXPECT_TRUE(d.success);
    EXPECT_EQ(d.label, "microwave-kettle-light-slide");
    EXPECT_EQ(d.targets_completed, 4);
    EXPECT_LE(d.num_steps, kMaxEpisodeSteps);
    EXPECT_GT(d.num_steps, 120);
    float ret = 0;
    for (float r : d.rewards) ret += r;
    EXPECT_EQ(ret, 4.f);
    EXPECT_EQ(d.rewards.back(), 1.f);  // the episode ends on the fourth subtask
    first_try += d.attempts == 1;
  }
  EXPECT_GE(first_try, 3);  // the demonstrator rarely needs a second attempt
}

TEST(KitchenDemos, PartialAndMixedSolveTheirPlans) {
  for (const char* v : {"partial", "mixed"}) {
    const auto plans = make_plans(v, 6, 1);
    const auto demos = make_demos(v, 6, 1);
    ASSERT_EQ(demos.size(), 6u);
    for (std::size_t i = 0; i < demos.size(); ++i) {
      EXPECT_EQ(demos[i].subtasks, plans[i]) << v << " " << i;
      float ret = 0;
      for (float r : demos[i].rewards) ret += r;
      EXPECT_EQ(ret, static_cast<float>(demos[i].targets_completed));
      if (std::string(v) == "mixed") {
        EXPECT_FALSE(demos[i].success);
      }
      EXPECT_EQ(demos[i].obs_dim, kObsDim);
      EXPECT_EQ(demos[i].obs.size(), static_cast<std::size_t>(demos[i].num_steps) * kObsDim);
    }
  }
}

TEST(KitchenDemos, ReplayReproducesTheDemonstration) {
  const auto demos = make_demos("mixed", 2, 7);
  for (const auto& d : demos) {
    KitchenEnv env(variant_by_name("mixed").task, EnvOptions{280});
    std::vector<float> obs = env.reset(d.seed);
    for (int t = 0; t < d.num_steps; ++t) {
      ASSERT_TRUE(std::equal(obs.begin(), obs.end(),
                             d.obs.begin() + static_cast<std::ptrdiff_t>(t) * kObsDim))
          << "step " << t;
      const auto r =
          env.step(d.actions.data() + static_cast<std::size_t>(t) * kActionDim, kActionDim);
      ASSERT_EQ(static_cast<float>(r.reward), d.rewards[static_cast<std::size_t>(t)]);
      obs = r.obs;
    }
    EXPECT_EQ(env.completion_order(), d.subtasks);
  }
}
