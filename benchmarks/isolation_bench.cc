// A physics step in a worker process (server/session_worker.h: the whole StepResult over a
// Unix socket, without and with the frames) vs the same step in process, same run: what
// isolating physics sessions costs.
#include <benchmark/benchmark.h>

#include "benchmarks/env_steps.h"
#include "env/core/scenario.h"
#include "env/sim/sim_env.h"
#include "server/session_worker.h"

namespace cleanarena {
namespace {

void WorkerStep(benchmark::State& state, bool frames) {
  server::WorkerOptions options;
  options.executable = CLEANARENA_BINARY;
  options.frames = frames;
  server::WorkerEnv env(bench::StepScenario(), "retract", options);
  bench::StepEpisodes(state, env);
}

void InProcessStep(benchmark::State& state) {
  auto env = sim::MakeSimCleaningEnv(bench::StepScenario());
  bench::StepEpisodes(state, *env);
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  benchmark::RegisterBenchmark("physics_step_in_worker/ours", WorkerStep, false)->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::RegisterBenchmark("physics_step_in_worker_with_frames/ours", WorkerStep, true)
      ->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::RegisterBenchmark("physics_step_in_worker/floor", InProcessStep)->Unit(benchmark::kMillisecond)->MinTime(3.0);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
