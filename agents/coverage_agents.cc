#include "agents/coverage_agents.h"

#include <limits>
#include <stdexcept>

#include "env/core/errors.h"

namespace cleanarena::agents {
namespace {

// Privileged agents read info.privileged; an env without ground truth (a real robot) sends
// an empty dirt_per_cell, which would read as a clean table.
void RequireGroundTruth(const core::StepResult& first, const std::string& agent) {
  if (!first.info.privileged.available || first.info.privileged.dirt_per_cell.empty()) {
    throw std::invalid_argument(core::FieldError("agent", agent,
                                                 "needs the env's ground truth (info.privileged), which this env does "
                                                 "not provide (a real robot has none); pick a non-privileged agent"));
  }
}

}  // namespace

void Boustrophedon::DoReset(const core::StepResult& first, uint64_t /*seed*/) {
  const core::CellGrid& g = spec().grid;
  const int start = first.observation.tool_cell;
  const bool rows_up = g.Row(start) < g.rows() / 2.0;
  bool left_to_right = g.Col(start) < g.cols() / 2.0;
  order_.clear();
  for (int i = 0; i < g.rows(); ++i) {
    const int r = rows_up ? i : g.rows() - 1 - i;
    for (int j = 0; j < g.cols(); ++j) order_.push_back(g.Index(r, left_to_right ? j : g.cols() - 1 - j));
    left_to_right = !left_to_right;
  }
  next_ = 0;
}

core::Action Boustrophedon::DoAct(const core::StepResult& latest) {
  while (next_ < order_.size() && !latest.info.action_mask[static_cast<size_t>(order_[next_])]) ++next_;
  if (next_ >= order_.size()) return {spec().stop_action()};
  return {order_[next_++]};
}

Oracle::Oracle(double stop_fraction) : stop_fraction_(stop_fraction) {
  if (!(stop_fraction >= 0.0 && stop_fraction <= 1.0)) {
    throw std::invalid_argument(core::FieldError("stop_fraction", stop_fraction, "must be in [0, 1]"));
  }
}

void Oracle::DoReset(const core::StepResult& first, uint64_t /*seed*/) {
  RequireGroundTruth(first, name());
}

core::Action Oracle::DoAct(const core::StepResult& latest) {
  const core::GroundTruth& truth = latest.info.privileged;
  if (truth.table_clean || truth.dirt_fraction <= stop_fraction_) return {spec().stop_action()};
  int best = -1;
  float most = 0.0f;
  double best_d = std::numeric_limits<double>::infinity();
  for (int a = 0; a < spec().num_cells(); ++a) {
    const float dirt = truth.dirt_per_cell[static_cast<size_t>(a)];
    if (!(dirt > 0.0f) || !latest.info.action_mask[static_cast<size_t>(a)]) continue;
    const double d = spec().grid.Distance(latest.observation.tool_cell, a);
    if (dirt > most || (dirt == most && d < best_d)) {
      most = dirt;
      best_d = d;
      best = a;
    }
  }
  // dirt that no allowed cell holds (pushed off the grid, fallen) cannot be cleaned: stop
  return {best < 0 ? spec().stop_action() : best};
}

void NearestDirtOracle::DoReset(const core::StepResult& first, uint64_t /*seed*/) {
  RequireGroundTruth(first, name());
}

core::Action NearestDirtOracle::DoAct(const core::StepResult& latest) {
  const core::GroundTruth& truth = latest.info.privileged;
  if (truth.table_clean) return {spec().stop_action()};
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (!(truth.dirt_per_cell[static_cast<size_t>(a)] > 0.0f) || !latest.info.action_mask[static_cast<size_t>(a)]) continue;
    const double d = spec().grid.Distance(latest.observation.tool_cell, a);
    if (d < best_d) {
      best_d = d;
      best = a;
    }
  }
  // dirt that no cell holds (pushed off the grid, fallen) cannot be cleaned: stop
  return {best < 0 ? spec().stop_action() : best};
}

}  // namespace cleanarena::agents
