#include "agents/lookahead_planner.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <span>
#include <stdexcept>

#include "env/core/errors.h"

namespace cleanarena::agents {

LookaheadPlanner::LookaheadPlanner(LearnerConfig config, int horizon, int beam)
    : TransitionLearner(config), horizon_(horizon), beam_(beam) {
  if (horizon < 1 || horizon > 6) throw std::invalid_argument(core::FieldError("horizon", horizon, "must be in [1, 6]"));
  if (beam < 1 || beam > 16) throw std::invalid_argument(core::FieldError("beam", beam, "must be in [1, 16]"));
}

core::Action LookaheadPlanner::DoAct(const core::StepResult& latest) {
  const core::Observation& obs = latest.observation;
  if (ShouldStop(obs)) return {spec().stop_action()};
  const int n = spec().num_cells();
  const double alpha = TransitionLearner::alpha();
  const std::vector<double> gain = Gains(latest);
  const std::vector<uint8_t> choosable = Choosable(latest, gain);
  std::vector<int> cells;
  for (int a = 0; a < n; ++a) {
    if (choosable[static_cast<size_t>(a)]) cells.push_back(a);
  }
  if (cells.empty()) return {spec().stop_action()};
  if (Informed()) {
    // plan over the cells worth cleaning (Worthwhile's test), when there are any
    const std::vector<uint8_t> useful = Useful(latest, gain);
    std::vector<int> kept;
    for (int a : cells) {
      if (useful[static_cast<size_t>(a)]) kept.push_back(a);
    }
    if (!kept.empty()) cells = std::move(kept);
  }
  // candidates: the beam cells of highest gain, plus the greedy choice (so that the plan is
  // never worse than greedy's first step)
  std::stable_sort(cells.begin(), cells.end(), [&](int a, int b) { return gain[static_cast<size_t>(a)] > gain[static_cast<size_t>(b)]; });
  std::vector<int> cand(cells.begin(), cells.begin() + std::min<size_t>(static_cast<size_t>(beam_), cells.size()));
  int greedy = cells.front();
  double greedy_v = -std::numeric_limits<double>::infinity();
  for (int a : cells) {
    const double v = Value(obs, a, gain[static_cast<size_t>(a)]);
    if (v > greedy_v) {
      greedy_v = v;
      greedy = a;
    }
  }
  if (std::find(cand.begin(), cand.end(), greedy) == cand.end()) cand.push_back(greedy);
  const int depth = std::min<int>(horizon_, static_cast<int>(cand.size()));
  const auto& grid = spec().grid;
  double best = -std::numeric_limits<double>::infinity();
  int best_first = greedy;
  std::vector<uint8_t> used(cand.size(), 0);
  // depth-first over ordered sequences without repetition
  // discounted (γ = 0.9): a plan that idles now and cleans later scores below the one that
  // cleans now, so the receding horizon does not postpone the same work for ever
  constexpr double kDiscount = 0.9;
  auto search = [&](auto&& self, int from, int level, double score, int first, double weight) -> void {
    if (level == depth) {
      if (score > best) {
        best = score;
        best_first = first;
      }
      return;
    }
    for (size_t i = 0; i < cand.size(); ++i) {
      if (used[i]) continue;
      const int c = cand[i];
      used[i] = 1;
      const double step = alpha * gain[static_cast<size_t>(c)] - (1.0 - alpha) * grid.Distance(from, c);
      self(self, c, level + 1, score + weight * step, level == 0 ? c : first, weight * kDiscount);
      used[i] = 0;
    }
  };
  search(search, obs.tool_cell, 0, 0.0, greedy, 1.0);
  return {Worthwhile(latest, best_first, gain)};
}

}  // namespace cleanarena::agents
