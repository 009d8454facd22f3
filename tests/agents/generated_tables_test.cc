// The learners on tables no constant was tuned on: scenarios generated from a seed (colours,
// debris sizes and counts, clusters, how much a clean leaves, observation noise), on GridEnv.

#include <gtest/gtest.h>

#include <cstdio>
#include <utility>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/lookahead_planner.h"
#include "agents/transition_learner.h"
#include "env/core/rng.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena::agents {
namespace {

// A table generated from `seed`: paper-env-1's geometry, everything else drawn.
core::Scenario GenerateTable(uint64_t seed) {
  core::Rng rng(seed);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * rng.Uniform01(); };
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.set_name("generated-" + std::to_string(seed));
  for (auto& c : *s.mutable_classes()) {
    c.mutable_color()->set_r(uniform(0, 1));
    c.mutable_color()->set_g(uniform(0, 1));
    c.mutable_color()->set_b(uniform(0, 1));
  }
  // debris from a fifth to one and a half coffee beans, in two to four clusters
  auto* kind = s.mutable_debris_kinds(0);
  const double scale = uniform(0.45, 1.5);
  kind->set_size_x_m(kind->size_x_m() * scale);
  kind->set_size_y_m(kind->size_y_m() * scale);
  s.clear_debris();
  const int clusters = 2 + static_cast<int>(rng.UniformInt(3));
  for (int i = 0; i < clusters; ++i) {
    auto* d = s.add_debris();
    d->set_kind(kind->name());
    d->set_count(static_cast<int>(uniform(6, 26) / scale));
    d->set_center_x_m(uniform(-0.12, 0.12));
    d->set_center_y_m(uniform(-0.2, 0.2));
    d->set_spread_m(uniform(0.006, 0.015));
  }
  // a clean leaves 5-25 % of the dirt, reveals 0-10 % as the patch class; noise 0-3 %
  auto* fidelity = s.mutable_grid_fidelity();
  const double stay = uniform(0.05, 0.25), reveal = uniform(0.0, 0.1);
  auto* row = fidelity->mutable_true_transition(2);
  row->clear_p();
  row->add_p(1.0 - stay - reveal);
  row->add_p(reveal);
  row->add_p(stay);
  fidelity->set_observation_noise(uniform(0.0, 0.03));
  return s;
}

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
