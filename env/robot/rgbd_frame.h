#pragma once

/// One camera frame as a robot delivers it (simulated or real): colour, depth in metres,
/// the pinhole intrinsics and the camera pose in the robot base frame.

#include <Eigen/Geometry>

#include "env/core/step.h"

namespace cleanarena::robot {

/// Pinhole intrinsics, pixels. Pixel (u, v) covers [u, u + 1) x [v, v + 1); a point
/// (x, y, z) in the camera frame C (x right, y down, z forward: OpenCV's convention) projects
/// to (fx x / z + cx, fy y / z + cy).
struct CameraIntrinsics {
  int width = 0;
  int height = 0;
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
};

struct RgbdFrame {
  core::Image<uint8_t> rgb;   // height x width x 3, sRGB
  core::Image<float> depth;   // height x width, metres along C's z; 0 = no measurement
  CameraIntrinsics intrinsics;
  Eigen::Isometry3d X_BC = Eigen::Isometry3d::Identity();  // camera frame C in base frame B
  double timestamp_s = 0.0;   // capture time (simulated or wall clock), seconds
};

}  // namespace cleanarena::robot
