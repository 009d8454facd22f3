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
    kEllipse,   // flat, in the xy plane, facing +z; size: full extents (x, y, -); within Scene::flat_clip
    kRectangle, // flat, in the xy plane, facing +z; size: full extents (x, y, -); within Scene::flat_clip
  };
  Shape shape = Shape::kBox;
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  Eigen::Isometry3d X_BP = Eigen::Isometry3d::Identity();  // primitive frame in B
  Eigen::Vector3f color = Eigen::Vector3f::Ones();          // sRGB albedo, [0, 1]
  uint8_t label = kBackgroundLabel;
  // Finish (v1::Finish): Blinn-Phong highlight strength in [0, 1] and exponent; micro-relief
  // as the normal tilted by a smooth random field of rms slope `roughness` (radians) varying
  // over `relief_size_m` metres, fixed in B (so that a table and the stains on it share it).
  float gloss = 0.0f;
  float shininess = 40.0f;
  float roughness = 0.0f;
  float relief_size_m = 0.003f;
};

/// The light of a rendering: ambient plus one directional light, so that a matte surface with
/// normal n shows albedo · (ambient + diffuse · max(0, n·l) · lit), lit = 0 where the light's
/// way is blocked (shadows) and 1 elsewhere; a glossy one adds gloss · max(0, n·h)^shininess ·
/// lit in white (h: halfway between l and the direction to the eye).
inline constexpr float kAmbient = 0.55f;
inline constexpr float kDiffuse = 0.45f;
inline Eigen::Vector3f LightDirection() { return Eigen::Vector3f(0.3f, 0.2f, 1.0f).normalized(); }

struct Lighting {
  Eigen::Vector3f direction_B = LightDirection();  // unit, towards the light, in B
  float ambient = kAmbient;
  float diffuse = kDiffuse;
  bool shadows = false;
};

/// Where flat primitives (kEllipse, kRectangle: paint on a surface) may show: inside the
/// rectangle |x| <= half_size.x, |y| <= half_size.y of frame R's xy plane (z is not bounded).
/// A stain drawn past the table's edge ends at the edge, as paint does, instead of floating
/// at the table's height beyond it (where the camera's depth saw a ledge: the table detected
/// a centimetre too wide).
struct FlatClip {
  bool enabled = false;
  Eigen::Isometry3d X_BR = Eigen::Isometry3d::Identity();  // the rectangle's frame in B
  Eigen::Vector2d half_size_m = Eigen::Vector2d::Zero();    // metres, in R's x and y
};

struct Scene {
  std::vector<Primitive> primitives;
  FlatClip flat_clip;
  Eigen::Vector3f background = Eigen::Vector3f(0.12f, 0.12f, 0.14f);
  Lighting light;
};

}  // namespace cleanarena::render
