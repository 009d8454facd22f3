// CleaningEnv step end to end (physics, camera, perception, bookkeeping) in both observation
// modes, vs the floor: the same parts measured alone and summed — Execute of the same clean
// path, the retract (retract mode), Capture and per-frame perception — without the env.
// cleaning_env_step_retract_2threads: throughput with one env per core; /still_camera: the
// default table without its camera's sway (what the sway's second render costs).
#include <benchmark/benchmark.h>

#include "benchmarks/env_steps.h"

#include <chrono>
#include <memory>
#include <string>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/tournament.h"
#include "env/core/scenario_family.h"

#include "env/cleaning_env.h"
#include "env/sim/sim_env.h"
#include "env/core/scenario.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/perception/table_detector.h"
#include "env/robot/cleaning_motion.h"
#include "env/sim/sim_robot.h"

namespace cleanarena {
namespace {

using bench::NextCell;

void EnvStep(benchmark::State& state, env::ObservationMode mode, bool still_camera = false) {
  core::Scenario s = bench::StepScenario();
  // the default table's camera sways (a second render a frame, of the true labels): without it,
  // what that costs
  if (still_camera) s.mutable_camera()->set_sway_deg(0);
  auto env = sim::MakeSimCleaningEnv(s, mode);
  bench::StepEpisodes(state, *env);
}

void PartsFloor(benchmark::State& state, bool retract) {
  const core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  sim::SimRobot robot(s);
  robot.Retract();
  const robot::RgbdFrame first = robot.Capture();
  const perception::CellStateEstimator estimator(first, perception::DetectTable(first), core::MakeCellGrid(s));
  const perception::ColorClassifier classes = perception::ColorClassifier::Fit(estimator.CellColours(first), 3, 0);
  const robot::CleaningMotion motion = robot::MakeCleaningMotion(s);
  perception::CellObservation obs;
  int i = 0, in_episode = 0;
  uint64_t episode = 0;
  for (auto _ : state) {
    if (++in_episode > 40) {
      state.PauseTiming();
      robot.Reset(++episode);
      in_episode = 1;
      state.ResumeTiming();
    }
    robot.Execute(robot::CleanCellPath(estimator.table().X_BT, core::MakeCellGrid(s), NextCell(i++), motion));
    if (retract) robot.Retract();
    estimator.Estimate(robot.Capture(), classes, obs);
    benchmark::DoNotOptimize(obs.class_probs.data());
  }
  state.SetItemsProcessed(state.iterations());
}

// The learners on tables they were not tuned on: the first `scenarios` of paper-tables' test
// split (physics, one episode each), against the privileged oracle on the same scenario and
// seed — the floor of actions to <= 5 %. Counters: mean actions to 5 % of each (the action
// limit when never reached), their ratio, and the learner's share of correct stops (<= 5 %
// left, within 5 actions of first reaching it). One iteration: a statistic, not a timing.
void FamilyTestSplit(benchmark::State& state, const std::string& agent_name, int scenarios) {
  const core::Family family = core::LoadFamily("paper-tables");
  const core::SeedRange test = core::SplitSeeds(family, core::Split::kTest);
  double agent_to5 = 0, oracle_to5 = 0, correct = 0, seconds = 0;
  for (auto _ : state) {
    for (int i = 0; i < scenarios; ++i) {
      const uint64_t seed = test.first + static_cast<uint64_t>(i);
      const core::Scenario s = core::GenerateFromFamily(family, seed);
      auto env = sim::MakeSimCleaningEnv(s);
      auto agent = agents::MakeAgent(agent_name);
      const auto t0 = std::chrono::steady_clock::now();
      const agents::EpisodeRecord r = agents::RunEpisode(*env, *agent, seed);
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      agents::Oracle oracle;
      const agents::EpisodeRecord o = agents::RunEpisode(*env, oracle, seed);
      const int t5 = agents::ActionsToDirtFraction(r, 0.05), o5 = agents::ActionsToDirtFraction(o, 0.05);
      agent_to5 += t5 < 0 ? r.max_actions : t5;
      oracle_to5 += o5 < 0 ? o.max_actions : o5;
      correct += r.stopped && t5 >= 0 && r.final_dirt_fraction <= 0.05 && static_cast<int>(r.actions.size()) - t5 <= 5;
    }
  }
  const double episodes = static_cast<double>(state.iterations()) * scenarios;
  state.counters["actions_to_5pct"] = agent_to5 / episodes;
  state.counters["oracle_actions_to_5pct"] = oracle_to5 / episodes;
  state.counters["x_oracle"] = agent_to5 / oracle_to5;
  state.counters["correct_stop_share"] = correct / episodes;
  state.counters["wall_s_per_episode"] = seconds / episodes;
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  benchmark::RegisterBenchmark("cleaning_env_step_retract/ours", [](benchmark::State& s) { EnvStep(s, env::ObservationMode::kRetract); })
      ->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::RegisterBenchmark("cleaning_env_step_retract/still_camera", [](benchmark::State& s) { EnvStep(s, env::ObservationMode::kRetract, true); })
      ->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::RegisterBenchmark("cleaning_env_step_retract/floor", [](benchmark::State& s) { PartsFloor(s, true); })
      ->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::RegisterBenchmark("cleaning_env_step_occluded/ours", [](benchmark::State& s) { EnvStep(s, env::ObservationMode::kOccluded); })
      ->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::RegisterBenchmark("cleaning_env_step_occluded/floor", [](benchmark::State& s) { PartsFloor(s, false); })
      ->Unit(benchmark::kMillisecond)->MinTime(3.0);
  // one env per thread (each with its own EGL context): the steps/s the 2 cores give
  benchmark::RegisterBenchmark("cleaning_env_step_retract_2threads", [](benchmark::State& s) { EnvStep(s, env::ObservationMode::kRetract); })
      ->Unit(benchmark::kMillisecond)->MinTime(3.0)->Threads(2)->UseRealTime();
  for (const char* agent : {"transition-learner", "lookahead"}) {
    benchmark::RegisterBenchmark((std::string("family_paper_tables_test_8/") + agent).c_str(),
                                 [agent](benchmark::State& s) { FamilyTestSplit(s, agent, 8); })
        ->Unit(benchmark::kSecond)->Iterations(1);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
