#include "env/render/scene_renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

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

// A 0.4 × 0.3 m table top under LookingDown's camera: a box centred at (0.5, 0), its top face
// at z = 0.75 m.
Primitive TableTop(uint8_t label) {
  Primitive top;
  top.shape = Primitive::Shape::kBox;
  top.size = Eigen::Vector3d(0.4, 0.3, 0.1);
  top.X_BP = Eigen::Isometry3d(Eigen::Translation3d(0.5, 0.0, 0.70));
  top.label = label;
  return top;
}

TEST(SceneRendererTest, KnownColourDepthAndLabelAtKnownPixels) {
  SceneRenderer renderer;
  Scene scene;
  Primitive top = TableTop(7);
  top.color = Eigen::Vector3f(0.8f, 0.2f, 0.4f);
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

// Paint (flat primitives: stains) ends at the edge of the surface it is on: with the scene's
// FlatClip on the table's top, a stain drawn across the edge shows only its half on the table —
// its other half is background, not a patch floating at the table's height (which the depth
// camera saw as a ledge: the table detected a centimetre too wide, paper-tables-937), in
// every program (plain, lit, with shadows).
TEST(SceneRendererTest, PaintEndsAtTheTablesEdge) {
  SceneRenderer renderer;
  Scene scene;
  const Primitive top = TableTop(1);
  Primitive stain;
  stain.shape = Primitive::Shape::kRectangle;
  stain.size = Eigen::Vector3d(0.1, 0.1, 0.0);
  stain.X_BP = Eigen::Isometry3d(Eigen::Translation3d(0.7, 0.0, 0.7502));  // across the +x edge
  stain.color = Eigen::Vector3f(0.1f, 0.6f, 0.2f);
  stain.label = 2;
  scene.primitives = {top, stain};
  const CameraModel cam = LookingDown(128, 96);
  auto count = [&](uint8_t label) {
    RenderOutput out;
    renderer.Render(scene, cam, out);
    return std::count(out.labels.data.begin(), out.labels.data.end(), label);
  };
  const auto whole = count(2), background = count(kBackgroundLabel);
  ASSERT_GT(whole, 100);
  scene.flat_clip.enabled = true;
  scene.flat_clip.X_BR = Eigen::Isometry3d(Eigen::Translation3d(0.5, 0.0, 0.75));
  scene.flat_clip.half_size_m = Eigen::Vector2d(0.2, 0.15);
  for (const char* program : {"plain", "lit", "lit with shadows"}) {
    scene.primitives[1].gloss = std::string(program) == "plain" ? 0.0f : 0.3f;
    scene.light.shadows = std::string(program) == "lit with shadows";
    const auto clipped = count(2);
    EXPECT_NEAR(static_cast<double>(clipped), whole / 2.0, whole * 0.06) << program;
    EXPECT_EQ(count(kBackgroundLabel) - background, whole - clipped) << program << ": the rest is background";
  }
}

// A debris capsule is drawn as a closed mesh of its own shape (length over radius), made the
// first time the renderer meets the shape: a capsule is as tall, as long and as wide as it is
// (to the mesh's facets), and a renderer that has drawn many other shapes in between (and
// dropped its meshes to make them anew) draws it bit for bit as before.
TEST(SceneRendererTest, ACapsuleHasItsSizeAndIsDrawnTheSameAfterManyOtherShapes) {
  SceneRenderer renderer;
  const CameraModel cam = LookingDown(320, 240);
  auto capsule_scene = [](double length, double radius) {
    Scene scene;
    Primitive c;
    c.shape = Primitive::Shape::kCapsuleX;
    c.size = Eigen::Vector3d(length, radius, radius);
    c.X_BP = Eigen::Isometry3d(Eigen::Translation3d(0.5, 0.0, 0.75));
    c.color = Eigen::Vector3f(0.5f, 0.3f, 0.1f);
    c.label = 3;
    scene.primitives.push_back(c);
    return scene;
  };
  RenderOutput first;
  renderer.Render(capsule_scene(0.30, 0.05), cam, first);
  // its extent in the image, in metres at the capsule's height (0.75 m below the eye)
  int x0 = 320, x1 = -1, y0 = 240, y1 = -1;
  float nearest = 10.0f;
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      const size_t i = static_cast<size_t>(y * 320 + x);
      if (first.labels.data[i] != 3) continue;
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
      nearest = std::min(nearest, first.depth.data[i]);
    }
  }
  const double m_per_px = 2.0 * 0.75 * std::tan(20.0 * M_PI / 180.0) / 240.0;
  const int across = x1 - x0 + 1, down = y1 - y0 + 1;  // the camera's up is the world's x
  EXPECT_NEAR(std::max(across, down) * m_per_px, 0.30, 0.01) << "length";
  EXPECT_NEAR(std::min(across, down) * m_per_px, 0.10, 0.01) << "width";
  EXPECT_NEAR(nearest, 0.75 - 0.05, 0.002) << "its top, a radius above its axis";
  for (int i = 0; i < 80; ++i) {  // more shapes than the renderer keeps meshes for
    RenderOutput other;
    renderer.Render(capsule_scene(0.12 + 0.002 * i, 0.02), cam, other);
  }
  RenderOutput again;
  renderer.Render(capsule_scene(0.30, 0.05), cam, again);
  EXPECT_TRUE(again.rgb.data == first.rgb.data);
  EXPECT_TRUE(again.depth.data == first.depth.data);
  EXPECT_TRUE(again.labels.data == first.labels.data);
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
  s.mutable_camera()->set_sway_deg(0);  // the renderer's geometry, from the nominal pose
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

// A floor lit from straight above, with a box hovering over its centre.
Scene FloorWithOccluder(bool shadows) {
  Scene scene;
  scene.light.direction_B = Eigen::Vector3f(1.0f, 0.0f, 1.0f).normalized();  // 45° from +x
  scene.light.shadows = shadows;
  Primitive floor;
  floor.shape = Primitive::Shape::kBox;
  floor.size = Eigen::Vector3d(0.6, 0.6, 0.02);
  floor.X_BP = Eigen::Isometry3d(Eigen::Translation3d(0.5, 0.0, -0.01));  // top at z = 0
  floor.color = Eigen::Vector3f(0.8f, 0.8f, 0.8f);
  floor.label = 1;
  scene.primitives.push_back(floor);
  Primitive box;
  box.shape = Primitive::Shape::kBox;
  box.size = Eigen::Vector3d(0.1, 0.1, 0.02);
  box.X_BP = Eigen::Isometry3d(Eigen::Translation3d(0.5 + 0.15, 0.0, 0.4));  // over x = 0.65
  box.color = Eigen::Vector3f(0.2f, 0.2f, 0.9f);
  box.label = 2;
  scene.primitives.push_back(box);
  return scene;
}

// Pixel of a point on the floor (z = 0) in the looking-down camera.
size_t PixelOf(const CameraModel& cam, double x, double y) {
  const Eigen::Vector3d p_C = cam.X_BC.inverse() * Eigen::Vector3d(x, y, 0.0);
  const int u = static_cast<int>(cam.intrinsics.fx * p_C.x() / p_C.z() + cam.intrinsics.cx);
  const int v = static_cast<int>(cam.intrinsics.fy * p_C.y() / p_C.z() + cam.intrinsics.cy);
  return static_cast<size_t>(v * cam.intrinsics.width + u);
}

// Shadows: the floor straight below the box gets the ambient light alone; a point beside it
// all of it; without shadows both are lit. The box itself is not darkened by its own shadow.
TEST(SceneRendererTest, AnOccluderShadowsTheFloorBelowItFromTheLight) {
  SceneRenderer renderer;
  const CameraModel cam = LookingDown(160, 120);
  RenderOutput with, without;
  renderer.Render(FloorWithOccluder(true), cam, with);
  renderer.Render(FloorWithOccluder(false), cam, without);
  // the box at x = 0.65, 0.4 m up, casts its shadow 0.4 m towards -x: around (0.25, 0)
  const size_t under = PixelOf(cam, 0.25, 0.0), beside = PixelOf(cam, 0.45, 0.15);
  ASSERT_EQ(with.labels.data[under], 1) << "the floor is seen there";
  const float cosine = std::sqrt(0.5f);
  const float lit = 0.8f * (kAmbient + kDiffuse * cosine) * 255.0f, dark = 0.8f * kAmbient * 255.0f;
  EXPECT_NEAR(with.rgb.data[under * 3], dark, 2.5) << "in the shadow: ambient only";
  EXPECT_NEAR(without.rgb.data[under * 3], lit, 1.5);
  EXPECT_NEAR(with.rgb.data[beside * 3], lit, 1.5) << "beside it: lit, no acne";
  const size_t top = PixelOf(cam, 0.65, 0.0);
  ASSERT_EQ(with.labels.data[top], 2);
  EXPECT_EQ(with.rgb.data[top * 3 + 2], without.rgb.data[top * 3 + 2]) << "the box's top faces the light";
}

// A glossy surface shows the light's highlight where the mirror direction meets the eye (the
// camera straight above, the light straight above: the centre of the view), not far from it;
// a matte one shows none.
TEST(SceneRendererTest, AGlossyFinishShowsAHighlightAtTheMirrorDirection) {
  SceneRenderer renderer;
  const CameraModel cam = LookingDown(160, 120);
  Scene matte = FloorWithOccluder(false);
  matte.primitives.pop_back();
  matte.light.direction_B = Eigen::Vector3f::UnitZ();
  matte.primitives[0].color = Eigen::Vector3f::Constant(0.5f);
  Scene glossy = matte;
  glossy.primitives[0].gloss = 0.3f;
  glossy.primitives[0].shininess = 1000.0f;
  RenderOutput m, g;
  renderer.Render(matte, cam, m);
  renderer.Render(glossy, cam, g);
  const size_t centre = PixelOf(cam, 0.5, 0.0), off = PixelOf(cam, 0.75, 0.0);
  EXPECT_GT(g.rgb.data[centre * 3 + 1], m.rgb.data[centre * 3 + 1] + 60) << "the highlight: 0.3 of white";
  EXPECT_LT(g.rgb.data[off * 3 + 1], m.rgb.data[off * 3 + 1] + 10) << "falls off away from the mirror direction";
}

// Micro-relief: the same light gives a grained surface a spread of shades a smooth one has
// not, fixed to the surface (the same frame twice is the same image), and a light from
// another direction re-shades the grains pixel by pixel.
TEST(SceneRendererTest, ARoughFinishShadesItsGrainsByTheLightsDirection) {
  SceneRenderer renderer;
  const CameraModel cam = LookingDown(160, 120);
  Scene scene = FloorWithOccluder(false);
  scene.primitives.pop_back();
  scene.light.direction_B = Eigen::Vector3f(0.3f, 0.2f, 1.0f).normalized();
  scene.primitives[0].roughness = 0.3f;
  scene.primitives[0].relief_size_m = 0.01f;
  RenderOutput a, b, c;
  renderer.Render(scene, cam, a);
  renderer.Render(scene, cam, b);
  EXPECT_EQ(a.rgb.data, b.rgb.data) << "deterministic";
  scene.light.direction_B = Eigen::Vector3f(-0.4f, 0.1f, 1.0f).normalized();
  renderer.Render(scene, cam, c);
  double sum = 0, sum2 = 0, moved = 0;
  int n = 0;
  for (size_t i = 0; i < a.labels.data.size(); ++i) {
    if (a.labels.data[i] != 1) continue;
    const double v = a.rgb.data[i * 3];
    sum += v, sum2 += v * v, ++n;
    moved += std::abs(v - c.rgb.data[i * 3]) > 3.0;
  }
  ASSERT_GT(n, 3000);
  const double sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  EXPECT_GT(sd, 4.0) << "grains";
  EXPECT_GT(moved / n, 0.2) << "re-shaded by the other light";
}

// The simulated camera: a scenario's light direction jitter changes the frames' shading from
// one capture to the next (and draws from the camera noise only when set: the default keeps
// its frames); the blur lowers an edge's contrast and keeps the mean.
// Culling the closed meshes' back faces changes no pixel: the arm over the table and retracted,
// beans (capsules) and paper bits (boxes), plain and lit with shadows and a glossy top; and
// RenderLabels draws the labels Render does.
TEST(SceneRendererTest, CullingBackFacesChangesNoPixel) {
  SceneRenderer culled, drawn;
  drawn.set_cull_back_faces(false);
  int frames = 0;
  for (const char* name : {"paper-env-1", "mixed-debris"}) {
    sim::SimRobot robot(core::LoadScenario(name));
    robot.ResetWorld(1);
    for (bool retracted : {false, true}) {
      if (retracted) {
        ASSERT_TRUE(robot.Retract().ok());
      }
      for (bool lit : {false, true}) {
        Scene scene = sim::MakeScene(robot.world());
        if (lit) {
          scene.light.shadows = true;
          scene.primitives[0].gloss = 0.3f;
        }
        RenderOutput a, b;
        culled.Render(scene, robot.camera(), a);
        drawn.Render(scene, robot.camera(), b);
        SCOPED_TRACE(std::string(name) + (retracted ? " retracted" : " arm over the table") + (lit ? ", lit" : ""));
        EXPECT_TRUE(a.rgb.data == b.rgb.data);
        EXPECT_TRUE(a.depth.data == b.depth.data);
        EXPECT_TRUE(a.labels.data == b.labels.data);
        // the labels alone (no shadow pass, no colour or depth read-back) are Render's
        core::Image<uint8_t> labels;
        culled.RenderLabels(scene, robot.camera(), labels);
        EXPECT_TRUE(labels.data == a.labels.data);
        EXPECT_EQ(labels.width, a.labels.width);
        EXPECT_EQ(labels.height, a.labels.height);
        ++frames;
      }
    }
  }
  EXPECT_EQ(frames, 8);
}

// A swaying head (Camera.sway_deg): each frame from a camera turned a little about its own axes,
// reported at its nominal pose, so that the image moves against perception's pixel map; the true
// labels stay those of the nominal pose (what the pixel map means), the same for every frame of a
// still world. 0.3 degree is a few pixels at the table: the labels differ near every border only.
TEST(SceneRendererTest, TheSimulatedCameraSwaysAboutItsNominalPose) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_camera()->set_pixel_noise(0);
  s.mutable_camera()->set_illumination_jitter(0);
  s.mutable_camera()->set_sway_deg(0);
  sim::SimRobot still(s);
  still.ResetWorld(3);
  const robot::RgbdFrame nominal = still.Capture();
  const std::vector<uint8_t> nominal_labels = still.last_render().labels.data;
  EXPECT_EQ(still.true_labels().data, nominal_labels) << "no sway: the render's own labels";
  core::Scenario swaying = s;
  swaying.mutable_camera()->set_sway_deg(0.3);
  auto frames = [&](std::vector<std::vector<uint8_t>>* moved_labels) {
    sim::SimRobot robot(swaying);
    robot.ResetWorld(3);
    std::vector<std::vector<uint8_t>> rgb;
    for (int i = 0; i < 3; ++i) {
      const robot::RgbdFrame f = robot.Capture();
      EXPECT_TRUE(f.X_BC.isApprox(nominal.X_BC)) << "the frame reports the nominal pose";
      EXPECT_EQ(robot.true_labels().data, nominal_labels) << "the truth stays at the nominal pose";
      if (moved_labels) moved_labels->push_back(robot.last_render().labels.data);
      rgb.push_back(f.rgb.data);
    }
    return rgb;
  };
  std::vector<std::vector<uint8_t>> moved;
  const auto rgb = frames(&moved);
  EXPECT_NE(rgb[0], rgb[1]);
  EXPECT_NE(rgb[1], rgb[2]);
  EXPECT_EQ(frames(nullptr), rgb) << "the same seed, the same sway";
  for (const auto& labels : moved) {
    size_t differ = 0;
    for (size_t i = 0; i < labels.size(); ++i) differ += labels[i] != nominal_labels[i];
    EXPECT_GT(differ, 0u);
    EXPECT_LT(static_cast<double>(differ) / static_cast<double>(labels.size()), 0.05) << "a few pixels at each border";
  }
}

TEST(SceneRendererTest, TheSimulatedCameraJittersTheLightAndBlurs) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_camera()->set_pixel_noise(0);
  s.mutable_camera()->set_illumination_jitter(0);
  s.mutable_camera()->set_sway_deg(0);
  auto frames = [](const core::Scenario& sc) {
    sim::SimRobot robot(sc);
    robot.ResetWorld(3);
    std::vector<std::vector<uint8_t>> f;
    for (int i = 0; i < 2; ++i) f.push_back(robot.Capture().rgb.data);
    return f;
  };
  const auto still = frames(s);
  EXPECT_EQ(still[0], still[1]) << "no jitter, no noise: the same frame";
  core::Scenario jittered = s;
  jittered.mutable_lighting()->set_direction_jitter_deg(10);
  const auto moving = frames(jittered);
  EXPECT_NE(moving[0], moving[1]) << "the light moved";
  EXPECT_EQ(frames(jittered), moving) << "the same seed, the same light";
  core::Scenario blurred = s;
  blurred.mutable_camera()->set_blur_sd_px(1.0);
  const auto soft = frames(blurred);
  double sharp_edges = 0, soft_edges = 0, sharp_mean = 0, soft_mean = 0;
  const size_t row = 640 * 3;
  for (size_t i = row; i + row < still[0].size(); ++i) {
    const double d_sharp = static_cast<int>(still[0][i]) - still[0][i - 3];
    const double d_soft = static_cast<int>(soft[0][i]) - soft[0][i - 3];
    sharp_edges += d_sharp * d_sharp;  // the gradients' energy: what a blur takes
    soft_edges += d_soft * d_soft;
    sharp_mean += still[0][i];
    soft_mean += soft[0][i];
  }
  EXPECT_LT(soft_edges, 0.6 * sharp_edges);
  EXPECT_NEAR(soft_mean / sharp_mean, 1.0, 0.002);
}

}  // namespace
}  // namespace cleanarena::render
