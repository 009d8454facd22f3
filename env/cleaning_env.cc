#include "env/cleaning_env.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "env/model/reward.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/perception/table_detector.h"
#include "env/robot/cleaning_motion.h"
#include "env/sim/sim_robot.h"

namespace cleanarena::env {

struct CleaningEnv::Impl {
  core::Scenario scenario;
  ObservationMode mode;
  core::CellGrid grid;
  sim::SimRobot robot;
  robot::CleaningMotion motion;
  int k = 0;
  std::unique_ptr<perception::CellStateEstimator> estimator;
  std::unique_ptr<perception::ColorClassifier> classes;
  perception::CellObservation now;
  std::vector<uint8_t> last_seen;  // per pixel: its label when its cell was last observed
  std::vector<uint8_t> pending;    // per cell: cleaned while hidden, transitions still owed
  std::vector<uint8_t> dirt_class; // per perceived class: matches a dirt colour (privileged)
  std::vector<int32_t> scratch;

  Impl(const core::Scenario& s, ObservationMode m)
      : scenario(s), mode(m), grid(core::MakeCellGrid(s)), robot(s), motion(robot::MakeCleaningMotion(s)),
        k(s.mdp().num_classes()) {}

  robot::RgbdFrame Observe() {
    if (mode == ObservationMode::kRetract) {
      const robot::ExecStatus st = robot.Retract();
      if (!st.ok()) throw std::runtime_error("retract failed: " + st.message);
    }
    return robot.Capture();
  }

  // Merges a new observation into the published distributions: observed rows replace the
  // old ones, hidden rows stay; last_seen keeps each cell's latest visible labels.
  void Publish(core::StepResult& result) {
    auto& probs = result.observation.class_probs;
    for (int cell = 0; cell < grid.num_cells(); ++cell) {
      const size_t c = static_cast<size_t>(cell);
      result.observation.observed[c] = now.observed[c];
      if (!now.observed[c]) continue;
      std::copy_n(&now.class_probs[c * static_cast<size_t>(k)], k, &probs[c * static_cast<size_t>(k)]);
      for (int32_t i : estimator->cell_pixels()[c]) last_seen[static_cast<size_t>(i)] = now.labels[static_cast<size_t>(i)];
    }
  }

  void FillTruth(core::StepResult& result) {
    const sim::SimGroundTruth g = robot.world().GroundTruth();
    core::GroundTruth& truth = result.info.privileged;
    truth.dirt_fraction = g.dirt_fraction;
    truth.table_clean = g.initial == 0 || std::all_of(g.on_table_per_kind.begin(), g.on_table_per_kind.end(),
                                                      [](int n) { return n == 0; });
    // debris per cell of the env's grid, which lies on the *detected* table
    std::fill(truth.dirt_per_cell.begin(), truth.dirt_per_cell.end(), 0.0f);
    const Eigen::Isometry3d X_TB = estimator->table().X_BT.inverse();
    const double cell_area = grid.cell_size_m() * grid.cell_size_m();
    for (const sim::DebrisState& d : robot.world().Debris()) {
      if (d.status != sim::DebrisStatus::kOnTable) continue;
      const Eigen::Vector3d p = X_TB * d.X_BD.translation();
      const int cell = grid.CellAt({p.x(), p.y()});
      if (cell < 0) continue;
      const auto& kind = scenario.debris_kinds(d.kind);
      float& f = truth.dirt_per_cell[static_cast<size_t>(cell)];
      f = std::min(1.0f, f + static_cast<float>(kind.size_x_m() * kind.size_y_m() * M_PI / 4 / cell_area));
    }
    truth.dirt_classes = dirt_class;
  }
};

namespace {

// The MDP's spec plus the camera frame every observation is perceived from.
core::Spec PhysicsSpec(const core::Scenario& scenario) {
  core::ValidateScenario(scenario);
  core::Spec spec = core::MakeSpec(scenario.name(), "physics", core::MakeCellGrid(scenario),
                                   scenario.mdp().num_classes(), scenario.mdp().max_actions(), scenario.mdp().alpha());
  spec.rgb = core::BoxSpace{core::DType::kUInt8, {scenario.camera().height_px(), scenario.camera().width_px(), 3}, 0, 255};
  return spec;
}

}  // namespace

CleaningEnv::CleaningEnv(const core::Scenario& scenario, ObservationMode mode)
    : core::Env(PhysicsSpec(scenario)), impl_(std::make_unique<Impl>(scenario, mode)) {}

CleaningEnv::~CleaningEnv() = default;

ObservationMode CleaningEnv::mode() const { return impl_->mode; }

std::vector<float> CleaningEnv::class_colors() const {
  std::vector<float> colors;
  if (!impl_->classes) return colors;
  for (int j = 0; j < impl_->classes->num_classes(); ++j) {
    const Eigen::Vector3f c = impl_->classes->mean_rgb(j);
    colors.insert(colors.end(), {c.x(), c.y(), c.z()});
  }
  return colors;
}

void CleaningEnv::DoReset(uint64_t seed, core::StepResult& result) {
  Impl& e = *impl_;
  e.robot.Reset(seed);
  // perception is set up on a clear view whatever the mode: table, pixel map, colour classes
  const robot::ExecStatus st = e.robot.Retract();
  if (!st.ok()) throw std::runtime_error("retract failed: " + st.message);
  robot::RgbdFrame frame = e.robot.Capture();
  perception::TableDetectorOptions detector;
  detector.seed = seed;
  e.estimator = std::make_unique<perception::CellStateEstimator>(frame, perception::DetectTable(frame, detector), e.grid);
  std::vector<uint8_t> samples;
  for (const auto& pixels : e.estimator->cell_pixels()) {
    for (int32_t i : pixels) {
      const uint8_t* px = &frame.rgb.data[static_cast<size_t>(i) * 3];
      samples.insert(samples.end(), px, px + 3);
    }
  }
  e.classes = std::make_unique<perception::ColorClassifier>(perception::ColorClassifier::Fit(samples, e.k, seed));
  e.estimator->Estimate(frame, *e.classes, e.now);
  result.observation.rgb = std::move(frame.rgb);  // the frame's last use

  // which perceived classes look like dirt (privileged, for evaluation): nearest true class
  e.dirt_class.assign(static_cast<size_t>(e.k), 0);
  for (int j = 0; j < e.k; ++j) {
    double best = std::numeric_limits<double>::infinity();
    for (int t = 0; t < e.scenario.classes_size(); ++t) {
      const auto& c = e.scenario.classes(t).color();
      const double d = (perception::ColorClassifier::ToLab(Eigen::Vector3f(static_cast<float>(c.r()), static_cast<float>(c.g()),
                                                                            static_cast<float>(c.b()))) -
                        e.classes->mean_lab(j))
                           .norm();
      if (d < best) {
        best = d;
        e.dirt_class[static_cast<size_t>(j)] = e.scenario.classes(t).dirt();
      }
    }
  }

  const size_t n = static_cast<size_t>(e.grid.num_cells()), k = static_cast<size_t>(e.k);
  result.observation.tool_cell = e.scenario.mdp().start_cell();
  e.last_seen.assign(e.now.labels.size(), perception::kNoLabel);
  e.pending.assign(n, 0);
  // a cell hidden in the very first view has no distribution yet: uniform until it is seen
  for (size_t c = 0; c < n; ++c) {
    for (size_t j = 0; j < k; ++j) result.observation.class_probs[c * k + j] = 1.0f / static_cast<float>(k);
  }
  e.Publish(result);
  e.FillTruth(result);
  if (e.mode == ObservationMode::kOccluded) {
    // the episode starts with the arm back over the table, as it will be from now on
    robot::ToolPath home = robot::CleanCellPath(e.estimator->table().X_BT, e.grid, e.scenario.mdp().start_cell(), e.motion);
    home.waypoints.resize(1);
    e.robot.Execute(home);
  }
}

void CleaningEnv::DoStep(int cell, core::StepResult& result) {
  Impl& e = *impl_;
  core::Info& info = result.info;
  info.travel_m = spec().grid.Distance(result.observation.tool_cell, cell);
  result.observation.tool_cell = cell;
  const double t0 = e.robot.world().time_s();
  const robot::ExecStatus st =
      e.robot.Execute(robot::CleanCellPath(e.estimator->table().X_BT, e.grid, cell, e.motion));
  if (!st.ok()) throw std::runtime_error("cleaning cell " + std::to_string(cell) + " failed: " + st.message);
  e.pending[static_cast<size_t>(cell)] = 1;
  robot::RgbdFrame frame = e.Observe();
  info.action_seconds = e.robot.world().time_s() - t0;
  e.estimator->Estimate(frame, *e.classes, e.now);
  result.observation.rgb = std::move(frame.rgb);  // the frame's last use

  // transitions of every cleaned cell seen now, against its labels before the clean
  const size_t k = static_cast<size_t>(e.k);
  std::fill(info.cell_transitions.begin(), info.cell_transitions.end(), 0);
  info.changed_fraction = 0.0;
  perception::CellObservation before;
  before.labels = e.last_seen;
  for (int c = 0; c < e.grid.num_cells(); ++c) {
    if (!e.pending[static_cast<size_t>(c)] || !e.now.observed[static_cast<size_t>(c)]) continue;
    e.estimator->CountTransitions(before, e.now, c, e.k, e.scratch);
    int total = 0, same = 0;
    for (size_t i = 0; i < k; ++i) {
      for (size_t j = 0; j < k; ++j) {
        info.cell_transitions[i * k + j] += e.scratch[i * k + j];
        total += e.scratch[i * k + j];
      }
      same += e.scratch[i * k + i];
    }
    if (c == cell && total > 0) info.changed_fraction = 1.0 - static_cast<double>(same) / total;
    e.pending[static_cast<size_t>(c)] = 0;
  }
  e.Publish(result);
  e.FillTruth(result);
  result.reward = model::Reward(info.changed_fraction, info.travel_m, spec().reward_alpha);
  result.terminated = e.scenario.mdp().terminate_when_clean() && info.privileged.table_clean;
}

}  // namespace cleanarena::env
