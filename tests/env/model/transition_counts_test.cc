#include "env/model/transition_counts.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace cleanarena::model {
namespace {

TEST(TransitionCountsTest, PriorMakesEveryTransitionEquallyLikely) {
  const TransitionCounts t(3, 0.5);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(t.Probability(i, j), 1.0 / 3.0);
  }
  EXPECT_EQ(t.observed_pixels(), 0.0);
}

TEST(TransitionCountsTest, Eq10NormalisesCountsWithThePrior) {
  TransitionCounts t(3, 1.0);
  t.Add(0, 0, 7);  // eq. 9, seven pixels stayed class 0
  t.Add(0, 1);     // one went to class 1
  // row 0: t = [1 + 7, 1 + 1, 1] = [8, 2, 1], sum 11
  EXPECT_DOUBLE_EQ(t.Count(0, 0), 8.0);
  EXPECT_DOUBLE_EQ(t.Probability(0, 0), 8.0 / 11.0);
  EXPECT_DOUBLE_EQ(t.Probability(0, 1), 2.0 / 11.0);
  EXPECT_DOUBLE_EQ(t.Probability(0, 2), 1.0 / 11.0);
  EXPECT_DOUBLE_EQ(t.ChangeProbability(0), 3.0 / 11.0);
  // other rows untouched
  EXPECT_DOUBLE_EQ(t.Probability(1, 1), 1.0 / 3.0);
  const std::vector<double> p = t.Probabilities();
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(p[i * 3] + p[i * 3 + 1] + p[i * 3 + 2], 1.0);
  EXPECT_DOUBLE_EQ(t.observed_pixels(), 8.0);
}

TEST(TransitionCountsTest, AddCountsTakesACellsTransitionMatrix) {
  TransitionCounts a(2, 1.0), b(2, 1.0);
  a.AddCounts(std::vector<int32_t>{90, 2, 30, 8});
  b.Add(0, 0, 90);
  b.Add(0, 1, 2);
  b.Add(1, 0, 30);
  b.Add(1, 1, 8);
  EXPECT_EQ(a.Probabilities(), b.Probabilities());
  EXPECT_DOUBLE_EQ(a.Probability(1, 0), 31.0 / 40.0);
}

// Counts shaped like the paper's Fig. 6a (environment 1): green (class 1 in the paper) and
// white stay with 0.89 and 0.77; brown becomes white with 0.71.
TEST(TransitionCountsTest, ReproducesTheShapeOfFig6a) {
  enum { kGreen = 0, kBrown = 1, kWhite = 2 };
  TransitionCounts t(3, 1.0);
  t.AddCounts(std::vector<int32_t>{
      88, 5, 4,    // green  -> [89, 6, 5] / 100
      8, 19, 70,   // brown  -> [9, 20, 71] / 100
      12, 9, 76,   // white  -> [13, 10, 77] / 100
  });
  EXPECT_NEAR(t.Probability(kGreen, kGreen), 0.89, 1e-12);
  EXPECT_NEAR(t.Probability(kWhite, kWhite), 0.77, 1e-12);
  EXPECT_NEAR(t.Probability(kBrown, kWhite), 0.71, 1e-12);
  // the learner's view: brown is the class cleaning changes
  EXPECT_GT(t.ChangeProbability(kBrown), 3 * t.ChangeProbability(kGreen));
  EXPECT_GT(t.ChangeProbability(kBrown), 3 * t.ChangeProbability(kWhite));
}

TEST(TransitionCountsTest, RejectsBadInput) {
  EXPECT_THROW(TransitionCounts(0, 1.0), std::invalid_argument);
  EXPECT_THROW(TransitionCounts(3, 0.0), std::invalid_argument);
  EXPECT_THROW(TransitionCounts(3, -1.0), std::invalid_argument);
  TransitionCounts t(2, 1.0);
  EXPECT_THROW(t.AddCounts(std::vector<int32_t>{1, 2, 3}), std::invalid_argument);
  try {
    t.AddCounts(std::vector<int32_t>{1, -2, 3, 4});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "counts[0][1] = -2: must be >= 0");
  }
}

}  // namespace
}  // namespace cleanarena::model
