// The Avoid demonstrator: every demonstration reaches y > 0.4 without collision through
// its intended modes, the recorded actions replay to the same outcome, and each variant's
// set holds both of its routes in equal share.
#include <gtest/gtest.h>

#include <map>

#include "models/avoid/avoid_demos.h"
#include "models/avoid/avoid_env.h"

using namespace dia::models;

namespace {

void check_variant(const std::string& name, int n) {
  const auto v = avoid::variant_by_name(name);
  const auto demos = avoid::make_demos(name, n, 42);
  ASSERT_EQ(static_cast<int>(demos.size()), n);
  std::map<int, int> final_count;
  int min_len = 1 << 30, max_len = 0;
  for (const Demo& d : demos) {
    ASSERT_EQ(d.obs_dim, 4);
    ASSERT_EQ(d.action_dim, 2);
    ASSERT_EQ(d.obs.size(), static_cast<std::size_t>(d.num_steps) * 4);
    ASSERT_EQ(d.actions.size(), static_cast<std::size_t>(d.num_steps) * 2);
    ASSERT_LE(d.num_steps, avoid::kDemoMaxSteps);
    EXPECT_EQ(d.modes[0], 1);
    EXPECT_EQ(d.modes[1], 2);
    EXPECT_TRUE(d.modes[2] == v.final_modes[0] || d.modes[2] == v.final_modes[1]);
    final_count[d.modes[2]]++;
    min_len = std::min(min_len, d.num_steps);
    max_len = std::max(max_len, d.num_steps);
    // Replay the recorded actions in a fresh env: the obs match and the outcome holds.
    EnvOptions opt;
    opt.max_episode_steps = avoid::kDemoMaxSteps;
    AvoidEnv env(opt);
    std::vector<float> obs = env.reset(0);
    StepResult r;
    bool collided = false;
    double best = -1;
    for (int t = 0; t < d.num_steps; ++t) {
      for (int k = 0; k < 4; ++k) ASSERT_EQ(obs[k], d.obs[t * 4 + k]) << name << " t " << t;
      r = env.step(d.actions.data() + t * 2, 2);
      ASSERT_EQ(static_cast<float>(r.reward), d.rewards[t]);
      collided = collided || r.info.collision;
      best = std::max(best, r.reward);
      obs = r.obs;
    }
    EXPECT_FALSE(collided);
    EXPECT_GT(env.actual_y(), avoid::kGoalY);
    EXPECT_EQ(r.info.modes, d.modes);
    // Mode-5 routes earn the success reward; the other route earns the goal only.
    EXPECT_DOUBLE_EQ(best, d.modes[2] == 5 ? 2.0 : 1.0);
  }
  EXPECT_EQ(final_count[v.final_modes[0]], (n + 1) / 2);
  EXPECT_EQ(final_count[v.final_modes[1]], n / 2);
  EXPECT_GT(max_len - min_len, 20) << "episode lengths should vary";
}

}  // namespace

TEST(AvoidDemos, M1) { check_variant("m1", 40); }
TEST(AvoidDemos, M2) { check_variant("m2", 40); }
TEST(AvoidDemos, M3) { check_variant("m3", 40); }

TEST(AvoidDemos, DeterministicPerSeed) {
  const auto a = avoid::make_demos("m2", 4, 9);
  const auto b = avoid::make_demos("m2", 4, 9);
  const auto c = avoid::make_demos("m2", 4, 10);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(a[i].actions, b[i].actions);
    EXPECT_NE(a[i].actions, c[i].actions);
  }
  EXPECT_THROW(avoid::make_demos("m4", 4, 0), std::invalid_argument);
}
