#include "driver/safety_limits.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "env/core/errors.h"

namespace cleanarena::driver {
namespace {

std::string Vec(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

}  // namespace

void ValidateLimits(const SafetyLimits& l) {
  auto positive = [](const char* name, double v) {
    if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument(core::FieldError(name, v, "must be > 0 and finite"));
  };
  positive("max_tool_speed_mps", l.max_tool_speed_mps);
  positive("max_height_m", l.max_height_m);
  positive("max_path_length_m", l.max_path_length_m);
  if (!(l.table_margin_m >= 0 && l.table_margin_m < 1)) throw std::invalid_argument(core::FieldError("table_margin_m", l.table_margin_m, "must be in [0, 1) m"));
  if (!(l.below_surface_m >= 0 && l.below_surface_m < 0.05)) throw std::invalid_argument(core::FieldError("below_surface_m", l.below_surface_m, "must be in [0, 0.05) m"));
  if (!(l.min_clearance_m >= 0 && l.min_clearance_m < l.max_height_m)) throw std::invalid_argument(core::FieldError("min_clearance_m", l.min_clearance_m, "must be in [0, max_height_m)"));
  if (l.max_waypoints < 1 || l.max_waypoints > 100000) throw std::invalid_argument(core::FieldError("max_waypoints", l.max_waypoints, "must be in [1, 100000]"));
}

std::string CheckPath(const robot::ToolPath& path, const Eigen::Vector3d& p_start_B, const SafetyLimits& limits,
                      double driver_max_speed_mps, const Box& driver_box, const std::optional<TableBox>& table) {
  const double cap = std::min(limits.max_tool_speed_mps, driver_max_speed_mps);
  if (static_cast<int>(path.waypoints.size()) > limits.max_waypoints) {
    return core::FieldError("path.waypoints", static_cast<int64_t>(path.waypoints.size()),
                            "is more waypoints than the limit of " + std::to_string(limits.max_waypoints));
  }
  if (std::string why = robot::ValidateToolPath(path, cap); !why.empty()) return why;  // empty, NaN, speed, axis
  if (!p_start_B.allFinite()) return "the tool's pose is not finite: the robot's state cannot be trusted";
  double length = 0.0;
  Eigen::Vector3d from = p_start_B;
  for (size_t i = 0; i < path.waypoints.size(); ++i) {
    const robot::Waypoint& w = path.waypoints[i];
    const std::string name = "path.waypoints[" + std::to_string(i) + "].p_BTool";
    if (!driver_box.Contains(w.p_BTool)) {
      return name + " = " + Vec(w.p_BTool) + " m is outside the driver's workspace " + Vec(driver_box.min) + " to " +
             Vec(driver_box.max);
    }
    if (table) {
      const Eigen::Vector3d p_T = table->X_BT.inverse() * w.p_BTool;
      const double hx = table->size_x_m / 2 + limits.table_margin_m, hy = table->size_y_m / 2 + limits.table_margin_m;
      if (std::abs(p_T.x()) > hx || std::abs(p_T.y()) > hy) {
        return name + " = " + Vec(w.p_BTool) + " m is " + Vec(p_T) + " m in the table frame: outside the table plus " +
               std::to_string(limits.table_margin_m) + " m (|x| <= " + std::to_string(hx) + ", |y| <= " + std::to_string(hy) + ")";
      }
      if (p_T.z() < -limits.below_surface_m || p_T.z() > limits.max_height_m) {
        return name + " height " + std::to_string(p_T.z()) + " m above the table: must be in [" +
               std::to_string(-limits.below_surface_m) + ", " + std::to_string(limits.max_height_m) + "] m";
      }
      if (!w.vacuum_on && p_T.z() < limits.min_clearance_m) {
        return name + " height " + std::to_string(p_T.z()) + " m above the table with the vacuum off: outside cleaning " +
               "the tool keeps at least " + std::to_string(limits.min_clearance_m) + " m clear";
      }
    }
    length += (w.p_BTool - from).norm();
    from = w.p_BTool;
  }
  if (length > limits.max_path_length_m) {
    return core::FieldError("path length", length, "is longer than the limit of " + std::to_string(limits.max_path_length_m) + " m");
  }
  return "";
}

}  // namespace cleanarena::driver
