#pragma once

/// The robot seam (docs/architecture.md#the-seams): what a physical robot offers the env. SimRobot
/// (Bullet and the EGL renderer) and RemoteRobot (a driver over gRPC) implement it, so that
/// CleaningEnv and every agent above it run unchanged in simulation and on hardware. Expected
/// failures are values (ExecStatus), never exceptions through a control loop.

#include <Eigen/Geometry>
#include <string>

#include "env/robot/rgbd_frame.h"
#include "env/robot/tool_path.h"

namespace cleanarena::robot {

struct RobotStatus {
  bool ready = true;        // accepts paths
  bool estopped = false;    // a latched stop: Reset (sim) or an operator (real) clears it
  std::string fault;        // "" when none
  Eigen::Isometry3d X_BTool = Eigen::Isometry3d::Identity();  // tool pose now, base frame
  double time_s = 0.0;      // robot clock, seconds
};

class Robot {
 public:
  virtual ~Robot() = default;

  /// One RGB-D frame as the robot's camera sees it now.
  virtual RgbdFrame Capture() = 0;

  /// Executes a tool path (waypoints in the base frame); returns how it ended.
  virtual ExecStatus Execute(const ToolPath& path) = 0;

  /// Moves the arm out of the camera's view (for unoccluded captures).
  virtual ExecStatus Retract() = 0;

  /// Stops any motion and latches the robot stopped until it is reset.
  virtual void Stop() = 0;

  virtual RobotStatus Status() const = 0;
};

}  // namespace cleanarena::robot
