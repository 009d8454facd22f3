#pragma once

/// The paper's reward and stopping maths, each equation once.

#include <span>

#include "env/model/transition_counts.h"

namespace cleanarena::model {

/// Eq. 3–5 with class distributions: R = α·changed_fraction − (1 − α)·travel_m, where
/// changed_fraction in [0, 1] is the fraction of the acted cell's pixels whose class changed
/// and travel_m the tool's travel between cell centres, metres (docs/mdp.md).
double Reward(double changed_fraction, double travel_m, double alpha);

/// The clean term of eq. 6 without α: sum_j P(s'_a != j | s_a = j)·P(s_a = j), the expected
/// fraction of the cell's pixels that cleaning changes. cell_probs: the cell's k class
/// probabilities.
double ExpectedChange(const TransitionCounts& model, std::span<const float> cell_probs);

/// Eq. 6: α·ExpectedChange − (1 − α)·travel_m.
double ExpectedReward(const TransitionCounts& model, std::span<const float> cell_probs,
                      double travel_m, double alpha);

/// Eq. 11 in two forms (docs/mdp.md).
enum class LambdaForm {
  /// sum_a sum_j (1 − P(j|j))·P(s_a = j): the expected number of cells cleaning would still
  /// change (sum of ExpectedChange over cells). Implemented default.
  kWeighted,
  /// sum_a sum_j (1 − P(j|j)), as printed in the paper: independent of the table's state.
  kPrinted,
};

/// Eq. 11 over all cells; class_probs is row-major [n][k] (Observation::class_probs).
double StopLambda(const TransitionCounts& model, std::span<const float> class_probs,
                  LambdaForm form);

}  // namespace cleanarena::model
