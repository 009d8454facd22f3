// `cleanarena perceive`: the paper's perception on one simulated frame, with the pictures of
// Fig. 2 and Fig. 3 and a JSON summary of how well it did against the simulator's truth.

#include "apps/perceive.h"

#include "apps/png.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>

#include "env/core/atomic_file.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/perception/reset_perception.h"
#include "env/robot/cleaning_motion.h"
#include "env/sim/sim_robot.h"

namespace cleanarena::apps {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

cv::Mat ToBgr(const core::Image<uint8_t>& rgb) {
  cv::Mat m(rgb.height, rgb.width, CV_8UC3, const_cast<uint8_t*>(rgb.data.data()));
  cv::Mat bgr;
  cv::cvtColor(m, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

cv::Scalar Bgr(const Eigen::Vector3f& rgb) { return cv::Scalar(rgb.z() * 255, rgb.y() * 255, rgb.x() * 255); }

cv::Point2f Project(const robot::RgbdFrame& f, const Eigen::Vector3d& p_B) {
  const Eigen::Vector3d p = f.X_BC.inverse() * p_B;
  return {static_cast<float>(f.intrinsics.fx * p.x() / p.z() + f.intrinsics.cx),
          static_cast<float>(f.intrinsics.fy * p.y() / p.z() + f.intrinsics.cy)};
}

// `image`: 8-bit BGR, as OpenCV draws
void WritePng(const std::string& path, const cv::Mat& image) {
  cv::Mat rgb;
  cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB);
  core::WriteFileAtomically(path, EncodePng({rgb.data, rgb.step * static_cast<size_t>(rgb.rows)}, rgb.cols, rgb.rows, 3, rgb.step));
}

// Fig. 3: one cell's class distribution as bars in the classes' mean colours.
void DrawHistogram(cv::Mat& img, cv::Rect area, const float* probs, const perception::ColorClassifier& c,
                   const std::string& title) {
  cv::rectangle(img, area, cv::Scalar(255, 255, 255), cv::FILLED);
  const int k = c.num_classes(), bar = area.width / (k + 1);
  for (int j = 0; j < k; ++j) {
    const int h = static_cast<int>(probs[j] * (area.height - 70));
    const cv::Rect r(area.x + bar / 2 + j * bar, area.y + area.height - 25 - h, bar * 3 / 4, h);
    cv::rectangle(img, r, Bgr(c.mean_rgb(j)), cv::FILLED);
    cv::rectangle(img, r, cv::Scalar(0, 0, 0), 1);
    cv::putText(img, std::to_string(j + 1), {r.x + r.width / 2 - 5, area.y + area.height - 6},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1);
    char pct[16];
    std::snprintf(pct, sizeof pct, "%.0f%%", 100.0 * probs[j]);
    cv::putText(img, pct, {r.x, r.y - 4}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  }
  cv::putText(img, title, {area.x + 8, area.y + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1);
}

}  // namespace

int RunPerceive(const PerceiveOptions& opt) {
  const core::Scenario scenario = core::LoadScenario(opt.scenario);
  sim::SimRobot robot(scenario);
  robot.Reset(opt.seed);
  if (const robot::ExecStatus st = robot.Retract(); !st.ok()) throw std::runtime_error("retract: " + st.message);

  const auto t0 = Clock::now();
  const robot::RgbdFrame frame = robot.Capture();
  const auto t1 = Clock::now();
  const core::CellGrid grid = core::MakeCellGrid(scenario);
  const int k = scenario.mdp().num_classes();
  // as an env's Reset perceives: the same seed, the same perception
  const perception::ResetPerception perceived = perception::PerceiveAtReset(frame, grid, k, opt.seed);
  const perception::CellStateEstimator& estimator = *perceived.estimator;
  const perception::TableEstimate& table = estimator.table();
  const perception::ColorClassifier& classes = *perceived.classes;
  const perception::CellObservation& obs = perceived.first;

  // truth: table corners and heading, and the true class under each cell (noise-free labels)
  const sim::SimWorld& world = robot.world();
  std::array<Eigen::Vector3d, 4> true_corners;
  {
    int i = 0;
    for (double cx : {-0.5, 0.5}) {
      for (double cy : {-0.5, 0.5}) {
        true_corners[static_cast<size_t>(i++)] =
            world.X_BT() * Eigen::Vector3d(cx * scenario.table().size_x_m(), cy * scenario.table().size_y_m(), 0);
      }
    }
  }
  double corner_error = 0.0;
  for (const Eigen::Vector3d& c : table.corners_B) {
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& t : true_corners) nearest = std::min(nearest, (c - t).norm());
    corner_error = std::max(corner_error, nearest);
  }
  const Eigen::Vector3d x_true = world.X_BT().linear().col(0), x_est = table.X_BT.linear().col(0);
  double angle = std::acos(std::clamp(std::abs(x_true.dot(x_est)), 0.0, 1.0)) * 180.0 / std::numbers::pi;
  const auto& labels = robot.true_labels().data;  // the nominal pose's: what the pixel map means
  const std::vector<Eigen::Vector3f> nominal = perception::NominalColours(scenario);
  const std::vector<int> to_true = perception::MatchTrueClasses(obs, &labels, classes, nominal);
  int judged = 0, correct = 0;
  for (int cell = 0; cell < grid.num_cells(); ++cell) {
    std::vector<int> truth(static_cast<size_t>(scenario.classes_size()), 0);
    for (int32_t i : estimator.cell_pixels()[static_cast<size_t>(cell)]) {
      const int l = labels[static_cast<size_t>(i)];
      if (l >= 1 && l <= scenario.classes_size()) ++truth[static_cast<size_t>(l - 1)];
    }
    const int true_class = static_cast<int>(std::max_element(truth.begin(), truth.end()) - truth.begin());
    if (!obs.observed[static_cast<size_t>(cell)] || truth[static_cast<size_t>(true_class)] == 0) continue;
    const float* p = &obs.class_probs[static_cast<size_t>(cell) * k];
    const int seen = static_cast<int>(std::max_element(p, p + k) - p);
    ++judged;
    correct += to_true[static_cast<size_t>(seen)] == true_class;
  }

  std::filesystem::create_directories(opt.out);
  // the camera image, and Fig. 2: each cell in its dominant class's mean colour, corners marked
  cv::Mat camera = ToBgr(frame.rgb);
  WritePng(opt.out + "/camera.png", camera);
  cv::Mat discretised = camera.clone();
  for (int cell = 0; cell < grid.num_cells(); ++cell) {
    const core::Vec2 c = grid.Centre(cell);
    const double h = grid.cell_size_m() / 2;
    std::vector<cv::Point> quad;
    for (auto [dx, dy] : {std::pair{-h, -h}, {h, -h}, {h, h}, {-h, h}}) {
      const cv::Point2f q = Project(frame, table.X_BT * Eigen::Vector3d(c.x + dx, c.y + dy, 0));
      quad.emplace_back(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    }
    const float* p = &obs.class_probs[static_cast<size_t>(cell) * k];
    const cv::Scalar colour = obs.observed[static_cast<size_t>(cell)]
                                  ? Bgr(classes.mean_rgb(static_cast<int>(std::max_element(p, p + k) - p)))
                                  : cv::Scalar(128, 0, 128);
    cv::fillConvexPoly(discretised, quad, colour);
    cv::polylines(discretised, quad, true, cv::Scalar(90, 90, 90), 1);
  }
  for (const Eigen::Vector3d& corner : table.corners_B) cv::circle(discretised, Project(frame, corner), 6, cv::Scalar(0, 0, 0), cv::FILLED);
  WritePng(opt.out + "/table.png", discretised);
  // each grid pixel in its class's mean colour (what the cell states count); off the grid dimmed
  cv::Mat labelled = camera * 0.3;
  for (size_t i = 0; i < obs.labels.size(); ++i) {
    if (obs.labels[i] == perception::kNoLabel) continue;
    const cv::Scalar c = Bgr(classes.mean_rgb(obs.labels[i]));
    labelled.at<cv::Vec3b>(static_cast<int>(i) / frame.rgb.width, static_cast<int>(i) % frame.rgb.width) =
        cv::Vec3b(cv::saturate_cast<uint8_t>(c[0]), cv::saturate_cast<uint8_t>(c[1]), cv::saturate_cast<uint8_t>(c[2]));
  }
  WritePng(opt.out + "/labels.png", labelled);

  // Fig. 3: the distribution of the cell showing most of a dirt-coloured class (picked with
  // the evaluation's class mapping; only the picture uses it), before and after cleaning it
  int cell = 0;
  double most_dirt = -1;
  for (int c = 0; c < grid.num_cells(); ++c) {
    const float* p = &obs.class_probs[static_cast<size_t>(c) * k];
    double dirt = 0.0;
    for (int j = 0; j < k; ++j) dirt += scenario.classes(to_true[static_cast<size_t>(j)]).dirt() ? p[j] : 0.0;
    if (obs.observed[static_cast<size_t>(c)] && dirt > most_dirt) {
      most_dirt = dirt;
      cell = c;
    }
  }
  const robot::ExecStatus st = robot.Execute(
      robot::CleanCellPath(table.X_BT, grid, cell, robot::MakeCleaningMotion(scenario)));
  if (!st.ok()) throw std::runtime_error("clean: " + st.message);
  robot.Retract();
  perception::CellObservation after;
  estimator.Estimate(robot.Capture(), classes, after);
  cv::Mat hist(300, 760, CV_8UC3, cv::Scalar(255, 255, 255));
  DrawHistogram(hist, {0, 0, 370, 300}, &obs.class_probs[static_cast<size_t>(cell) * k], classes,
                "cell " + std::to_string(cell) + " before cleaning");
  DrawHistogram(hist, {390, 0, 370, 300}, &after.class_probs[static_cast<size_t>(cell) * k], classes,
                "cell " + std::to_string(cell) + " after cleaning");
  WritePng(opt.out + "/histogram.png", hist);

  nlohmann::json classes_json = nlohmann::json::array();
  for (int j = 0; j < k; ++j) {
    const Eigen::Vector3f c = classes.mean_rgb(j);
    classes_json.push_back({{"class", j + 1},
                            {"mean_rgb", {c.x(), c.y(), c.z()}},
                            {"weight", classes.weight(j)},
                            {"true_class", scenario.classes(to_true[static_cast<size_t>(j)]).name()}});
  }
  int observed_cells = 0;
  for (uint8_t o : obs.observed) observed_cells += o;
  const nlohmann::json summary = {
      {"scenario", scenario.name()},
      {"seed", opt.seed},
      {"renderer", robot.renderer().renderer_name()},
      {"table_corner_error_m", corner_error},
      {"table_angle_error_deg", angle},
      {"table_size_m", {table.size_x_m, table.size_y_m}},
      {"cell_accuracy", judged > 0 ? static_cast<double>(correct) / judged : 0.0},
      {"cells_observed", observed_cells},
      {"cells", grid.num_cells()},
      {"classes", classes_json},
      {"render_ms", Ms(t0, t1)},
      {"em_fit_ms", perceived.fit_ms},
      {"perception_ms", perceived.observe_ms},
      {"table_detection_ms", perceived.detect_ms},
      {"histogram_cell", cell},
      {"images", {opt.out + "/camera.png", opt.out + "/table.png", opt.out + "/labels.png", opt.out + "/histogram.png"}}};
  core::WriteFileAtomically(opt.out + "/perceive.json", summary.dump(2) + "\n");
  std::printf("%s\n", summary.dump(2).c_str());
  return 0;
}

}  // namespace cleanarena::apps
