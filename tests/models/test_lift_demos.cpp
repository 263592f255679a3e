// The Lift demonstrators: >= 90% succeed, lengths spread across the six profiles, and the
// recorded actions replay to the recorded observations.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "models/env.h"
#include "models/lift/lift_demos.h"
#include "models/lift/lift_env.h"

using namespace dia::models;

TEST(LiftDemos, SucceedAndSpreadAcrossProfiles) {
  // 120 episodes (20 per profile) keep the suite short; `dia demos --task lift` makes 300.
  const auto demos = lift::make_demos(120, 3);
  ASSERT_EQ(demos.size(), 120u);
  int ok = 0, retries = 0;
  std::map<int, std::vector<int>> lengths;
  for (const Demo& d : demos) {
    ok += d.success;
    retries += d.attempts > 1;
    lengths[d.profile].push_back(d.num_steps);
    ASSERT_EQ(d.obs.size(), static_cast<std::size_t>(d.num_steps) * 19);
    ASSERT_EQ(d.actions.size(), static_cast<std::size_t>(d.num_steps) * 7);
    for (float a : d.actions) ASSERT_LE(std::fabs(a), 1.0f);
    // Demonstrations end some steps after success: the last reward is the success reward.
    if (d.success) {
      EXPECT_EQ(d.rewards.back(), 1.0f);
    }
  }
  EXPECT_GE(ok, 108) << "at least 90% of the demonstrations succeed";
  EXPECT_GT(retries, 5) << "some demonstrations contain a failed grasp and a retry";
  ASSERT_EQ(lengths.size(), 6u);
  std::vector<int> medians;
  for (auto& [p, l] : lengths) {
    EXPECT_EQ(l.size(), 20u);
    std::sort(l.begin(), l.end());
    medians.push_back(l[l.size() / 2]);
  }
  // The worst profile's median is well over twice the best one's.
  EXPECT_GT(*std::max_element(medians.begin(), medians.end()),
            2 * *std::min_element(medians.begin(), medians.end()));
}

TEST(LiftDemos, ReplayReproducesTheRecordedEpisode) {
  const Demo d = lift::make_demo(5, 77);  // the novice: pauses, noise, retries
  EnvOptions opt;
  opt.max_episode_steps = 600;
  LiftEnv env(opt);
  std::vector<float> obs = env.reset(d.seed);
  for (int t = 0; t < d.num_steps; ++t) {
    ASSERT_TRUE(std::equal(obs.begin(), obs.end(), d.obs.begin() + t * 19)) << "step " << t;
    const StepResult r = env.step(d.actions.data() + t * 7, 7);
    ASSERT_EQ(static_cast<float>(r.reward), d.rewards[t]);
    obs = r.obs;
  }
  EXPECT_EQ(d.success, env.success_now());
  EXPECT_THROW(lift::make_demo(6, 0), std::invalid_argument);
}
