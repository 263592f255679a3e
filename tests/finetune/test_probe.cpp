// The probe's variance decomposition (trainer/finetune/probe.h, within_state_share): the
// share of a quantity's variance that lies between chains at one state.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "trainer/finetune/probe.h"

using dia::finetune::within_state_share;

TEST(ProbeWithinState, SharesOfKnownDecompositions) {
  // Constant within each state: all variance is between states.
  const auto between = within_state_share({1, 1, 1, 5, 5, 5}, 2, 3);
  EXPECT_DOUBLE_EQ(between.share, 0.0);
  EXPECT_DOUBLE_EQ(between.total_sd, 2.0);
  // Same mean at every state: all variance is within.
  const auto within = within_state_share({-1, 1, -1, 1}, 2, 2);
  EXPECT_DOUBLE_EQ(within.share, 1.0);
  EXPECT_DOUBLE_EQ(within.within_sd, 1.0);
  // Mixed: states {0, 2} and {10, 12}: within var 1, total var 26 (mean 6).
  const auto mixed = within_state_share({0, 2, 10, 12}, 2, 2);
  EXPECT_NEAR(mixed.share, 1.0 / 26.0, 1e-15);
  EXPECT_TRUE(std::isnan(within_state_share({3, 3, 3, 3}, 2, 2).share));  // no variance at all
  EXPECT_THROW(within_state_share({1, 2, 3}, 2, 2), std::invalid_argument);
  EXPECT_THROW(within_state_share({1, 2}, 2, 1), std::invalid_argument);
}
