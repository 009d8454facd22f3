#include "env/sim/sim_robot.h"

#include <algorithm>
#include <cmath>

#include "env/core/state_hash.h"

namespace cleanarena::sim {
namespace {

constexpr uint64_t kCameraStream = 13;
constexpr size_t kGaussianTable = size_t{1} << 20;

Eigen::Vector3f ClassColor(const core::Scenario& s, int cls) {
  const auto& c = s.classes(cls).color();
  return Eigen::Vector3f(static_cast<float>(c.r()), static_cast<float>(c.g()), static_cast<float>(c.b()));
}

uint8_t ClassLabel(int cls) { return static_cast<uint8_t>(1 + cls); }

void SetFinish(const v1::Finish& f, render::Primitive& p) {
  p.gloss = static_cast<float>(f.gloss());
  p.shininess = static_cast<float>(f.shininess());
  p.roughness = static_cast<float>(f.roughness());
  p.relief_size_m = static_cast<float>(f.relief_size_m());
}

// One pass of the 3-tap kernel [w, 256 − 2w, w] / 256 along rows and along columns (variance
// 2w/256 px² each way, at most 0.5), in place; `row` is scratch. Edges repeat their pixel.
void BlurPass(core::Image<uint8_t>& img, int w, std::vector<uint16_t>& row) {
  const int width = img.width, h = img.height, ch = img.channels;
  if (width < 2 || h < 2 || w <= 0) return;
  const int centre = 256 - 2 * w;
  const size_t stride = static_cast<size_t>(width) * static_cast<size_t>(ch);
  row.resize(stride * 2);
  uint8_t* data = img.data.data();
  for (int y = 0; y < h; ++y) {  // horizontal
    uint8_t* r = data + static_cast<size_t>(y) * stride;
    for (size_t i = 0; i < stride; ++i) row[i] = r[i];
    for (int x = 0; x < width; ++x) {
      const size_t xl = static_cast<size_t>(std::max(0, x - 1)) * ch, xr = static_cast<size_t>(std::min(width - 1, x + 1)) * ch;
      const size_t xc = static_cast<size_t>(x) * ch;
      for (int c = 0; c < ch; ++c) {
        r[xc + c] = static_cast<uint8_t>((w * (row[xl + c] + row[xr + c]) + centre * row[xc + c] + 128) >> 8);
      }
    }
  }
  uint16_t* above = row.data();  // the unblurred row above and this one
  uint16_t* here = row.data() + stride;
  for (size_t i = 0; i < stride; ++i) above[i] = here[i] = data[i];
  for (int y = 0; y < h; ++y) {  // vertical
    uint8_t* r = data + static_cast<size_t>(y) * stride;
    const uint8_t* below = data + static_cast<size_t>(std::min(h - 1, y + 1)) * stride;
    for (size_t i = 0; i < stride; ++i) {
      const uint16_t mine = here[i];
      const uint16_t next = below[i];
      r[i] = static_cast<uint8_t>((w * (above[i] + next) + centre * mine + 128) >> 8);
      above[i] = mine;
      here[i] = next;
    }
  }
}

// A Gaussian blur of sd `sd_px` as the fewest 3-tap passes of at most 0.5 px² each.
void Blur(core::Image<uint8_t>& img, double sd_px, std::vector<uint16_t>& row) {
  const double variance = sd_px * sd_px;
  if (!(variance > 0.0)) return;
  const int passes = static_cast<int>(std::ceil(variance / 0.5 - 1e-9));
  const int w = static_cast<int>(std::lround(variance / passes / 2.0 * 256.0));
  for (int i = 0; i < passes; ++i) BlurPass(img, w, row);
}

}  // namespace

render::Scene MakeScene(const SimWorld& world) {
  using render::Primitive;
  const core::Scenario& s = world.scenario();
  render::Scene scene;
  // the table: a box whose top face is T's xy plane
  Primitive table;
  table.shape = Primitive::Shape::kBox;
  table.size = Eigen::Vector3d(s.table().size_x_m(), s.table().size_y_m(), 0.04);
  table.X_BP = world.X_BT() * Eigen::Translation3d(0, 0, -0.02);
  table.color = ClassColor(s, s.table().surface_class());
  table.label = ClassLabel(s.table().surface_class());
  SetFinish(s.table().finish(), table);
  scene.primitives.push_back(table);
  const v1::Lighting& light = s.lighting();
  scene.light.direction_B =
      Eigen::Vector3f(static_cast<float>(light.direction_x()), static_cast<float>(light.direction_y()),
                      static_cast<float>(light.direction_z()))
          .normalized();
  scene.light.ambient = static_cast<float>(light.ambient());
  scene.light.diffuse = static_cast<float>(light.diffuse());
  scene.light.shadows = light.shadows();
  // stains: flat patches just above the top, later ones over earlier ones, ending at its edges
  scene.flat_clip.enabled = true;
  scene.flat_clip.X_BR = world.X_BT();
  scene.flat_clip.half_size_m = Eigen::Vector2d(s.table().size_x_m(), s.table().size_y_m()) / 2;
  double lift = 0.0002;
  for (const auto& stain : s.stains()) {
    Primitive p;
    p.shape = stain.shape() == v1::ELLIPSE ? Primitive::Shape::kEllipse : Primitive::Shape::kRectangle;
    p.size = Eigen::Vector3d(stain.size_x_m(), stain.size_y_m(), 0);
    p.X_BP = world.X_BT() * Eigen::Translation3d(stain.center_x_m(), stain.center_y_m(), lift) *
             Eigen::AngleAxisd(stain.yaw_deg() * M_PI / 180.0, Eigen::Vector3d::UnitZ());
    p.color = ClassColor(s, stain.surface_class());
    p.label = ClassLabel(stain.surface_class());
    SetFinish(s.table().finish(), p);  // paint on the same top
    scene.primitives.push_back(p);
    lift += 0.00002;
  }
  for (const DebrisState& d : world.Debris()) {
    if (d.status != DebrisStatus::kOnTable) continue;
    const auto& kind = s.debris_kinds(d.kind);
    Primitive p;
    switch (kind.shape()) {
      case v1::BOX:
        p.shape = Primitive::Shape::kBox;
        p.size = Eigen::Vector3d(kind.size_x_m(), kind.size_y_m(), kind.size_z_m());
        break;
      case v1::SPHERE:
        p.shape = Primitive::Shape::kSphere;
        p.size = Eigen::Vector3d::Constant(kind.size_x_m() / 2);
        break;
      default: {  // as simulated: a capsule along x
        const double r = std::min(kind.size_y_m(), kind.size_z_m()) / 2;
        p.shape = Primitive::Shape::kCapsuleX;
        p.size = Eigen::Vector3d(kind.size_x_m(), r, r);
      }
    }
    p.X_BP = d.X_BD;
    p.color = ClassColor(s, kind.surface_class());
    p.label = ClassLabel(kind.surface_class());
    scene.primitives.push_back(p);
  }
  // the arm, as its collision geometry
  const std::vector<Eigen::Isometry3d> links = world.LinkPoses();
  const auto& arm_links = world.arm().links();
  for (size_t i = 0; i < arm_links.size(); ++i) {
    const Eigen::Isometry3d X_BL = i == 0 ? world.X_BR() : links[i - 1];
    for (const CollisionPrimitive& c : arm_links[i].collisions) {
      Primitive p;
      switch (c.type) {
        case CollisionPrimitive::Type::kBox:
          p.shape = Primitive::Shape::kBox;
          break;
        case CollisionPrimitive::Type::kCylinder:
          p.shape = Primitive::Shape::kCylinder;
          break;
        case CollisionPrimitive::Type::kSphere:
          p.shape = Primitive::Shape::kSphere;
          break;
      }
      p.size = c.size;
      p.X_BP = X_BL * c.X_LS;
      p.color = Eigen::Vector3f(0.55f, 0.57f, 0.62f);
      p.label = render::kArmLabel;
      scene.primitives.push_back(p);
    }
  }
  return scene;
}

SimRobot::SimRobot(const core::Scenario& scenario)
    : world_(scenario), camera_(render::MakeCamera(scenario.camera())) {
  core::Rng table_rng(0x6A55);
  gaussian_.resize(kGaussianTable);
  for (float& g : gaussian_) g = static_cast<float>(table_rng.Normal());
  ResetWorld(0);
}

void SimRobot::ResetWorld(uint64_t seed) {
  world_.Reset(seed);
  noise_rng_.Seed(core::DeriveSeed(seed, kCameraStream));
}

robot::ExecStatus SimRobot::Reset(uint64_t seed) {
  robot::ExecStatus st;
  if (estopped_) {
    st.code = robot::ExecStatus::Code::kStopped;
    st.message = "the robot is stopped (latched): ClearStop() clears it, Reset does not";
    return st;
  }
  ResetWorld(seed);
  return st;
}

robot::RgbdFrame SimRobot::Capture() {
  robot::RgbdFrame frame;
  Capture(frame);
  return frame;
}

robot::ExecStatus SimRobot::ClearStop() {
  estopped_ = false;
  return {};
}

std::optional<uint64_t> SimRobot::StateHash() const {
  core::StateHasher h;
  h.Add(world_.StateHash());
  for (uint64_t w : noise_rng_.state()) h.Add(w);
  return h.Digest();
}

robot::ExecStatus SimRobot::Truth(robot::EvalTruth& truth) const {
  const SimGroundTruth g = world_.GroundTruth();
  truth.dirt_fraction = g.dirt_fraction;
  int fallen = 0;
  for (int f : g.fallen_per_kind) fallen += f;
  truth.fallen_fraction = g.initial > 0 ? std::min(g.dirt_fraction, static_cast<double>(fallen) / g.initial) : 0.0;
  truth.table_clean = std::all_of(g.on_table_per_kind.begin(), g.on_table_per_kind.end(), [](int n) { return n == 0; });
  truth.on_table.clear();
  for (const DebrisState& d : world_.Debris()) {
    if (d.status != DebrisStatus::kOnTable) continue;
    const auto& kind = world_.scenario().debris_kinds(d.kind);
    truth.on_table.push_back({d.X_BD.translation(), kind.size_x_m() * kind.size_y_m() * M_PI / 4});
  }
  const core::Image<uint8_t>& labels = true_labels();
  truth.labels = labels.data.empty() ? nullptr : &labels.data;
  return {};
}

robot::ExecStatus SimRobot::Capture(robot::RgbdFrame& frame) {
  render::Scene scene = MakeScene(world_);
  const v1::Camera& cam = world_.scenario().camera();
  // the light's direction moves from frame to frame (drawn only where it does: a scenario
  // without it keeps its noise stream)
  const double jitter = world_.scenario().lighting().direction_jitter_deg();
  if (jitter > 0.0) {
    constexpr double kDeg = M_PI / 180.0;
    const Eigen::Vector3d l = scene.light.direction_B.cast<double>();
    const double azimuth = std::atan2(l.y(), l.x()) + jitter * kDeg * (2.0 * noise_rng_.Uniform01() - 1.0);
    const double elevation = std::clamp(std::asin(std::clamp(l.z(), -1.0, 1.0)) +
                                            jitter * kDeg * (2.0 * noise_rng_.Uniform01() - 1.0),
                                        5.0 * kDeg, 90.0 * kDeg);
    scene.light.direction_B = Eigen::Vector3f(static_cast<float>(std::cos(elevation) * std::cos(azimuth)),
                                              static_cast<float>(std::cos(elevation) * std::sin(azimuth)),
                                              static_cast<float>(std::sin(elevation)));
  }
  // the head's sway: the image from a camera turned about its own axes, the frame's pose the
  // nominal one (drawn only where it sways, likewise); the true labels from the nominal pose
  if (sways()) {
    const double sd = cam.sway_deg() * M_PI / 180.0;
    const Eigen::Vector3d turn(sd * noise_rng_.Normal(), sd * noise_rng_.Normal(), sd * noise_rng_.Normal());
    render::CameraModel swayed = camera_;
    if (turn.norm() > 0.0) swayed.X_BC = camera_.X_BC * Eigen::AngleAxisd(turn.norm(), turn.normalized());
    renderer_.Render(scene, swayed, render_);
    renderer_.RenderLabels(scene, camera_, nominal_labels_);
  } else {
    renderer_.Render(scene, camera_, render_);
  }
  // into the caller's buffers: a caller that keeps its frame (a driver) reuses their pages
  frame.intrinsics = camera_.intrinsics;
  frame.X_BC = camera_.X_BC;
  frame.timestamp_s = world_.time_s();
  frame.rgb = render_.rgb;
  frame.depth = render_.depth;
  // optics: a little blur before the sensor's noise
  Blur(frame.rgb, cam.blur_sd_px(), blur_row_);
  // camera noise: one brightness factor per frame, Gaussian pixel and depth noise indexed from
  // a fixed table at a seeded offset and stride (cheap, and the same for the same seed)
  const double gain = 1.0 + cam.illumination_jitter() * (2.0 * noise_rng_.Uniform01() - 1.0);
  const float sigma = static_cast<float>(cam.pixel_noise());
  const size_t mask = kGaussianTable - 1;
  size_t at = noise_rng_.NextU64() & mask;
  const size_t stride = (noise_rng_.NextU64() & mask) | 1;  // odd: visits every entry
  // v · gain per value from a table of the 256 (the same float as computing it per pixel), and
  // lround as floor(x + 0.5) by truncation of the clamped sum: exact for the x a pixel can take
  // (|x| < 2^22, where x + 0.5f is exact), with no libm call per value — the loop was a fifth of
  // a CleaningEnv step (perf)
  float scaled[256];
  for (int v = 0; v < 256; ++v) scaled[v] = static_cast<float>(v * gain);
  // the table (4 MB) is walked by a stride, so each draw is a cache miss unless asked for
  // early: prefetched kAhead draws ahead (the same draws, in the same order)
  constexpr size_t kAhead = 32;
  const size_t ahead = (kAhead * stride) & mask;
  for (uint8_t& v : frame.rgb.data) {
    __builtin_prefetch(&gaussian_[(at + ahead) & mask]);
    const float x = scaled[v] + sigma * gaussian_[at];
    at = (at + stride) & mask;
    v = static_cast<uint8_t>(std::min(std::max(x + 0.5f, 0.0f), 255.0f));
  }
  const float depth_sigma = static_cast<float>(cam.depth_noise_m());
  for (float& d : frame.depth.data) {
    __builtin_prefetch(&gaussian_[(at + ahead) & mask]);
    if (d > 0.0f) d = std::max(0.0f, d + depth_sigma * gaussian_[at]);
    at = (at + stride) & mask;
  }
  return {};
}

robot::ExecStatus SimRobot::Execute(const robot::ToolPath& path) {
  if (estopped_) {
    robot::ExecStatus st;
    st.code = robot::ExecStatus::Code::kStopped;
    st.message = "the robot is stopped (latched): ClearStop() clears it";
    return st;
  }
  return world_.Execute(path, &estopped_);
}

robot::ExecStatus SimRobot::Retract() {
  const auto& arm = world_.scenario().arm();
  robot::ToolPath path;
  robot::Waypoint up;
  const Eigen::Isometry3d X_TB = world_.X_BT().inverse();
  // straight up from where the tool is, then over to the retract point
  Eigen::Vector3d p_T = X_TB * world_.ToolPose().translation();
  p_T.z() = std::max(p_T.z(), arm.approach_height_m());
  up.p_BTool = world_.X_BT() * p_T;
  up.speed_mps = arm.travel_speed_mps();
  robot::Waypoint away;
  away.p_BTool = Eigen::Vector3d(arm.retract_x_m(), arm.retract_y_m(), arm.retract_z_m());
  away.speed_mps = arm.travel_speed_mps();
  path.waypoints = {up, away};
  return Execute(path);
}

void SimRobot::Stop() { estopped_ = true; }

robot::RobotStatus SimRobot::Status() const {
  robot::RobotStatus s;
  s.ready = !estopped_;
  s.estopped = estopped_;
  s.X_BTool = world_.ToolPose();
  s.time_s = world_.time_s();
  return s;
}

}  // namespace cleanarena::sim
