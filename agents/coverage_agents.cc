#include "agents/coverage_agents.h"

#include <limits>

namespace cleanarena::agents {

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

void Oracle::DoReset(const core::StepResult& /*first*/, uint64_t /*seed*/) {}

core::Action Oracle::DoAct(const core::StepResult& latest) {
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
