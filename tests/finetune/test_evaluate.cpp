// Evaluation (trainer/finetune/evaluate.h): the loop tests' small BC policy on Avoid, and
// the success rule it shares with the rollout (episode_success.h).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "ft_test_util.h"
#include "models/env.h"
#include "runtime/checkpoint/random_model.h"
#include "trainer/finetune/episode_success.h"
#include "trainer/finetune/evaluate.h"

using namespace dia;
using namespace dia::finetune;

// dia eval's mode counts (the paper's appendix counts which side of obstacle 1 the episodes
// pass): every row only latches its own modes, each episode is counted once per row it
// reached, and every successful episode (reward 2 per step needs mode 5) latched mode 5.
TEST(Evaluate, AvoidModeCountsAreConsistent) {
  EvalOptions o;
  o.task = "avoid";
  o.episodes = 20;
  o.n_envs = 10;
  o.deterministic = false;
  const auto r = evaluate_policy(fttest::small_avoid_bc(), o);
  ASSERT_EQ(r.modes.size(), 20u);
  const auto c = mode_counts(r);
  const int lo[3] = {0, 2, 5}, hi[3] = {1, 4, 8};
  for (int row = 0; row < 3; ++row) {
    int in_row = 0, reached = 0;
    for (int k = 0; k < 9; ++k) {
      if (k < lo[row] || k > hi[row]) {
        EXPECT_EQ(c[row][k], 0) << "row " << row << " mode " << k;
      }
      in_row += c[row][k];
    }
    for (const auto& m : r.modes) reached += m[row] >= 0;
    EXPECT_EQ(in_row, reached);
  }
  EXPECT_GT(c[0][0] + c[0][1], 0) << "no episode reached obstacle 1";
  for (size_t e = 0; e < r.modes.size(); ++e)
    if (r.success[e]) {
      EXPECT_EQ(r.modes[e][2], 5) << e;
    }
}

// One success rule for dia eval and the rollout's train_success (episode_success.h): an
// explicit threshold is DPPO's chunk criterion; otherwise the task's own.
TEST(EpisodeSuccess, ExplicitThresholdIsDpposChunkCriterionElseTheTasks) {
  // Kitchen: a chunk that completed one subtask (reward 1 over 4 steps, 0.25 per step) is no
  // success by default; only a step with StepInfo::success (all four targets) is.
  const SuccessRule kitchen = SuccessRule::make(std::nullopt, true, 0.25);
  EXPECT_TRUE(kitchen.defined());
  EXPECT_FALSE(kitchen(0.25, -1));
  EXPECT_FALSE(kitchen(1.0, -1));
  EXPECT_TRUE(kitchen(0.0, 212));
  EXPECT_TRUE(kitchen(0.0, 0));
  // The same task with a config threshold: DPPO's criterion, whatever the steps said.
  const SuccessRule chunk = SuccessRule::make(0.25, true, 0.25);
  EXPECT_TRUE(chunk(0.25, -1));
  EXPECT_FALSE(chunk(0.2, 212));
  // Avoid and Lift: DPPO's criterion with the task's threshold.
  const SuccessRule avoid = SuccessRule::make(std::nullopt, false, 2.0);
  EXPECT_TRUE(avoid(2.0, -1));
  EXPECT_FALSE(avoid(1.99, 40));
  // An external env with no threshold: no success rate at all.
  EXPECT_FALSE(SuccessRule::make(std::nullopt, false, std::numeric_limits<double>::quiet_NaN()).defined());
}

TEST(EpisodeSuccess, KitchenCountsFullTaskSuccessAvoidAndLiftDppos) {
  using C = models::Env::SuccessCriterion;
  EXPECT_EQ(models::make_env("kitchen")->success_criterion(), C::kStepSuccess);
  EXPECT_EQ(models::make_env("kitchen_mixed")->success_criterion(), C::kStepSuccess);
  EXPECT_EQ(models::make_env("avoid")->success_criterion(), C::kBestChunkReward);
  EXPECT_EQ(models::make_env("lift")->success_criterion(), C::kBestChunkReward);
}

// dia eval on Kitchen goes through the task's rule: a random policy never completes the
// four targets (success 0 and no time to success), while an explicit threshold of 0 (every
// chunk reward is >= 0) makes every episode a success by DPPO's criterion.
TEST(EpisodeSuccess, KitchenEvaluationUsesFullTaskSuccess) {
  checkpoint::RandomModelSpec spec;
  spec.obs_dim = 29;
  spec.action_dim = 4;
  spec.mlp_dims = {32, 32, 32};
  spec.task_name = "kitchen";
  const PolicyModel model = checkpoint::make_random_model(spec, 7);
  EvalOptions o;
  o.task = "kitchen";
  o.robot = "gripper";  // the 29/4 floating-gripper Kitchen
  o.episodes = 2;
  o.n_envs = 2;
  o.max_episode_steps = 40;
  const EvalResult full = evaluate_policy(model, o);
  EXPECT_EQ(full.success_rate, 0.0);
  EXPECT_TRUE(std::isnan(full.mean_time_to_first_success));
  o.success_threshold = 0.0;
  const EvalResult chunk = evaluate_policy(model, o);
  EXPECT_EQ(chunk.success_rate, 1.0);
  EXPECT_EQ(chunk.returns, full.returns);  // same rollouts, only the rule differs
}
