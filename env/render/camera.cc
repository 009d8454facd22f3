#include "env/render/camera.h"

#include <cmath>
#include <numbers>

namespace cleanarena::render {

CameraModel MakeCamera(const v1::Camera& c) {
  CameraModel m;
  m.intrinsics.width = c.width_px();
  m.intrinsics.height = c.height_px();
  m.intrinsics.fy = (c.height_px() / 2.0) / std::tan(c.fov_y_deg() * std::numbers::pi / 360.0);
  m.intrinsics.fx = m.intrinsics.fy;
  m.intrinsics.cx = c.width_px() / 2.0;
  m.intrinsics.cy = c.height_px() / 2.0;
  const Eigen::Vector3d eye(c.eye_x_m(), c.eye_y_m(), c.eye_z_m());
  const Eigen::Vector3d target(c.target_x_m(), c.target_y_m(), c.target_z_m());
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  if (std::abs(z.dot(up)) > 0.999) up = Eigen::Vector3d::UnitX();  // looking straight down
  const Eigen::Vector3d x = z.cross(up).normalized();  // image right
  const Eigen::Vector3d y = z.cross(x);                 // image down
  m.X_BC.linear().col(0) = x;
  m.X_BC.linear().col(1) = y;
  m.X_BC.linear().col(2) = z;
  m.X_BC.translation() = eye;
  return m;
}

}  // namespace cleanarena::render
