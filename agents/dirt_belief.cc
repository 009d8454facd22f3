#include "agents/dirt_belief.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <unordered_map>

#include "env/core/check.h"

namespace cleanarena::agents {
namespace {

// ln Γ(x), thread-safe: std::lgamma also stores Γ's sign in the process-wide `signgam`, a data
// race between the agents a tournament runs on its threads (ThreadSanitizer's find).
// lgamma_r is glibc's reentrant form of the same computation: the same values.
double LogGamma(double x) {
  int sign = 0;
  return ::lgamma_r(x, &sign);
}

// EM iterations for the prior: from a flat start, then per update from the previous fit (the
// model changes little from one step to the next)
constexpr int kEmFirst = 400;
constexpr int kEmNext = 30;
constexpr double kRevive = 1e-3;
// draws of the priors' uncertainty
constexpr int kDraws = 48;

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

// Noise counts per cell on the cells without class j: Poisson(λ). The maximum-likelihood λ
// from the readings that show at most T pixels of j (a Poisson truncated at T), T two sd above
// a first guess λ0: the dirty cells, which show more, do not count as noise. `values` are the
// readings' fractions of j with their weights (a cell's readings together count as the
// readings they are worth: one under a frozen noise), sorted by value; `pixels` per cell.
double PoissonNoiseRate(const std::vector<std::pair<float, double>>& values, double pixels, double lambda0) {
  const int T = std::max(1, static_cast<int>(std::floor(lambda0 + 2.0 * std::sqrt(lambda0))));
  double cells = 0.0, sum = 0.0;
  for (const auto& [v, w] : values) {
    const double x = std::round(v * pixels);
    if (x > T) break;
    cells += w;
    sum += w * x;
  }
  if (!(sum > 0.0)) return 0.0;
  // the score S/λ − N + N·p(T; λ)/F(T; λ) falls with λ: bisection for its zero
  auto score = [&](double lambda) {
    double term = std::exp(-lambda), cdf = 0.0;
    for (int x = 0; x <= T; ++x) {
      cdf += term;
      if (x < T) term *= lambda / (x + 1);
    }
    return sum / lambda - cells + cells * term / cdf;
  };
  double lo = 1e-9, hi = std::max(1.0, 4.0 * (lambda0 + 1.0));
  for (int it = 0; it < 80; ++it) {
    const double mid = 0.5 * (lo + hi);
    (score(mid) > 0.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// One cell's evidence about the noise of one class: its pixels of each surface, and the counts
// of the class its readings showed, each distinct count with its weight.
struct NoiseCell {
  std::vector<double> exposure;                   // [k] pixels of each surface (0: not a surface here)
  std::vector<std::pair<double, double>> counts;  // (count, weight)
  void Add(double count, double weight) {
    for (auto& [x, w] : counts) {
      if (x == count) {
        w += weight;
        return;
      }
    }
    counts.emplace_back(count, weight);
  }
};

// Noise rates per pixel of each surface, f_s in [0, 1]: a clean cell's count of the class is
// Poisson(μ = Σ_s n_s f_s) over its n_s pixels of each surface. Maximum likelihood (with a
// Gamma prior of mean `table_rate` and one cell's `pixels` of exposure per surface, so that a
// surface of a few cells is shrunk to the whole table's rate) over the counts at most
// T = μ + 2√μ (at least 1): a dirty cell shows more and does not count, and the likelihood
// is the Poisson's truncated at T, as PoissonNoiseRate's. T follows the fit (a few rounds);
// each round's rates by the fixed point of the score, f_s ← f_s·Σ n_s y/μ / Σ n_s (1 − p(T)/F(T)).
// The first guess per surface is the median count per pixel over the cells it covers half of.
// k rates (the cells' exposures have k entries); with no cells, each the table's.
std::vector<double> SurfaceNoiseRates(const std::vector<NoiseCell>& cells, size_t k, double table_rate, double pixels) {
  std::vector<double> f(k, table_rate), exposed(k, 0.0);
  for (const NoiseCell& c : cells) {
    for (size_t s = 0; s < k; ++s) exposed[s] += c.exposure[s];
  }
  for (size_t s = 0; s < k; ++s) {
    if (!(exposed[s] > 0.0)) continue;
    std::vector<std::pair<double, double>> rates;  // (count per pixel, pixels)
    for (const NoiseCell& c : cells) {
      double all = 0.0, mean = 0.0, weight = 0.0;
      for (double e : c.exposure) all += e;
      if (!(c.exposure[s] >= 0.5 * all) || !(all > 0.0)) continue;
      for (const auto& [x, w] : c.counts) mean += x * w, weight += w;
      if (weight > 0.0) rates.emplace_back(mean / weight / all, c.exposure[s]);
    }
    if (rates.empty()) continue;
    std::sort(rates.begin(), rates.end());
    double total = 0.0, below = 0.0;
    for (const auto& r : rates) total += r.second;
    for (const auto& [rate, w] : rates) {
      below += w;
      if (below >= 0.5 * total) {
        f[s] = rate;
        break;
      }
    }
  }
  constexpr int kRounds = 3, kSteps = 25;
  std::vector<int> cut(cells.size());
  std::vector<double> num(k), den(k);
  auto mean_of = [&](const NoiseCell& c) {
    double mu = 0.0;
    for (size_t s = 0; s < k; ++s) mu += c.exposure[s] * f[s];
    return mu;
  };
  for (int round = 0; round < kRounds; ++round) {
    for (size_t i = 0; i < cells.size(); ++i) {
      const double mu = mean_of(cells[i]);
      cut[i] = std::max(1, static_cast<int>(std::floor(mu + 2.0 * std::sqrt(mu))));
    }
    for (int step = 0; step < kSteps; ++step) {
      std::fill(num.begin(), num.end(), 0.0);
      std::fill(den.begin(), den.end(), 0.0);
      for (size_t i = 0; i < cells.size(); ++i) {
        const NoiseCell& c = cells[i];
        const double mu = std::max(mean_of(c), 1e-12);
        // p(T)/F(T) of a Poisson(μ): the truncation's pull on the score
        double term = std::exp(-mu), cdf = 0.0;
        for (int x = 0; x <= cut[i]; ++x) {
          cdf += term;
          if (x < cut[i]) term *= mu / (x + 1);
        }
        const double pull = cdf > 0.0 ? term / cdf : 0.0;
        for (const auto& [x, w] : c.counts) {
          if (x > cut[i]) continue;
          for (size_t s = 0; s < k; ++s) {
            num[s] += w * c.exposure[s] * x / mu;
            den[s] += w * c.exposure[s] * (1.0 - pull);
          }
        }
      }
      for (size_t s = 0; s < k; ++s) {
        if (!(exposed[s] > 0.0)) continue;
        f[s] = std::clamp((f[s] * num[s] + table_rate * pixels) / (den[s] + pixels), 0.0, 1.0);
      }
    }
  }
  return f;
}

// The weight in the log-likelihood of each earlier reading of a state read `readings` times,
// when a share `fresh` of the noise is drawn anew between readings (DirtBelief::Expectation::
// fresh_share): (n_eff − 1)/(n − 1), n_eff = n / (1 + (n − 1)(1 − fresh)); the newest has 1.
double EarlierWeight(int readings, double fresh) {
  if (readings <= 1 || !(fresh > 0.0)) return 0.0;
  const double n = static_cast<double>(readings);
  const double n_eff = n / (1.0 + (n - 1.0) * (1.0 - fresh));
  return (n_eff - 1.0) / (n - 1.0);
}

// A cell's own cleans against what the model expects of them: its seen outcomes' drops in the
// reading z, Σ (z_before − z_after), over the drop the model expects, (1 − stay^c) of what
// z_before shows above the noise's mean `offset` — shrunk to 1 by one expected outcome's worth
// (the first one's, and never less than three sd of a difference of two readings, so that
// noise alone cannot move a cell of a few pixels of dirt) on each side: a Beta-like posterior
// mean that one unlucky clean moves to 1/2 at most, and k cleans that change nothing to about
// 1/(1 + k), with its sd. In [0, 1]; 1 (sd 0) for a cell never cleaned, or whose outcomes are
// not seen yet. The drops are summed with their signs (the sum clamped at 0): noise moves a
// single drop both ways and adds nothing on average — clipped at 0 one by one, a stain cell's
// noise alone summed to 1.6 over 129 futile cleans where the signed drops summed to 0.025. Dirt
// that stays where every clean leaves it (a bean stuck where the nozzle's path never passes
// close, a stain the classifier takes for dirt) drives it down, and the cell stops promising a
// change its cleans do not make.
struct Efficacy {
  double mean = 1.0;
  double sd = 0.0;
};
Efficacy CellEfficacy(const ReadingModel& model, const std::vector<DirtBelief::CellReading>& h, double offset, double stay,
                      double noise_sd) {
  double seen = 0.0, expected = 0.0, prior = -1.0;
  for (size_t r = 0; r + 1 < h.size(); ++r) {
    if (h[r].cleans_after == 0) continue;
    const double before = model.Reading(h[r].probs), after = model.Reading(h[r + 1].probs);
    const double drop = (1.0 - std::pow(stay, h[r].cleans_after)) * std::max(0.0, before - offset);
    if (prior < 0.0) prior = std::max(drop, 3.0 * std::sqrt(2.0) * noise_sd);  // a drop noise cannot fake
    seen += before - after;
    expected += drop;
  }
  if (!(prior > 0.0)) return {};
  seen = std::max(0.0, seen);
  // a Beta's mean and sd, in units of the prior's outcome: (prior + expected) / prior trials
  const double mean = std::clamp((prior + seen) / (prior + expected), 0.0, 1.0);
  const double trials = (prior + expected) / prior;
  return {mean, std::sqrt(mean * (1.0 - mean) / (trials + 1.0))};
}

}  // namespace

double ReadingModel::Reading(std::span<const float> probs) const {
  double z = 0.0;
  for (size_t j = 0; j < probs.size(); ++j) z += removal[j] * probs[j];
  return z;
}

double DirtBelief::Expectation::Upper(double z) const {
  double upper = total + z * std::sqrt(variance);
  // a cell's efficacy at its bound: cleans that changed little are as likely bad luck as dirt
  // that stays, until there are enough of them
  for (size_t c = 0; c < efficacy.size() && c < unscaled.size(); ++c) {
    if (efficacy_sd[c] > 0.0) upper += unscaled[c] * (std::min(1.0, efficacy[c] + z * efficacy_sd[c]) - efficacy[c]);
  }
  // the remnants' shift at z sd, by the parabola through 0, 1 and 2 sd (a cell cleaned c
  // times holds about stay^c of what it held: convex in the rate)
  const double a = 2.0 * rate_shift[0] - 0.5 * rate_shift[1], b = 0.5 * (rate_shift[1] - 2.0 * rate_shift[0]);
  // and the cells not seen since a neighbour's clean, at reaches z sd higher (about linear)
  return upper + std::max(0.0, a * z + b * z * z) + z * reach_shift;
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
  rereads_.clear();
  reaches_.clear();
  for (auto& p : priors_) p.clear();
  updates_ = 0;
  for (size_t c = 0; c < n; ++c) {
    const float* row = &class_probs[c * static_cast<size_t>(k)];
    history_[c].push_back({std::vector<float>(row, row + k), 0, {}, 1});
  }
}

void DirtBelief::Observe(int acted, const core::Observation& obs) {
  const size_t k = static_cast<size_t>(k_);
  CLEANARENA_CHECK(obs.class_probs.size() == history_.size() * k && obs.observed.size() == history_.size());
  if (acted >= 0) {
    CLEANARENA_CHECK(static_cast<size_t>(acted) < history_.size());
    ++history_[static_cast<size_t>(acted)].back().cleans_after;
    ++pending_[static_cast<size_t>(acted)];
    const int row = acted / cols_, col = acted % cols_;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        const int r2 = row + dr, c2 = col + dc;
        if ((dr == 0 && dc == 0) || r2 < 0 || c2 < 0 || r2 >= rows_ || c2 >= cols_) continue;
        ++history_[static_cast<size_t>(r2 * cols_ + c2)].back().neighbour_cleans[(dr == 0 || dc == 0) ? 0 : 1];
      }
    }
  }
  for (size_t c = 0; c < history_.size(); ++c) {
    if (!obs.observed[c]) continue;  // hidden: its reading is the last one seen
    const float* row = &obs.class_probs[c * k];
    std::vector<CellReading>& h = history_[c];
    if (h.back().cleans_after > 0) {
      h.push_back({std::vector<float>(row, row + k), 0, {}, 1});  // the outcome of the cleans
    } else {  // no clean since: the newest reading of the same state; the last one kept
      CellReading& r = h.back();
      if (r.neighbour_cleans[0] + r.neighbour_cleans[1] > 0) {  // what the cleans around it did
        reaches_.push_back({static_cast<uint32_t>(c), r.probs, std::vector<float>(row, row + k), r.neighbour_cleans[0],
                            r.neighbour_cleans[1]});
        r.neighbour_cleans[0] = r.neighbour_cleans[1] = 0;
      }
      for (size_t j = 0; j < k; ++j) {
        rereads_.push_back({static_cast<uint32_t>(c), static_cast<uint8_t>(j), r.probs[j], row[j]});
      }
      auto same = std::find_if(r.earlier.begin(), r.earlier.end(), [&](const auto& e) { return e.first == r.probs; });
      if (same != r.earlier.end()) {
        ++same->second;
      } else {
        r.earlier.emplace_back(r.probs, 1);
      }
      ++r.readings;
      r.probs.assign(row, row + k);
    }
    pending_[c] = 0;
  }
}

DirtBelief::Expectation DirtBelief::Update(const ReadingModel& model) {
  const size_t n = history_.size(), k = static_cast<size_t>(k_);
  Expectation out;
  out.now.assign(n, 0.0);
  out.var.assign(n, 0.0);
  out.efficacy.assign(n, 1.0);
  out.efficacy_sd.assign(n, 0.0);
  out.unscaled.assign(n, 0.0);
  const double u_max = model.MaxRemovable();
  if (!(u_max > 0.0) || !(model.pixels > 0.0) || n == 0) return out;
  CLEANARENA_CHECK(model.removal.size() == k);

  // bins: whole pixels of dirt, u = u_max · d / pixels for d = 0, 1, 2, ... (a cell holds a
  // whole number of dirt pixels, and a reading counts whole pixels: a bin between 0 and 1
  // pixel would be dirt no reading can rule out), then geometrically up to all of the cell's
  // pixels. And their half-widths (the resolution of the grid there).
  constexpr size_t B = kBins;
  constexpr size_t kWhole = B / 3;  // bins of whole pixels, when the cells have more
  const double px = model.pixels;
  std::vector<double> d_px(B), u(B), half(B);
  const bool whole = px > static_cast<double>(B - 1);
  for (size_t i = 0; i < B; ++i) {
    if (!whole) {
      d_px[i] = px * static_cast<double>(i) / (B - 1);
    } else if (i < kWhole) {
      d_px[i] = static_cast<double>(i);
    } else {
      const double t = static_cast<double>(i - kWhole + 1) / static_cast<double>(B - kWhole);
      d_px[i] = (kWhole - 1) * std::pow(px / (kWhole - 1), t);
    }
    u[i] = u_max * d_px[i] / px;
  }
  for (size_t i = 0; i < B; ++i) {
    const double lo = i > 0 ? u[i - 1] : u[0], hi = i + 1 < B ? u[i + 1] : u[B - 1];
    half[i] = (hi - lo) / 4.0;
  }

  // the noise floors, from the first readings: what noise shows of class j on the cells that
  // hold none, which are most cells of a table. Noise counts are Poisson(λ = f · pixels) on
  // the clean cells: λ by maximum likelihood from the cells that show few pixels of j
  // (PoissonNoiseRate), so that the dirty cells, which show more, do not count — the share of
  // cells showing none alone, (1 - f)^pixels, counts them as noise too and overstates f by
  // their share, which makes real slivers read as noise; the mean of the lower half of the
  // readings, as a normal's, overstated it by a fifth at 6 % noise. Classes most of the
  // fitted cells show (their surface) get no floor, and cleaning does not remove them.
  // (each cell's first state with its readings at their weights, given the share of fresh
  // noise; first with the newest readings alone, then — once that share is known — with all)
  //
  // Noise is not the same on every surface: a noisy camera reads a few percent of a green
  // patch's pixels as the brown of the beans and hardly any of the white table's, and a dark
  // stain's sensor noise lands in a dirt class far more often than the table's. Each pixel of
  // surface s reads as class j with its own rate f_sj, so a cell's floor of j is the mix
  // Σ_s x_s f_sj over the shares x_s of the surfaces in its first reading (the classes a clean
  // does not remove: removal below half the largest), in eighths. f_sj of the classes a clean
  // removes is fitted over every cell at once (SurfaceNoiseRates: its count of j Poisson with
  // mean Σ_s n_s f_sj over its n_s pixels of each surface), so that a stain of two or three cells
  // counts with all of its pixels, borders included, each surface's rate shrunk to the whole
  // table's by one cell's pixels of pseudo-exposure; the surfaces' own classes (what a cell shows
  // of another surface is its mix along a border, not noise), and a cell covered in dirt before
  // the model knows what a clean removes, take the whole table's floors (Expectation::floor).
  // Model 0 is the whole table's, the others the distinct mixes.
  std::vector<uint32_t> noise_of(n, 0);        // each cell's noise model
  std::vector<std::vector<uint8_t>> mixes(1);  // per model: eighths per class (model 0: the whole table's)
  std::vector<std::vector<double>> share(n);   // per cell: its first reading's surface shares (empty: none)
  {
    for (size_t c = 0; c < n; ++c) {
      const std::vector<float>& p = history_[c].front().probs;
      double surfaces = 0.0;
      for (size_t j = 0; j < k; ++j) surfaces += model.removal[j] < 0.5 * u_max ? p[j] : 0.0;
      if (!(surfaces > 0.0)) continue;
      share[c].assign(k, 0.0);
      for (size_t j = 0; j < k; ++j) {
        if (model.removal[j] < 0.5 * u_max) share[c][j] = p[j] / surfaces;
      }
    }
    for (size_t c = 0; c < n; ++c) {
      if (share[c].empty()) continue;
      // eighths, rounded cumulatively: never negative, eight in all
      std::vector<uint8_t> eighths(k, 0);
      double cumulative = 0.0;
      long below = 0;
      size_t last = 0;  // the last surface the cell shows: it takes what rounding left
      for (size_t j = 0; j < k; ++j) {
        cumulative += share[c][j];
        const long upto = std::min(8L, std::lround(8.0 * cumulative));
        eighths[j] = static_cast<uint8_t>(std::max(0L, upto - below));
        below = std::max(below, upto);
        if (share[c][j] > 0.0) last = j;
      }
      eighths[last] = static_cast<uint8_t>(eighths[last] + 8 - below);
      const auto at = std::find(mixes.begin() + 1, mixes.end(), eighths);
      noise_of[c] = static_cast<uint32_t>(at - mixes.begin());
      if (at == mixes.end()) mixes.push_back(std::move(eighths));
    }
  }
  const size_t G = mixes.size();
  std::vector<double> table_floor(k, 0.0);                                   // the whole table's
  std::vector<std::vector<double>> surface_floor(k, std::vector<double>(k, 0.0));  // [s][j]
  std::vector<std::vector<double>> floors(G, std::vector<double>(k, 0.0));
  // the models' floors from the fits: the mix of its surfaces' for the classes a clean removes
  auto compose = [&] {
    floors[0] = table_floor;
    for (size_t g = 1; g < G; ++g) {
      for (size_t j = 0; j < k; ++j) {
        if (model.removal[j] < 0.5 * u_max) {
          floors[g][j] = table_floor[j];
          continue;
        }
        double f = 0.0;
        for (size_t s = 0; s < k; ++s) f += mixes[g][s] / 8.0 * surface_floor[s][j];
        floors[g][j] = f;
      }
    }
  };
  std::vector<std::pair<float, double>> values;
  std::vector<NoiseCell> noise_cells;
  auto fit_floors = [&](double fresh) {
    // the whole table's, over every cell's first state
    for (size_t j = 0; j < k; ++j) {
      values.clear();
      double total = 0.0;
      for (size_t c = 0; c < n; ++c) {
        const CellReading& r = history_[c].front();
        values.emplace_back(r.probs[j], 1.0);
        const double w = EarlierWeight(r.readings, fresh);
        if (w > 0.0) {
          for (const auto& [probs, times] : r.earlier) values.emplace_back(probs[j], w * times);
        }
      }
      std::sort(values.begin(), values.end());
      for (const auto& v : values) total += v.second;
      // the weighted lower and upper quantiles at share q
      auto quantile = [&](double q, bool upper) {
        double below = 0.0;
        for (const auto& [v, w] : values) {
          below += w;
          if (upper ? below > q * total : below >= q * total) return v;
        }
        return values.back().first;
      };
      double& f = table_floor[j];
      f = 0.0;
      // most cells show it — or, for a surface (a class a clean does not remove), a third of them
      // do: a two-tone table's other half, whose floor fitted over its own cells and the rest
      // came out near half its pixels, flipping from step to step with the median, and took the
      // dirt pixels' gain (1 − Σ floors) to nothing
      if (quantile(model.removal[j] < 0.5 * u_max ? 2.0 / 3.0 : 0.5, false) >= 0.5f) continue;
      // a first guess of λ: from the share showing none while it is a fair count, else the
      // median (a Poisson's lies about a third above its mean)
      double none = 0.0;
      for (const auto& [v, w] : values) {
        if (v >= static_cast<float>(0.5 / model.pixels)) break;
        none += w;
      }
      double lambda0 = -std::log(std::max(none, 1e-300) / total);
      if (none < 0.05 * total) lambda0 = std::max(0.5, std::round(quantile(0.5, true) * model.pixels) - 1.0 / 3.0);
      f = std::min(PoissonNoiseRate(values, model.pixels, lambda0) / model.pixels, 1.0);
    }
    // each surface's, for the classes a clean removes, over the cells that show surfaces
    for (size_t j = 0; j < k; ++j) {
      if (model.removal[j] < 0.5 * u_max) continue;
      noise_cells.clear();
      for (size_t c = 0; c < n; ++c) {
        if (share[c].empty()) continue;
        const CellReading& r = history_[c].front();
        NoiseCell cell;
        cell.exposure.resize(k);
        for (size_t s = 0; s < k; ++s) cell.exposure[s] = model.pixels * share[c][s];
        cell.Add(std::round(r.probs[j] * model.pixels), 1.0);
        const double w = EarlierWeight(r.readings, fresh);
        if (w > 0.0) {
          for (const auto& [probs, times] : r.earlier) cell.Add(std::round(probs[j] * model.pixels), w * times);
        }
        noise_cells.push_back(std::move(cell));
      }
      const std::vector<double> rates = SurfaceNoiseRates(noise_cells, k, table_floor[j], model.pixels);
      for (size_t s = 0; s < k; ++s) surface_floor[s][j] = rates[s];
    }
  };
  fit_floors(0.0);
  compose();
  const double quantum = 0.5 * u_max / model.pixels;
  // noise: a pixel not of class j reads as j with probability f_j and adds ρ_j / pixels to z.
  // Summed over a cell's pixels that is a sum of rare events: Poisson, not normal — a normal
  // of the same sd has too thin a right tail, and reads the few cells that show 4–6 noise
  // pixels as dirt. Over several classes of different ρ_j, a Poisson count N of matching mean
  // and variance scaled by `step`: noise = step · N, N ~ Poisson(λ). That holds for the
  // classes whose pixel counts as at least half a pixel of the most removable one (the
  // quantum a reading resolves); the others (a class a clean hardly removes, which a cell may
  // hold a lot of) add a continuous amount, normal with their binomial variance. One such
  // model per surface (noise group).
  struct Noise {
    double offset = 0.0, sd = 0.0, gain = 1.0, step = 0.0, lambda = 0.0, shift = 0.0;
    std::vector<double> spread;  // [B]
    std::unordered_map<double, std::vector<double>> memo;  // likelihood per reading z
  };
  std::vector<Noise> noise;
  std::vector<double> noise_scale(B);
  for (size_t i = 0; i < B; ++i) noise_scale[i] = std::max(0.0, 1.0 - u[i] / u_max);  // the pixels that are not dirt
  // (from the floors as they are: again once the second fit has moved them)
  auto build_noise = [&] {
    noise.assign(G, Noise{});
    // a dirt pixel read as dirt: its own colour's misreads, the whole table's floors, whatever
    // surface it lies on
    double floor_sum = 0.0;
    for (size_t j = 0; j < k; ++j) floor_sum += floors[0][j];
    const double gain = std::max(0.05, 1.0 - floor_sum);
    for (size_t g = 0; g < G; ++g) {
      Noise& nz = noise[g];
      double var = 0.0, counted = 0.0, second = 0.0, blur = 0.0;
      for (size_t j = 0; j < k; ++j) {
        const double rho = model.removal[j], f = floors[g][j];
        nz.offset += rho * f;
        var += rho * rho * f * (1.0 - f) / model.pixels;
        if (rho >= 0.5 * u_max) {
          counted += rho * f;
          second += rho * rho * f / model.pixels;
        } else {
          blur += rho * rho * f * (1.0 - f) / model.pixels;
        }
      }
      nz.sd = std::sqrt(var);
      nz.gain = gain;
      nz.step = counted > 0.0 ? second / counted : 0.0;        // z of one noise count
      nz.lambda = nz.step > 0.0 ? counted / nz.step : 0.0;     // noise counts on a clean cell
      nz.shift = nz.offset - counted;                          // the continuous part's mean
      // a reading is quantised to whole pixels: never sharper than half a pixel of dirt; and the
      // dirt pixels themselves are read as dirt with probability `gain` (binomial)
      nz.spread.resize(B);
      for (size_t i = 0; i < B; ++i) {
        nz.spread[i] = std::sqrt(quantum * quantum + blur + u[i] * u_max * nz.gain * (1.0 - nz.gain) / model.pixels);
      }
    }
  };
  build_noise();
  // which cells' first readings stand out of the noise of their surface (3 sd, never under
  // half a pixel); and the neighbourhood groups they make (below)
  std::vector<uint8_t> stands_out(n);
  {
    for (size_t c = 0; c < n; ++c) {
      const Noise& nz = noise[noise_of[c]];
      stands_out[c] = model.Reading(history_[c].front().probs) > nz.offset + 3.0 * std::max(nz.sd, quantum);
    }
    group_.assign(n, kFar);
    for (size_t c = 0; c < n; ++c) {
      const int row = static_cast<int>(c) / cols_, col = static_cast<int>(c) % cols_;
      for (int dr = -1; dr <= 1; ++dr) {
        for (int dc = -1; dc <= 1; ++dc) {
          const int r2 = row + dr, c2 = col + dc;
          if ((dr == 0 && dc == 0) || r2 < 0 || c2 < 0 || r2 >= rows_ || c2 >= cols_) continue;
          if (stands_out[static_cast<size_t>(r2 * cols_ + c2)]) {
            group_[c] = std::min<uint8_t>(group_[c], (dr == 0 || dc == 0) ? kNear : kCorner);
          }
        }
      }
    }
  }
  // how much of the noise a re-reading draws anew: the noise classes' squared count changes
  // between consecutive readings of the quiet cells, both inside the noise, against what
  // independent Poisson noise gives there (Expectation::fresh_share)
  {
    // per surface and class: the truncation T_j and the variance of a Poisson(λ_j) truncated there
    std::vector<int> cut(G * k, -1);
    std::vector<double> truncated_variance(G * k, 0.0);
    for (size_t g = 0; g < G; ++g) {
      for (size_t j = 0; j < k; ++j) {
        const double lambda = floors[g][j] * model.pixels;
        if (!(lambda >= 0.5)) continue;  // no noise worth averaging in this class
        const int T = std::max(1, static_cast<int>(std::floor(lambda + 2.0 * std::sqrt(lambda))));
        cut[g * k + j] = T;
        double p = std::exp(-lambda), mass = 0.0, m1 = 0.0, m2 = 0.0;
        for (int x = 0; x <= T; ++x) {
          mass += p, m1 += p * x, m2 += p * x * x;
          p *= lambda / (x + 1);
        }
        const double mean = m1 / mass;
        truncated_variance[g * k + j] = m2 / mass - mean * mean;
      }
    }
    double seen = 0.0, independent = 0.0;
    for (const Reread& r : rereads_) {
      const size_t at = noise_of[r.cell] * k + r.cls;
      if (cut[at] < 0 || stands_out[r.cell]) continue;
      const double before = r.before * model.pixels, after = r.after * model.pixels;
      if (std::round(before) > cut[at] || std::round(after) > cut[at]) continue;  // a real change
      seen += (after - before) * (after - before);
      independent += 2.0 * truncated_variance[at];
    }
    out.fresh_share = independent > 0.0 ? std::clamp(seen / independent, 0.0, 1.0) : 0.0;
  }
  // fresh frames: the floors from every reading (one frame's cells fix λ to a few tenths of a
  // pixel, which summed over the table's clean cells is more than the stop's margin)
  if (out.fresh_share > 0.0) fit_floors(out.fresh_share), compose(), build_noise();
  out.floor = floors[0];
  out.cell_floor.assign(n * k, 0.0);
  for (size_t c = 0; c < n; ++c) std::copy_n(floors[noise_of[c]].begin(), k, out.cell_floor.begin() + static_cast<std::ptrdiff_t>(c * k));

  out.sd = noise[0].sd;
  // P(z | u_i) = Σ_n Poisson(n; λ_i) · N(z; gain·u_i + shift_i + step·n, spread_i²), relative to its
  // largest value over the bins, so that a reading far from every bin (a model change, a
  // reading the model cannot explain) still ranks the bins instead of underflowing to zero.
  // Readings are whole pixel counts, so few distinct z occur: each is computed once per surface.
  std::vector<double> log_factorial;  // ln n!, as far as the terms below have needed
  auto likelihood = [&](size_t g, std::span<const float> probs, std::vector<double>& l) {
    Noise& nz = noise[g];
    const double z = model.Reading(probs);
    auto [it, fresh] = nz.memo.try_emplace(z);
    if (!fresh) {
      l = it->second;
      return;
    }
    std::vector<double> logs(B), terms;
    for (size_t i = 0; i < B; ++i) {
      const double lam = nz.lambda * noise_scale[i];
      const double mean = nz.gain * u[i] + nz.shift * noise_scale[i];
      const double spread = nz.spread[i];
      if (!(lam > 0.0)) {
        const double r = (z - mean) / spread;
        logs[i] = -0.5 * r * r - std::log(spread);
        continue;
      }
      // the terms around the n that explains z, in logs (log-sum-exp)
      const double n_hat = std::max(0.0, (z - mean) / nz.step);
      const int lo = std::max(0, static_cast<int>(n_hat - 6.0 * std::sqrt(n_hat + lam) - 8.0));
      const int hi = static_cast<int>(n_hat + 6.0 * std::sqrt(n_hat + lam) + 8.0);
      double most = -std::numeric_limits<double>::infinity();
      terms.resize(static_cast<size_t>(hi - lo + 1));
      while (log_factorial.size() <= static_cast<size_t>(hi)) log_factorial.push_back(LogGamma(static_cast<double>(log_factorial.size()) + 1.0));
      const double log_lam = std::log(lam);
      for (int nn = lo; nn <= hi; ++nn) {
        const double r = (z - mean - nz.step * nn) / spread;
        const double t = nn * log_lam - lam - log_factorial[static_cast<size_t>(nn)] - 0.5 * r * r;
        terms[static_cast<size_t>(nn - lo)] = t;
        most = std::max(most, t);
      }
      double sum = 0.0;
      for (double t : terms) sum += std::exp(t - most);
      logs[i] = most + std::log(sum) - std::log(spread);
    }
    const double best = *std::max_element(logs.begin(), logs.end());
    l.resize(B);
    for (size_t i = 0; i < B; ++i) l[i] = std::exp(logs[i] - best);
    it->second = l;
  };

  // the likelihood of a state's readings: the newest's times the earlier ones' weighted by the
  // share of them that is new information (Expectation::fresh_share), in logs, relative to
  // its largest value
  std::vector<double> single, state_logs(B);
  auto state_likelihood = [&](size_t c, const CellReading& r, std::vector<double>& l) {
    const size_t g = noise_of[c];
    likelihood(g, r.probs, l);
    const double weight = EarlierWeight(r.readings, out.fresh_share);
    if (r.earlier.empty() || !(weight > 0.0)) return;
    // (a bin one reading rules out entirely keeps a trace, so that readings that disagree
    // still rank the bins)
    constexpr double kTiny = 1e-300;
    for (size_t i = 0; i < B; ++i) state_logs[i] = std::log(std::max(l[i], kTiny));
    for (const auto& [probs, times] : r.earlier) {
      likelihood(g, probs, single);
      for (size_t i = 0; i < B; ++i) state_logs[i] += weight * times * std::log(std::max(single[i], kTiny));
    }
    const double best = *std::max_element(state_logs.begin(), state_logs.end());
    for (size_t i = 0; i < B; ++i) l[i] = std::exp(state_logs[i] - best);
  };

  // a clean: u -> (1 - ρ) u, spread binomially over the cell's pixels, from each bin to all
  double stay_num = 0.0, stay_den = 0.0;
  for (size_t j = 0; j < k; ++j) {
    stay_num += model.removal[j] * model.removal[j] * (1.0 - model.removal[j]);
    stay_den += model.removal[j] * model.removal[j];
  }
  const double stay = stay_den > 0.0 ? stay_num / stay_den : 1.0;
  // The removal rates are estimated from a few dozen cleans: an error in them moves the remnant
  // of every cleaned cell the same way (Upper). The sd of stay = Σρ²(1−ρ)/Σρ² from theirs, by
  // its gradient in ρ_j, (2ρ_j − 3ρ_j² − 2ρ_j·stay)/Σρ².
  out.stay = stay;
  if (!model.removal_variance.empty() && stay_den > 0.0) {
    CLEANARENA_CHECK(model.removal_variance.size() == k);
    double stay_variance = 0.0;
    for (size_t j = 0; j < k; ++j) {
      const double r = model.removal[j];
      const double grad = (2.0 * r - 3.0 * r * r - 2.0 * r * stay) / stay_den;
      stay_variance += grad * grad * std::max(0.0, model.removal_variance[j]);
    }
    out.stay_sd = std::sqrt(stay_variance);
  }
  auto make_clean = [&](double leaves, std::vector<double>& clean) {
    clean.assign(B * B, 0.0);  // [from][to]
    for (size_t i = 0; i < B; ++i) {
      if (whole && i < kWhole) {  // d whole pixels: what stays is Binomial(d, leaves), exactly
        const int dd = static_cast<int>(i);
        for (int t = 0; t <= dd; ++t) {
          clean[i * B + static_cast<size_t>(t)] =
              std::exp(LogGamma(dd + 1.0) - LogGamma(t + 1.0) - LogGamma(dd - t + 1.0) +
                       t * std::log(std::max(leaves, 1e-300)) + (dd - t) * std::log1p(-std::min(leaves, 1.0 - 1e-16)));
        }
        continue;
      }
      const double mean = leaves * u[i];
      const double binomial = u_max * u[i] * leaves * (1.0 - leaves) / model.pixels;  // its variance
      double sum = 0.0;
      for (size_t t = 0; t < B; ++t) {
        const double v = binomial + half[t] * half[t];
        const double d = u[t] - mean;
        clean[i * B + t] = std::exp(-0.5 * d * d / v) * half[t];
        sum += clean[i * B + t];
      }
      for (size_t t = 0; t < B; ++t) clean[i * B + t] = sum > 0.0 ? clean[i * B + t] / sum : (t == 0);
    }
  };
  std::vector<double> clean, clean_higher[2];
  make_clean(stay, clean);
  // a clean's reach into the cells around it (Expectation::reach): from the cells read just
  // before and after one neighbour's clean, whose first reading stands out of the noise
  {
    for (int side = 0; side < 2; ++side) {
      double kept = 0.0, held = 0.0;
      int pairs = 0;
      for (const Reach& e : reaches_) {
        if (e.edge != (side == 0 ? 1 : 0) || e.corner != (side == 0 ? 0 : 1)) continue;
        const Noise& nz = noise[noise_of[e.cell]];
        const double before = model.Reading(e.before);
        if (!(before > nz.offset + 3.0 * std::max(nz.sd, quantum))) continue;
        kept += std::max(0.0, model.Reading(e.after) - nz.offset);
        held += before - nz.offset;
        ++pairs;
      }
      if (pairs == 0) continue;
      const double one = held / pairs;  // one such reading's worth
      const double mean = std::clamp((kept + one) / (held + one), 0.0, 1.0);
      out.reach[side] = mean;
      out.reach_sd[side] = std::sqrt(mean * (1.0 - mean) / (pairs + 2.0));
    }
  }
  // the map of what stays through the neighbours' cleans not seen yet, per share that stays
  std::vector<std::pair<double, std::vector<double>>> reach_maps;
  auto reach_map = [&](double leaves) -> const std::vector<double>& {
    for (const auto& [l, m] : reach_maps) {
      if (l == leaves) return m;
    }
    reach_maps.emplace_back(leaves, std::vector<double>{});
    make_clean(leaves, reach_maps.back().second);
    return reach_maps.back().second;
  };
  // the same at a rate one and two sd higher: how much more each cleaned cell would hold then
  // (Upper)
  if (out.stay_sd > 0.0) {
    for (int s = 0; s < 2; ++s) make_clean(std::min(1.0, stay + (s + 1) * out.stay_sd), clean_higher[s]);
  }

  // the priors: EM (the mixture that makes the cells' readings most likely), one per
  // neighbourhood group — debris lies in clusters, and a bean across a cell border leaves a
  // sliver in the next cell that one noisy reading cannot tell from noise: cells that share an
  // edge with a cell whose first reading stands out of the noise (3 sd) hold dirt more often
  // than those that share only a corner, and those more than the rest. The groups are set by
  // the neighbours' readings, never the cell's own: a group chosen by its members' readings
  // (a cell that stands out, one that does not) truncates them, and the fit of a truncated
  // sample shrinks its dirt to nothing. Each cell counts with all of its readings (its
  // evidence about its dirt at reset, backwards through its cleans): a cell cleaned and read
  // again tells how much it held.
  std::vector<std::vector<double>> first(n), evidence(n);
  std::vector<double> l, back(B), next(B);
  for (size_t c = 0; c < n; ++c) {
    state_likelihood(c, history_[c].front(), first[c]);
    // the evidence of all of the cell's readings about its dirt at reset, P(readings | u_0):
    // backwards through the cleans (the cells cleaned since, re-read, tell the prior most),
    // without the come-back mixing (it is the prior being fitted); cleans not seen yet add
    // nothing
    const std::vector<CellReading>& h = history_[c];
    std::fill(back.begin(), back.end(), 1.0);
    for (size_t r = h.size(); r-- > 0;) {
      if (r + 1 < h.size()) {  // the cleans between reading r and r + 1
        for (int s = 0; s < h[r].cleans_after; ++s) {
          for (size_t i = 0; i < B; ++i) {
            double sum = 0.0;
            const double* row = &clean[i * B];
            for (size_t t = 0; t < B; ++t) sum += row[t] * back[t];
            next[i] = sum;
          }
          back.swap(next);
        }
      }
      if (r > 0) {
        state_likelihood(c, h[r], l);
      }
      const std::vector<double>& lr = r > 0 ? l : first[c];
      double most = 0.0;
      for (size_t i = 0; i < B; ++i) most = std::max(most, back[i] *= lr[i]);
      if (most > 0.0) for (double& x : back) x /= most;  // its scale cancels in the EM
    }
    evidence[c] = back;
  }
  const std::vector<double> flat(B, 1.0 / B);
  std::vector<double> post(B);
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
        for (size_t i = 0; i < B; ++i) post[i] = prior[i] * evidence[c][i];
        Normalise(post, prior);
        for (size_t i = 0; i < B; ++i) next[i] += post[i];
      }
      for (size_t i = 0; i < B; ++i) prior[i] = next[i] / static_cast<double>(members);
    }
  }

  // a cell's posterior now, forwards through its readings and cleans under a clean matrix:
  // E[u], E[u²], and E[u] after the first reading alone (at_reset)
  struct Moments {
    double e = 0.0, e2 = 0.0, at_reset = 0.0;
  };
  std::vector<double> belief(B);
  auto apply = [&](const std::vector<double>& matrix) {
    std::fill(next.begin(), next.end(), 0.0);
    for (size_t i = 0; i < B; ++i) {
      if (belief[i] == 0.0) continue;
      const double* row = &matrix[i * B];
      for (size_t t = 0; t < B; ++t) next[t] += belief[i] * row[t];
    }
  };
  auto forward = [&](size_t c, const std::vector<double>& clean_matrix, const double (&reach)[2]) {
    const std::vector<double>& prior = priors_[group_[c]];
    belief = prior;
    Moments m;
    bool first_reading = true;
    for (const CellReading& r : history_[c]) {
      const bool front = &r == &history_[c].front();
      if (!front) state_likelihood(c, r, l);
      const std::vector<double>& lr = front ? first[c] : l;  // the prior's fit computed the first
      for (size_t i = 0; i < B; ++i) belief[i] *= lr[i];
      Normalise(belief, prior);
      if (first_reading) {  // what the first reading alone says
        first_reading = false;
        for (size_t i = 0; i < B; ++i) m.at_reset += belief[i] * u[i];
      }
      // the neighbours' cleans since its newest reading, which the camera has not seen here
      const double leaves = std::pow(reach[0], r.neighbour_cleans[0]) * std::pow(reach[1], r.neighbour_cleans[1]);
      if (leaves < 1.0) {
        apply(reach_map(leaves));
        belief.swap(next);
      }
      for (int s = 0; s < r.cleans_after; ++s) {
        apply(clean_matrix);
        for (size_t i = 0; i < B; ++i) belief[i] = (1.0 - kComeBack) * next[i] + kComeBack * prior[i];
      }
    }
    for (size_t i = 0; i < B; ++i) m.e += belief[i] * u[i], m.e2 += belief[i] * u[i] * u[i];
    return m;
  };

  for (size_t c = 0; c < n; ++c) {
    const Moments m = forward(c, clean, out.reach);
    double e = m.e, e2 = m.e2;
    const double at_reset = m.at_reset;
    // what this cell's own cleans did: dirt its cleans leave in place is not dirt a clean removes
    const Noise& nz = noise[noise_of[c]];
    const Efficacy efficacy = CellEfficacy(model, history_[c], nz.offset, stay, nz.sd);
    out.efficacy[c] = efficacy.mean;
    out.efficacy_sd[c] = efficacy.sd;
    out.unscaled[c] = e;
    e *= efficacy.mean, e2 *= efficacy.mean * efficacy.mean;
    out.now[c] = e;
    out.total += e;
    out.var[c] = std::max(0.0, e2 - e * e);
    out.variance += out.var[c];
    out.at_reset += at_reset;
    // the same cell at the rate a clean leaves one sd higher: its remnant is what the model
    // predicts from before the clean, corrected by what the readings since showed
    if (!clean_higher[0].empty() && (history_[c].size() > 1 || history_[c].front().cleans_after > 0)) {
      for (int s = 0; s < 2; ++s) {
        out.rate_shift[s] += std::max(0.0, forward(c, clean_higher[s], out.reach).e * efficacy.mean - e);
      }
    }
    // the same cell, not seen since a neighbour's clean, at reaches one sd higher
    const CellReading& newest = history_[c].back();
    if (newest.neighbour_cleans[0] + newest.neighbour_cleans[1] > 0 && out.reach_sd[0] + out.reach_sd[1] > 0.0) {
      const double higher[2] = {std::min(1.0, out.reach[0] + out.reach_sd[0]), std::min(1.0, out.reach[1] + out.reach_sd[1])};
      out.reach_shift += std::max(0.0, forward(c, clean, higher).e * efficacy.mean - e);
    }
  }

  for (size_t c = 0; c < n; ++c) {
    size_t cleans = 0;
    for (const CellReading& r : history_[c]) cleans += static_cast<size_t>(r.cleans_after);
    if (cleans == 0) continue;
    if (out.by_cleans.size() <= cleans) out.by_cleans.resize(cleans + 1, 0.0);
    out.by_cleans[cleans] += out.now[c];
  }

  // The priors are fitted to a few dozen cells each: of the cells read once and never cleaned,
  // whose dirt only the prior and one reading tell, the sum is as uncertain as the priors.
  // Their Bayesian uncertainty, drawn: prior weights ~ Dirichlet(1/B + the EM's soft counts
  // of each bin), the sum of those cells' E[u] under each draw; its variance across the draws
  // is added to the total's (law of total variance: the within-cell variances above are those
  // given the fitted prior).
  std::vector<size_t> read_once;
  for (size_t c = 0; c < n; ++c) {
    if (history_[c].size() == 1 && history_[c].front().cleans_after == 0) read_once.push_back(c);
  }
  if (!read_once.empty()) {
    std::mt19937_64 rng(0x6469727462656c66ULL ^ updates_);  // deterministic per update
    std::vector<size_t> members(kGroups, 0);
    for (size_t c = 0; c < n; ++c) ++members[group_[c]];
    std::vector<double> w[kGroups];
    double sum = 0.0, sum2 = 0.0;
    for (int draw = 0; draw < kDraws; ++draw) {
      for (int g = 0; g < kGroups; ++g) {
        w[g].resize(B);
        double total = 0.0;
        for (size_t i = 0; i < B; ++i) {
          const double shape = 1.0 / B + static_cast<double>(members[static_cast<size_t>(g)]) * priors_[g][i];
          w[g][i] = std::gamma_distribution<double>(shape, 1.0)(rng);
          total += w[g][i];
        }
        for (double& x : w[g]) x = total > 0.0 ? x / total : 1.0 / B;
      }
      double draw_total = 0.0;
      for (size_t c : read_once) {
        const std::vector<double>& wc = w[group_[c]];
        double num = 0.0, den = 0.0;
        for (size_t i = 0; i < B; ++i) {
          const double p = wc[i] * first[c][i];
          num += p * u[i];
          den += p;
        }
        draw_total += den > 0.0 ? num / den : 0.0;
      }
      sum += draw_total;
      sum2 += draw_total * draw_total;
    }
    const double mean = sum / kDraws;
    out.prior_variance = std::max(0.0, sum2 / kDraws - mean * mean);
    out.variance += out.prior_variance;
  }
  ++updates_;
  return out;
}

}  // namespace cleanarena::agents
