#include "apps/tournament_report.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "env/cleaning_env.h"

namespace cleanarena::apps {
namespace {

namespace fs = std::filesystem;

std::vector<nlohmann::json> Lines(const std::string& path) {
  std::vector<nlohmann::json> out;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) out.push_back(nlohmann::json::parse(line));
  return out;
}

TournamentOptions GridTournament(const std::string& out) {
  TournamentOptions opt;
  opt.scenarios = {"paper-env-1", "paper-env-2"};
  opt.agents = {"transition-learner", "boustrophedon", "random", "lookahead", "oracle"};
  opt.seeds = 3;
  opt.fidelity = "grid";
  opt.max_actions = 60;
  opt.out = out;
  return opt;
}

TEST(TournamentTest, GridSummaryHasEveryField) {
  const std::string out = (fs::temp_directory_path() / "cleanarena_tournament_fields").string();
  fs::remove_all(out);
  testing::internal::CaptureStdout();
  RunTournamentCommand(GridTournament(out));
  testing::internal::GetCapturedStdout();
  EXPECT_EQ(Lines(out + "/episodes.jsonl").size(), 2u * 5u * 3u);
  std::ifstream in(out + "/summary.json");
  const nlohmann::json summary = nlohmann::json::parse(in);
  for (const char* scenario : {"paper-env-1", "paper-env-2"}) {
    for (const char* agent : {"transition-learner", "boustrophedon", "random", "lookahead", "oracle"}) {
      SCOPED_TRACE(std::string(scenario) + " " + agent);
      const auto& s = summary["scenarios"][scenario][agent];
      EXPECT_EQ(s["episodes"], 3);
      for (const char* field : {"actions_to_5pct", "final_dirt_fraction", "travel_cells", "sim_seconds", "stop_dirt_fraction"}) {
        ASSERT_TRUE(s.contains(field)) << field;
        EXPECT_TRUE(s[field].contains("mean") && s[field].contains("iqm") && s[field]["ci95"].size() == 2) << field;
        EXPECT_LE(s[field]["ci95"][0].get<double>(), s[field]["ci95"][1].get<double>());
      }
      EXPECT_TRUE(s.contains("reached_5pct_share"));
      EXPECT_EQ(s["dirt_curve"]["mean"].size(), s["dirt_curve"]["two_sigma"].size());
    }
    EXPECT_EQ(summary["scenarios"][scenario]["transition-learner"]["mean_learned_transition"].size(), 9u);
    EXPECT_TRUE(summary["scenarios"][scenario]["oracle"]["privileged"].get<bool>());
  }
  fs::remove_all(out);
}

TEST(TournamentTest, ResumesAfterAKillWithoutLosingOrDoublingEpisodes) {
  const std::string out = (fs::temp_directory_path() / "cleanarena_tournament_resume").string();
  fs::remove_all(out);
  TournamentOptions opt = GridTournament(out);
  testing::internal::CaptureStdout();
  RunTournamentCommand(opt);
  const std::vector<nlohmann::json> full = Lines(out + "/episodes.jsonl");
  // a killed run: 7 complete lines and a torn eighth
  {
    std::ifstream in(out + "/episodes.jsonl");
    std::ostringstream kept;
    std::string line;
    for (int i = 0; i < 7 && std::getline(in, line); ++i) kept << line << "\n";
    std::getline(in, line);
    kept << line.substr(0, line.size() / 2);
    in.close();
    std::ofstream(out + "/episodes.jsonl") << kept.str();
  }
  RunTournamentCommand(opt);
  testing::internal::GetCapturedStdout();
  const std::vector<nlohmann::json> resumed = Lines(out + "/episodes.jsonl");
  ASSERT_EQ(resumed.size(), full.size());
  std::set<std::string> keys;
  for (const auto& e : resumed) {
    keys.insert(e["scenario"].get<std::string>() + "/" + e["agent"].get<std::string>() + "/" + std::to_string(e["seed"].get<int>()));
  }
  EXPECT_EQ(keys.size(), full.size());
  // the same episodes, whichever run produced them
  auto by_key = [](const std::vector<nlohmann::json>& v) {
    std::map<std::string, nlohmann::json> m;
    for (const auto& e : v) m[e["scenario"].get<std::string>() + e["agent"].get<std::string>() + e["seed"].dump()] = e;
    return m;
  };
  EXPECT_EQ(by_key(resumed), by_key(full));
  fs::remove_all(out);
}

TEST(CleaningEnvTest, AWholeEpisodeIsDeterministic) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(12);
  env::CleaningEnv a(s), b(s);
  agents::TransitionLearner la, lb;
  const agents::EpisodeRecord ra = agents::RunEpisode(a, la, 3), rb = agents::RunEpisode(b, lb, 3);
  EXPECT_EQ(ra.actions, rb.actions);
  EXPECT_EQ(ra.dirt_fraction, rb.dirt_fraction);
  EXPECT_EQ(ra.total_reward, rb.total_reward);
  EXPECT_EQ(ra.learned_transition, rb.learned_transition);
  EXPECT_EQ(a.spec().fidelity, "physics");
  EXPECT_EQ(core::CheckObservation(a.spec(), a.last().observation), "");
}

TEST(CleaningEnvTest, OccludedModeHidesCellsUnderTheArmAndCatchesUpLater) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  env::CleaningEnv env(s, env::ObservationMode::kOccluded);
  env.Reset(0);
  int hidden_steps = 0;
  for (int cell : {60, 61, 74, 120, 8}) {
    const core::StepResult& r = env.Step({cell});
    int hidden = 0;
    for (uint8_t o : r.observation.observed) hidden += !o;
    hidden_steps += hidden > 0;
    ASSERT_EQ(core::CheckObservation(env.spec(), r.observation), "");
  }
  EXPECT_GT(hidden_steps, 0) << "the arm should hide some cells when it stays in view";
}

}  // namespace
}  // namespace cleanarena::apps
