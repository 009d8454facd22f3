#pragma once

/// The camera model of the renderer: intrinsics and the camera pose in the robot base frame,
/// made from a scenario's camera fields.

#include <Eigen/Geometry>

#include "env/core/scenario.h"
#include "env/robot/rgbd_frame.h"

namespace cleanarena::render {

struct CameraModel {
  robot::CameraIntrinsics intrinsics;
  Eigen::Isometry3d X_BC = Eigen::Isometry3d::Identity();  // C: x right, y down, z forward
  double near_m = 0.05;  // clipping planes along C's z, metres
  double far_m = 5.0;
};

/// A camera at eye_*, looking at target_*, with B's z axis up in the image; square pixels
/// from fov_y_deg; principal point at the image centre.
CameraModel MakeCamera(const v1::Camera& camera);

}  // namespace cleanarena::render
