#pragma once

/// Paper §III.B step 1 on any RgbdFrame (simulated or real): depth → point cloud in the base
/// frame → the dominant plane whose normal is near "up" (RANSAC, then a least-squares refit)
/// → its inliers → their convex hull → the minimal enclosing rectangle = the surface to clean.

#include <Eigen/Geometry>
#include <array>
#include <cstdint>

#include "env/robot/rgbd_frame.h"

namespace cleanarena::perception {

struct TableEstimate {
  /// The detected table frame in B: origin at the rectangle's centre on the plane, z the
  /// plane normal (up), x along the rectangle's shorter side, pointing away from B's origin.
  Eigen::Isometry3d X_BT = Eigen::Isometry3d::Identity();
  double size_x_m = 0.0;  // rectangle extent along x (the shorter side)
  double size_y_m = 0.0;
  std::array<Eigen::Vector3d, 4> corners_B;  // rectangle corners, B
  int inliers = 0;        // pixels on the plane
};

struct TableDetectorOptions {
  double max_tilt_deg = 20.0;        // plane normal within this of B's +z
  double inlier_distance_m = 0.006;  // a point within this of the plane is on it
  int ransac_iterations = 300;
  int sample_stride = 4;             // RANSAC uses every stride-th pixel in both directions
  int min_inliers = 500;             // fewer: "no plane in view"
  uint64_t seed = 0;                 // RANSAC's generator
};

/// Throws std::invalid_argument for malformed frames (empty, sizes not matching the
/// intrinsics, non-finite depth or pose) and when no plane is in view.
TableEstimate DetectTable(const robot::RgbdFrame& frame, const TableDetectorOptions& options = {});

/// Checks a frame's shape and values; "" when fine, else what is wrong.
std::string CheckFrame(const robot::RgbdFrame& frame);

}  // namespace cleanarena::perception
