#include "env/core/spec.h"

#include <utility>

namespace cleanarena::core {

std::string_view DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kUInt8:
      return "uint8";
    case DType::kInt32:
      return "int32";
    case DType::kFloat32:
      return "float32";
    case DType::kFloat64:
      return "float64";
  }
  return "unknown";
}

int DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kUInt8:
      return 1;
    case DType::kInt32:
    case DType::kFloat32:
      return 4;
    case DType::kFloat64:
      return 8;
  }
  return 0;
}

int64_t BoxSpace::num_elements() const {
  int64_t count = 1;
  for (int64_t d : shape) count *= d;
  return count;
}

Spec MakeSpec(std::string scenario, std::string fidelity, const CellGrid& grid, int num_classes,
              int max_actions, double reward_alpha) {
  Spec spec;
  spec.scenario = std::move(scenario);
  spec.fidelity = std::move(fidelity);
  spec.grid = grid;
  spec.num_classes = num_classes;
  spec.max_actions = max_actions;
  spec.reward_alpha = reward_alpha;
  const int64_t n = grid.num_cells();
  spec.action = {n + 1};
  spec.class_probs = {DType::kFloat32, {n, num_classes}, 0.0, 1.0};
  spec.tool_cell = {DType::kInt32, {}, 0.0, static_cast<double>(n - 1)};
  spec.observed = {DType::kUInt8, {n}, 0.0, 1.0};
  // eq. 5: the clean term is in [0, α], the travel term in [-(1-α) d_max, 0]
  spec.reward_low = -(1.0 - reward_alpha) * grid.MaxDistance();
  spec.reward_high = reward_alpha;
  return spec;
}

}  // namespace cleanarena::core

#include <cmath>
#include <sstream>

#include "env/core/step.h"

namespace cleanarena::core {

std::string CheckObservation(const Spec& spec, const Observation& obs) {
  std::ostringstream why;
  const int n = spec.num_cells();
  const int k = spec.num_classes;
  if (static_cast<int64_t>(obs.class_probs.size()) != spec.class_probs.num_elements()) {
    why << "class_probs has " << obs.class_probs.size() << " elements, spec says "
        << spec.class_probs.num_elements();
    return why.str();
  }
  for (int i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int j = 0; j < k; ++j) {
      const float p = obs.class_probs[static_cast<size_t>(i * k + j)];
      if (!(p >= spec.class_probs.low && p <= spec.class_probs.high)) {
        why << "class_probs[" << i << "][" << j << "] = " << p << " outside ["
            << spec.class_probs.low << ", " << spec.class_probs.high << "]";
        return why.str();
      }
      sum += p;
    }
    if (std::abs(sum - 1.0) > 1e-4) {
      why << "class_probs[" << i << "] sums to " << sum << ", not 1";
      return why.str();
    }
  }
  if (obs.tool_cell < spec.tool_cell.low || obs.tool_cell > spec.tool_cell.high) {
    why << "tool_cell = " << obs.tool_cell << " outside [" << spec.tool_cell.low << ", "
        << spec.tool_cell.high << "]";
    return why.str();
  }
  if (static_cast<int>(obs.observed.size()) != n) {
    why << "observed has " << obs.observed.size() << " elements, spec says " << n;
    return why.str();
  }
  for (int i = 0; i < n; ++i) {
    if (obs.observed[static_cast<size_t>(i)] > 1) {
      why << "observed[" << i << "] = " << int{obs.observed[static_cast<size_t>(i)]}
          << " outside [0, 1]";
      return why.str();
    }
  }
  if (spec.rgb && !obs.rgb.empty()) {
    const auto& s = spec.rgb->shape;
    if (obs.rgb.height != s[0] || obs.rgb.width != s[1] || obs.rgb.channels != 3) {
      why << "rgb is " << obs.rgb.height << "x" << obs.rgb.width << "x" << obs.rgb.channels
          << ", spec says " << s[0] << "x" << s[1] << "x3";
      return why.str();
    }
  }
  return "";
}

}  // namespace cleanarena::core
