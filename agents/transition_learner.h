#pragma once

/// The paper's agent (§III.D–E): a counting matrix with a prior, updated from the observed
/// pixel transitions of every clean (eq. 9–10); the greedy (γ = 0) choice of eq. 6 over all
/// cells; STOP by a criterion.
///
/// Pending outcomes: a clean whose cell the camera does not see afterwards (observation.observed
/// is 0 for it: the arm hides it in occluded mode) has an outcome not yet observed. Until the
/// cell is seen again the agent values it by its predicted state — its last reading through the
/// learned matrix, once per clean owed — not by that stale reading, which would promise the
/// same change again and again — and, like any cell the camera does not see now, does not clean
/// it while a visible cell is allowed: a clean under the arm that stays there could never be
/// seen, and moving on is what lets the camera see it. The env delivers the owed transitions in
/// cell_transitions of the first step that sees the cell (docs/mdp.md).
///
/// Stop rules:
///   kLambdaPrinted  — eq. 11 as printed, λ = Σ_a Σ_j (1 − P(j|j)) < 1. It ignores the table's
///                     state; with any noise it never fires on a 135-cell table.
///   kLambdaWeighted — the weighted form (docs/mdp.md), λ = Σ_a Σ_j (1 − P(j|j)) P(s_a = j) < 1.
///                     With immutable classes whose learned diagonal is ~0.8–0.95 (noise), λ
///                     stays far above 1 on a 135-cell table.
///   kExcess         — the working rule: subtract the change rate b = min_j (1 − P(j|j)) that
///                     the least-changing class shows (observation noise, nothing cleanable),
///                     λ_excess = Σ_a Σ_j max(0, (1 − P(j|j)) − b) P(s_a = j), and stop once it
///                     is below StopThreshold() cells' worth of change, once the outcomes of
///                     min_actions cleans have been seen. StopThreshold(): `threshold`, or the
///                     smallest change beyond noise that one clean has made in its cell, seen
///                     from a view that hides no cell, if smaller (debris smaller than a
///                     coffee bean).
///                     While it says dirt is left but eq. 6's choice promises under a tenth of the
///                     best cell's excess change, or nothing that stands out of a clean cell's
///                     reading noise beyond the noise floors (Noise()), the agent goes for that
///                     best cell instead: greedy would re-clean its own clean cell for ever (no
///                     trip pays for its travel, and noise makes a clean cell "change"). The
///                     default.

#include <optional>
#include <span>
#include <string>

#include "agents/agent.h"
#include "env/model/reward.h"
#include "env/model/transition_counts.h"

namespace cleanarena::agents {

enum class StopRule { kLambdaPrinted, kLambdaWeighted, kExcess };

/// "printed", "weighted", "excess".
std::string_view StopRuleName(StopRule rule);
/// Parses a StopRuleName; throws std::invalid_argument naming the allowed values.
StopRule ParseStopRule(std::string_view name);

struct LearnerConfig {
  /// The eq. 5/6 weight the agent plans with, [0, 1]. Unset (the default): the env's own α
  /// (Spec::reward_alpha, the scenario's mdp.alpha), so that the agent maximises the reward it
  /// is paid. Set: an explicit override, shown by settings().
  std::optional<double> alpha = std::nullopt;
  double prior = 1.0;      // initial t_ij, > 0
  StopRule stop = StopRule::kExcess;
  double threshold = 0.05;  // kExcess: stop below this many cells' worth of expected change at most (one bean ≈ 0.04)
  int min_actions = 5;     // kExcess: never stop before the outcomes of this many cleans were seen
};

class TransitionLearner : public Agent {
 public:
  /// Throws std::invalid_argument for parameters out of range.
  explicit TransitionLearner(LearnerConfig config = {});

  std::string name() const override;
  std::string settings() const override;
  std::vector<double> LearnedTransition() const override { return counts_.Probabilities(); }

  const model::TransitionCounts& model() const { return counts_; }
  const LearnerConfig& config() const { return config_; }
  /// The α in use: the override, else the env's (valid after Reset).
  double alpha() const { return config_.alpha.value_or(spec().reward_alpha); }

  /// The stop statistic of the configured rule for a table state (exposed for reports).
  double StopStatistic(const core::Observation& obs) const;
  /// kExcess: the statistic's threshold now (see the stop rules above).
  double StopThreshold() const;

  /// The cell's class distribution as the agent believes it now: its reading, or while its
  /// outcome is pending, the prediction (k entries).
  std::vector<float> CellBelief(const core::Observation& obs, int cell) const;
  /// Allowed by the mask, and seen now and not pending, unless no other allowed cell is.
  bool Choosable(const core::StepResult& latest, int cell) const;
  /// Cleans owed per cell: cleaned, and not seen since.
  const std::vector<int>& pending() const { return pending_; }
  /// Steps whose observation delivered clean outcomes (cell_transitions not all zero).
  int seen_cleans() const { return seen_cleans_; }
  /// What observing alone changes, from the counts: per class j the excess e_j of its change
  /// rate over the least-changing class's (b), the floor f_j (how often noise shows j where
  /// there is none: the least-changing class's counted pixels seen as j after a clean), and
  /// the standard deviation of Σ_j e_j p_j for a clean cell's reading (binomial, over the
  /// pixels per cell the seen outcomes counted).
  struct NoiseModel {
    std::vector<double> excess;  // [k]
    std::vector<double> floor;   // [k]
    double reading_sd = 0.0;
    /// Σ_j e_j max(0, p_j − f_j): what a cell with these class probabilities promises beyond
    /// noise (k entries).
    double Beyond(std::span<const float> probs) const;
  };
  NoiseModel Noise() const;

 protected:
  /// Expected eq. 6 reward of cleaning `cell` from the tool's cell.
  double Value(const core::Observation& obs, int cell) const;
  bool ShouldStop(const core::Observation& obs) const;
  /// Expected change of a cell beyond the noise floor b (kExcess's per-cell term).
  double ExcessChange(const core::Observation& obs, int cell) const;
  /// kExcess: `choice`, or the cell of most excess change when `choice` would change nothing.
  int Worthwhile(const core::StepResult& latest, int choice) const;
  /// kExcess: [n] 1 for the choosable cells that are not nearly useless (see Worthwhile);
  /// *best: the choosable cell of most excess change (-1: none).
  std::vector<uint8_t> Useful(const core::StepResult& latest, int* best) const;

  void DoReset(const core::StepResult& first, uint64_t seed) override;
  core::Action DoAct(const core::StepResult& latest) override;
  void DoObserve(const core::StepResult& result) override;

 private:
  LearnerConfig config_;
  model::TransitionCounts counts_;
  int seen_cleans_ = 0;
  double pixels_sum_ = 0.0;  // pixels the seen outcomes counted, summed
  double smallest_removal_ = 0.0;  // the smallest change beyond noise a seen clean made
  std::vector<float> previous_;    // the previous observation's class_probs
  std::vector<int> pending_;  // [n]
};

}  // namespace cleanarena::agents
