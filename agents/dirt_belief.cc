#include "agents/dirt_belief.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "env/core/check.h"

namespace cleanarena::agents {
namespace {

// EM iterations for the prior: from a flat start, then per update from the previous fit (the
// model changes little from one step to the next)
constexpr int kEmFirst = 400;
constexpr int kEmNext = 30;
constexpr double kRevive = 1e-3;

// Normalises w in place; a vector with no mass (every bin ruled out, which finite readings
// do not produce, but a model change could) becomes `fallback`.
void Normalise(std::vector<double>& w, const std::vector<double>& fallback) {
  double sum = 0.0;
  for (double x : w) sum += x;
  if (!(sum > 0.0) || !std::isfinite(sum)) {
    w = fallback;
    return;
  }
  for (double& x : w) x /= sum;
}

}  // namespace

double ReadingModel::Reading(std::span<const float> probs) const {
  double z = 0.0;
  for (size_t j = 0; j < probs.size(); ++j) z += removal[j] * probs[j];
  return z;
}

double ReadingModel::MaxRemovable() const {
  double most = 0.0;
  for (double r : removal) most = std::max(most, r);
  return most;
}

void DirtBelief::Reset(std::span<const float> class_probs, int k, int rows, int cols) {
  CLEANARENA_CHECK(k > 0 && rows > 0 && cols > 0 && class_probs.size() == static_cast<size_t>(rows * cols * k));
  k_ = k;
  rows_ = rows;
  cols_ = cols;
  const size_t n = class_probs.size() / static_cast<size_t>(k);
  history_.assign(n, {});
  pending_.assign(n, 0);
  for (auto& p : priors_) p.clear();
  for (size_t c = 0; c < n; ++c) {
    const float* row = &class_probs[c * static_cast<size_t>(k)];
    history_[c].push_back({std::vector<float>(row, row + k), 0});
  }
}

void DirtBelief::Observe(int acted, const core::Observation& obs) {
  const size_t k = static_cast<size_t>(k_);
  CLEANARENA_CHECK(obs.class_probs.size() == history_.size() * k && obs.observed.size() == history_.size());
  if (acted >= 0) {
    CLEANARENA_CHECK(static_cast<size_t>(acted) < history_.size());
    ++history_[static_cast<size_t>(acted)].back().cleans_after;
    ++pending_[static_cast<size_t>(acted)];
  }
  for (size_t c = 0; c < history_.size(); ++c) {
    if (!obs.observed[c]) continue;  // hidden: its reading is the last one seen
    const float* row = &obs.class_probs[c * k];
    std::vector<Reading>& h = history_[c];
    if (h.back().cleans_after > 0) {
      h.push_back({std::vector<float>(row, row + k), 0});  // the outcome of the cleans
    } else {
      h.back().probs.assign(row, row + k);  // no clean since: the newest reading of the same state
    }
    pending_[c] = 0;
  }
}

DirtBelief::Expectation DirtBelief::Update(const ReadingModel& model) {
  const size_t n = history_.size(), k = static_cast<size_t>(k_);
  Expectation out;
  out.now.assign(n, 0.0);
  const double u_max = model.MaxRemovable();
  if (!(u_max > 0.0) || !(model.pixels > 0.0) || n == 0) return out;
  CLEANARENA_CHECK(model.removal.size() == k);

  // bins: u_0 = 0, then from half a pixel's worth u_lo to u_max, quadratically (dense where
  // the decisions are); a reading resolves whole pixels, so less than half a pixel of dirt is
  // none. And their half-widths (the resolution of the grid there).
  constexpr size_t B = kBins;
  const double u_lo = std::min(0.5 * u_max / model.pixels, u_max);
  std::vector<double> u(B), half(B);
  for (size_t i = 1; i < B; ++i) {
    const double t = static_cast<double>(i - 1) / (B - 2);
    u[i] = u_lo + (u_max - u_lo) * t * t;
  }
  for (size_t i = 0; i < B; ++i) {
    const double lo = i > 0 ? u[i - 1] : u[0], hi = i + 1 < B ? u[i + 1] : u[B - 1];
    half[i] = (hi - lo) / 4.0;
  }

  // the noise floors, from the first readings: what noise shows of class j on the cells that
  // hold none, which are most cells of a table. Where noise is sparse (at least 5 % of the
  // cells show no pixel of j), from the share that show none: (1 - f)^pixels. Otherwise the
  // lower half of the cells' readings of j is taken as the lower half of the noise-only
  // readings, whose mean lies 0.798 sd below theirs (normal). Classes most cells show (the
  // table) get no floor, and cleaning does not remove them.
  out.floor.assign(k, 0.0);
  std::vector<float> values(n);
  for (size_t j = 0; j < k; ++j) {
    for (size_t c = 0; c < n; ++c) values[c] = history_[c].front().probs[j];
    std::sort(values.begin(), values.end());
    const size_t lower = (n + 1) / 2;  // the lower half of the cells
    if (values[lower - 1] >= 0.5f) continue;
    const double none = static_cast<double>(
        std::lower_bound(values.begin(), values.end(), static_cast<float>(0.5 / model.pixels)) - values.begin());
    double f = 0.0;
    if (none >= 0.05 * static_cast<double>(n)) {
      f = 1.0 - std::pow(none / static_cast<double>(n), 1.0 / model.pixels);
    } else {
      double low = 0.0;
      for (size_t c = 0; c < lower; ++c) low += values[c];
      low /= static_cast<double>(lower);
      f = low;
      for (int it = 0; it < 3; ++it) f = low + 0.798 * std::sqrt(std::max(0.0, f * (1.0 - f)) / model.pixels);
    }
    out.floor[j] = std::min(f, 1.0);
  }
  double offset = 0.0, floors = 0.0, var = 0.0;
  for (size_t j = 0; j < k; ++j) {
    offset += model.removal[j] * out.floor[j];
    floors += out.floor[j];
    var += model.removal[j] * model.removal[j] * out.floor[j] * (1.0 - out.floor[j]) / model.pixels;
  }
  out.sd = std::sqrt(var);
  const double gain = std::max(0.05, 1.0 - floors);
  // a reading is quantised to whole pixels: never sharper than half a pixel of dirt
  const double sd = std::max(out.sd, 0.5 * u_max / model.pixels);
  // relative to its largest value, so that a reading far from every bin (a model change, a
  // reading the model cannot explain) still ranks the bins instead of underflowing to zero
  auto likelihood = [&](std::span<const float> probs, std::vector<double>& l) {
    const double z = model.Reading(probs);
    l.resize(B);
    double least = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < B; ++i) {
      const double r = (z - offset - gain * u[i]) / sd;
      l[i] = r * r;
      least = std::min(least, l[i]);
    }
    for (size_t i = 0; i < B; ++i) l[i] = std::exp(-0.5 * (l[i] - least));
  };

  // the priors: EM over the first readings (the mixture that makes them most likely), one per
  // neighbourhood group — debris lies in clusters, and a bean across a cell border leaves a
  // sliver in the next cell that one noisy reading cannot tell from noise: cells next to a
  // cell whose first reading stands out of the noise (3 sd) hold dirt more often than the rest
  std::vector<std::vector<double>> first(n);
  std::vector<uint8_t> stands_out(n);
  for (size_t c = 0; c < n; ++c) {
    likelihood(history_[c].front().probs, first[c]);
    stands_out[c] = model.Reading(history_[c].front().probs) > offset + 3.0 * sd;
  }
  group_.assign(n, kFar);
  for (size_t c = 0; c < n; ++c) {
    if (stands_out[c]) {
      group_[c] = kStandsOut;
      continue;
    }
    const int row = static_cast<int>(c) / cols_, col = static_cast<int>(c) % cols_;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        const int r2 = row + dr, c2 = col + dc;
        if (r2 < 0 || c2 < 0 || r2 >= rows_ || c2 >= cols_) continue;
        if (stands_out[static_cast<size_t>(r2 * cols_ + c2)]) group_[c] = kNear;
      }
    }
  }
  const std::vector<double> flat(B, 1.0 / B);
  std::vector<double> next(B), post(B);
  for (int g = 0; g < kGroups; ++g) {
    std::vector<double>& prior = priors_[static_cast<size_t>(g)];
    const bool warm = prior.size() == B;
    if (!warm) prior = flat;
    // EM never revives a bin it has emptied: keep a trace of every bin (the last fit was made
    // under another model)
    for (size_t i = 0; i < B; ++i) prior[i] = (1.0 - kRevive) * prior[i] + kRevive * flat[i];
    size_t members = 0;
    for (size_t c = 0; c < n; ++c) members += group_[c] == g;
    if (members == 0) continue;
    for (int it = 0, iterations = warm ? kEmNext : kEmFirst; it < iterations; ++it) {
      std::fill(next.begin(), next.end(), 0.0);
      for (size_t c = 0; c < n; ++c) {
        if (group_[c] != g) continue;
        for (size_t i = 0; i < B; ++i) post[i] = prior[i] * first[c][i];
        Normalise(post, prior);
        for (size_t i = 0; i < B; ++i) next[i] += post[i];
      }
      for (size_t i = 0; i < B; ++i) prior[i] = next[i] / static_cast<double>(members);
    }
  }

  // a clean: u -> (1 - ρ) u, spread binomially over the cell's pixels, from each bin to all
  double stay_num = 0.0, stay_den = 0.0;
  for (size_t j = 0; j < k; ++j) {
    stay_num += model.removal[j] * model.removal[j] * (1.0 - model.removal[j]);
    stay_den += model.removal[j] * model.removal[j];
  }
  const double stay = stay_den > 0.0 ? stay_num / stay_den : 1.0;
  std::vector<double> clean(B * B);  // [from][to]
  for (size_t i = 0; i < B; ++i) {
    const double mean = stay * u[i];
    const double spread = u_max * u[i] * stay * (1.0 - stay) / model.pixels;  // binomial variance
    double sum = 0.0;
    for (size_t t = 0; t < B; ++t) {
      const double v = spread + half[t] * half[t];
      const double d = u[t] - mean;
      clean[i * B + t] = std::exp(-0.5 * d * d / v) * half[t];
      sum += clean[i * B + t];
    }
    for (size_t t = 0; t < B; ++t) clean[i * B + t] = sum > 0.0 ? clean[i * B + t] / sum : (t == 0);
  }

  std::vector<double> l;
  for (size_t c = 0; c < n; ++c) {
    const std::vector<double>& prior = priors_[group_[c]];
    std::vector<double> belief = prior;
    double at_reset = -1.0;
    for (const Reading& r : history_[c]) {
      const bool front = &r == &history_[c].front();
      if (!front) likelihood(r.probs, l);
      const std::vector<double>& lr = front ? first[c] : l;  // the prior's fit computed the first
      for (size_t i = 0; i < B; ++i) belief[i] *= lr[i];
      Normalise(belief, prior);
      if (at_reset < 0.0) {  // what the first reading alone says
        at_reset = 0.0;
        for (size_t i = 0; i < B; ++i) at_reset += belief[i] * u[i];
      }
      for (int s = 0; s < r.cleans_after; ++s) {
        std::fill(next.begin(), next.end(), 0.0);
        for (size_t i = 0; i < B; ++i) {
          if (belief[i] == 0.0) continue;
          const double* row = &clean[i * B];
          for (size_t t = 0; t < B; ++t) next[t] += belief[i] * row[t];
        }
        for (size_t i = 0; i < B; ++i) belief[i] = (1.0 - kComeBack) * next[i] + kComeBack * prior[i];
      }
    }
    double e = 0.0, e2 = 0.0;
    for (size_t i = 0; i < B; ++i) e += belief[i] * u[i], e2 += belief[i] * u[i] * u[i];
    out.now[c] = e;
    out.total += e;
    out.variance += std::max(0.0, e2 - e * e);
    out.at_reset += at_reset;
  }
  return out;
}

}  // namespace cleanarena::agents
