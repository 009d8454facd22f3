#pragma once

/// The safety layer every command passes before it leaves the process for a robot driver
/// (docs/robot-driver.md#safety). It is the client's own check, inside the limits the driver
/// states and never looser: a path that fails it is rejected with the reason and nothing is
/// sent.

#include <Eigen/Geometry>
#include <optional>
#include <string>

#include "env/robot/tool_path.h"

namespace cleanarena::driver {

struct SafetyLimits {
  double max_tool_speed_mps = 0.25;  // (0, driver's max]
  double table_margin_m = 0.05;      // the box: the detected table plus this, in its plane
  double max_height_m = 0.60;        // the box's top above the table surface
  double below_surface_m = 0.005;    // how far under the detected surface the mouth may go
  double min_clearance_m = 0.02;     // above the surface, for waypoints with the vacuum off
  double max_path_length_m = 3.0;    // from the tool's pose, through every waypoint
  int max_waypoints = 256;
};

/// An axis-aligned box in the base frame B (m).
struct Box {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(-1e9);
  Eigen::Vector3d max = Eigen::Vector3d::Constant(1e9);
  bool Contains(const Eigen::Vector3d& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
};

/// The detected table: frame T in B, extents (m).
struct TableBox {
  Eigen::Isometry3d X_BT = Eigen::Isometry3d::Identity();
  double size_x_m = 0.0;
  double size_y_m = 0.0;
};

/// Throws std::invalid_argument naming the field when the limits themselves are unusable.
void ValidateLimits(const SafetyLimits& limits);

/// "" when `path`, starting from the tool at p_start_B, may be sent: well-formed, at most
/// max_waypoints, speeds within the cap (and the driver's), inside the driver's box and — once
/// a table is known — inside the table box, above the surface, clear of it where the vacuum is
/// off, and no longer than max_path_length_m. Otherwise what is wrong, naming the waypoint,
/// the field, its value and what is allowed.
std::string CheckPath(const robot::ToolPath& path, const Eigen::Vector3d& p_start_B, const SafetyLimits& limits,
                      double driver_max_speed_mps, const Box& driver_box, const std::optional<TableBox>& table);

}  // namespace cleanarena::driver
