#include "agents/stats.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "env/core/rng.h"

namespace cleanarena::agents {

double InterquartileMean(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  const size_t cut = n < 4 ? 0 : n / 4;
  double sum = 0.0;
  for (size_t i = cut; i < n - cut; ++i) sum += v[i];
  return sum / static_cast<double>(n - 2 * cut);
}

Estimate Summarize(const std::vector<double>& values, uint64_t seed, int resamples) {
  Estimate e;
  if (values.empty()) return e;
  // the sample in a fixed order: the bootstrap draws indices, and a tournament's episodes arrive
  // in the order its threads finish them, so the same episodes gave different intervals
  std::vector<double> v = values;
  std::sort(v.begin(), v.end());
  const double n = static_cast<double>(v.size());
  e.mean = std::accumulate(v.begin(), v.end(), 0.0) / n;
  e.iqm = InterquartileMean(v);
  core::Rng rng(core::DeriveSeed(seed, 0xB007));
  std::vector<double> means(static_cast<size_t>(resamples));
  for (double& m : means) {
    double sum = 0.0;
    for (size_t i = 0; i < v.size(); ++i) sum += v[rng.UniformInt(v.size())];
    m = sum / n;
  }
  // the two order statistics, as a sort would place them (a report estimates dozens of these)
  const auto lo = means.begin() + static_cast<std::ptrdiff_t>(0.025 * (resamples - 1));
  const auto hi = means.begin() + static_cast<std::ptrdiff_t>(0.975 * (resamples - 1));
  std::nth_element(means.begin(), lo, means.end());
  std::nth_element(lo + (hi > lo ? 1 : 0), hi, means.end());
  e.ci95_lo = *lo;
  e.ci95_hi = *hi;
  return e;
}

}  // namespace cleanarena::agents
