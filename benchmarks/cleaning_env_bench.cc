// CleaningEnv step end to end (physics, camera, perception, bookkeeping) in both observation
// modes, vs the floor: the same parts measured alone and summed — Execute of the same clean
// path, the retract (retract mode), Capture and per-frame perception — without the env.
// cleaning_env_step_retract_2threads: throughput with one env per core.
#include <benchmark/benchmark.h>

#include "benchmarks/env_steps.h"

#include <memory>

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

void EnvStep(benchmark::State& state, env::ObservationMode mode) {
  core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  s.mutable_mdp()->set_max_actions(40);
  auto env = sim::MakeSimCleaningEnv(s, mode);
  bench::StepEpisodes(state, *env);
}

void PartsFloor(benchmark::State& state, bool retract) {
  const core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  sim::SimRobot robot(s);
  robot.Retract();
  const robot::RgbdFrame first = robot.Capture();
  const perception::CellStateEstimator estimator(first, perception::DetectTable(first), core::MakeCellGrid(s));
  std::vector<uint8_t> samples;
  for (const auto& pixels : estimator.cell_pixels()) {
    for (int32_t p : pixels) samples.insert(samples.end(), &first.rgb.data[p * 3u], &first.rgb.data[p * 3u] + 3);
  }
  const perception::ColorClassifier classes = perception::ColorClassifier::Fit(samples, 3, 0);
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

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  benchmark::RegisterBenchmark("cleaning_env_step_retract/ours", [](benchmark::State& s) { EnvStep(s, env::ObservationMode::kRetract); })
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
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
