// Fuzz target: scenario-family text from outside (families/*.textproto, `--family FILE`) through
// parsing, validation (which draws the first scenarios of each split) and, when valid, a few
// more draws of each split. Any input must end in a clean std::invalid_argument or valid
// scenarios; a crash, a sanitizer report, a hang or a leak is a finding
// (docs/scenarios.md#families).
//   scripts/dev fuzz [seconds]   libFuzzer, clang 14, ASan + UBSan
//   ctest -R fuzz.               replays fuzz/corpus/family and the shipped families (any compiler)
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "env/core/scenario.h"
#include "env/core/scenario_family.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cleanarena::core;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const Family f = ParseFamily(bytes, "fuzz");
    for (const Split split : {Split::kTrain, Split::kTest}) {
      const SeedRange seeds = SplitSeeds(f, split);
      // past the 8 validation drew: every scenario drawn is valid, or the draw says why
      for (uint64_t i = 8; i < 12 && i < seeds.count; ++i) ValidateScenario(GenerateFromFamily(f, seeds.first + i));
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
