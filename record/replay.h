#pragma once

/// Verified replay (docs/recording.md#replay): a recorded episode's actions re-taken on an env
/// rebuilt from the record, every step compared with what was recorded — bit for bit, since
/// the env promises the same trajectory for the same binary, CPU features, seed and actions.

#include <cstddef>
#include <string>

#include "env/core/env.h"
#include "record/recording.h"

namespace cleanarena::record {

struct ReplayResult {
  bool equal = false;
  /// The first observation that differs: 0 the one after reset, t + 1 the one after action t.
  int step = -1;
  std::string field;   // what differs there ("obs/class_probs", "rewards", "states", ...)
  std::string detail;  // recorded against replayed
  size_t steps = 0;    // steps re-taken
  bool states_compared = false;  // both the record and the env have state fingerprints
  double step_seconds = 0.0;      // wall-clock seconds of the re-taken steps (Reset excluded, as
                                  // in the record's wall_s)
};

/// Resets `env` with the trace's seed, re-takes its actions and compares each step with the
/// record; stops at the first difference. An action the replayed env refuses is a difference.
ReplayResult Replay(core::Env& env, const Trace& trace);

}  // namespace cleanarena::record
