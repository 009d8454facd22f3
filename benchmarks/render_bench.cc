// Rendering and perception against their floors, measured in the same run:
//  render_WxH: the default scene (table, stains, debris, arm) rendered and read back (colour,
//    depth, labels) vs a bare EGL clear and the same read-back of the same size.
//  perception_640x480: labelling one frame into cell distributions after the fit vs a copy
//    of the frame's colour and depth (touching every pixel once).
//  em_fit: ColorClassifier::Fit (EM on a 5000-pixel subsample plus its lookup table) vs
//    cv::ml::EM alone on the same samples.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>

#include <cstdio>
#include <cstring>
#include <memory>

#include "env/core/scenario.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/perception/table_detector.h"
#include "env/sim/sim_robot.h"

namespace cleanarena {
namespace {

sim::SimRobot& Robot() {
  static std::unique_ptr<sim::SimRobot> robot = [] {
    auto r = std::make_unique<sim::SimRobot>(core::LoadScenario(core::kDefaultScenario));
    r->Retract();
    std::fprintf(stderr, "renderer: %s via EGL %s\n", r->renderer().renderer_name().c_str(),
                 r->renderer().platform().c_str());
    return r;
  }();
  return *robot;
}

render::CameraModel Sized(int w, int h) {
  render::CameraModel cam = Robot().camera();
  const double scale = static_cast<double>(h) / cam.intrinsics.height;
  cam.intrinsics.width = w;
  cam.intrinsics.height = h;
  cam.intrinsics.fx *= scale;
  cam.intrinsics.fy *= scale;
  cam.intrinsics.cx = w / 2.0;
  cam.intrinsics.cy = h / 2.0;
  return cam;
}

// One renderer for the process: EGL contexts are per thread, benchmarks run on one.
render::SceneRenderer& Renderer() {
  static render::SceneRenderer renderer;
  return renderer;
}

void RenderOurs(benchmark::State& state, int w, int h) {
  const render::CameraModel cam = Sized(w, h);
  render::RenderOutput out;
  for (auto _ : state) {
    Renderer().Render(sim::MakeScene(Robot().world()), cam, out);
    benchmark::DoNotOptimize(out.rgb.data.data());
  }
}

// The same scene under a camera's light (docs/scenarios.md#lighting): a glossy, grained top,
// the shadow map, the light's direction as given.
void RenderLit(benchmark::State& state, int w, int h) {
  const render::CameraModel cam = Sized(w, h);
  render::RenderOutput out;
  render::Scene scene = sim::MakeScene(Robot().world());
  scene.light.shadows = true;
  for (int i : {0, 1}) {  // the table and its first stain
    scene.primitives[static_cast<size_t>(i)].gloss = 0.2f;
    scene.primitives[static_cast<size_t>(i)].roughness = 0.1f;
  }
  for (auto _ : state) {
    Renderer().Render(scene, cam, out);
    benchmark::DoNotOptimize(out.rgb.data.data());
  }
}

// The segmentation alone (RenderLabels: a swaying camera's true labels at its nominal pose).
void RenderLabels(benchmark::State& state, int w, int h) {
  const render::CameraModel cam = Sized(w, h);
  core::Image<uint8_t> labels;
  for (auto _ : state) {
    Renderer().RenderLabels(sim::MakeScene(Robot().world()), cam, labels);
    benchmark::DoNotOptimize(labels.data.data());
  }
}

void RenderFloor(benchmark::State& state, int w, int h) {
  const render::CameraModel cam = Sized(w, h);
  render::RenderOutput out;
  for (auto _ : state) {
    Renderer().ClearAndRead(cam, out);
    benchmark::DoNotOptimize(out.rgb.data.data());
  }
}

struct Perception {
  robot::RgbdFrame frame;
  std::unique_ptr<perception::CellStateEstimator> estimator;
  std::vector<uint8_t> samples;
  std::unique_ptr<perception::ColorClassifier> classes;
  Perception() {
    frame = Robot().Capture();
    const core::Scenario& s = Robot().world().scenario();
    estimator = std::make_unique<perception::CellStateEstimator>(frame, perception::DetectTable(frame),
                                                                 core::MakeCellGrid(s));
    samples = estimator->CellColours(frame);
    classes = std::make_unique<perception::ColorClassifier>(
        perception::ColorClassifier::Fit(samples, s.mdp().num_classes(), 0));
  }
};

Perception& P() {
  static Perception p;
  return p;
}

void PerceptionOurs(benchmark::State& state) {
  perception::CellObservation out;
  for (auto _ : state) {
    P().estimator->Estimate(P().frame, *P().classes, out);
    benchmark::DoNotOptimize(out.class_probs.data());
  }
}

void PerceptionFloor(benchmark::State& state) {
  std::vector<uint8_t> rgb(P().frame.rgb.data.size());
  std::vector<float> depth(P().frame.depth.data.size());
  for (auto _ : state) {
    std::memcpy(rgb.data(), P().frame.rgb.data.data(), rgb.size());
    std::memcpy(depth.data(), P().frame.depth.data.data(), depth.size() * sizeof(float));
    benchmark::DoNotOptimize(rgb.data());
    benchmark::DoNotOptimize(depth.data());
    benchmark::ClobberMemory();
  }
}

void EmFitOurs(benchmark::State& state) {
  for (auto _ : state) {
    auto c = perception::ColorClassifier::Fit(P().samples, 3, 0);
    benchmark::DoNotOptimize(c);
  }
}

void EmFitFloor(benchmark::State& state) {
  // the same 5000-pixel subsample, in Lab, as Fit uses it
  const size_t n = std::min<size_t>(5000, P().samples.size() / 3);
  cv::Mat img(1, static_cast<int>(n), CV_8UC3, P().samples.data()), f, lab;
  img.convertTo(f, CV_32FC3, 1.0 / 255);
  cv::cvtColor(f, lab, cv::COLOR_RGB2Lab);
  const cv::Mat samples = lab.reshape(1, static_cast<int>(n)).clone();
  for (auto _ : state) {
    cv::theRNG().state = 1;
    auto em = cv::ml::EM::create();
    em->setClustersNumber(3);
    em->setTermCriteria(cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-4));
    em->trainEM(samples);
    benchmark::DoNotOptimize(em);
  }
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  for (auto [w, h] : {std::pair{84, 84}, {128, 128}, {320, 240}, {640, 480}}) {
    const std::string name = "render_" + std::to_string(w) + "x" + std::to_string(h);
    benchmark::RegisterBenchmark((name + "/ours").c_str(), [w, h](benchmark::State& s) { RenderOurs(s, w, h); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((name + "/floor").c_str(), [w, h](benchmark::State& s) { RenderFloor(s, w, h); })
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RegisterBenchmark("render_640x480_lit/ours", [](benchmark::State& s) { RenderLit(s, 640, 480); })
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("render_640x480_labels/ours", [](benchmark::State& s) { RenderLabels(s, 640, 480); })
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("perception_640x480/ours", PerceptionOurs)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("perception_640x480/floor", PerceptionFloor)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("em_fit/ours", EmFitOurs)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("em_fit/floor", EmFitFloor)->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
