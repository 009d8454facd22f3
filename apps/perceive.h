#pragma once

#include <cstdint>
#include <string>

#include "env/core/scenario.h"

namespace cleanarena::apps {

struct PerceiveOptions {
  std::string scenario = core::kDefaultScenario;
  uint64_t seed = 0;
  std::string out = "cleanarena-perceive";
};

/// Renders one frame of the scenario (arm retracted), runs table detection, EM colour classes
/// and the cell states on it, writes camera.png, table.png (Fig. 2), labels.png (each
/// grid pixel in its colour class's mean colour), histogram.png (Fig. 3)
/// and perceive.json into opt.out, and prints the JSON summary.
int RunPerceive(const PerceiveOptions& opt);

}  // namespace cleanarena::apps
