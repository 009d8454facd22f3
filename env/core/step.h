#pragma once

/// The values that pass between an env and an agent: Action, Observation, Info (with the
/// privileged GroundTruth kept apart) and StepResult.

#include <cstdint>
#include <string>
#include <vector>

namespace cleanarena::core {

/// Action index: 0..n-1 moves the tool to that cell and cleans it; n (Spec::stop_action())
/// is STOP, which ends the episode (terminated).
struct Action {
  int32_t index = 0;
};

/// An image, row-major, interleaved channels.
template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<T> data;  // height * width * channels
  bool empty() const { return data.empty(); }
};

struct Observation {
  /// P(s_i = j), row-major [n][k]; each row sums to 1. For an unobserved cell, the row of
  /// its last observation.
  std::vector<float> class_probs;
  /// The cell the tool is at, [0, n-1].
  int32_t tool_cell = 0;
  /// [n]: 1 if the cell was seen in this observation, 0 if hidden (e.g. by the arm).
  std::vector<uint8_t> observed;
  /// Optional camera images; empty when the session does not render them.
  Image<uint8_t> rgb;   // 3 channels, sRGB
  Image<float> depth;   // 1 channel, metres along the optical axis
};

/// Ground truth for evaluation only: never part of what an agent may learn from. Only agents
/// that declare themselves privileged (the Oracle) read it.
struct GroundTruth {
  /// False where the env has no ground truth (a real robot): every field below is then
  /// meaningless (not "clean"), and reports show "n/a".
  bool available = true;
  /// Dirt left / dirt at reset, in [0, 1] (the quantity of the paper's Fig. 7). 0 when the
  /// scenario has no dirt.
  double dirt_fraction = 0.0;
  /// [n]: fraction of each cell's area covered by dirt, [0, 1]. Empty where the env cannot
  /// provide it (RemoteEnv: EnvService carries only dirt_fraction and table_clean).
  std::vector<float> dirt_per_cell;
  /// [k]: 1 where true class j is dirt. For perceived classes (physics fidelity): the
  /// classes matched to dirt colours. Empty where unavailable, as dirt_per_cell.
  std::vector<uint8_t> dirt_classes;
  /// Of dirt_fraction, what no clean can reach: fallen off the table, or on it outside the grid,
  /// / dirt at reset, [0, dirt_fraction]. 0 in GridEnv (its dirt is on its cells).
  double unreachable_fraction = 0.0;
  /// No dirt left on the table.
  bool table_clean = false;
  /// [k][k] row-major: the pixels whose clean outcomes this step delivered (those counted in
  /// info.cell_transitions), by *true* class before the clean and after it — the simulator's
  /// own labels, not the camera's — in the observation's class order, so that summed over an
  /// episode and normalised by rows it is the true P(j | i) the learned matrix estimates
  /// (docs/mdp.md#ground-truth-privileged). All zero on steps that delivered no outcome. Empty
  /// where the env cannot tell: a real robot, a remote env, perceived classes that do not
  /// match the scenario's one to one.
  std::vector<int32_t> true_transitions;
};

struct Info {
  /// [n + 1]: 1 where the action is allowed now (STOP always is).
  std::vector<uint8_t> action_mask;
  /// The cell acted on by the last action; -1 after reset and STOP.
  int32_t acted_cell = -1;
  /// [k][k] row-major, observed (camera, not privileged): how many of the acted cell's pixels
  /// were seen as class i before the action and as class j after it (eq. 9 counts these).
  /// All zero after reset and STOP, and when the acted cell was not observed.
  std::vector<int32_t> cell_transitions;
  /// Fraction of the acted cell's pixels whose observed class changed: [s_a != s'_a] of eq. 3.
  double changed_fraction = 0.0;
  /// Tool travel of the last action, metres (the d of eq. 5).
  double travel_m = 0.0;
  /// Seconds of (simulated or real) time the last action took; 0 in GridEnv, which has no
  /// clock.
  double action_seconds = 0.0;
  /// Actions taken in this episode so far, STOP included.
  int32_t actions_taken = 0;
  /// "" unless the robot failed (a fault, a stop, a driver gone): the episode then ended
  /// truncated, and this names the failure.
  std::string fault;
  /// Privileged: for evaluation only.
  GroundTruth privileged;
};

/// The outcome of Reset (reward 0, neither flag set) or of one Step.
struct StepResult {
  Observation observation;
  double reward = 0.0;
  bool terminated = false;  // the agent issued STOP (or the scenario ends clean episodes)
  bool truncated = false;   // max_actions reached
  Info info;

  bool done() const { return terminated || truncated; }
};

}  // namespace cleanarena::core
