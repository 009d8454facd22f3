#include "agents/random_agent.h"

#include <gtest/gtest.h>

#include <set>
#include <stdexcept>

#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena::agents {
namespace {

TEST(RandomAgentTest, UniformOverAllowedCellsAndNeverStops) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  RandomAgent agent;
  core::StepResult latest = env.Reset(0);
  latest.info.action_mask.assign(latest.info.action_mask.size(), 0);
  for (int a : {3, 17, 99}) latest.info.action_mask[a] = 1;
  latest.info.action_mask.back() = 1;  // STOP
  agent.Reset(env.spec(), latest, 1);
  std::set<int> seen;
  for (int i = 0; i < 300; ++i) seen.insert(agent.Act(latest).index);
  EXPECT_EQ(seen, (std::set<int>{3, 17, 99}));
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
