#include "env/render/scene_renderer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "env/core/scenario.h"
#include "env/sim/sim_robot.h"

namespace cleanarena::render {
namespace {

CameraModel LookingDown(int w, int h) {
  v1::Camera c;
  c.set_width_px(w);
  c.set_height_px(h);
  c.set_fov_y_deg(40);
  c.set_eye_x_m(0.5);
  c.set_eye_y_m(0.0);
  c.set_eye_z_m(1.5);
  c.set_target_x_m(0.5);
  c.set_target_y_m(0.0);
  c.set_target_z_m(0.0);
  return MakeCamera(c);
}

TEST(SceneRendererTest, KnownColourDepthAndLabelAtKnownPixels) {
  SceneRenderer renderer;
  Scene scene;
  Primitive top;
  top.shape = Primitive::Shape::kBox;
  top.size = Eigen::Vector3d(0.4, 0.3, 0.1);
  top.X_BP = Eigen::Isometry3d(Eigen::Translation3d(0.5, 0.0, 0.70));  // top face at z = 0.75
  top.color = Eigen::Vector3f(0.8f, 0.2f, 0.4f);
  top.label = 7;
  scene.primitives.push_back(top);
  const CameraModel cam = LookingDown(64, 48);
  RenderOutput out;
  renderer.Render(scene, cam, out);
  ASSERT_EQ(out.rgb.width, 64);
  ASSERT_EQ(out.rgb.height, 48);
  const size_t centre = static_cast<size_t>(24 * 64 + 32);
  const float shade = kAmbient + kDiffuse * LightDirection().z();  // the top faces +z
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_NEAR(out.rgb.data[centre * 3 + ch], top.color[ch] * shade * 255.0f, 1.01) << "channel " << ch;
  }
  EXPECT_EQ(out.labels.data[centre], 7);
  EXPECT_NEAR(out.depth.data[centre], 1.5 - 0.75, 0.002);
  // a corner pixel sees nothing
  EXPECT_EQ(out.labels.data[0], kBackgroundLabel);
  EXPECT_EQ(out.depth.data[0], 0.0f);
  EXPECT_NEAR(out.rgb.data[0], scene.background.x() * 255.0f, 1.01);
}

TEST(SceneRendererTest, ImageRowsRunTopDownAndColumnsLeftRight) {
  SceneRenderer renderer;
  Scene scene;
  Primitive marker;
  marker.shape = Primitive::Shape::kBox;
  marker.size = Eigen::Vector3d(0.05, 0.05, 0.05);
  const CameraModel cam = LookingDown(64, 48);
  // a point ahead of the camera's image "up" direction and to its right
  const Eigen::Vector3d p_C(0.15, -0.1, 1.0);
  marker.X_BP = Eigen::Isometry3d(Eigen::Translation3d(cam.X_BC * p_C));
  marker.label = 3;
  scene.primitives.push_back(marker);
  RenderOutput out;
  renderer.Render(scene, cam, out);
  const int u = static_cast<int>(cam.intrinsics.fx * p_C.x() / p_C.z() + cam.intrinsics.cx);
  const int v = static_cast<int>(cam.intrinsics.fy * p_C.y() / p_C.z() + cam.intrinsics.cy);
  EXPECT_EQ(out.labels.data[static_cast<size_t>(v * 64 + u)], 3) << "projected at (" << u << ", " << v << ")";
}

// Depth of the default oblique camera against the table plane's exact geometry.
TEST(SceneRendererTest, DepthMatchesTheTableGeometryWithin2mm) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_camera()->set_depth_noise_m(0);
  sim::SimRobot robot(s);
  ASSERT_TRUE(robot.Retract().ok());
  robot.Capture();
  const RenderOutput& out = robot.last_render();
  const CameraModel& cam = robot.camera();
  const Eigen::Isometry3d X_TC = robot.world().X_BT().inverse() * cam.X_BC;
  const uint8_t table_label = static_cast<uint8_t>(1 + s.table().surface_class());
  double worst = 0;
  int checked = 0;
  for (int v = 0; v < out.depth.height; ++v) {
    for (int u = 0; u < out.depth.width; ++u) {
      const size_t i = static_cast<size_t>(v * out.depth.width + u);
      if (out.labels.data[i] != table_label) continue;
      const Eigen::Vector3d ray = X_TC.linear() * Eigen::Vector3d((u + 0.5 - cam.intrinsics.cx) / cam.intrinsics.fx,
                                                                  (v + 0.5 - cam.intrinsics.cy) / cam.intrinsics.fy, 1);
      const double expected = -X_TC.translation().z() / ray.z();
      const Eigen::Vector3d hit = X_TC.translation() + expected * ray;
      // only the top face's interior (the table's side faces carry its label too)
      if (std::abs(hit.x()) > s.table().size_x_m() / 2 - 0.002 || std::abs(hit.y()) > s.table().size_y_m() / 2 - 0.002) continue;
      worst = std::max(worst, std::abs(expected - out.depth.data[i]));
      ++checked;
    }
  }
  EXPECT_GT(checked, 20000);
  EXPECT_LT(worst, 0.002);
}

}  // namespace
}  // namespace cleanarena::render
