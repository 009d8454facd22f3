#pragma once

/// Tables generated from a seed, for trying agents on tables no constant was tuned on
/// (`cleanarena scenarios --generate`, tests/agents/generated_tables_test.cc).

#include <cstdint>

#include "env/core/scenario.h"

namespace cleanarena::core {

/// A table drawn from `seed` on `base`'s geometry (grid, table, stains, camera, arm): every
/// class colour uniform in RGB; the first debris kind scaled by 0.45–1.5 in x and y; 2–4
/// clusters of it anywhere on the central 0.24 m × 0.40 m (6–26 of the base size's worth of
/// dirt each, spread 6–15 mm); on GridEnv, a clean leaves 5–25 % of its pixels dirty and reveals
/// 0–10 % as the first class that is neither the table's nor the dirt's, and the observation
/// noise is 0–3 %. Deterministic in the seed; named "<base>-gen-<seed>", and valid
/// (ValidateScenario). Throws std::invalid_argument when `base` has no debris kind.
Scenario GenerateTable(const Scenario& base, uint64_t seed);

}  // namespace cleanarena::core
