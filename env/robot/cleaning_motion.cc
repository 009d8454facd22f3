#include "env/robot/cleaning_motion.h"

#include "env/core/check.h"

namespace cleanarena::robot {

CleaningMotion MakeCleaningMotion(const core::Scenario& s) {
  CleaningMotion m;
  m.approach_height_m = s.arm().approach_height_m();
  m.working_height_m = s.vacuum().working_height_m();
  m.travel_speed_mps = s.arm().travel_speed_mps();
  m.clean_speed_mps = s.arm().clean_speed_mps();
  m.pattern = s.arm().pattern();
  m.passes = s.arm().passes();
  return m;
}

ToolPath CleanCellPath(const Eigen::Isometry3d& X_BT, const core::CellGrid& grid, int cell,
                       const CleaningMotion& motion) {
  CLEANARENA_CHECK(cell >= 0 && cell < grid.num_cells());
  const core::Vec2 c = grid.Centre(cell);
  const double half = grid.cell_size_m() * motion.coverage / 2;
  const Eigen::Vector3d z_down = -X_BT.linear().col(2);
  ToolPath path;
  auto add = [&](double x_T, double y_T, double height, double speed, bool vacuum) {
    Waypoint w;
    w.p_BTool = X_BT * Eigen::Vector3d(c.x + x_T, c.y + y_T, height);
    w.z_BTool = z_down;
    w.speed_mps = speed;
    w.vacuum_on = vacuum;
    path.waypoints.push_back(w);
  };
  const double work = motion.working_height_m, clean = motion.clean_speed_mps;
  const int passes = std::max(1, motion.passes);
  // the pattern's first point, then travel there high, descend with the vacuum on
  std::vector<std::pair<double, double>> pattern;
  if (motion.pattern == v1::SPIRAL) {
    for (int loop = 0; loop < passes; ++loop) {
      const double r = half * (passes - loop) / passes;
      pattern.insert(pattern.end(), {{-r, -r}, {r, -r}, {r, r}, {-r, r}});
    }
    pattern.push_back({0.0, 0.0});
  } else {
    for (int i = 0; i < passes; ++i) {
      const double y = passes == 1 ? 0.0 : -half + 2 * half * i / (passes - 1);
      const double x0 = i % 2 == 0 ? -half : half;
      pattern.push_back({x0, y});
      pattern.push_back({-x0, y});
    }
  }
  add(pattern.front().first, pattern.front().second, motion.approach_height_m,
      motion.travel_speed_mps, false);
  add(pattern.front().first, pattern.front().second, work, clean, true);
  for (size_t i = 1; i < pattern.size(); ++i) add(pattern[i].first, pattern[i].second, work, clean, true);
  add(pattern.back().first, pattern.back().second, motion.approach_height_m, clean, true);
  return path;
}

}  // namespace cleanarena::robot
