#include "agents/transition_learner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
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

void TransitionLearner::DoReset(const core::StepResult& first, uint64_t /*seed*/) {
  counts_ = model::TransitionCounts(spec().num_classes, config_.prior);
  seen_cleans_ = 0;
  pixels_sum_ = 0.0;
  smallest_removal_ = std::numeric_limits<double>::infinity();
  previous_ = first.observation.class_probs;
  pending_.assign(static_cast<size_t>(spec().num_cells()), 0);
}

void TransitionLearner::DoObserve(const core::StepResult& result) {
  // a clean counts once its outcome has been seen (in occluded mode, maybe steps later)
  int seen = 0;
  for (int32_t c : result.info.cell_transitions) seen += c;
  if (seen > 0) {
    ++seen_cleans_;
    pixels_sum_ += seen;  // the cells' size in pixels, from what the cleans' outcomes count
  }
  counts_.AddCounts(result.info.cell_transitions);  // eq. 9: observed pixels only
  const int acted = result.info.acted_cell;
  const auto& observed = result.observation.observed;
  const bool clear_view = std::all_of(observed.begin(), observed.end(), [](uint8_t o) { return o != 0; });
  if (acted >= 0 && clear_view && pending_[static_cast<size_t>(acted)] == 0) {
    // the change beyond noise this clean made in its cell, read from a view that hides no
    // cell (a partly hidden cell's reading is partial): the smallest one that stands out of the
    // noise is the scale of the smallest debris the agent has seen go
    const NoiseModel noise = Noise();
    const size_t k = static_cast<size_t>(spec().num_classes), at = static_cast<size_t>(acted) * k;
    const double removed = noise.Beyond(std::span<const float>(&previous_[at], k)) -
                           noise.Beyond(std::span<const float>(&result.observation.class_probs[at], k));
    // two readings' noise: sd √2
    if (removed > 2.0 * std::sqrt(2.0) * noise.reading_sd) smallest_removal_ = std::min(smallest_removal_, removed);
  }
  previous_ = result.observation.class_probs;
  if (acted >= 0) ++pending_[static_cast<size_t>(acted)];
  for (size_t c = 0; c < pending_.size(); ++c) {
    if (result.observation.observed[c]) pending_[c] = 0;  // seen: the reading tells
  }
}

bool TransitionLearner::Choosable(const core::StepResult& latest, int cell) const {
  if (!latest.info.action_mask[static_cast<size_t>(cell)]) return false;
  // seen now and not pending: a cell the camera does not see has a stale reading, and a clean
  // of it would not be seen either (the arm stays over it)
  auto fine = [&](int a) {
    return (pending_.empty() || pending_[static_cast<size_t>(a)] == 0) && latest.observation.observed[static_cast<size_t>(a)];
  };
  if (fine(cell)) return true;
  // the others only when nothing else is allowed
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (latest.info.action_mask[static_cast<size_t>(a)] && fine(a)) return false;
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

double TransitionLearner::StopThreshold() const {
  // what the agent has seen one clean remove: debris smaller than the threshold's coffee bean
  // must not hide below it
  return std::min(config_.threshold, smallest_removal_);
}

bool TransitionLearner::ShouldStop(const core::Observation& obs) const {
  if (config_.stop == StopRule::kExcess) {
    return seen_cleans_ >= config_.min_actions && StopStatistic(obs) < StopThreshold();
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

double TransitionLearner::NoiseModel::Beyond(std::span<const float> probs) const {
  double beyond = 0.0;
  for (size_t j = 0; j < probs.size(); ++j) beyond += excess[j] * std::max(0.0, probs[j] - floor[j]);
  return beyond;
}

TransitionLearner::NoiseModel TransitionLearner::Noise() const {
  const int k = spec().num_classes;
  NoiseModel m;
  m.excess.assign(static_cast<size_t>(k), 0.0);
  m.floor.assign(static_cast<size_t>(k), 0.0);
  double b = 1.0;
  int r = 0;
  for (int j = 0; j < k; ++j) {
    if (counts_.ChangeProbability(j) < b) b = counts_.ChangeProbability(j), r = j;
  }
  double evidence = 0.0;
  for (int j = 0; j < k; ++j) evidence += counts_.Count(r, j) - counts_.prior();
  // the cells' size in pixels: what the seen outcomes counted, per step that delivered some
  const double pixels = seen_cleans_ > 0 ? pixels_sum_ / seen_cleans_ : 0.0;
  double var = 0.0;
  for (int j = 0; j < k; ++j) {
    const size_t i = static_cast<size_t>(j);
    m.excess[i] = std::max(0.0, counts_.ChangeProbability(j) - b);
    // how often noise shows j where the surface holds none: the least-changing class's counted
    // pixels (the prior is no observation) seen as j after a clean
    if (j != r && evidence > 0) m.floor[i] = (counts_.Count(r, j) - counts_.prior()) / evidence;
    if (pixels > 0) var += m.excess[i] * m.excess[i] * m.floor[i] * (1.0 - m.floor[i]) / pixels;
  }
  m.reading_sd = std::sqrt(var);
  return m;
}

std::vector<uint8_t> TransitionLearner::Useful(const core::StepResult& latest, int* best) const {
  // a cell is "nearly useless" when it promises under a tenth of the best cell's excess change,
  // or when what it promises beyond the noise floors does not stand out of a clean cell's
  // reading noise (two standard deviations: with observation noise a clean cell still shows a
  // few pixels of every class, and eq. 6 would re-clean the tool's own cell for them)
  const core::Observation& obs = latest.observation;
  const int n = spec().num_cells();
  const NoiseModel noise = Noise();
  std::vector<double> excess(static_cast<size_t>(n), 0.0);
  double most = 0.0;
  *best = -1;
  for (int a = 0; a < n; ++a) {
    if (!Choosable(latest, a)) continue;
    excess[static_cast<size_t>(a)] = ExcessChange(obs, a);
    if (excess[static_cast<size_t>(a)] > most) most = excess[static_cast<size_t>(a)], *best = a;
  }
  std::vector<uint8_t> useful(static_cast<size_t>(n), 0);
  for (int a = 0; a < n; ++a) {
    if (!Choosable(latest, a) || excess[static_cast<size_t>(a)] < 0.1 * most) continue;
    useful[static_cast<size_t>(a)] = noise.Beyond(CellBelief(obs, a)) > 2.0 * noise.reading_sd;
  }
  return useful;
}

int TransitionLearner::Worthwhile(const core::StepResult& latest, int choice) const {
  // eq. 6 alone re-cleans the tool's own clean cell for ever once no trip pays for its travel
  // (a few beans far away): while the stop rule says dirt is left, go for the cell with the
  // most excess change instead
  if (seen_cleans_ < config_.min_actions) return choice;
  int best = -1;
  const std::vector<uint8_t> useful = Useful(latest, &best);
  if (best < 0) return spec().stop_action();
  return useful[static_cast<size_t>(choice)] ? choice : best;
}

}  // namespace cleanarena::agents
