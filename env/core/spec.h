#pragma once

/// What an environment offers an agent: its spaces with dtype, shape and bounds
/// (Gymnasium's Box and Discrete), the grid geometry and the reward's form.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "env/core/cell_grid.h"

namespace cleanarena::core {

enum class DType : uint8_t { kUInt8, kInt32, kFloat32, kFloat64 };

/// "uint8", "int32", "float32", "float64" (numpy's names).
std::string_view DTypeName(DType dtype);

/// Size of one element, bytes.
int DTypeSize(DType dtype);

/// A box of values of one dtype and shape, every element in [low, high] (Gymnasium's Box).
struct BoxSpace {
  DType dtype = DType::kFloat32;
  std::vector<int64_t> shape;  // empty: a scalar
  double low = 0.0;
  double high = 1.0;

  int64_t num_elements() const;
};

/// The integers [0, n) (Gymnasium's Discrete); which of them are allowed at a step is
/// given by Info::action_mask.
struct DiscreteSpace {
  int64_t n = 1;
};

struct Spec {
  std::string scenario;  // scenario name
  std::string fidelity;  // "grid" (GridEnv) or "physics" (CleaningEnv)
  CellGrid grid{1, 1, 0.03};
  int num_classes = 0;   // k
  int max_actions = 0;   // episode truncated after this many actions
  double reward_alpha = 0.5;  // the env's α of eq. 5

  /// Actions 0..n-1 clean a cell; action n is STOP. n = grid.num_cells().
  DiscreteSpace action;
  /// Observation parts.
  BoxSpace class_probs;  // float32 [n, k], P(s_i = j), rows sum to 1
  BoxSpace tool_cell;    // int32 scalar, [0, n-1]
  BoxSpace observed;     // uint8 [n], 1 = the cell was seen in this observation
  std::optional<BoxSpace> rgb;    // uint8 [H, W, 3], when the env renders images
  std::optional<BoxSpace> depth;  // float32 [H, W], metres along the optical axis

  /// Bounds of the reward of one action (eq. 5).
  double reward_low = 0.0;
  double reward_high = 1.0;

  int num_cells() const { return grid.num_cells(); }
  int stop_action() const { return grid.num_cells(); }
};

/// The Spec of the MDP part shared by every fidelity: spaces for a grid of k classes.
Spec MakeSpec(std::string scenario, std::string fidelity, const CellGrid& grid, int num_classes,
              int max_actions, double reward_alpha);

}  // namespace cleanarena::core

namespace cleanarena::core {
struct Observation;

/// Checks that an observation has the spec's shapes and every element inside its bounds
/// (class rows summing to 1 within 1e-4). Returns "" when it does, else what is wrong.
std::string CheckObservation(const Spec& spec, const Observation& observation);

}  // namespace cleanarena::core
