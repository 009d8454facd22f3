#pragma once

/// The robot seam (docs/architecture.md#the-seams): what a physical robot offers the env. SimRobot
/// (Bullet and the EGL renderer) and RemoteRobot (a driver over gRPC) implement it, so that
/// CleaningEnv and every agent above it run unchanged in simulation and on hardware. Expected
/// failures are values (ExecStatus), never exceptions through a control loop.

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "env/robot/rgbd_frame.h"
#include "env/robot/tool_path.h"

namespace cleanarena::robot {

struct RobotStatus {
  bool ready = true;        // accepts paths
  bool estopped = false;    // a latched stop: only ClearStop() clears it, never Reset()
  std::string fault;        // "" when none
  Eigen::Isometry3d X_BTool = Eigen::Isometry3d::Identity();  // tool pose now, base frame
  double time_s = 0.0;      // robot clock, seconds
};

/// Ground truth for evaluation only, from a robot that knows it (the simulator; a real robot
/// does not). Never an input to perception or to an agent's choices.
struct EvalTruth {
  /// A debris body on the table: centre in the base frame (m) and its footprint area (m²).
  struct Body {
    Eigen::Vector3d p_B = Eigen::Vector3d::Zero();
    double area_m2 = 0.0;
  };
  std::vector<Body> on_table;
  double dirt_fraction = 0.0;  // dirt not removed (on the table or fallen) / dirt at reset, [0, 1]
  double fallen_fraction = 0.0;  // of it, fallen off the table / dirt at reset, [0, dirt_fraction]
  bool table_clean = false;    // no debris on the table
  /// The true surface class of each pixel of the last captured frame, as 1 + the scenario's
  /// class index (0: background, 255: the arm), row-major at the camera's size; null where the
  /// robot has no such image (hardware). Valid until the robot's next Capture.
  const std::vector<uint8_t>* labels = nullptr;
};

/// The optional interface behind which a robot offers EvalTruth (docs/architecture.md#the-seams).
class GroundTruthSource {
 public:
  virtual ~GroundTruthSource() = default;
  /// Fails (a value, not an exception) when the truth cannot be read now (a remote driver gone).
  virtual ExecStatus Truth(EvalTruth& truth) const = 0;
};

class Robot {
 public:
  virtual ~Robot() = default;

  /// Starts an episode. In simulation the world is rebuilt from `seed`; a real robot homes the
  /// arm and starts from the table as it is (the seed seeds only cleanarena's own randomness).
  /// A latched stop or fault is never cleared here: Reset fails while one is latched.
  virtual ExecStatus Reset(uint64_t seed) = 0;

  /// One RGB-D frame as the robot's camera sees it now, into `frame`.
  virtual ExecStatus Capture(RgbdFrame& frame) = 0;

  /// Executes a tool path (waypoints in the base frame); returns how it ended.
  virtual ExecStatus Execute(const ToolPath& path) = 0;

  /// Moves the arm out of the camera's view (for unoccluded captures).
  virtual ExecStatus Retract() = 0;

  /// Execute(path) and, once it ended ok, Retract(), into `retract` (left as it is when the
  /// path did not end ok): one command where the robot can make it one (RemoteRobot: one
  /// driver call, not two). Returns the path's status.
  virtual ExecStatus ExecuteThenRetract(const ToolPath& path, ExecStatus& retract) {
    ExecStatus st = Execute(path);
    if (st.ok()) retract = Retract();
    return st;
  }

  /// Stops any motion and latches the robot stopped. Idempotent.
  virtual void Stop() = 0;

  /// The explicit call that clears a latched stop or fault (an operator's decision).
  virtual ExecStatus ClearStop() = 0;

  virtual RobotStatus Status() const = 0;

  /// The table the env detected: frame T (origin at the top's centre, z up) in B, and its
  /// extents (m). Called after each Reset's detection; a robot may bound its motion by it
  /// (RemoteRobot's safety layer does). The simulator needs nothing from it.
  virtual void SetTable(const Eigen::Isometry3d& /*X_BT*/, double /*size_x_m*/, double /*size_y_m*/) {}

  /// Evaluation-only ground truth, where the robot has it (a simulator); nullptr on hardware.
  virtual const GroundTruthSource* ground_truth() const { return nullptr; }

  /// A fingerprint of the whole robot and world state (core::StateHasher), where the robot can
  /// see all of it: a simulator. nullopt on hardware.
  virtual std::optional<uint64_t> StateHash() const { return std::nullopt; }
};

}  // namespace cleanarena::robot
