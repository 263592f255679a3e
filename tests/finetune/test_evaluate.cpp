// Evaluation (trainer/finetune/evaluate.h) of the loop tests' small BC policy on Avoid.
#include <gtest/gtest.h>

#include "ft_test_util.h"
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
