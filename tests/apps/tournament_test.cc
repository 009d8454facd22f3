#include "apps/tournament_report.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "agents/episode.h"
#include "apps/report.h"
#include "agents/transition_learner.h"
#include "env/cleaning_env.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "env/sim/sim_env.h"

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

// A short GridEnv run of paper-env-1 into `dir`, emptied first.
TournamentOptions PaperEnv1Run(const fs::path& dir, std::vector<std::string> agents, int seeds, int max_actions) {
  fs::remove_all(dir);
  TournamentOptions opt;
  opt.scenarios = {"paper-env-1"};
  opt.agents = std::move(agents);
  opt.seeds = seeds;
  opt.fidelity = "grid";
  opt.max_actions = max_actions;
  opt.out = dir.string();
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
        if (s[field].is_null()) {  // n/a: nothing to estimate from (an agent that never stops)
          EXPECT_EQ(std::string(field), "stop_dirt_fraction");
          EXPECT_EQ(s["stopped_share"].get<double>(), 0.0);
          continue;
        }
        EXPECT_TRUE(s[field].contains("mean") && s[field].contains("iqm") && s[field]["ci95"].size() == 2) << field;
        EXPECT_LE(s[field]["ci95"][0].get<double>(), s[field]["ci95"][1].get<double>());
      }
      EXPECT_TRUE(s.contains("reached_5pct_share"));
      EXPECT_TRUE(s.contains("stopped_clean_of_reachable_share"));
      EXPECT_EQ(s["robot_faults"], 0);
      EXPECT_EQ(s["dirt_curve"]["mean"].size(), s["dirt_curve"]["two_sigma"].size());
    }
    EXPECT_EQ(summary["scenarios"][scenario]["transition-learner"]["mean_learned_transition"].size(), 9u);
    EXPECT_TRUE(summary["scenarios"][scenario]["oracle"]["privileged"].get<bool>());
    // the simulator's true matrix beside the learned one, and the learner's error against it:
    // the immutable rows exact, the dirt row GridEnv's draw of the configured one
    const auto& learner = summary["scenarios"][scenario]["transition-learner"];
    ASSERT_EQ(learner["true_transition"].size(), 9u);
    EXPECT_EQ(learner["true_transition"][0], 1.0);
    EXPECT_EQ(learner["true_transition"][4], 1.0);
    const core::Scenario s = core::LoadScenario(scenario);
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(learner["true_transition"][6 + j].get<double>(), s.grid_fidelity().true_transition(2).p(j), 0.1);
    }
    EXPECT_GT(learner["transition_error"]["mean"].get<double>(), 0.0);
    EXPECT_LT(learner["transition_error"]["mean"].get<double>(), 0.1);
    // and the net removal it plans with against the simulator's: none of the immutable classes
    // (what came in nets out what left, clamped at 0), the beans' what leaves them
    ASSERT_EQ(learner["true_removal"].size(), 3u);
    EXPECT_EQ(learner["true_removal"][0], 0.0);
    EXPECT_EQ(learner["true_removal"][1], 0.0);
    EXPECT_NEAR(learner["true_removal"][2].get<double>(), 1.0 - s.grid_fidelity().true_transition(2).p(2), 0.1);
    ASSERT_EQ(learner["mean_learned_removal"].size(), 3u);
    EXPECT_NEAR(learner["mean_learned_removal"][2].get<double>(), learner["true_removal"][2].get<double>(), 0.1);
    EXPECT_GE(learner["removal_error"]["mean"].get<double>(), 0.0);
    EXPECT_LT(learner["removal_error"]["mean"].get<double>(), 0.05);
    EXPECT_FALSE(summary["scenarios"][scenario]["oracle"].contains("removal_error")) << "the oracle learns no rates";
  }
  fs::remove_all(out);
}

// A family's test split: its scenarios drawn by seed and run like named ones (episodes under
// "<family>-<seed>"), summarised per agent over the family — actions to 5 %, the ratio to the
// oracle on the same scenario and seed (1 for the oracle itself), correct stops and failures
// that add up with what the episodes show.
TEST(TournamentTest, AFamilysSplitIsSummarizedPerAgent) {
  const std::string out = (fs::temp_directory_path() / "cleanarena_tournament_family").string();
  fs::remove_all(out);
  TournamentOptions opt;
  opt.family = "paper-tables";
  opt.split = "test";
  opt.family_scenarios = 4;
  opt.agents = {"transition-learner", "random", "oracle"};
  opt.seeds = 2;
  opt.fidelity = "grid";
  opt.max_actions = 80;
  opt.out = out;
  testing::internal::CaptureStdout();
  RunTournamentCommand(opt);
  const std::string printed = testing::internal::GetCapturedStdout();
  EXPECT_NE(printed.find("family paper-tables, test split, 4 scenarios x 2 seeds"), std::string::npos) << printed;
  const auto lines = Lines(out + "/episodes.jsonl");
  ASSERT_EQ(lines.size(), 4u * 3u * 2u);
  std::set<std::string> scenarios;
  int random_truncated = 0;
  for (const nlohmann::json& e : lines) {
    scenarios.insert(e["scenario"].get<std::string>());
    if (e["agent"] == "random") random_truncated += e["truncated"].get<bool>();
  }
  EXPECT_EQ(scenarios, (std::set<std::string>{"paper-tables-800", "paper-tables-801", "paper-tables-802", "paper-tables-803"}));
  std::ifstream in(out + "/summary.json");
  const nlohmann::json summary = nlohmann::json::parse(in);
  const auto& family = summary["family"];
  EXPECT_EQ(family["name"], "paper-tables");
  EXPECT_EQ(family["split"], "test");
  const auto& oracle = family["agents"]["oracle"];
  EXPECT_EQ(oracle["episodes"], 8);
  EXPECT_EQ(oracle["scenarios"], 4);
  EXPECT_DOUBLE_EQ(oracle["ratio_to_oracle"]["mean"].get<double>(), 1.0);
  EXPECT_EQ(oracle["stopped_within_5_of_clean_share"].get<double>(), 1.0);
  const auto& learner = family["agents"]["transition-learner"];
  EXPECT_GT(learner["ratio_to_oracle"]["mean"].get<double>(), 1.0);
  EXPECT_EQ(family["agents"]["random"]["failures"]["never_stopped"].get<int>(), random_truncated);
  for (const char* f : {"stopped_with_dirt_left", "stopped_with_only_unreachable_dirt_left", "stopped_late", "never_stopped",
                        "stuck_recleaning", "robot_fault"}) {
    EXPECT_TRUE(learner["failures"][f].is_number_integer()) << f;
  }
  // every episode with the truth is a correct stop or one of the ways to stop wrongly or not at all
  for (const auto& [agent, a] : family["agents"].items()) {
    const auto& f = a["failures"];
    const double episodes = a["episodes"].get<double>();
    const double accounted = a["stopped_within_5_of_clean_share"].get<double>() * episodes + f["stopped_with_dirt_left"].get<int>() +
                             f["stopped_with_only_unreachable_dirt_left"].get<int>() + f["stopped_late"].get<int>() +
                             f["never_stopped"].get<int>() + f["robot_fault"].get<int>();
    EXPECT_NEAR(accounted, episodes, 1e-9) << agent;
  }
  // and per scenario as always
  EXPECT_EQ(summary["scenarios"].size(), 4u);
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

// A scenario given as a file resumes by its name (no episode run twice), and a run with other
// options (--max-actions, --mode) reuses none of another run's episodes, nor loses them.
TEST(TournamentTest, ResumeMatchesScenarioFilesAndTheRunsOptions) {
  const fs::path dir = fs::temp_directory_path() / "cleanarena_tournament_resume_file";
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::ifstream in(core::ScenarioDir() + "/paper-env-1.textproto");
    std::ostringstream text;
    text << in.rdbuf();
    std::string body = text.str();
    const size_t at = body.find("name: \"paper-env-1\"");
    ASSERT_NE(at, std::string::npos);
    body.replace(at, std::string("name: \"paper-env-1\"").size(), "name: \"my-table\"");
    std::ofstream(dir / "my table.textproto") << body;
  }
  TournamentOptions opt;
  opt.scenarios = {(dir / "my table.textproto").string()};
  opt.agents = {"transition-learner", "random"};
  opt.seeds = 2;
  opt.fidelity = "grid";
  opt.max_actions = 30;
  opt.out = (dir / "out").string();
  testing::internal::CaptureStdout();
  RunTournamentCommand(opt);
  const size_t first = Lines(opt.out + "/episodes.jsonl").size();
  RunTournamentCommand(opt);  // everything is done: nothing runs again
  EXPECT_EQ(Lines(opt.out + "/episodes.jsonl").size(), first);
  opt.max_actions = 20;  // another run: its own episodes, beside the first run's
  RunTournamentCommand(opt);
  testing::internal::GetCapturedStdout();
  const std::vector<nlohmann::json> lines = Lines(opt.out + "/episodes.jsonl");
  EXPECT_EQ(first, 4u);
  ASSERT_EQ(lines.size(), 2 * first);
  int short_runs = 0;
  for (const auto& e : lines) {
    EXPECT_EQ(e["scenario"], "my-table");
    short_runs += e["run_options"]["max_actions"] == 20;
    if (e["run_options"]["max_actions"] == 20) {
      EXPECT_LE(e["actions"].size(), 20u);
    }
  }
  EXPECT_EQ(short_runs, 4);
  std::ifstream in(opt.out + "/summary.json");
  EXPECT_EQ(nlohmann::json::parse(in)["scenarios"]["my-table"]["random"]["episodes"], 2) << "the summary counts its own run";
  fs::remove_all(dir);
}

// The plot script is run without a shell: a quote or $(...) in --out is part of a path.
// What EpisodeJson writes, CheckEpisodeJson accepts, with ground truth and without (a robot's
// episode has no dirt curve); a field of another type is named.
TEST(TournamentTest, EpisodeRecordsAreCheckedFieldByField) {
  agents::EpisodeRecord r;
  r.scenario = "s";
  r.fidelity = "grid";
  r.agent = "random";
  r.actions = {3, 4};
  r.dirt_fraction = {1.0, 0.5, 0.25};
  r.final_dirt_fraction = 0.25;
  r.cell_size_m = 0.03;
  r.max_actions = 10;
  auto roundtrip = [](const agents::EpisodeRecord& rec) { return nlohmann::json::parse(report::EpisodeJson(rec).dump()); };
  EXPECT_EQ(report::CheckEpisodeJson(roundtrip(r)), "");
  agents::EpisodeRecord robot = r;
  robot.truth_available = false;
  robot.dirt_fraction.clear();
  robot.final_dirt_fraction = std::nan("");
  EXPECT_EQ(report::CheckEpisodeJson(roundtrip(robot)), "");
  nlohmann::json bad = roundtrip(r);
  bad["stopped"] = 1;
  EXPECT_EQ(report::CheckEpisodeJson(bad), "stopped: must be true or false");
  bad = roundtrip(r);
  bad["dirt_fraction"] = nlohmann::json::array();
  EXPECT_EQ(report::CheckEpisodeJson(bad), "dirt_fraction: must be numbers, at least one where there is ground truth");
  EXPECT_EQ(report::CheckEpisodeJson(nlohmann::json::array()), "the line is not an object");
  bad = roundtrip(r);
  bad.erase("true_transition_counts");  // written before it existed: still an episode
  EXPECT_EQ(report::CheckEpisodeJson(bad), "");
  bad["true_transition_counts"] = {1, -2};
  EXPECT_EQ(report::CheckEpisodeJson(bad), "true_transition_counts: must be integers >= 0");
  bad = roundtrip(r);
  bad.erase("learned_removal");  // likewise
  EXPECT_EQ(report::CheckEpisodeJson(bad), "");
  bad["learned_removal"] = {0.5, 1.5};
  EXPECT_EQ(report::CheckEpisodeJson(bad), "learned_removal: must be numbers in [0, 1]");
}

// A line this version cannot read as its own episode (edited: a field of another type, an
// empty dirt curve) is kept in the file but never counted: its episode runs again, and the
// summary counts every episode once (it used to throw, or read past an empty array).
TEST(TournamentTest, EditedLinesAreKeptButTheirEpisodesRunAgain) {
  const fs::path dir = fs::temp_directory_path() / "cleanarena_tournament_edited";
  TournamentOptions opt = PaperEnv1Run(dir, {"random"}, 3, 5);
  testing::internal::CaptureStdout();
  RunTournamentCommand(opt);
  std::vector<nlohmann::json> lines = Lines(opt.out + "/episodes.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  lines[0]["dirt_fraction"] = nlohmann::json::array();
  lines[1]["privileged"] = "yes";
  {
    std::ofstream out(opt.out + "/episodes.jsonl", std::ios::trunc);
    for (const auto& e : lines) out << e.dump() << "\n";
  }
  RunTournamentCommand(opt);
  testing::internal::GetCapturedStdout();
  const std::vector<nlohmann::json> after = Lines(opt.out + "/episodes.jsonl");
  EXPECT_EQ(after.size(), 5u) << "the two edited lines kept, their episodes run again";
  std::ifstream in(opt.out + "/summary.json");
  EXPECT_EQ(nlohmann::json::parse(in)["scenarios"]["paper-env-1"]["random"]["episodes"], 3);
  fs::remove_all(dir);
}

// A stop whose only dirt above 5 % is unreachable (fallen off the table, off the grid) is clean of
// what a clean could reach: stopped_clean_of_reachable_share counts it, stopped_clean_share not.
TEST(TournamentTest, AStopWithOnlyUnreachableDirtLeftIsCleanOfWhatCleansReach) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  agents::TransitionLearner learner;
  const nlohmann::json base = report::EpisodeJson(agents::RunEpisode(env, learner, 1));
  ASSERT_TRUE(base["stopped"].get<bool>());
  std::vector<nlohmann::json> episodes(4, base);
  for (size_t i = 0; i < episodes.size(); ++i) episodes[i]["seed"] = i;
  episodes[1]["final_dirt_fraction"] = 0.07, episodes[1]["final_unreachable_fraction"] = 0.04;  // reachable 3 %
  episodes[2]["final_dirt_fraction"] = 0.07, episodes[2]["final_unreachable_fraction"] = 0.01;  // reachable 6 %
  episodes[3]["final_dirt_fraction"] = 0.02, episodes[3]["final_unreachable_fraction"] = 0.0;
  episodes[0]["final_dirt_fraction"] = 0.0, episodes[0]["final_unreachable_fraction"] = 0.0;
  const nlohmann::json s = Summarize(episodes)["paper-env-1"]["transition-learner"];
  EXPECT_DOUBLE_EQ(s["stopped_clean_share"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["stopped_clean_of_reachable_share"].get<double>(), 0.75);
}

// The ratio to the oracle pairs an episode with the oracle's on the same scenario and seed where
// that oracle reached 5 % (one that never did is no reference: counted apart, not scored as the
// action limit); of the reachable dirt, each step's fallen and off-grid dirt does not count.
TEST(TournamentTest, TheOraclesRatioPairsOnlyWhereTheOracleReachedFivePercent) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  agents::TransitionLearner learner;
  // as a line of episodes.jsonl reads (what the checks are for)
  nlohmann::json e = nlohmann::json::parse(report::EpisodeJson(agents::RunEpisode(env, learner, 1)).dump());
  e["scenario"] = "f-1", e["max_actions"] = uint64_t{20};
  e["actions"] = {1, 2, 3, 4, 5, 6};
  e["stopped"] = true, e["truncated"] = false;
  e.erase("unreachable_fraction");  // as written before it was recorded per step: all the dirt counts
  nlohmann::json o = e;
  o["agent"] = "oracle";
  std::vector<nlohmann::json> episodes;
  // seed 0: the oracle reaches 5 % after 2 actions, the learner after 4
  o["seed"] = uint64_t{0}, o["dirt_fraction"] = {1.0, 0.3, 0.04, 0.0, 0.0, 0.0, 0.0};
  e["seed"] = uint64_t{0}, e["dirt_fraction"] = {1.0, 0.5, 0.3, 0.1, 0.05, 0.0, 0.0};
  e["final_dirt_fraction"] = 0.0, e["final_unreachable_fraction"] = 0.0;
  episodes.push_back(o), episodes.push_back(e);
  // seed 1: 8 % blew off the table at the first clean; the oracle never reaches 5 % of all the
  // dirt, of what it could reach after 3 actions; the learner after 6 — in neither ratio of all
  // the dirt, in the one of the reachable dirt at 6 / 3
  o["seed"] = uint64_t{1}, o["dirt_fraction"] = {1.0, 0.5, 0.2, 0.1, 0.08, 0.08, 0.08};
  o["unreachable_fraction"] = {0.0, 0.08, 0.08, 0.08, 0.08, 0.08, 0.08};
  e["seed"] = uint64_t{1}, e["dirt_fraction"] = {1.0, 0.6, 0.4, 0.3, 0.2, 0.15, 0.1};
  e["unreachable_fraction"] = {0.0, 0.08, 0.08, 0.08, 0.08, 0.08, 0.08};
  e["final_dirt_fraction"] = 0.1, e["final_unreachable_fraction"] = 0.08;
  episodes.push_back(o), episodes.push_back(e);
  for (const auto& ep : episodes) ASSERT_EQ(report::CheckEpisodeJson(ep), "") << ep.dump();
  const nlohmann::json s = SummarizeFamily(episodes)["transition-learner"];
  EXPECT_DOUBLE_EQ(s["ratio_to_oracle"]["mean"].get<double>(), 2.0);  // seed 0 alone: 4 / 2
  EXPECT_EQ(s["unpaired_with_oracle"].get<int>(), 1);
  EXPECT_DOUBLE_EQ(s["ratio_to_oracle_of_reachable"]["mean"].get<double>(), (2.0 + 6.0 / 3.0) / 2.0);
  EXPECT_EQ(SummarizeFamily(episodes)["oracle"]["unpaired_with_oracle"].get<int>(), 1);
  // both stopped after 6 actions: seed 0 two after reaching 5 % with nothing left, a correct
  // stop; seed 1 with 10 % left, 8 % out of reach — of the reachable dirt, a correct stop too
  EXPECT_DOUBLE_EQ(s["stopped_within_5_of_clean_share"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["stopped_within_5_of_reachable_clean_share"].get<double>(), 1.0);
  // a record's unreachable dirt is checked: one value a step, none above that step's dirt
  nlohmann::json bad = e;
  bad["unreachable_fraction"] = {0.0, 0.08};
  EXPECT_NE(report::CheckEpisodeJson(bad).find("unreachable_fraction"), std::string::npos);
  bad["unreachable_fraction"] = {0.0, 0.08, 0.08, 0.08, 0.08, 0.08, 0.2};
  EXPECT_NE(report::CheckEpisodeJson(bad).find("unreachable_fraction"), std::string::npos);
  // an empty one (a record built without it) is accepted, and then all the dirt counts: the
  // learner's seed 1 never reaches 5 % of it, the action limit over the oracle's 3
  nlohmann::json none = e;
  none["unreachable_fraction"] = nlohmann::json::array();
  EXPECT_EQ(report::CheckEpisodeJson(none), "");
  episodes.back() = none;
  EXPECT_DOUBLE_EQ(SummarizeFamily(episodes)["transition-learner"]["ratio_to_oracle_of_reachable"]["mean"].get<double>(),
                   (2.0 + 20.0 / 3.0) / 2.0);
}

// An episode a robot fault ended, or did not let start (a Reset out of reach: no steps, no
// truth), is counted as a fault, per scenario and per family agent — not as never stopped, and
// not silently left out of the shares that need the truth.
TEST(TournamentTest, ARobotFaultIsCountedAsOne) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  agents::TransitionLearner learner;
  const nlohmann::json base = report::EpisodeJson(agents::RunEpisode(env, learner, 1));
  std::vector<nlohmann::json> episodes(3, base);
  for (size_t i = 0; i < episodes.size(); ++i) episodes[i]["seed"] = i;
  nlohmann::json& reset = episodes[1];
  reset["fault"] = "reset: moving to the start cell failed: unreachable: waypoints[0] is out of reach";
  reset["actions"] = nlohmann::json::array(), reset["dirt_fraction"] = nlohmann::json::array();
  reset["truth_available"] = false, reset["truncated"] = true, reset["stopped"] = false;
  reset["final_dirt_fraction"] = nullptr, reset["final_unreachable_fraction"] = nullptr;
  episodes[2]["fault"] = "fault: joint 3 over its torque limit", episodes[2]["truncated"] = true, episodes[2]["stopped"] = false;
  const nlohmann::json s = Summarize(episodes)["paper-env-1"]["transition-learner"];
  EXPECT_EQ(s["robot_faults"], 2);
  EXPECT_EQ(s["episodes"], 3);
  EXPECT_DOUBLE_EQ(s["truth_available_share"].get<double>(), 2.0 / 3.0);
  const nlohmann::json f = SummarizeFamily(episodes)["transition-learner"]["failures"];
  EXPECT_EQ(f["robot_fault"], 2);
  EXPECT_EQ(f["never_stopped"], 0);
}

// Stuck re-cleaning: five cleans of one cell in a row that took nothing — not five that took the
// cell's last sticky bean in the fifth; with no truth to judge by, any five in a row.
TEST(TournamentTest, StuckRecleaningIsARunOfOneCellThatRemovedNothing) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  agents::TransitionLearner learner;
  nlohmann::json e = report::EpisodeJson(agents::RunEpisode(env, learner, 1));
  e["scenario"] = "f-1";
  e["final_dirt_fraction"] = 0.0, e["final_unreachable_fraction"] = 0.0;
  e["actions"] = {3, 7, 7, 7, 7, 7, 9};
  // dirt_fraction[t]: before action t (and after the last)
  e["dirt_fraction"] = {1.0, 0.2, 0.2, 0.2, 0.2, 0.2, 0.1, 0.0};  // the fifth clean of 7 took some
  auto stuck = [](const nlohmann::json& ep) {
    nlohmann::json o = ep;
    o["agent"] = "oracle";
    return SummarizeFamily({ep, o})["transition-learner"]["failures"]["stuck_recleaning"].get<int>();
  };
  EXPECT_EQ(stuck(e), 0);
  e["dirt_fraction"] = {1.0, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.0};  // all five took nothing
  EXPECT_EQ(stuck(e), 1);
  e["actions"] = {3, 7, 7, 7, 7, 9, 9};  // four in a row is not stuck
  EXPECT_EQ(stuck(e), 0);
  e["actions"] = {3, 7, 7, 7, 7, 7, 9};
  e["dirt_fraction"] = {1.0, 0.2, 0.2, 0.2, 0.2, 0.2, 0.1, 0.0};
  e["truth_available"] = false;  // a real robot's episode: no dirt to judge by
  EXPECT_EQ(stuck(e), 1);
}

// --observation-noise: GridEnv's noise for every scenario of the run, recorded in its options
// (a run without it is another run), and refused for physics, whose noise is the renderer's.
TEST(TournamentTest, ANoiseOverrideIsItsOwnRunAndOnlyForGridEnv) {
  const fs::path dir = fs::temp_directory_path() / "cleanarena_tournament_noise";
  TournamentOptions opt = PaperEnv1Run(dir, {"transition-learner"}, 2, 30);
  opt.observation_noise = 0.0;
  testing::internal::CaptureStdout();
  RunTournamentCommand(opt);
  opt.observation_noise.reset();
  RunTournamentCommand(opt);
  testing::internal::GetCapturedStdout();
  const std::vector<nlohmann::json> lines = Lines(opt.out + "/episodes.jsonl");
  ASSERT_EQ(lines.size(), 4u);
  // the noiseless run's episode is GridEnv's on the scenario with noise 0
  core::Scenario quiet = core::LoadScenario("paper-env-1");
  quiet.mutable_mdp()->set_max_actions(30);
  quiet.mutable_grid_fidelity()->set_observation_noise(0.0);
  env::GridEnv env(quiet);
  agents::TransitionLearner learner;
  const agents::EpisodeRecord expected = agents::RunEpisode(env, learner, 0);
  int overridden = 0;
  for (const auto& e : lines) {
    if (!e["run_options"].contains("observation_noise")) continue;
    ++overridden;
    EXPECT_EQ(e["run_options"]["observation_noise"], 0.0);
    if (e["seed"] == 0) {
      EXPECT_EQ(e["actions"].get<std::vector<int32_t>>(), expected.actions);
    }
  }
  EXPECT_EQ(overridden, 2);
  opt.fidelity = "physics";
  opt.observation_noise = 0.01;
  EXPECT_THROW(RunTournamentCommand(opt), std::invalid_argument);
  fs::remove_all(dir);
}

TEST(TournamentTest, AnOutputPathIsNeverACommand) {
  const fs::path dir = fs::temp_directory_path() / "cleanarena_tournament_quote";
  fs::remove_all(dir);
  const fs::path marker = dir / "pwned";
  TournamentOptions opt;
  opt.scenarios = {"paper-env-1"};
  opt.agents = {"random"};
  opt.seeds = 1;
  opt.fidelity = "grid";
  opt.max_actions = 5;
  opt.out = (dir / ("x'; touch '" + marker.string() + "'; '$(touch " + marker.string() + ")")).string();
  opt.plot_script = "/bin/true";
  testing::internal::CaptureStdout();
  RunTournamentCommand(opt);
  testing::internal::GetCapturedStdout();
  EXPECT_TRUE(fs::exists(opt.out + "/episodes.jsonl"));
  EXPECT_FALSE(fs::exists(marker)) << "the path ran as a command";
  fs::remove_all(dir);
}

TEST(CleaningEnvTest, AWholeEpisodeIsDeterministic) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(12);
  auto a = sim::MakeSimCleaningEnv(s), b = sim::MakeSimCleaningEnv(s);
  agents::TransitionLearner la, lb;
  const agents::EpisodeRecord ra = agents::RunEpisode(*a, la, 3), rb = agents::RunEpisode(*b, lb, 3);
  EXPECT_EQ(ra.actions, rb.actions);
  EXPECT_EQ(ra.dirt_fraction, rb.dirt_fraction);
  EXPECT_EQ(ra.total_reward, rb.total_reward);
  EXPECT_EQ(ra.learned_transition, rb.learned_transition);
  EXPECT_EQ(a->spec().fidelity, "physics");
  EXPECT_EQ(core::CheckObservation(a->spec(), a->last().observation), "");
}

// The learner with the arm in view (occluded) against the same episode with the arm retracted:
// cleaning under the arm leaves outcomes pending, and the learner moves on instead of
// re-cleaning a cell it cannot see (it used to clean one cell to the action limit).
TEST(CleaningEnvTest, TheLearnerCleansWithTheArmInViewAboutAsFastAsRetracted) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(25);
  auto run = [&](env::ObservationMode mode) {
    auto env = sim::MakeSimCleaningEnv(s, mode);
    agents::TransitionLearner learner;
    return agents::RunEpisode(*env, learner, 1);
  };
  const agents::EpisodeRecord retract = run(env::ObservationMode::kRetract);
  const agents::EpisodeRecord occluded = run(env::ObservationMode::kOccluded);
  auto to5 = [](const agents::EpisodeRecord& r) {
    const int t = agents::ActionsToDirtFraction(r, 0.05);
    return t < 0 ? 1000 : t;
  };
  RecordProperty("retract_actions_to_5pct", to5(retract));
  RecordProperty("occluded_actions_to_5pct", to5(occluded));
  for (const auto* r : {&retract, &occluded}) {
    EXPECT_TRUE(r->stopped) << r->actions.size() << " actions";
    EXPECT_LE(r->final_dirt_fraction, 0.05);
    // a correct stop: at most 5 actions after the 5 % moment (the last action is the STOP)
    EXPECT_LE(static_cast<int>(r->actions.size()) - 1 - to5(*r), 5);
  }
  EXPECT_LE(to5(occluded), to5(retract) + 3);
}

// The paper's tables with the head's sway they ship with (Camera.sway_deg): the learned diagonals
// of the immutable classes land near the paper's 0.77-0.89 (0.8-0.98 here) because labels flip at
// the borders from frame to frame, while the simulator's true ones — from its labels at the
// nominal pose — stay at 1: the observation, not the world, and not the prior (its pseudo-counts
// are a few in thousands of counted pixels). Without the sway the learned ones are ~0.999.
TEST(CleaningEnvTest, ASwayingCameraGivesThePapersImmutableDiagonalsAndTheWorldsStayOne) {
  for (const char* name : {"paper-env-1", "paper-env-2"}) {
    SCOPED_TRACE(name);
    core::Scenario s = core::LoadScenario(name);
    ASSERT_GT(s.camera().sway_deg(), 0.0);
    s.mutable_mdp()->set_max_actions(10);
    auto env = sim::MakeSimCleaningEnv(s);
    agents::TransitionLearner learner;
    const agents::EpisodeRecord r = agents::RunEpisode(*env, learner, 0);
    ASSERT_EQ(r.true_transition_counts.size(), 9u);
    for (int j : {0, 1}) {  // the table and its stains
      const double learned = r.learned_transition[static_cast<size_t>(4 * j)];
      int64_t row = 0;
      for (int i = 0; i < 3; ++i) row += r.true_transition_counts[static_cast<size_t>(3 * j + i)];
      ASSERT_GT(row, 0);
      const double truth = static_cast<double>(r.true_transition_counts[static_cast<size_t>(4 * j)]) / static_cast<double>(row);
      EXPECT_GT(learned, 0.8) << "class " << j;
      EXPECT_LT(learned, 0.99) << "class " << j;
      EXPECT_GT(truth, 0.99) << "class " << j;
    }
    core::Scenario still = s;
    still.mutable_camera()->set_sway_deg(0);
    auto still_env = sim::MakeSimCleaningEnv(still);
    agents::TransitionLearner still_learner;
    const agents::EpisodeRecord q = agents::RunEpisode(*still_env, still_learner, 0);
    EXPECT_GT(q.learned_transition[0], 0.99) << "a still camera: the table's labels hardly flip";
  }
}

int Sum(const std::vector<int32_t>& v) { return std::accumulate(v.begin(), v.end(), 0); }

// A scripted episode over the four dirtiest cells (by the ground truth at reset): each clean
// removes dirt there, the table's dirt fraction falls, the reward is eq. 5 of what the camera
// saw change and the travel between the cells' centres.
TEST(CleaningEnvTest, CleaningTheDirtyCellsRemovesDirtAndPaysForWhatWasSeen) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_camera()->set_sway_deg(0);  // a still camera: what the camera saw change is the clean's
  auto owned = sim::MakeSimCleaningEnv(s);
  env::CleaningEnv& env = *owned;
  const core::StepResult& first = env.Reset(2);
  const std::vector<float> dirt0 = first.info.privileged.dirt_per_cell;
  std::vector<int> order(dirt0.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return dirt0[static_cast<size_t>(a)] > dirt0[static_cast<size_t>(b)]; });
  order.resize(4);
  const double total = std::accumulate(dirt0.begin(), dirt0.end(), 0.0);
  double share = 0.0;  // of the dirt, what the four cells held
  for (int c : order) share += dirt0[static_cast<size_t>(c)] / total;
  ASSERT_GT(share, 0.2);
  const core::CellGrid& grid = env.spec().grid;
  const double alpha = env.spec().reward_alpha;
  double dirt = first.info.privileged.dirt_fraction, travel = 0.0;
  EXPECT_EQ(dirt, 1.0);
  int from = first.observation.tool_cell;
  const size_t k = static_cast<size_t>(env.spec().num_classes);
  for (int cell : order) {
    SCOPED_TRACE("cell " + std::to_string(cell));
    const float before = env.last().info.privileged.dirt_per_cell[static_cast<size_t>(cell)];
    const core::StepResult& r = env.Step({cell});
    EXPECT_LT(r.info.privileged.dirt_per_cell[static_cast<size_t>(cell)], 0.5f * before) << "most of the cell's dirt goes";
    EXPECT_LT(r.info.privileged.dirt_fraction, dirt) << "the table's dirt falls with every dirty cell cleaned";
    dirt = r.info.privileged.dirt_fraction;
    EXPECT_DOUBLE_EQ(r.info.travel_m, grid.Distance(from, cell));
    const core::Vec2 a = grid.Centre(from), b = grid.Centre(cell);
    EXPECT_NEAR(r.info.travel_m, std::hypot(b.x - a.x, b.y - a.y), 1e-12) << "Euclidean between cell centres, metres";
    travel += r.info.travel_m;
    // the change the reward pays for is the one the camera saw in the cell's pixels
    int seen = 0, same = 0;
    for (size_t i = 0; i < k; ++i) {
      for (size_t j = 0; j < k; ++j) seen += r.info.cell_transitions[i * k + j];
      same += r.info.cell_transitions[i * k + i];
    }
    ASSERT_GT(seen, 0);
    EXPECT_DOUBLE_EQ(r.info.changed_fraction, 1.0 - static_cast<double>(same) / seen);
    EXPECT_GT(r.info.changed_fraction, 0.05) << "beans going is a visible change";
    EXPECT_DOUBLE_EQ(r.reward, alpha * r.info.changed_fraction - (1 - alpha) * r.info.travel_m);
    from = cell;
  }
  EXPECT_LT(dirt, 1.0 - 0.5 * share) << "at least half of the four cells' dirt left the table";
  EXPECT_GT(travel, 0.0);
}

// Occluded mode: a cell cleaned while the arm hides it owes its transitions, and they arrive,
// once, in the first step that sees it again. Each cell's pixel count comes from the same
// episode in retract mode, where every clean is seen whole at once (both modes perceive the
// table on the same clear view at reset). A cell counts as seen with at least half of its
// pixels visible (CellStateEstimator's min_visible_fraction), and only visible pixels count.
TEST(CleaningEnvTest, OccludedModeHidesCellsUnderTheArmAndCatchesUpLater) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  const std::vector<int> cells = {60, 61, 74, 120, 8, 130};
  std::map<int, int> pixels;  // cell -> pixels it counts when seen
  {
    auto owned_retract = sim::MakeSimCleaningEnv(s, env::ObservationMode::kRetract);
    env::CleaningEnv& retract = *owned_retract;
    retract.Reset(0);
    for (int cell : cells) {
      const core::StepResult& r = retract.Step({cell});
      ASSERT_EQ(r.observation.observed[static_cast<size_t>(cell)], 1);
      pixels[cell] = Sum(r.info.cell_transitions);
      ASSERT_GT(pixels[cell], 0);
    }
  }
  auto owned = sim::MakeSimCleaningEnv(s, env::ObservationMode::kOccluded);
  env::CleaningEnv& env = *owned;
  env.Reset(0);
  std::set<int> owed;
  int hidden_at_clean = 0, delivered_later = 0;
  for (int cell : cells) {
    const core::StepResult& r = env.Step({cell});
    ASSERT_EQ(core::CheckObservation(env.spec(), r.observation), "");
    owed.insert(cell);
    int expected = 0;
    for (auto it = owed.begin(); it != owed.end();) {
      if (r.observation.observed[static_cast<size_t>(*it)]) {
        expected += pixels[*it];
        delivered_later += *it != cell;
        it = owed.erase(it);
      } else {
        ++it;
      }
    }
    const bool seen = r.observation.observed[static_cast<size_t>(cell)];
    hidden_at_clean += !seen;
    SCOPED_TRACE("cell " + std::to_string(cell));
    const int counted = Sum(r.info.cell_transitions);
    EXPECT_LE(counted, expected) << "only cells seen now that owed transitions count, once";
    EXPECT_GE(counted, expected / 2) << "the owed cells seen now deliver at least their visible half";
    if (!seen) {
      EXPECT_EQ(r.info.changed_fraction, 0.0) << "no change observed yet for a hidden cell";
      EXPECT_DOUBLE_EQ(r.reward, -(1 - env.spec().reward_alpha) * r.info.travel_m);
    }
  }
  EXPECT_GT(hidden_at_clean, 0) << "the arm should hide the cell it cleans when it stays in view";
  EXPECT_GT(delivered_later, 0) << "owed transitions must arrive in a later step";
}

}  // namespace
}  // namespace cleanarena::apps
