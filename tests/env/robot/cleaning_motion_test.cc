#include "env/robot/cleaning_motion.h"

#include <gtest/gtest.h>

#include <cmath>

#include "env/core/scenario.h"

namespace cleanarena::robot {
namespace {

TEST(CleaningMotionTest, ZigZagCoversTheCellAtWorkingHeight) {
  const core::Scenario s = core::LoadScenario("paper-env-1");
  const core::CellGrid grid = core::MakeCellGrid(s);
  Eigen::Isometry3d X_BT = Eigen::Isometry3d::Identity();
  X_BT.translation() = Eigen::Vector3d(0.55, 0.0, 0.75);
  const CleaningMotion m = MakeCleaningMotion(s);
  const ToolPath path = CleanCellPath(X_BT, grid, 40, m);
  ASSERT_EQ(ValidateToolPath(path, 2.0), "");
  const core::Vec2 c = grid.Centre(40);
  // approach high with the vacuum off, then down, a zig-zag, and up again
  EXPECT_FALSE(path.waypoints.front().vacuum_on);
  EXPECT_NEAR(path.waypoints.front().p_BTool.z(), 0.75 + m.approach_height_m, 1e-12);
  EXPECT_NEAR(path.waypoints.back().p_BTool.z(), 0.75 + m.approach_height_m, 1e-12);
  double min_x = 1e9, max_x = -1e9, min_y = 1e9, max_y = -1e9;
  for (size_t i = 1; i + 1 < path.waypoints.size(); ++i) {
    const Waypoint& w = path.waypoints[i];
    EXPECT_TRUE(w.vacuum_on);
    EXPECT_NEAR(w.p_BTool.z(), 0.75 + m.working_height_m, 1e-12);
    EXPECT_DOUBLE_EQ(w.speed_mps, m.clean_speed_mps);
    EXPECT_EQ(w.z_BTool, Eigen::Vector3d(0, 0, -1));
    min_x = std::min(min_x, w.p_BTool.x() - 0.55 - c.x);
    max_x = std::max(max_x, w.p_BTool.x() - 0.55 - c.x);
    min_y = std::min(min_y, w.p_BTool.y() - c.y);
    max_y = std::max(max_y, w.p_BTool.y() - c.y);
  }
  EXPECT_NEAR(min_x, -0.01, 1e-12);
  EXPECT_NEAR(max_x, 0.01, 1e-12);
  EXPECT_NEAR(min_y, -0.01, 1e-12);
  EXPECT_NEAR(max_y, 0.01, 1e-12);
  EXPECT_EQ(path.waypoints.size(), 2u * m.passes + 2u);  // approach, descend, pattern, rise
}

TEST(CleaningMotionTest, SpiralEndsAtTheCentreAndFollowsTheTablePose) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_arm()->set_pattern(v1::SPIRAL);
  const core::CellGrid grid = core::MakeCellGrid(s);
  Eigen::Isometry3d X_BT = Eigen::Isometry3d::Identity();
  X_BT.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_BT.translation() = Eigen::Vector3d(0.5, 0.1, 0.7);
  const ToolPath path = CleanCellPath(X_BT, grid, 7, MakeCleaningMotion(s));
  const Eigen::Vector3d centre_T(grid.Centre(7).x, grid.Centre(7).y, s.vacuum().working_height_m());
  const Waypoint& last_low = path.waypoints[path.waypoints.size() - 2];
  EXPECT_LT((X_BT.inverse() * last_low.p_BTool - centre_T).norm(), 1e-12);
}

TEST(ToolPathTest, ValidationNamesTheWaypointAndField) {
  ToolPath p;
  EXPECT_EQ(ValidateToolPath(p, 1.0), "waypoints: empty path");
  p.waypoints.resize(2);
  p.waypoints[1].speed_mps = 0.0;
  EXPECT_EQ(ValidateToolPath(p, 1.0), "waypoints[1].speed_mps = 0: must be in (0, 1]");
  p.waypoints[1].speed_mps = 0.5;
  p.waypoints[0].p_BTool.x() = std::nan("");
  EXPECT_EQ(ValidateToolPath(p, 1.0), "waypoints[0].p_BTool: not finite");
  p.waypoints[0].p_BTool.x() = 0;
  p.waypoints[0].z_BTool = Eigen::Vector3d(0, 0, -2);
  EXPECT_EQ(ValidateToolPath(p, 1.0), "waypoints[0].z_BTool: must be a unit vector");
}

}  // namespace
}  // namespace cleanarena::robot
