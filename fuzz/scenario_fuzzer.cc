// Fuzz target: scenario text and bytes from outside (files, CreateSession's inline scenario)
// through parsing, validation and, when valid, a GridEnv episode's first steps. Any input must
// end in a clean std::invalid_argument or an env that steps; a crash, a sanitizer report, a
// hang or a leak is a finding (docs/protocol.md#admission).
//   scripts/dev fuzz [seconds]   libFuzzer, clang 14, ASan + UBSan
//   ctest -R fuzz.               replays fuzz/corpus and the shipped scenarios (any compiler)
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace {

void Run(const cleanarena::core::Scenario& s) {
  // bounded work per input: the env is built only for grids a fuzzer can step quickly
  if (int64_t{s.grid().rows()} * s.grid().cols() * s.grid_fidelity().pixels_per_cell() > 2000000) return;
  cleanarena::env::GridEnv env(s);
  env.Reset(1);
  for (int i = 0; i < 4 && env.episode_running(); ++i) env.Step({(i * 7) % (env.spec().num_cells() + 1)});
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {  // as a scenario file
    Run(cleanarena::core::ParseScenario(bytes, "fuzz"));
  } catch (const std::invalid_argument&) {
  }
  cleanarena::core::Scenario s;  // as an inline scenario off the wire
  if (s.ParseFromString(bytes)) {
    try {
      cleanarena::core::ValidateScenario(s);
      Run(s);
    } catch (const std::invalid_argument&) {
    }
  }
  return 0;
}
