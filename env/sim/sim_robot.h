#pragma once

/// SimRobot: the Bullet world (SimWorld) and the EGL renderer behind the Robot seam. Capture
/// renders the world as it is (table, stains, every debris body, the arm) from the scenario's
/// head camera and adds seeded camera noise (pixel noise, illumination change, depth noise, and
/// the head's sway: Camera.sway_deg).

#include <memory>

#include "env/core/rng.h"
#include "env/render/camera.h"
#include "env/render/scene.h"
#include "env/render/scene_renderer.h"
#include "env/robot/robot.h"
#include "env/sim/sim_world.h"

namespace cleanarena::sim {

/// The scene of a world as the renderer draws it: labels are 1 + the true surface class of
/// each surface (table, stains, debris) and render::kArmLabel for the arm.
render::Scene MakeScene(const SimWorld& world);

class SimRobot final : public robot::Robot, public robot::GroundTruthSource {
 public:
  /// Throws std::invalid_argument for a bad scenario, std::runtime_error without EGL.
  explicit SimRobot(const core::Scenario& scenario);

  /// A new episode: the world and the camera noise from the seed (fails while stopped).
  robot::ExecStatus Reset(uint64_t seed) override;
  /// The world and the camera noise from the seed, whatever the stop latch (for tools and
  /// tests that drive the simulator directly).
  void ResetWorld(uint64_t seed);

  robot::ExecStatus Capture(robot::RgbdFrame& frame) override;
  /// Capture that cannot fail (the simulator's camera always answers).
  robot::RgbdFrame Capture();
  robot::ExecStatus Execute(const robot::ToolPath& path) override;
  robot::ExecStatus Retract() override;
  void Stop() override;
  robot::ExecStatus ClearStop() override;
  robot::RobotStatus Status() const override;
  /// The stop latch alone (safe from any thread, unlike Status, which reads the world).
  bool estopped() const { return estopped_; }
  const robot::GroundTruthSource* ground_truth() const override { return this; }
  robot::ExecStatus Truth(robot::EvalTruth& truth) const override;
  /// The world's (SimWorld::StateHash) and the camera noise's generator.
  std::optional<uint64_t> StateHash() const override;

  SimWorld& world() { return world_; }
  const SimWorld& world() const { return world_; }
  const render::CameraModel& camera() const { return camera_; }
  /// The noise-free render of the last Capture (segmentation included), from the pose the
  /// camera had (swayed: Camera.sway_deg).
  const render::RenderOutput& last_render() const { return render_; }
  /// The true surface labels of the last Capture from the camera's nominal pose (the pixels
  /// perception's pixel map means): the segmentation of last_render() when the camera does
  /// not sway, else a second render's. What evaluation judges perception against.
  const core::Image<uint8_t>& true_labels() const { return sways() ? nominal_labels_ : render_.labels; }
  /// The renderer (its GL device name, for reports).
  const render::SceneRenderer& renderer() const { return renderer_; }

 private:
  bool sways() const { return world_.scenario().camera().sway_deg() > 0.0; }

  SimWorld world_;
  render::CameraModel camera_;
  render::SceneRenderer renderer_;
  render::RenderOutput render_;
  core::Image<uint8_t> nominal_labels_;  // a swaying camera's true labels (true_labels)
  core::Rng noise_rng_;
  std::vector<float> gaussian_;  // a fixed table of N(0, 1) draws the noise indexes into
  std::vector<uint16_t> blur_row_;  // scratch of the blur
  std::atomic<bool> estopped_{false};  // Stop() may come from another thread (a driver's)
};

}  // namespace cleanarena::sim
