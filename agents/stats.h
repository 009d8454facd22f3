#pragma once

/// Summary statistics for tournaments: mean, interquartile mean and a bootstrap 95 %
/// confidence interval of the mean (seeded, so a report is reproducible).

#include <cstdint>
#include <vector>

namespace cleanarena::agents {

struct Estimate {
  double mean = 0.0;
  double iqm = 0.0;      // mean of the middle half (25 %–75 %) of the sorted values
  double ci95_lo = 0.0;  // percentile bootstrap of the mean
  double ci95_hi = 0.0;
};

/// All zero for an empty sample. The same values in any order give the same estimate.
Estimate Summarize(const std::vector<double>& values, uint64_t seed = 0, int resamples = 2000);

/// Interquartile mean (for n < 4 the plain mean).
double InterquartileMean(std::vector<double> values);

}  // namespace cleanarena::agents
