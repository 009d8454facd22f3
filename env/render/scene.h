#pragma once

/// What the renderer draws: a list of coloured primitives with poses in the robot base frame
/// B. Engine-neutral: the simulation fills it from its world, a test by hand.

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace cleanarena::render {

/// Segmentation labels: 0 = nothing (background), 1 + j = surface class j, kArmLabel = arm.
inline constexpr uint8_t kBackgroundLabel = 0;
inline constexpr uint8_t kArmLabel = 255;

struct Primitive {
  enum class Shape {
    kBox,       // size: full extents
    kCylinder,  // along z; size: (radius, radius, length)
    kSphere,    // size: (r, r, r)
    kCapsuleX,  // along x; size: (total length, radius, radius)
    kEllipse,   // flat, in the xy plane, facing +z; size: full extents (x, y, -)
    kRectangle, // flat, in the xy plane, facing +z; size: full extents (x, y, -)
  };
  Shape shape = Shape::kBox;
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  Eigen::Isometry3d X_BP = Eigen::Isometry3d::Identity();  // primitive frame in B
  Eigen::Vector3f color = Eigen::Vector3f::Ones();          // sRGB albedo, [0, 1]
  uint8_t label = kBackgroundLabel;
};

struct Scene {
  std::vector<Primitive> primitives;
  Eigen::Vector3f background = Eigen::Vector3f(0.12f, 0.12f, 0.14f);
};

/// The light of every rendering: ambient plus one directional light (from above, slightly
/// in front), so that a surface with normal n shows albedo * (kAmbient + kDiffuse * max(0, n·l)).
inline constexpr float kAmbient = 0.55f;
inline constexpr float kDiffuse = 0.45f;
inline Eigen::Vector3f LightDirection() { return Eigen::Vector3f(0.3f, 0.2f, 1.0f).normalized(); }

}  // namespace cleanarena::render
