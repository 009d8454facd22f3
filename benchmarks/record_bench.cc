// Recording (docs/recording.md) against the same episodes unrecorded, in the same run: each
// iteration runs one episode plain and the same seed recorded (episode file written, compressed),
// order alternating, and reports their mean times and ratio (goal: <= 1.05 without frames).
// Episodes of the transition-learner on GridEnv (a tournament's cost), of the cheapest agent
// (boustrophedon: recording's worst case, the env's own step ~0.1 us), and on the physics env
// with and without the 640x480 frames. And replay: the steps re-taken against the recorded run.

#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "env/sim/sim_env.h"
#include "record/recording.h"
#include "record/replay.h"

namespace cleanarena {
namespace {

namespace fs = std::filesystem;

std::string Scratch() {
  const fs::path dir = fs::temp_directory_path() / ("cleanarena_record_bench_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return (dir / "episode.hdf5").string();
}

template <typename MakeAgent>
void Paired(benchmark::State& state, core::Env& env, MakeAgent make_agent, bool frames) {
  const std::string path = Scratch();
  const std::string args = record::EnvArgsJson(env.spec().scenario, "", env.spec().fidelity, "retract");
  double ms[2] = {0.0, 0.0};
  uint64_t seed = 0, steps = 0;
  for (auto _ : state) {
    for (int k = 0; k < 2; ++k) {
      const bool recorded = (seed + static_cast<uint64_t>(k)) % 2 == 1;
      auto agent = make_agent();
      record::RecordOptions ro;
      ro.frames = frames;
      record::EpisodeRecorder recorder(path, args, ro);
      const auto t0 = std::chrono::steady_clock::now();
      const agents::EpisodeRecord r = agents::RunEpisode(env, *agent, seed, recorded ? &recorder : nullptr);
      ms[recorded] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (recorded) steps += r.actions.size();
    }
    ++seed;
  }
  fs::remove_all(fs::path(path).parent_path());
  const double n = static_cast<double>(state.iterations());
  state.counters["plain_ms"] = ms[0] / n;
  state.counters["recorded_ms"] = ms[1] / n;
  state.counters["ratio"] = ms[1] / ms[0];
  state.counters["recorded_us_per_step"] = 1e3 * (ms[1] - ms[0]) / static_cast<double>(std::max<uint64_t>(steps, 1));
}

core::Scenario Limited(int max_actions) {
  core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  s.mutable_mdp()->set_max_actions(max_actions);
  return s;
}

void GridLearner(benchmark::State& state) {
  env::GridEnv env(Limited(200));
  Paired(state, env, [] { return std::make_unique<agents::TransitionLearner>(); }, false);
}

void GridBoustrophedon(benchmark::State& state) {
  env::GridEnv env(Limited(200));
  Paired(state, env, [] { return std::make_unique<agents::Boustrophedon>(); }, false);
}

void Physics(benchmark::State& state) {
  auto env = sim::MakeSimCleaningEnv(Limited(4));
  Paired(state, *env, [] { return std::make_unique<agents::TransitionLearner>(); }, state.range(0) != 0);
}

// Replay of a recorded learner episode on GridEnv: the steps alone, against the recorded run's
// (agent included, which replay does not run).
void ReplayGrid(benchmark::State& state) {
  env::GridEnv env(Limited(200));
  const std::string path = Scratch();
  {
    agents::TransitionLearner learner;
    record::EpisodeRecorder recorder(path, record::EnvArgsJson("paper-env-1", "", "grid", "retract"));
    agents::RunEpisode(env, learner, 0, &recorder);
  }
  const record::Trace trace = record::ReadDemo(path, "demo_0");
  double replay_s = 0.0;
  for (auto _ : state) {
    const record::ReplayResult r = record::Replay(env, trace);
    if (!r.equal) state.SkipWithError("the replay diverged");
    replay_s += r.step_seconds;
  }
  fs::remove_all(fs::path(path).parent_path());
  state.counters["replay_ms"] = 1e3 * replay_s / static_cast<double>(state.iterations());
  state.counters["recorded_ms"] = 1e3 * trace.wall_s;
  state.counters["speedup"] = trace.wall_s * static_cast<double>(state.iterations()) / replay_s;
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  benchmark::RegisterBenchmark("record_grid_learner/paired", GridLearner)->Unit(benchmark::kMillisecond)->MinTime(5.0)->UseRealTime();
  benchmark::RegisterBenchmark("record_grid_boustrophedon/paired", GridBoustrophedon)->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();
  benchmark::RegisterBenchmark("record_physics/paired", Physics)->Arg(0)->Arg(1)->ArgName("frames")->Unit(benchmark::kMillisecond)
      ->MinTime(8.0)->UseRealTime();
  benchmark::RegisterBenchmark("replay_grid_learner", ReplayGrid)->Unit(benchmark::kMillisecond)->MinTime(1.0)->UseRealTime();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
