#include "agents/episode.h"

#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "agents/random_agent.h"
#include "agents/tournament.h"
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

// A GridEnv that counts the envs alive (the base truncates: the inner one never does).
core::Scenario Untruncated(core::Scenario s) {
  s.mutable_mdp()->set_max_actions(1000);
  return s;
}
class CountedEnv final : public core::Env {
 public:
  CountedEnv(const core::Scenario& s, std::atomic<int>& alive, std::atomic<int>& most)
      : core::Env(env::GridEnv(s).spec()), inner_(Untruncated(s)), alive_(alive) {
    const int now = ++alive_;
    for (int m = most.load(); now > m && !most.compare_exchange_weak(m, now);) {
    }
  }
  ~CountedEnv() override { --alive_; }

 private:
  void DoReset(uint64_t seed, core::StepResult& result) override { result = inner_.Reset(seed); }
  void DoStep(int cell, core::StepResult& result) override {
    const auto taken = result.info.actions_taken;  // the base's count
    result = inner_.Step({cell});
    result.info.actions_taken = taken;
  }
  env::GridEnv inner_;
  std::atomic<int>& alive_;
};

// A tournament over many scenarios holds one env per thread, not one per scenario per thread
// (a family of 100 held 100 simulators on each thread, 5 GB): jobs are scenario-major, so a
// thread done with a scenario never meets it again. Its results are those of a fresh env each.
TEST(RunTournamentTest, AThreadHoldsOneEnvAtATime) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(5);
  TournamentPlan plan;
  for (int i = 0; i < 12; ++i) plan.scenarios.push_back("table-" + std::to_string(i));
  plan.agents = {"random", "boustrophedon"};
  plan.seeds = {0, 1};
  plan.threads = 2;
  std::atomic<int> alive{0}, most{0}, built{0};
  std::vector<EpisodeRecord> records;
  RunTournament(
      plan,
      [&](const std::string&) {
        ++built;
        return std::make_unique<CountedEnv>(s, alive, most);
      },
      [](const std::string& name) { return MakeAgent(name); },
      [&](const EpisodeRecord& r, int, int) { records.push_back(r); });
  EXPECT_EQ(records.size(), 12u * 2u * 2u);
  EXPECT_LE(most.load(), 2) << "at most one env per thread at a time";
  EXPECT_EQ(alive.load(), 0);
  EXPECT_LE(built.load(), 12 * 2) << "an env per scenario and thread at most";
  // the same episodes as on an env of their own
  for (const EpisodeRecord& r : records) {
    env::GridEnv fresh(s);
    std::unique_ptr<Agent> agent = MakeAgent(r.agent);
    EXPECT_EQ(RunEpisode(fresh, *agent, r.seed).actions, r.actions) << r.agent << " seed " << r.seed;
  }
}

}  // namespace
}  // namespace cleanarena::agents
