#pragma once

/// The learned transition model of paper §III.D: a k x k counting matrix T, initialised to a
/// prior, where t_ij counts pixels seen as class i before a clean and class j after it
/// (eq. 9), and P(s'_a = j | s_a = i, a) = t_ij / sum_j' t_ij' (eq. 10).

#include <cstdint>
#include <span>
#include <vector>

namespace cleanarena::model {

class TransitionCounts {
 public:
  /// num_classes (k) in [1, 64]; prior > 0 and finite: the initial value of every t_ij,
  /// which makes all transitions equally likely before anything is observed.
  TransitionCounts(int num_classes, double prior);

  int num_classes() const { return k_; }
  double prior() const { return prior_; }

  /// Eq. 9 for `count` pixels that went from class `from` to class `to`.
  void Add(int from, int to, double count = 1.0);

  /// Eq. 9 for a whole cell: counts is row-major k x k (Info::cell_transitions).
  void AddCounts(std::span<const int32_t> counts);

  /// t_ij, prior included.
  double Count(int from, int to) const { return t_[Idx(from, to)]; }

  /// Eq. 10: P(s' = to | s = from).
  double Probability(int from, int to) const { return t_[Idx(from, to)] / row_sum_[from]; }

  /// P(s' != j | s = j) = 1 - P(j | j): how likely cleaning changes a pixel of class j.
  double ChangeProbability(int j) const { return 1.0 - Probability(j, j); }

  /// All of eq. 10, row-major k x k; rows sum to 1.
  std::vector<double> Probabilities() const;

  /// Pixels counted so far, prior excluded.
  double observed_pixels() const { return observed_; }

 private:
  size_t Idx(int from, int to) const { return static_cast<size_t>(from * k_ + to); }

  int k_;
  double prior_;
  std::vector<double> t_;        // k x k
  std::vector<double> row_sum_;  // k
  double observed_ = 0.0;
};

}  // namespace cleanarena::model
