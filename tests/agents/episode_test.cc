#include "agents/episode.h"

#include <gtest/gtest.h>

#include "agents/random_agent.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena::agents {
namespace {

TEST(EpisodeTest, RecordsEveryActionUntilTruncation) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(40);
  env::GridEnv env(s);
  RandomAgent agent;
  const EpisodeRecord r = RunEpisode(env, agent, 3);
  EXPECT_EQ(r.agent, "random");
  EXPECT_EQ(r.scenario, "paper-env-1");
  EXPECT_EQ(r.fidelity, "grid");
  EXPECT_EQ(r.actions.size(), 40u);
  EXPECT_EQ(r.dirt_fraction.size(), 41u);
  EXPECT_EQ(r.dirt_fraction.front(), 1.0);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.stopped);
  EXPECT_EQ(r.final_dirt_fraction, r.dirt_fraction.back());
  EXPECT_GT(r.travel_m, 0.0);
  // dirt never comes back
  for (size_t i = 1; i < r.dirt_fraction.size(); ++i) {
    EXPECT_LE(r.dirt_fraction[i], r.dirt_fraction[i - 1]);
  }
}

TEST(EpisodeTest, SameSeedSameEpisode) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  RandomAgent agent;
  const EpisodeRecord a = RunEpisode(env, agent, 11);
  const EpisodeRecord b = RunEpisode(env, agent, 11);
  EXPECT_EQ(a.actions, b.actions);
  EXPECT_EQ(a.dirt_fraction, b.dirt_fraction);
  EXPECT_EQ(a.total_reward, b.total_reward);
  const EpisodeRecord c = RunEpisode(env, agent, 12);
  EXPECT_NE(a.actions, c.actions);
}

TEST(EpisodeTest, StopIsRecorded) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  RandomAgent agent(1.0);
  const EpisodeRecord r = RunEpisode(env, agent, 0);
  EXPECT_TRUE(r.stopped);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.actions, (std::vector<int32_t>{135}));
}

}  // namespace
}  // namespace cleanarena::agents
