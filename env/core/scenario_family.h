#pragma once

/// Scenarios drawn from a seed, for trying agents on tables no constant was tuned on:
/// GenerateTable (`cleanarena scenarios --generate`) varies one table's colours and debris;
/// a ScenarioFamily (schema: proto/cleanarena/v1/scenario.proto; shipped ones in
/// scenarios/families/, docs/scenarios.md#families) declares what varies and how far, with a
/// fixed train/test split of its seeds (`cleanarena scenarios --family`, `tournament --family`).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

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

using Family = cleanarena::v1::ScenarioFamily;

/// The two fixed parts of a family's seeds: train [0, train_seeds), test [train_seeds,
/// train_seeds + test_seeds).
enum class Split { kTrain, kTest };
std::string_view SplitName(Split split);
/// "train" or "test"; throws std::invalid_argument naming the allowed values.
Split ParseSplit(std::string_view name);
/// The split's first seed and how many it holds.
struct SeedRange {
  uint64_t first = 0;
  uint64_t count = 0;
};
SeedRange SplitSeeds(const Family& family, Split split);

/// Throws std::invalid_argument listing every invalid field (an interval outside its allowed
/// range or with min > max, an unknown base, a name that is not a file stem), prefixed with the
/// family's name; then draws the first 8 scenarios of each split and validates them, so that a
/// family whose ranges make invalid tables (a grid off the table, colours that cannot be kept
/// apart) is refused when it is loaded, not mid-tournament.
void ValidateFamily(const Family& family);
/// Parses and validates text-format protobuf (origin names it in messages).
Family ParseFamily(const std::string& text, const std::string& origin);
/// By name (in FamilyDir()) or by path (anything with a '/' or ending in ".textproto"); an
/// unnamed family takes the file's stem.
Family LoadFamily(const std::string& name_or_path);
/// Where named families live: ScenarioDir()/families.
std::string FamilyDir();
/// Names of the families in FamilyDir(), sorted.
std::vector<std::string> ListFamilies();

/// Scenario `seed` of the family, named "<family>-<seed>": the base scenario with what the
/// family varies drawn from its intervals (an interval left unset keeps the base's value).
/// Deterministic in (family, seed); valid (ValidateScenario). Throws std::invalid_argument for
/// a seed outside both splits.
Scenario GenerateFromFamily(const Family& family, uint64_t seed);

}  // namespace cleanarena::core
