#include "env/cleaning_env.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "env/core/errors.h"
#include "env/core/state_hash.h"
#include "env/model/reward.h"
#include "env/perception/cell_state_estimator.h"
#include "env/perception/color_classifier.h"
#include "env/perception/reset_perception.h"
#include "env/robot/cleaning_motion.h"

namespace cleanarena::env {

struct CleaningEnv::Impl {
  core::Scenario scenario;
  ObservationMode mode;
  core::CellGrid grid;
  std::unique_ptr<robot::Robot> owned;
  robot::Robot& robot;
  robot::CleaningMotion motion;
  int k = 0;
  std::unique_ptr<perception::CellStateEstimator> estimator;
  std::unique_ptr<perception::ColorClassifier> classes;
  perception::CellObservation now;
  std::vector<uint8_t> last_seen;  // per pixel: its label when its cell was last observed
  std::vector<uint8_t> pending;    // per cell: cleaned while hidden, transitions still owed
  std::vector<uint8_t> dirt_class; // per perceived class: matches a dirt colour (privileged)
  // privileged, for the true transition counts: per true class, the perceived class it is seen
  // as (empty unless the two match one to one); per pixel, its true label when its cell was
  // last observed
  std::vector<int> perceived_of_true;
  std::vector<uint8_t> true_seen;
  std::vector<uint8_t> before_labels;  // last_seen as it was before this step's Publish
  std::vector<int32_t> scratch;

  Impl(const core::Scenario& s, std::unique_ptr<robot::Robot> r, ObservationMode m)
      : scenario(s), mode(m), grid(core::MakeCellGrid(s)), owned(std::move(r)), robot(*owned),
        motion(robot::MakeCleaningMotion(s)), k(s.mdp().num_classes()) {}

  // A frame from the robot that perception can use; a failure (or a frame it cannot use) is a value.
  robot::ExecStatus Capture(robot::RgbdFrame& frame) {
    robot::ExecStatus st = robot.Capture(frame);
    if (!st.ok()) {
      st.message = "capture failed: " + st.message;
    } else if (std::string why = ValidateFrame(frame); !why.empty()) {
      st.code = robot::ExecStatus::Code::kFault;
      st.message = why;
    }
    return st;
  }

  // A frame to perceive: after retracting the arm in retract mode (unless `retracted`, how the
  // retract that came with the path ended).
  robot::ExecStatus Observe(robot::RgbdFrame& frame, const robot::ExecStatus* retracted = nullptr) {
    if (mode == ObservationMode::kRetract) {
      robot::ExecStatus st = retracted ? *retracted : robot.Retract();
      if (!st.ok()) {
        st.message = "retract failed: " + st.message;
        return st;
      }
    }
    return Capture(frame);
  }

  // "" for a frame perception can use: the scenario's camera size, finite non-negative depth,
  // a finite pose and usable intrinsics; else what is wrong, naming the field.
  std::string ValidateFrame(const robot::RgbdFrame& f) const {
    const int w = scenario.camera().width_px(), h = scenario.camera().height_px();
    const size_t px = static_cast<size_t>(w) * static_cast<size_t>(h);
    auto field = [](const std::string& name, const std::string& value, const std::string& allowed) {
      return "capture: frame field " + name + " = " + value + " " + allowed;
    };
    if (f.rgb.width != w || f.rgb.height != h || f.rgb.channels != 3 || f.rgb.data.size() != px * 3) {
      return field("rgb", std::to_string(f.rgb.width) + "x" + std::to_string(f.rgb.height) + "x" + std::to_string(f.rgb.channels),
                   "must be " + std::to_string(w) + "x" + std::to_string(h) + "x3 (the scenario's camera)");
    }
    if (f.depth.width != w || f.depth.height != h || f.depth.channels != 1 || f.depth.data.size() != px) {
      return field("depth", std::to_string(f.depth.width) + "x" + std::to_string(f.depth.height), "must be " +
                   std::to_string(w) + "x" + std::to_string(h) + "x1");
    }
    for (float d : f.depth.data) {
      if (!std::isfinite(d) || d < 0.0f) return field("depth", std::to_string(d), "must be finite and >= 0 m (0: no measurement)");
    }
    if (!f.X_BC.matrix().allFinite()) return field("X_BC", "non-finite", "must be a finite pose");
    const robot::CameraIntrinsics& c = f.intrinsics;
    if (!(c.fx > 0 && c.fy > 0 && std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) && std::isfinite(c.cy))) {
      return field("intrinsics", "fx=" + std::to_string(c.fx) + " fy=" + std::to_string(c.fy), "must have finite fx, fy > 0");
    }
    return "";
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

  // Evaluation-only truth, where the robot has it; otherwise marked unavailable (never zeros
  // that would read as "clean"). `delivered`: the cells whose clean outcomes this step's
  // cell_transitions counted.
  void FillTruth(core::StepResult& result, const std::vector<int>& delivered = {}) {
    core::GroundTruth& truth = result.info.privileged;
    const robot::GroundTruthSource* source = robot.ground_truth();
    robot::EvalTruth g;
    if (source == nullptr || !source->Truth(g).ok()) {
      truth.available = false;
      truth.dirt_fraction = 0.0;
      truth.table_clean = false;
      truth.unreachable_fraction = 0.0;
      truth.dirt_per_cell.clear();
      truth.dirt_classes.clear();
      truth.true_transitions.clear();
      return;
    }
    CountTrueTransitions(g.labels, result.observation.observed, delivered, truth.true_transitions);
    truth.available = true;
    truth.dirt_fraction = g.dirt_fraction;
    truth.table_clean = g.table_clean;
    // debris per cell of the env's grid, which lies on the *detected* table
    truth.dirt_per_cell.assign(static_cast<size_t>(grid.num_cells()), 0.0f);
    const Eigen::Isometry3d X_TB = estimator->table().X_BT.inverse();
    const double cell_area = grid.cell_size_m() * grid.cell_size_m();
    size_t off_grid = 0;
    for (const robot::EvalTruth::Body& d : g.on_table) {
      const Eigen::Vector3d p = X_TB * d.p_B;
      const int cell = grid.CellAt({p.x(), p.y()});
      off_grid += cell < 0;
      if (cell < 0) continue;
      float& f = truth.dirt_per_cell[static_cast<size_t>(cell)];
      f = std::min(1.0f, f + static_cast<float>(d.area_m2 / cell_area));
    }
    truth.dirt_classes = dirt_class;
    // the bodies on the table are dirt_fraction - fallen_fraction of those at reset
    const double on_table = std::max(0.0, g.dirt_fraction - g.fallen_fraction);
    truth.unreachable_fraction = std::min(
        g.dirt_fraction, g.fallen_fraction + (g.on_table.empty() ? 0.0 : on_table * static_cast<double>(off_grid) / g.on_table.size()));
  }

  // Privileged, for evaluation, from the reset frame: which true class each perceived class is
  // (perception::MatchTrueClasses), as dirt_class and perceived_of_true.
  void MatchClasses() {
    const robot::GroundTruthSource* source = robot.ground_truth();
    robot::EvalTruth g;
    const std::vector<uint8_t>* labels = source != nullptr && source->Truth(g).ok() ? g.labels : nullptr;
    const std::vector<Eigen::Vector3f> nominal = perception::NominalColours(scenario);
    const std::vector<int> true_of = perception::MatchTrueClasses(now, labels, *classes, nominal);
    dirt_class.assign(static_cast<size_t>(k), 0);
    perceived_of_true.assign(nominal.size(), -1);
    for (int j = 0; j < k; ++j) {
      const int t = true_of[static_cast<size_t>(j)];
      dirt_class[static_cast<size_t>(j)] = scenario.classes(t).dirt();
      int& slot = perceived_of_true[static_cast<size_t>(t)];
      slot = slot < 0 ? j : -2;  // -2: two perceived classes are one true class
    }
    if (std::any_of(perceived_of_true.begin(), perceived_of_true.end(), [](int j) { return j < 0; })) {
      perceived_of_true.clear();
    }
  }

  // The true classes' moves over the pixels cell_transitions counted (both perceived labels
  // valid), from the labels of when each cell was last seen to the frame's now; then the
  // observed cells' labels become their last seen. Empty without labels or a one-to-one match.
  void CountTrueTransitions(const std::vector<uint8_t>* labels, const std::vector<uint8_t>& observed,
                            const std::vector<int>& delivered, std::vector<int32_t>& counts) {
    if (labels == nullptr || labels->size() != last_seen.size() || perceived_of_true.empty()) {
      counts.clear();
      return;
    }
    const auto cls = [&](uint8_t label) { return label >= 1 && label <= k ? perceived_of_true[label - 1u] : -1; };
    counts.assign(static_cast<size_t>(k * k), 0);
    for (int c : delivered) {
      for (int32_t i : estimator->cell_pixels()[static_cast<size_t>(c)]) {
        const size_t p = static_cast<size_t>(i);
        if (before_labels[p] == perception::kNoLabel || now.labels[p] == perception::kNoLabel) continue;
        const int a = cls(true_seen[p]), b = cls((*labels)[p]);
        if (a >= 0 && b >= 0) ++counts[static_cast<size_t>(a * k + b)];
      }
    }
    for (size_t cell = 0; cell < observed.size(); ++cell) {
      if (!observed[cell]) continue;
      for (int32_t i : estimator->cell_pixels()[cell]) true_seen[static_cast<size_t>(i)] = (*labels)[static_cast<size_t>(i)];
    }
  }

  // A robot failure ends the episode: truncated, info.fault naming it, the tool where the
  // executed part of the path left it, the rest of the observation as it was.
  void Fail(core::StepResult& result, const robot::ExecStatus& st) {
    robot.Stop();  // whatever the robot did, nothing moves now
    result.truncated = true;
    result.info.fault = std::string(robot::ExecCodeName(st.code)) + ": " + st.message;
    std::fill(result.observation.observed.begin(), result.observation.observed.end(), 0);
    std::fill(result.info.cell_transitions.begin(), result.info.cell_transitions.end(), 0);
    result.info.changed_fraction = 0.0;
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

CleaningEnv::CleaningEnv(const core::Scenario& scenario, std::unique_ptr<robot::Robot> robot, ObservationMode mode)
    : core::Env(PhysicsSpec(scenario)) {
  if (!robot) throw std::invalid_argument("CleaningEnv: robot must not be null");
  impl_ = std::make_unique<Impl>(scenario, std::move(robot), mode);
}

robot::Robot& CleaningEnv::robot() { return impl_->robot; }

CleaningEnv::~CleaningEnv() = default;

ObservationMode CleaningEnv::mode() const { return impl_->mode; }

std::span<const int32_t> CleaningEnv::PixelCells() const {
  if (!impl_->estimator) return {};
  return impl_->estimator->pixel_cell();
}

std::optional<uint64_t> CleaningEnv::StateHash() const {
  const std::optional<uint64_t> robot = impl_->robot.StateHash();
  if (!robot) return std::nullopt;
  core::StateHasher h;
  h.Add(*robot);
  h.Add(std::span<const uint8_t>(impl_->last_seen));
  h.Add(std::span<const uint8_t>(impl_->pending));
  return h.Digest();
}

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
  // a robot that cannot start an episode is an error of Reset (never a silent episode)
  auto require = [](const robot::ExecStatus& st, const std::string& what) {
    if (!st.ok()) throw RobotFault(what + " failed: " + std::string(robot::ExecCodeName(st.code)) + ": " + st.message);
  };
  require(e.robot.Reset(seed), "reset");
  // perception is set up on a clear view whatever the mode: table, pixel map, colour classes
  require(e.robot.Retract(), "retract");
  robot::RgbdFrame frame;
  require(e.Capture(frame), "capture");
  perception::ResetPerception p = perception::PerceiveAtReset(frame, e.grid, e.k, seed);
  e.estimator = std::move(p.estimator);
  e.classes = std::move(p.classes);
  e.now = std::move(p.first);
  e.robot.SetTable(e.estimator->table().X_BT, e.estimator->table().size_x_m, e.estimator->table().size_y_m);
  result.observation.rgb = std::move(frame.rgb);  // the frame's last use
  result.observation.depth = std::move(frame.depth);

  e.MatchClasses();

  const size_t n = static_cast<size_t>(e.grid.num_cells()), k = static_cast<size_t>(e.k);
  result.observation.tool_cell = e.scenario.mdp().start_cell();
  e.last_seen.assign(e.now.labels.size(), perception::kNoLabel);
  e.before_labels = e.last_seen;
  e.true_seen.assign(e.now.labels.size(), 0);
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
    require(e.robot.Execute(home), "moving to the start cell");
  }
}

void CleaningEnv::DoStep(int cell, core::StepResult& result) {
  Impl& e = *impl_;
  core::Info& info = result.info;
  const int from = result.observation.tool_cell;
  const double t0 = e.robot.Status().time_s;
  // in retract mode the retract goes with the path (one command to the robot)
  const robot::ToolPath path = robot::CleanCellPath(e.estimator->table().X_BT, e.grid, cell, e.motion);
  robot::ExecStatus retracted;
  const bool retract = e.mode == ObservationMode::kRetract;
  const robot::ExecStatus st = retract ? e.robot.ExecuteThenRetract(path, retracted) : e.robot.Execute(path);
  // the tool is where the executed part of the path left it: at the cell once it moved at all
  const bool moved = st.ok() || st.waypoints_done > 0;
  info.travel_m = moved ? spec().grid.Distance(from, cell) : 0.0;
  if (moved) result.observation.tool_cell = cell;
  if (!st.ok()) {
    info.action_seconds = st.seconds;
    e.Fail(result, st);
    result.reward = model::Reward(0.0, info.travel_m, spec().reward_alpha);
    return;
  }
  e.pending[static_cast<size_t>(cell)] = 1;
  robot::RgbdFrame frame;
  const robot::ExecStatus seen = e.Observe(frame, retract ? &retracted : nullptr);
  info.action_seconds = e.robot.Status().time_s - t0;
  if (!seen.ok()) {
    e.Fail(result, seen);
    result.reward = model::Reward(0.0, info.travel_m, spec().reward_alpha);
    return;
  }
  e.estimator->Estimate(frame, *e.classes, e.now);
  result.observation.rgb = std::move(frame.rgb);  // the frame's last use
  result.observation.depth = std::move(frame.depth);

  // transitions of every cleaned cell seen now, against its labels before the clean
  const size_t k = static_cast<size_t>(e.k);
  std::fill(info.cell_transitions.begin(), info.cell_transitions.end(), 0);
  info.changed_fraction = 0.0;
  perception::CellObservation before;
  before.labels = e.last_seen;
  std::vector<int> delivered;
  for (int c = 0; c < e.grid.num_cells(); ++c) {
    if (!e.pending[static_cast<size_t>(c)] || !e.now.observed[static_cast<size_t>(c)]) continue;
    delivered.push_back(c);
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
  e.before_labels.swap(before.labels);
  e.Publish(result);
  e.FillTruth(result, delivered);
  result.reward = model::Reward(info.changed_fraction, info.travel_m, spec().reward_alpha);
  result.terminated = e.scenario.mdp().terminate_when_clean() && info.privileged.table_clean;
}

}  // namespace cleanarena::env
