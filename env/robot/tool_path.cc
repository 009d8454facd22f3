#include "env/robot/tool_path.h"

#include <cmath>
#include <sstream>

namespace cleanarena::robot {

std::string_view ExecCodeName(ExecStatus::Code code) {
  switch (code) {
    case ExecStatus::Code::kOk:
      return "ok";
    case ExecStatus::Code::kInvalidPath:
      return "invalid_path";
    case ExecStatus::Code::kUnreachable:
      return "unreachable";
    case ExecStatus::Code::kStopped:
      return "stopped";
    case ExecStatus::Code::kFault:
      return "fault";
  }
  return "unknown";
}

std::string ValidateToolPath(const ToolPath& path, double max_speed_mps) {
  if (path.waypoints.empty()) return "waypoints: empty path";
  for (size_t i = 0; i < path.waypoints.size(); ++i) {
    const Waypoint& w = path.waypoints[i];
    std::ostringstream f;
    f << "waypoints[" << i << "]";
    if (!w.p_BTool.allFinite()) return f.str() + ".p_BTool: not finite";
    if (!w.z_BTool.allFinite() || std::abs(w.z_BTool.norm() - 1.0) > 1e-6) {
      return f.str() + ".z_BTool: must be a unit vector";
    }
    if (!(w.speed_mps > 0.0 && w.speed_mps <= max_speed_mps)) {
      std::ostringstream m;
      m << f.str() << ".speed_mps = " << w.speed_mps << ": must be in (0, " << max_speed_mps << "]";
      return m.str();
    }
  }
  return "";
}

}  // namespace cleanarena::robot
