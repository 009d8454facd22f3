#include "env/perception/reset_perception.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "env/core/errors.h"
#include "env/perception/table_detector.h"

namespace cleanarena::perception {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

}  // namespace

ResetPerception PerceiveAtReset(const robot::RgbdFrame& frame, const core::CellGrid& grid, int k, uint64_t seed) {
  ResetPerception p;
  const auto t0 = Clock::now();
  TableDetectorOptions detector;
  detector.seed = seed;
  // the frame was validated: a table perception cannot find is the scene's state (a camera
  // that does not see it), not a bad argument
  std::optional<TableEstimate> table;
  try {
    table = DetectTable(frame, detector);
  } catch (const std::invalid_argument& err) {
    throw core::FailedPrecondition(std::string("perception at reset: ") + err.what() +
                                   ": check the scenario's camera pose against its table");
  }
  p.estimator = std::make_unique<CellStateEstimator>(frame, *table, grid);
  const std::vector<uint8_t> samples = p.estimator->CellColours(frame);
  if (samples.size() / 3 < static_cast<size_t>(10 * k)) {
    throw core::FailedPrecondition("perception at reset: the camera sees " + std::to_string(samples.size() / 3) +
                                   " pixels of the table's cells, fewer than 10 per class (" + std::to_string(10 * k) +
                                   "): check the scenario's camera pose against its table");
  }
  const auto t1 = Clock::now();
  p.classes = std::make_unique<ColorClassifier>(ColorClassifier::Fit(samples, k, seed));
  const auto t2 = Clock::now();
  p.estimator->Estimate(frame, *p.classes, p.first);
  const auto t3 = Clock::now();
  p.detect_ms = Ms(t0, t1);
  p.fit_ms = Ms(t1, t2);
  p.observe_ms = Ms(t2, t3);
  return p;
}

std::vector<int> MatchTrueClasses(const CellObservation& observation, const std::vector<uint8_t>* true_labels,
                                  const ColorClassifier& classes, const std::vector<Eigen::Vector3f>& nominal_rgb) {
  const int k = classes.num_classes(), m = static_cast<int>(nominal_rgb.size());
  std::vector<int64_t> votes(static_cast<size_t>(k) * static_cast<size_t>(m), 0);  // [perceived][true]
  if (true_labels != nullptr && true_labels->size() == observation.labels.size()) {
    for (size_t i = 0; i < observation.labels.size(); ++i) {
      const int j = observation.labels[i], t = (*true_labels)[i] - 1;
      if (j < k && t >= 0 && t < m) ++votes[static_cast<size_t>(j * m + t)];
    }
  }
  std::vector<int64_t> total(static_cast<size_t>(m), 0);  // per true class, its pixels
  for (int j = 0; j < k; ++j) {
    for (int t = 0; t < m; ++t) total[static_cast<size_t>(t)] += votes[static_cast<size_t>(j * m + t)];
  }
  std::vector<int> true_of(static_cast<size_t>(k), -1);
  for (int j = 0; j < k; ++j) {
    // the true class under which this class is likeliest, P(j | t): the share of t's pixels
    // that read as j (not the share of j's pixels that are t, which the table's numbers decide
    // wherever small debris' pixels miss their labels by a pixel or two: the camera's sway)
    int best = -1;
    double likeliest = 0.0;
    for (int t = 0; t < m; ++t) {
      const int64_t v = votes[static_cast<size_t>(j * m + t)];
      const double share = v > 0 ? static_cast<double>(v) / static_cast<double>(total[static_cast<size_t>(t)]) : 0.0;
      if (share > likeliest) likeliest = share, best = t;
    }
    if (best < 0) {
      double nearest = std::numeric_limits<double>::infinity();
      for (int t = 0; t < m; ++t) {
        const double d = (ColorClassifier::ToLab(nominal_rgb[static_cast<size_t>(t)]) - classes.mean_lab(j)).norm();
        if (d < nearest) nearest = d, best = t;
      }
    }
    true_of[static_cast<size_t>(j)] = best;
  }
  return true_of;
}

std::vector<Eigen::Vector3f> NominalColours(const core::Scenario& scenario) {
  std::vector<Eigen::Vector3f> colours;
  for (const auto& c : scenario.classes()) {
    colours.emplace_back(static_cast<float>(c.color().r()), static_cast<float>(c.color().g()), static_cast<float>(c.color().b()));
  }
  return colours;
}

}  // namespace cleanarena::perception
