#include "agents/random_agent.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena::agents {
namespace {

// Pearson's chi-square statistic of `counts` against a uniform distribution over them.
double ChiSquare(const std::map<int, int>& counts, int draws) {
  const double expected = static_cast<double>(draws) / static_cast<double>(counts.size());
  double chi2 = 0.0;
  for (const auto& [cell, c] : counts) chi2 += (c - expected) * (c - expected) / expected;
  return chi2;
}

// The chi-square quantile for `df` degrees of freedom at upper tail 1e-6 (z = 4.753), by
// Wilson and Hilferty's cube-root approximation (within 1 % for df >= 10).
double ChiSquareCritical(int df) {
  const double a = 2.0 / (9.0 * df);
  return df * std::pow(1.0 - a + 4.753 * std::sqrt(a), 3.0);
}

TEST(RandomAgentTest, UniformOverAllowedCellsAndNeverStops) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  core::StepResult latest = env.Reset(0);
  const int n = env.spec().num_cells();
  // every cell allowed, then an irregular subset of 20 (the last cell among them)
  std::vector<std::vector<int>> allowed_sets(2);
  for (int a = 0; a < n; ++a) allowed_sets[0].push_back(a);
  for (int a = 3; a < n; a += 7) allowed_sets[1].push_back(a);
  allowed_sets[1].back() = n - 1;
  for (const auto& allowed : allowed_sets) {
    SCOPED_TRACE(allowed.size());
    latest.info.action_mask.assign(latest.info.action_mask.size(), 0);
    std::map<int, int> counts;
    for (int a : allowed) {
      latest.info.action_mask[static_cast<size_t>(a)] = 1;
      counts[a] = 0;
    }
    latest.info.action_mask.back() = 1;  // STOP is allowed, and never chosen
    RandomAgent agent;
    agent.Reset(env.spec(), latest, 1);
    const int draws = 400 * static_cast<int>(allowed.size());
    for (int i = 0; i < draws; ++i) {
      const int a = agent.Act(latest).index;
      ASSERT_TRUE(counts.count(a)) << "chose " << a << ", which is not allowed (or STOP)";
      ++counts[a];
    }
    const double chi2 = ChiSquare(counts, draws);
    const int df = static_cast<int>(allowed.size()) - 1;
    RecordProperty("chi2_df" + std::to_string(df), std::to_string(chi2));
    EXPECT_LT(chi2, ChiSquareCritical(df)) << "not uniform: chi2 = " << chi2 << " with " << df << " dof";
    for (const auto& [cell, c] : counts) EXPECT_GT(c, 0) << "cell " << cell << " never chosen";
  }
  // the test itself detects a bias: one cell drawn twice as often
  std::map<int, int> skewed;
  for (int a = 0; a < 20; ++a) skewed[a] = a == 7 ? 760 : 380;
  EXPECT_GT(ChiSquare(skewed, 380 * 19 + 760), ChiSquareCritical(19));
}

TEST(RandomAgentTest, SeededAndStoppable) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  const core::StepResult& first = env.Reset(0);
  RandomAgent a, b;
  a.Reset(env.spec(), first, 5);
  b.Reset(env.spec(), first, 5);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(a.Act(first).index, b.Act(first).index);
  RandomAgent stopper(1.0);
  stopper.Reset(env.spec(), first, 5);
  EXPECT_EQ(stopper.Act(first).index, env.spec().stop_action());
  EXPECT_THROW(RandomAgent(-0.1), std::invalid_argument);
  EXPECT_THROW(RandomAgent(1.1), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::agents
