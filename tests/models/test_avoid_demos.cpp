// The Avoid demonstrator: every demonstration moves like D3IL's humans (speed cap, y never
// decreasing, 60-106 steps), reaches y > 0.4 without collision through its intended modes,
// the recorded actions replay to the same outcome, and each variant's set holds both of
// its routes in equal share.
#include <gtest/gtest.h>

#include <cmath>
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
  long total_steps = 0, total_at_cap = 0;
  for (const Demo& d : demos) {
    ASSERT_EQ(d.obs_dim, 4);
    ASSERT_EQ(d.action_dim, 2);
    ASSERT_EQ(d.obs.size(), static_cast<std::size_t>(d.num_steps) * 4);
    ASSERT_EQ(d.actions.size(), static_cast<std::size_t>(d.num_steps) * 2);
    // Like D3IL's humans: 60..106 steps, at most 0.0125 per axis per step, never
    // backwards in y, at rest at the end.
    EXPECT_GE(d.num_steps, avoid::kDemoMinLength);
    EXPECT_LE(d.num_steps, avoid::kDemoMaxLength);
    int y_at_cap = 0;
    for (int t = 0; t < d.num_steps; ++t) {
      ASSERT_LE(std::fabs(d.actions[2 * t]), 0.0125f) << name << " t " << t;
      ASSERT_LE(d.actions[2 * t + 1], 0.0125f) << name << " t " << t;
      ASSERT_GE(d.actions[2 * t + 1], 0.0f) << name << " t " << t;
      y_at_cap += d.actions[2 * t + 1] >= 0.0125f * 0.999f;
    }
    EXPECT_EQ(d.actions[2 * (d.num_steps - 1)], 0.0f);
    EXPECT_EQ(d.actions[2 * (d.num_steps - 1) + 1], 0.0f);
    total_steps += d.num_steps;
    total_at_cap += y_at_cap;
    EXPECT_EQ(d.modes[0], 1);
    EXPECT_EQ(d.modes[1], 2);
    EXPECT_TRUE(d.modes[2] == v.final_modes[0] || d.modes[2] == v.final_modes[1]);
    final_count[d.modes[2]]++;
    min_len = std::min(min_len, d.num_steps);
    max_len = std::max(max_len, d.num_steps);
    // Replay the recorded actions in a fresh env (defaults: tracking plant, D3IL timing):
    // step t returns the state action t was chosen from, which is what obs[t] records.
    EnvOptions opt;
    opt.max_episode_steps = avoid::kDemoMaxSteps;
    AvoidEnv env(opt);
    const std::vector<float> first = env.reset(0);
    for (int k = 0; k < 4; ++k) ASSERT_EQ(first[k], d.obs[k]);
    StepResult r;
    bool collided = false;
    double best = -1;
    for (int t = 0; t < d.num_steps; ++t) {
      r = env.step(d.actions.data() + t * 2, 2);
      for (int k = 0; k < 4; ++k) ASSERT_EQ(r.obs[k], d.obs[t * 4 + k]) << name << " t " << t;
      ASSERT_EQ(static_cast<float>(r.reward), d.rewards[t]);
      collided = collided || r.info.collision;
      best = std::max(best, r.reward);
    }
    EXPECT_FALSE(collided);
    EXPECT_GT(env.actual_y(), avoid::kGoalY);
    EXPECT_EQ(r.info.modes, d.modes);
    // Mode-5 routes earn the success reward; the other route earns the goal only.
    EXPECT_DOUBLE_EQ(best, d.modes[2] == 5 ? 2.0 : 1.0);
  }
  EXPECT_EQ(final_count[v.final_modes[0]], (n + 1) / 2);
  EXPECT_EQ(final_count[v.final_modes[1]], n / 2);
  EXPECT_GT(max_len - min_len, 10) << "episode lengths should vary";
  // The humans' y runs at the cap on about half the steps.
  EXPECT_GT(total_at_cap, total_steps / 4);
  EXPECT_LT(total_at_cap, 3 * total_steps / 4);
}

}  // namespace

TEST(AvoidDemos, DefaultSetsAreDppoSized) {
  // DPPO's M1: 8 demonstrations, 4 through mode 5 and 4 through mode 6 (M2, M3 alike).
  EXPECT_EQ(avoid::kDefaultEpisodes, 8);
  check_variant("m1", avoid::kDefaultEpisodes);
}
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
