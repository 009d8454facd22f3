#pragma once

/// What the env asks a robot to do: a tool path of Cartesian waypoints in the robot base frame, and
/// how its execution ended (docs/architecture.md#the-seams). Shared by the simulated and the real
/// robot.

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace cleanarena::robot {

/// One point of a tool path. The tool (nozzle mouth centre) moves in a straight line from the
/// previous point to p_BTool at speed_mps, with its axis along z_BTool (unit, pointing out of
/// the mouth: down onto the surface); the vacuum is on during that segment when vacuum_on.
struct Waypoint {
  Eigen::Vector3d p_BTool = Eigen::Vector3d::Zero();   // metres, base frame B
  Eigen::Vector3d z_BTool = -Eigen::Vector3d::UnitZ(); // unit, base frame B
  double speed_mps = 0.1;                               // (0, max speed]
  bool vacuum_on = false;
};

struct ToolPath {
  std::vector<Waypoint> waypoints;
};

/// The outcome of executing a path. Expected failures are values, never exceptions.
struct ExecStatus {
  enum class Code {
    kOk,           // every waypoint reached
    kInvalidPath,  // rejected before moving: empty, non-finite, bad speed or axis
    kUnreachable,  // rejected before moving: a waypoint is outside the arm's reach or limits
    kStopped,      // Stop() or a latched e-stop ended it
    kFault,        // the robot reported a fault; it is latched in a safe stopped state
  };
  Code code = Code::kOk;
  std::string message;
  double seconds = 0.0;     // time the execution took (simulated or wall), seconds
  int waypoints_done = 0;

  bool ok() const { return code == Code::kOk; }
};

std::string_view ExecCodeName(ExecStatus::Code code);

/// "" when the path is well-formed (non-empty, finite, unit axes, speeds in (0, max_speed_mps]),
/// else what is wrong, naming the waypoint and field.
std::string ValidateToolPath(const ToolPath& path, double max_speed_mps);

}  // namespace cleanarena::robot
