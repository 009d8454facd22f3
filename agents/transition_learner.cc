#include "agents/transition_learner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <span>
#include <stdexcept>

#include "env/core/errors.h"

namespace cleanarena::agents {

std::string_view StopRuleName(StopRule rule) {
  switch (rule) {
    case StopRule::kLambdaPrinted:
      return "printed";
    case StopRule::kLambdaWeighted:
      return "weighted";
    case StopRule::kExcess:
      return "excess";
  }
  return "unknown";
}

StopRule ParseStopRule(std::string_view name) {
  for (StopRule r : {StopRule::kLambdaPrinted, StopRule::kLambdaWeighted, StopRule::kExcess}) {
    if (StopRuleName(r) == name) return r;
  }
  throw std::invalid_argument(core::FieldError("stop", std::string(name), "must be printed, weighted or excess"));
}

TransitionLearner::TransitionLearner(LearnerConfig config) : config_(config), counts_(1, 1.0) {
  if (config.alpha && !(*config.alpha >= 0 && *config.alpha <= 1)) {
    throw std::invalid_argument(core::FieldError("alpha", *config.alpha, "must be in [0, 1]"));
  }
  if (!(config.prior > 0 && std::isfinite(config.prior))) {
    throw std::invalid_argument(core::FieldError("prior", config.prior, "must be > 0"));
  }
  if (!(config.threshold >= 0)) throw std::invalid_argument(core::FieldError("threshold", config.threshold, "must be >= 0"));
  if (config.min_actions < 0) throw std::invalid_argument(core::FieldError("min_actions", config.min_actions, "must be >= 0"));
}

std::string TransitionLearner::name() const { return "transition-learner"; }

std::string TransitionLearner::settings() const {
  char buf[64];
  std::snprintf(buf, sizeof buf, "alpha=%g (%s)", alpha(), config_.alpha ? "override" : "env");
  return buf;
}

void TransitionLearner::DoReset(const core::StepResult& /*first*/, uint64_t /*seed*/) {
  counts_ = model::TransitionCounts(spec().num_classes, config_.prior);
  seen_cleans_ = 0;
  pending_.assign(static_cast<size_t>(spec().num_cells()), 0);
}

void TransitionLearner::DoObserve(const core::StepResult& result) {
  // a clean counts once its outcome has been seen (in occluded mode, maybe steps later)
  const auto& counted = result.info.cell_transitions;
  if (std::any_of(counted.begin(), counted.end(), [](int32_t c) { return c > 0; })) ++seen_cleans_;
  counts_.AddCounts(result.info.cell_transitions);  // eq. 9: observed pixels only
  if (result.info.acted_cell >= 0) ++pending_[static_cast<size_t>(result.info.acted_cell)];
  for (size_t c = 0; c < pending_.size(); ++c) {
    if (result.observation.observed[c]) pending_[c] = 0;  // seen: the reading tells
  }
}

bool TransitionLearner::Choosable(const core::StepResult& latest, int cell) const {
  if (!latest.info.action_mask[static_cast<size_t>(cell)]) return false;
  if (pending_.empty() || pending_[static_cast<size_t>(cell)] == 0) return true;
  // a pending cell only when nothing else is allowed
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (latest.info.action_mask[static_cast<size_t>(a)] && pending_[static_cast<size_t>(a)] == 0) return false;
  }
  return true;
}

std::vector<float> TransitionLearner::CellBelief(const core::Observation& obs, int cell) const {
  const size_t k = static_cast<size_t>(spec().num_classes);
  const float* row = &obs.class_probs[static_cast<size_t>(cell) * k];
  std::vector<float> p(row, row + k);
  for (int owed = pending_.empty() ? 0 : pending_[static_cast<size_t>(cell)]; owed > 0; --owed) {
    std::vector<float> next(k, 0.0f);
    for (size_t i = 0; i < k; ++i) {
      for (size_t j = 0; j < k; ++j) {
        next[j] += p[i] * static_cast<float>(counts_.Probability(static_cast<int>(i), static_cast<int>(j)));
      }
    }
    p = std::move(next);
  }
  return p;
}

double TransitionLearner::Value(const core::Observation& obs, int cell) const {
  const std::vector<float> p = CellBelief(obs, cell);
  return model::ExpectedReward(counts_, p, spec().grid.Distance(obs.tool_cell, cell), alpha());
}

double TransitionLearner::StopStatistic(const core::Observation& obs) const {
  switch (config_.stop) {
    case StopRule::kLambdaPrinted:
      return model::StopLambda(counts_, obs.class_probs, model::LambdaForm::kPrinted);
    case StopRule::kLambdaWeighted:
      return model::StopLambda(counts_, obs.class_probs, model::LambdaForm::kWeighted);
    case StopRule::kExcess: {
      double excess = 0.0;
      for (int a = 0; a < spec().num_cells(); ++a) excess += ExcessChange(obs, a);
      return excess;
    }
  }
  return 0.0;
}

bool TransitionLearner::ShouldStop(const core::Observation& obs) const {
  if (config_.stop == StopRule::kExcess) {
    return seen_cleans_ >= config_.min_actions && StopStatistic(obs) < config_.threshold;
  }
  return StopStatistic(obs) < 1.0;
}

core::Action TransitionLearner::DoAct(const core::StepResult& latest) {
  const core::Observation& obs = latest.observation;
  if (ShouldStop(obs)) return {spec().stop_action()};
  int best = -1;
  double best_value = -std::numeric_limits<double>::infinity();
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (!Choosable(latest, a)) continue;
    const double v = Value(obs, a);
    if (v > best_value) {  // ties: the lowest index
      best_value = v;
      best = a;
    }
  }
  if (best < 0) return {spec().stop_action()};
  return {config_.stop == StopRule::kExcess ? Worthwhile(latest, best) : best};
}

double TransitionLearner::ExcessChange(const core::Observation& obs, int cell) const {
  const int k = spec().num_classes;
  double floor = 1.0;
  for (int j = 0; j < k; ++j) floor = std::min(floor, counts_.ChangeProbability(j));
  const std::vector<float> p = CellBelief(obs, cell);
  double excess = 0.0;
  for (int j = 0; j < k; ++j) excess += std::max(0.0, counts_.ChangeProbability(j) - floor) * p[static_cast<size_t>(j)];
  return excess;
}

int TransitionLearner::Worthwhile(const core::StepResult& latest, int choice) const {
  // eq. 6 alone re-cleans the tool's own clean cell for ever once no trip pays for its travel
  // (a few beans far away): while the stop rule says dirt is left, go for the cell with the
  // most excess change instead
  const core::Observation& obs = latest.observation;
  if (seen_cleans_ < config_.min_actions) return choice;
  int best = -1;
  double most = 0.0;
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (!Choosable(latest, a)) continue;
    const double e = ExcessChange(obs, a);
    if (e > most) {
      most = e;
      best = a;
    }
  }
  // the choice is "nearly useless" when it promises under a tenth of the best cell's change
  if (best < 0) return spec().stop_action();
  return ExcessChange(obs, choice) >= 0.1 * most ? choice : best;
}

}  // namespace cleanarena::agents
