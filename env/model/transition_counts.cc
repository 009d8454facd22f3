#include "env/model/transition_counts.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "env/core/check.h"
#include "env/core/errors.h"

namespace cleanarena::model {

using core::FieldError;

TransitionCounts::TransitionCounts(int num_classes, double prior) : k_(num_classes), prior_(prior) {
  if (num_classes < 1 || num_classes > 64) {
    throw std::invalid_argument(FieldError("num_classes", num_classes, "must be in [1, 64]"));
  }
  if (!(prior > 0.0 && std::isfinite(prior))) {
    throw std::invalid_argument(FieldError("prior", prior, "must be > 0 and finite"));
  }
  t_.assign(static_cast<size_t>(k_ * k_), prior);
  row_sum_.assign(static_cast<size_t>(k_), prior * k_);
}

void TransitionCounts::Add(int from, int to, double count) {
  CLEANARENA_CHECK(from >= 0 && from < k_ && to >= 0 && to < k_);
  CLEANARENA_CHECK(count >= 0.0 && std::isfinite(count));
  t_[Idx(from, to)] += count;
  row_sum_[static_cast<size_t>(from)] += count;
  observed_ += count;
}

void TransitionCounts::AddCounts(std::span<const int32_t> counts) {
  if (counts.size() != t_.size()) {
    throw std::invalid_argument(FieldError("counts.size()", counts.size(),
                                           "must be num_classes^2 = " + std::to_string(t_.size())));
  }
  for (int i = 0; i < k_; ++i) {
    for (int j = 0; j < k_; ++j) {
      const int32_t c = counts[Idx(i, j)];
      if (c < 0) {
        throw std::invalid_argument(FieldError(
            "counts[" + std::to_string(i) + "][" + std::to_string(j) + "]", c, "must be >= 0"));
      }
      if (c > 0) Add(i, j, c);
    }
  }
}

std::vector<double> TransitionCounts::Probabilities() const {
  std::vector<double> p(t_.size());
  for (int i = 0; i < k_; ++i) {
    for (int j = 0; j < k_; ++j) p[Idx(i, j)] = Probability(i, j);
  }
  return p;
}

}  // namespace cleanarena::model
