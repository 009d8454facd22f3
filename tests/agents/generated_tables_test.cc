// The learners on tables no constant was tuned on: scenarios generated from a seed (colours,
// debris sizes and counts, clusters, how much a clean leaves, observation noise; see
// core::GenerateTable), on GridEnv.

#include <gtest/gtest.h>

#include <cstdio>
#include <utility>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/lookahead_planner.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/core/scenario_family.h"
#include "env/grid_env.h"

namespace cleanarena::agents {
namespace {

// A table generated from `seed` on paper-env-1's geometry, everything else drawn.
core::Scenario GenerateTable(uint64_t seed) { return core::GenerateTable(core::LoadScenario("paper-env-1"), seed); }

TEST(GeneratedTablesTest, TheLearnersStopCleanOnTablesTheyWereNotTunedOn) {
  struct Tally {
    int episodes = 0, clean_stops = 0, truncated = 0, reached = 0;
    double actions_to_5 = 0.0;  // summed over the episodes that reached it
  };
  Tally learner_tally, lookahead_tally, oracle_tally;
  auto run = [](env::GridEnv& env, Agent& agent, uint64_t seed, Tally& t) {
    const EpisodeRecord r = RunEpisode(env, agent, seed);
    ++t.episodes;
    t.clean_stops += r.stopped && r.final_dirt_fraction <= 0.05;
    t.truncated += r.truncated;
    const int to5 = ActionsToDirtFraction(r, 0.05);
    if (to5 >= 0) ++t.reached, t.actions_to_5 += to5;
  };
  for (uint64_t table = 1; table <= 8; ++table) {
    env::GridEnv env(GenerateTable(table));
    for (uint64_t seed = 0; seed < 3; ++seed) {
      TransitionLearner learner;
      LookaheadPlanner lookahead;
      Oracle oracle;
      run(env, learner, seed, learner_tally);
      run(env, lookahead, seed, lookahead_tally);
      run(env, oracle, seed, oracle_tally);
    }
  }
  for (const auto& [name, t] : {std::pair{"transition-learner", learner_tally}, std::pair{"lookahead", lookahead_tally}}) {
    const double mean = t.actions_to_5 / t.reached, oracle = oracle_tally.actions_to_5 / oracle_tally.reached;
    std::printf("%s: %d of %d stopped with <= 5 %% left; actions to <= 5 %%: %.1f where reached (%d), oracle %.1f\n",
                name, t.clean_stops, t.episodes, mean, t.reached, oracle);
    EXPECT_EQ(t.truncated, 0) << name << ": every episode ends by STOP";
    EXPECT_GE(t.clean_stops, t.episodes * 8 / 10) << name;
    EXPECT_LE(mean, 1.5 * oracle) << name;
  }
}

}  // namespace
}  // namespace cleanarena::agents
