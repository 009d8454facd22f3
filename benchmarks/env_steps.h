#pragma once

/// The CleaningEnv step loop the benchmarks share: the same walk over the table's cells and the
/// same episode handling in ours and floor (resets paused out of the timing).

#include <benchmark/benchmark.h>

#include <cstdint>

#include "env/core/env.h"
#include "env/core/scenario.h"

namespace cleanarena::bench {

/// The default scenario with episodes of 40 actions: the one every CleaningEnv step benchmark walks.
inline core::Scenario StepScenario() {
  core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  s.mutable_mdp()->set_max_actions(40);
  return s;
}

/// A walk over the default table's 135 cells.
inline int NextCell(int i) { return (i * 37 + 11) % 135; }

/// One env step per iteration along NextCell; an ended episode is reset untimed. Counter
/// sim_s_per_action: the robot's own seconds an action took (info.action_seconds; 0 for an env
/// without a clock), which a faster simulation must not change.
inline void StepEpisodes(benchmark::State& state, core::Env& env) {
  env.Reset(0);
  int i = 0;
  uint64_t episode = 0;
  double sim_s = 0.0;
  for (auto _ : state) {
    if (!env.episode_running()) {
      state.PauseTiming();
      env.Reset(++episode);
      state.ResumeTiming();
    }
    const core::StepResult& r = env.Step({NextCell(i++)});
    sim_s += r.info.action_seconds;
    benchmark::DoNotOptimize(r.reward);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["sim_s_per_action"] = benchmark::Counter(sim_s / static_cast<double>(state.iterations()), benchmark::Counter::kAvgThreads);
}

}  // namespace cleanarena::bench
