// GridEnv step on the default scenario vs its floor, a memcpy of the observation: with the
// acted cell alone re-read (grid_fidelity.reobserve = ACTED_CELL, the fast model) and with
// every cell re-read after each step (EVERY_CELL, as the shipped scenarios have it). The floor
// runs first; each step benchmark then reports x_floor, its time per step over the floor's,
// both measured in this run (absent when the floor was filtered out).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstring>
#include <vector>

#include "env/core/rng.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena {
namespace {

using Clock = std::chrono::steady_clock;

// The floor's time per copy in this run (s; 0 until it ran).
double floor_s = 0.0;

// Pre-drawn actions, so that choosing them costs the same in both benchmarks.
std::vector<int32_t> Actions(int n) {
  core::Rng rng(1);
  std::vector<int32_t> a(4096);
  for (int32_t& x : a) x = static_cast<int32_t>(rng.UniformInt(static_cast<uint64_t>(n)));
  return a;
}

void GridEnvStep(benchmark::State& state, v1::GridFidelity::Reobserve reobserve) {
  core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  s.mutable_mdp()->set_max_actions(100000);
  s.mutable_grid_fidelity()->set_reobserve(reobserve);
  env::GridEnv env(s);
  const std::vector<int32_t> actions = Actions(env.spec().num_cells());
  env.Reset(0);
  size_t i = 0;
  Clock::duration resets{};
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    if (!env.episode_running()) {
      state.PauseTiming();
      const Clock::time_point r0 = Clock::now();
      env.Reset(i);
      resets += Clock::now() - r0;
      state.ResumeTiming();
    }
    const core::StepResult& r = env.Step({actions[i++ & 4095]});
    benchmark::DoNotOptimize(r.reward);
  }
  const double step_s =
      std::chrono::duration<double>(Clock::now() - t0 - resets).count() / static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations());
  if (floor_s > 0.0) state.counters["x_floor"] = step_s / floor_s;
}

// Reset: the truth painted anew (stains, debris placed by the scenario's clusters), every cell
// read once. A training run pays it once an episode: on the default scenario's 200-action limit,
// about as much as the episode's steps (docs/platform.md).
void GridEnvReset(benchmark::State& state) {
  env::GridEnv env(core::LoadScenario(core::kDefaultScenario));
  uint64_t seed = 0;
  for (auto _ : state) {
    const core::StepResult& r = env.Reset(seed++);
    benchmark::DoNotOptimize(r.observation.class_probs.data());
  }
  state.SetItemsProcessed(state.iterations());
}

// The floor: copying one observation (class_probs, observed mask, tool cell) — the least a
// step can cost when it hands the observation over.
void ObservationMemcpy(benchmark::State& state) {
  env::GridEnv env(core::LoadScenario(core::kDefaultScenario));
  const core::StepResult& r = env.Reset(0);
  const core::Observation& src = r.observation;
  std::vector<float> probs(src.class_probs.size());
  std::vector<uint8_t> observed(src.observed.size());
  int32_t tool = 0;
  const Clock::time_point t0 = Clock::now();
  for (auto _ : state) {
    std::memcpy(probs.data(), src.class_probs.data(), probs.size() * sizeof(float));
    std::memcpy(observed.data(), src.observed.data(), observed.size());
    tool = src.tool_cell;
    benchmark::DoNotOptimize(probs.data());
    benchmark::DoNotOptimize(observed.data());
    benchmark::DoNotOptimize(tool);
    benchmark::ClobberMemory();
  }
  floor_s = std::chrono::duration<double>(Clock::now() - t0).count() / static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations());
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  benchmark::RegisterBenchmark("grid_env_step/floor", cleanarena::ObservationMemcpy);
  benchmark::RegisterBenchmark("grid_env_step/ours", cleanarena::GridEnvStep, cleanarena::v1::GridFidelity::ACTED_CELL);
  benchmark::RegisterBenchmark("grid_env_step_every_cell/ours", cleanarena::GridEnvStep,
                               cleanarena::v1::GridFidelity::EVERY_CELL);
  benchmark::RegisterBenchmark("grid_env_reset/ours", cleanarena::GridEnvReset)->Unit(benchmark::kMicrosecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
