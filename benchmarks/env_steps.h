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

/// One env step per iteration along NextCell; an ended episode is reset untimed.
inline void StepEpisodes(benchmark::State& state, core::Env& env) {
  env.Reset(0);
  int i = 0;
  uint64_t episode = 0;
  for (auto _ : state) {
    if (!env.episode_running()) {
      state.PauseTiming();
      env.Reset(++episode);
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(env.Step({NextCell(i++)}).reward);
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace cleanarena::bench
