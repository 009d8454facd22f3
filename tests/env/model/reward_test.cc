#include "env/model/reward.h"

#include <gtest/gtest.h>

namespace cleanarena::model {
namespace {

TEST(RewardTest, Eq5WeighsCleaningAgainstTravelInMetres) {
  EXPECT_DOUBLE_EQ(Reward(1.0, 0.0, 0.5), 0.5);
  EXPECT_DOUBLE_EQ(Reward(0.5, 0.03, 0.5), 0.25 - 0.015);
  EXPECT_DOUBLE_EQ(Reward(0.0, 0.06, 0.8), -0.2 * 0.06);
  EXPECT_DOUBLE_EQ(Reward(0.3, 0.1, 1.0), 0.3);
  // docs/mdp.md: with d in metres a one-cell move (0.03 m) never outweighs a full clean
  EXPECT_GT(Reward(1.0, 0.03, 0.5), 0.0);
}

// A 2-class model: P(0|0) = 0.9, P(1|1) = 0.3 (prior 1).
TransitionCounts TwoClassModel() {
  TransitionCounts t(2, 1.0);
  t.Add(0, 0, 8);  // row 0: [9, 1]
  t.Add(1, 0, 6);  // row 1: [7, 3]
  t.Add(1, 1, 2);
  return t;
}

TEST(RewardTest, Eq6OnATwoClassExample) {
  const TransitionCounts t = TwoClassModel();
  ASSERT_DOUBLE_EQ(t.Probability(0, 0), 0.9);
  ASSERT_DOUBLE_EQ(t.Probability(1, 1), 0.3);
  const std::vector<float> cell = {0.25f, 0.75f};
  // sum_j P(s' != j | j) P(j) = 0.1 * 0.25 + 0.7 * 0.75 = 0.55
  EXPECT_NEAR(ExpectedChange(t, cell), 0.55, 1e-7);
  EXPECT_NEAR(ExpectedReward(t, cell, 0.06, 0.5), 0.5 * 0.55 - 0.5 * 0.06, 1e-7);
  EXPECT_NEAR(ExpectedReward(t, cell, 0.0, 1.0), 0.55, 1e-7);
}

TEST(RewardTest, Eq11WeightedAndPrinted) {
  const TransitionCounts t = TwoClassModel();
  const std::vector<float> table = {0.25f, 0.75f,  // cell 0
                                    1.0f, 0.0f};   // cell 1
  // weighted: 0.55 + 0.1
  EXPECT_NEAR(StopLambda(t, table, LambdaForm::kWeighted), 0.65, 1e-7);
  // printed: n * sum_j (1 - P(j|j)) = 2 * (0.1 + 0.7), whatever the table shows
  EXPECT_NEAR(StopLambda(t, table, LambdaForm::kPrinted), 1.6, 1e-12);
  const std::vector<float> clean = {1.0f, 0.0f, 1.0f, 0.0f};
  EXPECT_NEAR(StopLambda(t, clean, LambdaForm::kWeighted), 0.2, 1e-7);
  EXPECT_NEAR(StopLambda(t, clean, LambdaForm::kPrinted), 1.6, 1e-12);
}

}  // namespace
}  // namespace cleanarena::model
