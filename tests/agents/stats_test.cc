#include "agents/stats.h"

#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

namespace cleanarena::agents {
namespace {

TEST(StatsTest, MeanAndInterquartileMeanAreExact) {
  const Estimate e = Summarize({1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0});
  EXPECT_DOUBLE_EQ(e.mean, 128.0 / 8.0);
  EXPECT_DOUBLE_EQ(e.iqm, (3.0 + 4.0 + 5.0 + 6.0) / 4.0);  // the middle half of 8
  EXPECT_LE(e.ci95_lo, e.mean);
  EXPECT_GE(e.ci95_hi, e.mean);
  EXPECT_LT(e.ci95_lo, e.ci95_hi);
}

// A tournament's episodes arrive in the order its threads finish them: the same episodes in
// another order are the same sample, and its report must not move.
TEST(StatsTest, TheSameValuesInAnyOrderGiveTheSameEstimate) {
  std::vector<double> v;
  for (int i = 0; i < 200; ++i) v.push_back(1.0 + 0.37 * ((i * 7919) % 101) / 101.0 + (i % 17 == 0 ? 20.0 : 0.0));
  const Estimate a = Summarize(v, 12);
  std::reverse(v.begin(), v.end());
  const Estimate b = Summarize(v, 12);
  std::rotate(v.begin(), v.begin() + 61, v.end());
  const Estimate c = Summarize(v, 12);
  for (const Estimate& x : {b, c}) {
    EXPECT_EQ(x.mean, a.mean);
    EXPECT_EQ(x.iqm, a.iqm);
    EXPECT_EQ(x.ci95_lo, a.ci95_lo);
    EXPECT_EQ(x.ci95_hi, a.ci95_hi);
  }
  EXPECT_NE(Summarize(v, 13).ci95_lo, a.ci95_lo) << "the seed still picks the resamples";
}

TEST(StatsTest, AnEmptySampleIsAllZero) {
  const Estimate e = Summarize({});
  EXPECT_EQ(e.mean, 0.0);
  EXPECT_EQ(e.ci95_hi, 0.0);
}

}  // namespace
}  // namespace cleanarena::agents
