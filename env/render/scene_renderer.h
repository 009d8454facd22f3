#pragma once

/// Renders a Scene headless (EglContext) into colour, linear depth and a segmentation image,
/// read back to memory. Its context is made current for each Render and released after it,
/// so a renderer may be used from any thread, one thread at a time.

#include <cstdint>
#include <memory>

#include "env/core/step.h"
#include "env/render/camera.h"
#include "env/render/scene.h"

namespace cleanarena::render {

struct RenderOutput {
  core::Image<uint8_t> rgb;     // height x width x 3, row 0 at the top
  core::Image<float> depth;     // metres along the camera's z; 0 where nothing was hit
  core::Image<uint8_t> labels;  // Primitive::label of the visible surface, 0 = background
};

class SceneRenderer {
 public:
  /// Creates the EGL context, shaders and meshes. Throws std::runtime_error without EGL.
  SceneRenderer();
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  /// Draws the scene from the camera and reads back all three images into `out` (reusing
  /// its buffers). Image size from camera.intrinsics, 1 to 8192 pixels a side.
  void Render(const Scene& scene, const CameraModel& camera, RenderOutput& out);

  /// The segmentation image alone, as Render draws it (bit for bit), without the light's shadow
  /// pass or the colour and depth read-back: a second view's labels (a swaying camera's nominal
  /// pose, SimRobot::true_labels).
  void RenderLabels(const Scene& scene, const CameraModel& camera, core::Image<uint8_t>& labels);

  /// Only a clear and the same read-back: the floor the benchmarks compare Render against.
  void ClearAndRead(const CameraModel& camera, RenderOutput& out);

  /// Whether the back faces of closed meshes (boxes, cylinders, spheres, debris capsules: every
  /// debris body and arm link) are culled; on by default. They always lie behind a front face of their own mesh,
  /// so the frame is the same either way (tests/env/render: bit for bit) and culling only saves
  /// rasterising them (llvmpipe: 3.1 -> 2.2 ms a 640x480 frame of paper-env-1).
  void set_cull_back_faces(bool cull);

  /// GL_RENDERER and how EGL was opened.
  const std::string& renderer_name() const;
  const std::string& platform() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::render
