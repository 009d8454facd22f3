#include "agents/transition_learner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <span>
#include <stdexcept>

#include "env/core/cell_grid.h"
#include "env/core/errors.h"

namespace cleanarena::agents {
namespace {

// The standard normal's distribution function Φ and density φ.
double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::numbers::sqrt2); }
double NormalPdf(double z) { return std::exp(-0.5 * z * z) / std::sqrt(2.0 * std::numbers::pi); }

// The standard normal quantile: z with Φ(z) = p, p in (0, 1) (bisection).
double NormalQuantile(double p) {
  double lo = -10.0, hi = 10.0;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (NormalCdf(mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Whether a class whose clean outcomes measure its removal rate at `rate` ± `sd` (normal; the
// rate as measured, negative ones included) is a surface's (rate 0) rather than dirt's (a rate
// uniform in [0, 1]) by a Bayes factor of at least kSurfaceEvidence: the normal's density at 0
// against its mass over [0, 1]. A measurement that tells nothing (sd far above 1) has a factor
// near 1 whatever its rate, and leaves the class removable. A rate known exactly (sd 0) is
// dirt's when it is above 0.
constexpr double kSurfaceEvidence = 3.0;
bool SurfaceByTheEvidence(double rate, double sd) {
  if (!(sd > 0.0)) return !(rate > 0.0);
  const double at_zero = NormalPdf(rate / sd) / sd;
  const double dirt = NormalCdf((1.0 - rate) / sd) - NormalCdf(-rate / sd);
  return at_zero >= kSurfaceEvidence * dirt;
}

// Whether f(i) holds for every cell i of the 3x3 block around `cell` (fewer at the grid's edge;
// the cell itself included), in row-major order, stopping at the first that does not.
template <typename F>
bool AllAround(const core::CellGrid& grid, int cell, F f) {
  const int rows = grid.rows(), cols = grid.cols(), r0 = cell / cols, c0 = cell % cols;
  for (int r = std::max(r0 - 1, 0); r <= std::min(r0 + 1, rows - 1); ++r) {
    for (int c = std::max(c0 - 1, 0); c <= std::min(c0 + 1, cols - 1); ++c) {
      if (!f(static_cast<size_t>(r * cols + c))) return false;
    }
  }
  return true;
}

// The measured removal rate of a class: pixels seen as it before the seen cleans minus after,
// over the pixels truly it before, with the prior's pseudo-observation of `pseudo` pixels of
// which (k − 1)/k leave (eq. 10's uniform start).
double MeasuredRate(double before, double after, double truly, double pseudo, int k) {
  return (before - after + pseudo * (k - 1) / k) / (truly + pseudo);
}

// An outcome's pixels no delivered cell holds: read at the whole table's floors.
constexpr uint32_t kNoCell = std::numeric_limits<uint32_t>::max();

// One seen outcome of class j (TransitionLearner::outcomes_, 2k + 1 numbers from `at`): its
// pixels before, after, and truly j before (less `noise`, what the floors show of j on its
// pixels: TransitionLearner::NoisePixels).
struct ClassOutcome {
  double before, after, truly;
};
ClassOutcome OutcomeOf(const std::vector<double>& outcomes, size_t at, size_t k, size_t j, double noise) {
  const double b = outcomes[at + j];
  return {b, outcomes[at + k + j], std::max(b - noise, 0.1 * b)};
}

}  // namespace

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
  if (!(config.stop_fraction >= 0 && config.stop_fraction < 1)) {
    throw std::invalid_argument(core::FieldError("stop_fraction", config.stop_fraction, "must be in [0, 1)"));
  }
  if (!(config.stop_confidence >= 0.5 && config.stop_confidence < 1)) {
    throw std::invalid_argument(core::FieldError("stop_confidence", config.stop_confidence, "must be in [0.5, 1)"));
  }
  if (!(config.useful_share >= 0 && config.useful_share <= 1)) {
    throw std::invalid_argument(core::FieldError("useful_share", config.useful_share, "must be in [0, 1]"));
  }
  upper_z_ = NormalQuantile(config.stop_confidence);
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
  {  // the class the cells seen at reset show least of, of those they show at all (Gains)
    const size_t n = static_cast<size_t>(spec().num_cells()), k = static_cast<size_t>(spec().num_classes);
    std::vector<double> share(k, 0.0);
    for (size_t c = 0; c < n; ++c) {
      if (!first.observation.observed[c]) continue;
      for (size_t j = 0; j < k; ++j) share[j] += first.observation.class_probs[c * k + j];
    }
    rarest_ = -1;
    for (size_t j = 0; j < k; ++j) {
      if (share[j] > 0.0 && (rarest_ < 0 || share[j] < share[static_cast<size_t>(rarest_)])) rarest_ = static_cast<int>(j);
    }
  }
  pixels_sum_ = 0.0;
  outcomes_.clear();
  outcome_cells_.clear();
  const size_t n = static_cast<size_t>(spec().num_cells()), k = static_cast<size_t>(spec().num_classes);
  win_sum_.assign(n * k, 0.0);
  win_frames_.assign(n, 0);
  latest_.assign(n * k, 0.0f);
  owed_shift_.assign(n * k, 0.0);
  owed_.assign(n, 0);
  open_at_.assign(n, -1);
  open_pixels_.assign(n, 0.0);
  open_first_.assign(n * k, 0.0);
  open_contrib_.assign(n * k, 0.0);
  before_shift_.assign(k, 0.0);
  after_shift_.assign(k, 0.0);
  AddBaseline(first.observation);
  seen_from_.assign(static_cast<size_t>(spec().num_cells()), {});
  belief_.Reset(first.observation.class_probs, spec().num_classes, spec().grid.rows(), spec().grid.cols());
  dirt_ = {};
  dirt_ = belief_.Update(Reading());
}

void TransitionLearner::AddBaseline(const core::Observation& obs) {
  const size_t n = static_cast<size_t>(spec().num_cells()), k = static_cast<size_t>(spec().num_classes);
  // only frames in which the arm is not near a cell are alike for it: where the arm hides a
  // neighbour, its links may hide a part of the cell too, another part from each pose, and the
  // cell's reading over the pixels seen differs from pose to pose; such a frame ends the cell's
  // window (an outcome it delivers is measured on its own frames, as the counts are)
  auto clear = [&](size_t c) {
    return AllAround(spec().grid, static_cast<int>(c), [&](size_t i) { return obs.observed[i] != 0; });
  };
  for (size_t c = 0; c < n; ++c) {
    if (!obs.observed[c]) continue;
    if (!clear(c)) {
      CloseWindow(c, false);
      continue;
    }
    for (size_t j = 0; j < k; ++j) {
      win_sum_[c * k + j] += obs.class_probs[c * k + j];
      latest_[c * k + j] = obs.class_probs[c * k + j];
    }
    ++win_frames_[c];
    UpdateAfter(c, false);
  }
}

void TransitionLearner::UpdateAfter(size_t c, bool exclude_latest) {
  const int at = open_at_[c];
  const size_t k = static_cast<size_t>(spec().num_classes);
  const int m = win_frames_[c] - (exclude_latest && win_frames_[c] >= 2 ? 1 : 0);
  if (at < 0 || m < 1) return;
  for (size_t j = 0; j < k; ++j) {
    const double sum = win_sum_[c * k + j] - (m < win_frames_[c] ? latest_[c * k + j] : 0.0);
    double& after = outcomes_[static_cast<size_t>(at) + k + j];
    double& contrib = open_contrib_[c * k + j];
    // the window's mean against the first frame after, in the outcome's pixels (after stays >= 0)
    const double now = std::max((sum / m - open_first_[c * k + j]) * open_pixels_[c], contrib - after);
    after += now - contrib;
    after_shift_[j] += now - contrib;
    contrib = now;
  }
}

void TransitionLearner::CloseWindow(size_t c, bool exclude_latest) {
  UpdateAfter(c, exclude_latest);
  open_at_[c] = -1;
  win_frames_[c] = 0;
  const size_t k = static_cast<size_t>(spec().num_classes);
  std::fill_n(win_sum_.begin() + static_cast<std::ptrdiff_t>(c * k), k, 0.0);
}

void TransitionLearner::DoObserve(const core::StepResult& result) {
  const int n = spec().num_cells(), k = spec().num_classes;
  const size_t kk = static_cast<size_t>(k);
  const int acted = result.info.acted_cell;
  if (acted >= 0 && acted < n) {
    // the clean's "before": the cell's mean reading since its content last changed, but for the
    // frame the choice was made on — a cell is chosen where that frame's noise shows more than
    // the cell holds, and measured against that frame a clean would seem to remove the noise (a
    // swaying camera's border pixels: a surface's rate 0.07, and a learner that never stopped).
    // A cell seen once since has only that frame; a clean owed twice, its prediction.
    const size_t a = static_cast<size_t>(acted);
    const int m = win_frames_[a];
    for (size_t j = 0; j < kk; ++j) {
      const double latest = latest_[a * kk + j];
      owed_shift_[a * kk + j] = !owed_[a] && m >= 2 ? (win_sum_[a * kk + j] - latest) / (m - 1) - latest : 0.0;
    }
    owed_[a] = 1;
    // the clean may change the cell and its neighbours: their windows end (the cell's without
    // the frame it was chosen on, likewise) and start anew
    AllAround(spec().grid, acted, [&](size_t i) {
      CloseWindow(i, i == a);
      return true;
    });
  }
  // a clean counts once its outcome has been seen (in occluded mode, maybe steps later): the
  // owed cells the camera sees now are those whose outcomes this step delivers
  int seen = 0;
  for (int32_t c : result.info.cell_transitions) seen += c;
  if (seen > 0) {
    ++seen_cleans_;
    pixels_sum_ += seen;  // the cells' size in pixels, from what the cleans' outcomes count
    const size_t at = outcomes_.size();
    outcomes_.resize(at + 2 * kk + 1, 0.0);
    for (int i = 0; i < k; ++i) {
      for (int j = 0; j < k; ++j) {
        const double c = result.info.cell_transitions[static_cast<size_t>(i * k + j)];
        outcomes_[at + static_cast<size_t>(i)] += c;      // seen as i before
        outcomes_[at + static_cast<size_t>(k + j)] += c;  // seen as j after
      }
    }
    outcomes_[at + 2 * kk] = seen;
    std::vector<size_t> delivered;
    for (size_t c = 0; c < static_cast<size_t>(n); ++c) {
      if (owed_[c] && result.observation.observed[c]) delivered.push_back(c);
    }
    // the counted pixels shared alike among the cells delivered together (one in retract mode)
    const double per_cell = delivered.empty() ? 0.0 : seen / static_cast<double>(delivered.size());
    outcome_cells_.emplace_back();
    for (size_t c : delivered) outcome_cells_.back().push_back({static_cast<uint32_t>(c), per_cell});
    if (delivered.empty()) outcome_cells_.back().push_back({kNoCell, static_cast<double>(seen)});  // the table's floors
    for (size_t c : delivered) {
      for (size_t j = 0; j < kk; ++j) {
        // a baseline's shift moves pixels between classes (the readings sum to 1): before stays >= 0
        const double shift = std::max(owed_shift_[c * kk + j] * per_cell, -outcomes_[at + j]);
        outcomes_[at + j] += shift;
        before_shift_[j] += shift;
        open_first_[c * kk + j] = result.observation.class_probs[c * kk + j];
        open_contrib_[c * kk + j] = 0.0;
      }
      owed_[c] = 0;
      // the "after" likewise: the mean of the frames from this one until the cell's content
      // changes again (noise that a choice took for dirt comes back in them; removed dirt does not)
      open_at_[c] = static_cast<int>(at);
      open_pixels_[c] = per_cell;
    }
  } else {
    for (size_t c = 0; c < static_cast<size_t>(n); ++c) {
      if (owed_[c] && result.observation.observed[c]) owed_[c] = 0;  // seen, yet nothing counted
    }
  }
  AddBaseline(result.observation);
  counts_.AddCounts(result.info.cell_transitions);  // eq. 9: observed pixels only
  belief_.Observe(result.info.acted_cell, result.observation);
  const int tool = result.observation.tool_cell;
  if (tool >= 0 && tool < spec().num_cells()) seen_from_[static_cast<size_t>(tool)] = result.observation.observed;
  if (config_.stop == StopRule::kExcess) dirt_ = belief_.Update(Reading());
}

std::vector<uint8_t> TransitionLearner::Choosable(const core::StepResult& latest, std::span<const double> gain) const {
  const int n = spec().num_cells();
  const std::vector<int>& owed = pending();
  std::vector<uint8_t> seen(static_cast<size_t>(n), 0), hidden(static_cast<size_t>(n), 0);
  double best_seen = -1.0, best_hidden = -1.0;
  for (int a = 0; a < n; ++a) {
    const size_t i = static_cast<size_t>(a);
    if (!latest.info.action_mask[i] || (!owed.empty() && owed[i] > 0)) continue;
    if (latest.observation.observed[i]) {
      seen[i] = 1;
      best_seen = std::max(best_seen, gain[i]);
    } else {
      hidden[i] = 1;
      best_hidden = std::max(best_hidden, gain[i]);
    }
  }
  // seen now and not pending: a cell the camera does not see has a stale reading (a neighbour's
  // clean may have taken or pushed its dirt since); once the belief is informed, the hidden ones
  // too when no cell in view promises useful_share of what the best hidden one does — the dirt
  // left lies under the arm's links, and no clean of a cell in view is worth its action
  if (Informed() && best_hidden > 0.0 && best_seen < config_.useful_share * best_hidden) {
    for (int a = 0; a < n; ++a) seen[static_cast<size_t>(a)] |= hidden[static_cast<size_t>(a)];
  }
  if (best_seen >= 0.0) return seen;
  if (best_hidden >= 0.0) return hidden;
  // the pending ones only when nothing else is allowed
  for (int a = 0; a < n; ++a) seen[static_cast<size_t>(a)] = latest.info.action_mask[static_cast<size_t>(a)];
  return seen;
}

std::vector<float> TransitionLearner::CellBelief(const core::Observation& obs, int cell) const {
  const size_t k = static_cast<size_t>(spec().num_classes);
  const float* row = &obs.class_probs[static_cast<size_t>(cell) * k];
  std::vector<float> p(row, row + k);
  const std::vector<int>& owed = pending();
  for (int left = owed.empty() ? 0 : owed[static_cast<size_t>(cell)]; left > 0; --left) {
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

double TransitionLearner::Value(const core::Observation& obs, int cell, double gain) const {
  return alpha() * gain - (1.0 - alpha()) * spec().grid.Distance(obs.tool_cell, cell);
}

double TransitionLearner::StopStatistic(const core::Observation& obs) const {
  switch (config_.stop) {
    case StopRule::kLambdaPrinted:
      return model::StopLambda(counts_, obs.class_probs, model::LambdaForm::kPrinted);
    case StopRule::kLambdaWeighted:
      return model::StopLambda(counts_, obs.class_probs, model::LambdaForm::kWeighted);
    case StopRule::kExcess: {
      // the one-sided upper bound at stop_confidence (normal approximation of the sum), over
      // what the table showed — or one pixel's worth, when it showed less: a bare table
      const ReadingModel m = Reading();
      const double pixel = m.pixels > 0 ? m.MaxRemovable() / m.pixels : 0.0;
      const double shown = std::max(dirt_.at_reset, pixel);
      return shown > 0.0 ? dirt_.Upper(upper_z_) / shown : 0.0;
    }
  }
  return 0.0;
}

bool TransitionLearner::ShouldStop(const core::Observation& obs) const {
  if (config_.stop == StopRule::kExcess) {
    return seen_cleans_ >= config_.min_actions && StopStatistic(obs) <= config_.stop_fraction;
  }
  return StopStatistic(obs) < 1.0;
}

bool TransitionLearner::Informed() const {
  return config_.stop == StopRule::kExcess && seen_cleans_ >= config_.min_actions;
}

std::vector<double> TransitionLearner::Gains(const core::StepResult& latest) const {
  if (Informed()) return dirt_.now;
  std::vector<double> gain(static_cast<size_t>(spec().num_cells()));
  if (seen_cleans_ == 0 && rarest_ >= 0) {
    // no outcome seen yet: eq. 10's uniform prior has every class change alike, and eq. 6 would
    // clean the tool's own cell, whatever it holds (a wasted first action on most tables). The
    // agent goes for the class the table shows least of at reset instead: most of a table is its
    // surface, its dirt a little — or a stain, and the clean shows which (docs/mdp.md)
    for (size_t a = 0; a < gain.size(); ++a) gain[a] = CellBelief(latest.observation, static_cast<int>(a))[static_cast<size_t>(rarest_)];
    return gain;
  }
  for (int a = 0; a < spec().num_cells(); ++a) {
    gain[static_cast<size_t>(a)] = model::ExpectedChange(counts_, CellBelief(latest.observation, a));
  }
  return gain;
}

core::Action TransitionLearner::DoAct(const core::StepResult& latest) {
  const core::Observation& obs = latest.observation;
  if (ShouldStop(obs)) return {spec().stop_action()};
  const std::vector<double> gain = Gains(latest);
  const std::vector<uint8_t> choosable = Choosable(latest, gain);
  int best = -1;
  double best_value = -std::numeric_limits<double>::infinity();
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (!choosable[static_cast<size_t>(a)]) continue;
    const double v = Value(obs, a, gain[static_cast<size_t>(a)]);
    if (v > best_value) {  // ties: the lowest index
      best_value = v;
      best = a;
    }
  }
  if (best < 0) return {spec().stop_action()};
  return {Worthwhile(latest, best, gain)};
}

double TransitionLearner::NoisePixels(size_t outcome, size_t j) const {
  const size_t k = static_cast<size_t>(spec().num_classes);
  const std::vector<double>& cell = dirt_.cell_floor;
  const double table = dirt_.floor.empty() ? 0.0 : dirt_.floor[j];
  double noise = 0.0;
  for (const auto& [c, pixels] : outcome_cells_[outcome]) noise += (cell.empty() || c == kNoCell ? table : cell[c * k + j]) * pixels;
  return noise;
}

bool TransitionLearner::SurfaceWhereAlone(int j, int first, double pseudo) const {
  const size_t k = static_cast<size_t>(spec().num_classes), stride = 2 * k + 1;
  const size_t cj = static_cast<size_t>(j), cf = static_cast<size_t>(first);
  // the outcomes of cleans whose cells showed the most removable class within its noise before
  // (at most the Poisson mean of their floors over the outcome's pixels, plus z of its sd)
  std::vector<ClassOutcome> alone;
  double before = 0.0, after = 0.0, truly = 0.0;
  for (size_t at = 0; at < outcomes_.size(); at += stride) {
    const double noise = NoisePixels(at / stride, cf);
    if (outcomes_[at + cf] > noise + upper_z_ * std::sqrt(noise)) continue;
    const ClassOutcome o = OutcomeOf(outcomes_, at, k, cj, NoisePixels(at / stride, cj));
    if (!(o.before > 0.0)) continue;
    alone.push_back(o);
    before += o.before;
    after += o.after;
    truly += o.truly;
  }
  // one outcome has no scatter to measure: what a clean takes moves in debris, not in pixels
  if (alone.size() < 2) return false;
  const double rate = MeasuredRate(before, after, truly, pseudo, static_cast<int>(k));
  const double rho = std::clamp(rate, 0.0, 1.0);
  double scatter = 0.0;
  for (const ClassOutcome& o : alone) {
    const double e = (o.before - o.after) - rho * o.truly;
    scatter += e * e;
  }
  return SurfaceByTheEvidence(rate, std::sqrt(scatter) / (truly + pseudo));
}

ReadingModel TransitionLearner::Reading() const {
  const int k = spec().num_classes;
  ReadingModel m;
  m.removal.assign(static_cast<size_t>(k), 0.0);
  const double prior = counts_.prior();
  // removal net of noise: pixels seen as j before a clean minus after, over the pixels truly j
  // before (those seen as j less what noise shows as j on the counted pixels); the prior is a
  // pseudo-observation of k·prior pixels of which (k-1)/k leave (eq. 10's uniform start).
  // Its variance, by the delta method of this ratio over the seen outcomes: each outcome's
  // residual (removed − ρ_j · truly) squared, over the denominator squared — the binomial
  // scatter of what a clean takes and the noise of both readings, as the outcomes show them.
  const double pseudo = prior * k;
  m.removal_variance.assign(static_cast<size_t>(k), 0.0);
  const size_t stride = 2 * static_cast<size_t>(k) + 1;
  for (int j = 0; j < k; ++j) {
    double before = 0.0, after = 0.0;
    for (int i = 0; i < k; ++i) {
      before += counts_.Count(j, i) - prior;
      after += counts_.Count(i, j) - prior;
    }
    // against the windows' means (DoObserve)
    before = std::max(before + before_shift_[static_cast<size_t>(j)], 0.0);
    after = std::max(after + after_shift_[static_cast<size_t>(j)], 0.0);
    // less what noise shows of j on the counted pixels, each outcome's cells at their own
    // floors (the last update's: a stain's, a patch's, the table's): a stain whose border reads
    // as the beans' class for a few percent of its pixels is not dirt that its cleans failed to take
    std::vector<double> outcome_noise(outcome_cells_.size());
    double noise = 0.0;
    for (size_t o = 0; o < outcome_cells_.size(); ++o) noise += outcome_noise[o] = NoisePixels(o, static_cast<size_t>(j));
    const double truly = std::max(before - noise, 0.1 * before);
    m.measured.push_back(MeasuredRate(before, after, truly, pseudo, k));
    const double rho = std::clamp(m.measured.back(), 0.0, 1.0);
    m.removal[static_cast<size_t>(j)] = rho;
    double scatter = 0.0;
    for (size_t at = 0; at < outcomes_.size(); at += stride) {
      const ClassOutcome o = OutcomeOf(outcomes_, at, static_cast<size_t>(k), static_cast<size_t>(j), outcome_noise[at / stride]);
      const double e = (o.before - o.after) - rho * o.truly;
      scatter += e * e;
    }
    m.removal_variance[static_cast<size_t>(j)] = scatter / ((truly + pseudo) * (truly + pseudo));
  }
  // a class the seen cleans show a clean removes at most stop_fraction as fast as the most
  // removable one (its rate z sd higher, at the stop's confidence) removes nothing: a surface's
  // net change is noise around none, clamped at 0 a small positive rate half the time, and that
  // rate over a surface's many pixels would read as dirt no clean takes. So does a class that
  // the evidence shows a surface (SurfaceByTheEvidence): a swaying camera moves a stain's border
  // across a cell by tens of pixels, one clean's outcome can put its rate at 0.15 ± 0.15, and
  // the first rule keeps it for tens of cleans. The most removable class is never zeroed by the
  // evidence alone: cleans of cells that held no dirt (on a table whose colours perception split
  // wrongly) show every class a surface, and the learner stopped at once with all its dirt
  // left. A class seen too little to tell keeps its rate (the prior presumes it removable).
  const double most = m.MaxRemovable();
  const size_t first = static_cast<size_t>(std::max_element(m.removal.begin(), m.removal.end()) - m.removal.begin());
  for (int j = 0; j < k; ++j) {
    const size_t i = static_cast<size_t>(j);
    const double sd = std::sqrt(m.removal_variance[i]);
    if (m.removal[i] + upper_z_ * sd <= config_.stop_fraction * most || (i != first && SurfaceByTheEvidence(m.measured[i], sd)) ||
        (i != first && m.removal[i] > 0.0 && SurfaceWhereAlone(j, static_cast<int>(first), pseudo))) {
      m.removal[i] = 0.0;
    }
  }
  // the cells' size in pixels: what the seen outcomes counted, per step that delivered some
  m.pixels = seen_cleans_ > 0 ? pixels_sum_ / seen_cleans_ : 0.0;
  return m;
}

int TransitionLearner::Uncover(const core::StepResult& latest, const std::vector<double>& gain) const {
  if (!Informed()) return -1;
  const int n = spec().num_cells();
  const std::vector<uint8_t> choosable = Choosable(latest, gain);
  // what seeing a cell the camera does not see now takes off the stop's bound: its sd's share
  std::vector<double> unsure(static_cast<size_t>(n), 0.0);
  bool any = false;
  for (int c = 0; c < n; ++c) {
    const size_t i = static_cast<size_t>(c);
    if (latest.observation.observed[i]) continue;
    unsure[i] = upper_z_ * std::sqrt(dirt_.var[i]);
    any |= unsure[i] > 0.0;
  }
  if (!any) return -1;
  double most = 0.0;
  for (int a = 0; a < n; ++a) {
    if (choosable[static_cast<size_t>(a)]) most = std::max(most, gain[static_cast<size_t>(a)]);
  }
  // what the camera would uncover from each cell the tool has been at (its view from there)
  std::vector<int> tools;
  std::vector<double> uncovers;
  for (int t = 0; t < n; ++t) {
    const std::vector<uint8_t>& seen = seen_from_[static_cast<size_t>(t)];
    if (seen.empty()) continue;
    double sum = 0.0;
    for (int c = 0; c < n; ++c) {
      if (seen[static_cast<size_t>(c)]) sum += unsure[static_cast<size_t>(c)];
    }
    tools.push_back(t);
    uncovers.push_back(sum);
  }
  if (tools.empty()) return -1;
  int best = -1;
  double best_seen = 0.0, best_score = 0.0, best_value = 0.0;
  for (int a = 0; a < n; ++a) {
    if (!choosable[static_cast<size_t>(a)]) continue;
    // as the camera saw the table with the tool at the nearest cell the tool has been at
    size_t from = 0;
    double nearest = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < tools.size(); ++i) {
      const double d = spec().grid.Distance(a, tools[i]);
      if (d < nearest) nearest = d, from = i;
    }
    // less the cell itself, which the arm will stand over
    const bool self = seen_from_[static_cast<size_t>(tools[from])][static_cast<size_t>(a)] != 0;
    const double uncovered = uncovers[from] - (self ? unsure[static_cast<size_t>(a)] : 0.0);
    const double score = gain[static_cast<size_t>(a)] + uncovered;
    const double value = Value(latest.observation, a, gain[static_cast<size_t>(a)]);
    if (best < 0 || score > best_score || (score == best_score && value > best_value)) {
      best = a, best_score = score, best_value = value, best_seen = uncovered;
    }
  }
  // only when seeing is worth more than any clean in reach
  return best_seen > most ? best : -1;
}

std::vector<uint8_t> TransitionLearner::Useful(const core::StepResult& latest, const std::vector<double>& gain) const {
  const int n = spec().num_cells();
  const std::vector<uint8_t> choosable = Choosable(latest, gain);
  double most = 0.0;
  for (int a = 0; a < n; ++a) {
    if (choosable[static_cast<size_t>(a)]) most = std::max(most, gain[static_cast<size_t>(a)]);
  }
  std::vector<uint8_t> useful(static_cast<size_t>(n), 0);
  for (int a = 0; a < n; ++a) {
    useful[static_cast<size_t>(a)] = most > 0.0 && choosable[static_cast<size_t>(a)] && gain[static_cast<size_t>(a)] >= config_.useful_share * most;
  }
  return useful;
}

int TransitionLearner::Worthwhile(const core::StepResult& latest, int choice, const std::vector<double>& gain) const {
  // eq. 6 alone re-cleans the tool's own clean cell for ever once no trip pays for its travel
  // (a few beans far away; or, before the belief is informed, the start cell — a few of its
  // pixels read as a class the prior still calls removable — while the dirt lies a trip away,
  // and its repeats teach the counts that dirt stays): while the stop rule says dirt is left,
  // go for the cell of most expected removable dirt instead. Before the belief is informed,
  // eq. 6's choice stands unless it repeats a clean whose outcome was seen.
  if (!Informed() && !belief_.OutcomeSeen(choice)) return choice;
  if (const int uncover = Uncover(latest, gain); uncover >= 0) return uncover;
  const std::vector<uint8_t> useful = Useful(latest, gain);
  if (useful[static_cast<size_t>(choice)]) return choice;
  int best = -1;
  for (int a = 0; a < spec().num_cells(); ++a) {
    if (useful[static_cast<size_t>(a)] && (best < 0 || gain[static_cast<size_t>(a)] > gain[static_cast<size_t>(best)])) best = a;
  }
  return best < 0 ? spec().stop_action() : best;
}

}  // namespace cleanarena::agents
