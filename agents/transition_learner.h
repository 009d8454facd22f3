#pragma once

/// The paper's agent (§III.D–E): a counting matrix with a prior, updated from the observed
/// pixel transitions of every clean (eq. 9–10); the greedy (γ = 0) choice of eq. 6 over all
/// cells; STOP by a criterion. Before any outcome is seen, eq. 6's expected change is the cell's
/// share of the class the first observation shows least of (eq. 10's uniform prior rates every
/// class alike, and the tool's own cell would be cleaned first, whatever it holds).
///
/// Pending outcomes: a clean whose cell the camera does not see afterwards (observation.observed
/// is 0 for it: the arm hides it in occluded mode) has an outcome not yet observed. Until the
/// cell is seen again the agent values it by its predicted state — its last reading through the
/// learned matrix, once per clean owed — not by that stale reading, which would promise the
/// same change again and again — and does not clean it again while another cell is allowed: a
/// clean under the arm that stays there could never be seen, and moving on is what lets the
/// camera see it. A cell hidden now but not pending is chosen only when no cell in view
/// promises useful_share of what it does (Choosable); what its neighbours' cleans did to it is
/// predicted by the clean's measured reach (DirtBelief). The env delivers the owed transitions
/// in cell_transitions of the first step that sees the cell (docs/mdp.md).
///
/// Stop rules:
///   kLambdaPrinted  — eq. 11 as printed, λ = Σ_a Σ_j (1 − P(j|j)) < 1. It ignores the table's
///                     state; with any noise it never fires on a 135-cell table.
///   kLambdaWeighted — the weighted form (docs/mdp.md), λ = Σ_a Σ_j (1 − P(j|j)) P(s_a = j) < 1.
///                     With immutable classes whose learned diagonal is ~0.8–0.95 (noise), λ
///                     stays far above 1 on a 135-cell table.
///   kExcess         — the working rule (a departure, docs/mdp.md#noise-aware-value-and-stopping).
///                     What a clean removes is measured net of noise: the removal rate ρ_j of
///                     class j is the net fraction of its pixels that the seen cleans took away
///                     (pixels seen as j before minus after, over before; the prior counts as a
///                     uniform pseudo-observation, so a class never cleaned is presumed
///                     removable, as the paper's prior does). Noise moves pixels both ways and
///                     nets out; an immutable class revealed by cleaning nets negative, i.e. 0.
///                     A DirtBelief turns every cell's readings into a posterior of its
///                     removable dirt u = Σ_j ρ_j x_j (x: true class fractions), with the noise
///                     floors and the prior from the first observation (most cells of a table
///                     are clean) and the reading noise binomial over the cells' pixels. Once the
///                     outcomes of min_actions cleans were seen: eq. 6 with E[u] as the
///                     expected change; STOP once the upper bound (stop_confidence) of Σ_a u_a is
///                     at most stop_fraction of what the first observation showed
///                     (Σ_a E[u_a | first reading]) — a threshold in the table's own units, so
///                     debris of any size is judged alike. When eq. 6's choice promises under
///                     useful_share of the best cell's E[u] (no trip
///                     pays for its travel, a few beans far away), the agent goes for that
///                     best cell instead. The default.

#include <optional>
#include <span>
#include <string>

#include "agents/agent.h"
#include "agents/dirt_belief.h"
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
  /// kExcess: stop once the expected removable dirt left is at most this fraction of what the
  /// first observation showed, [0, 1) (the 5 % the oracle stops at and tournaments score).
  double stop_fraction = 0.05;
  /// kExcess: how sure the agent must be of it, [0.5, 1): it stops once the one-sided upper
  /// bound at this confidence of the dirt left is at most stop_fraction.
  double stop_confidence = 0.95;
  /// kExcess: eq. 6 chooses among the cells that promise at least this share of the best
  /// cell's expected removable dirt, [0, 1]; the best cell when its choice promises less.
  double useful_share = 0.5;
  /// kExcess: never stop before the outcomes of this many cleans were seen, and until then
  /// choose by eq. 6 on the counts (the belief's removal rates need outcomes; their sd comes
  /// from how at least a few of them scatter). 3: in occluded mode outcomes arrive late, and
  /// with 5 the agent chose without its belief for 8–9 actions (docs/mdp.md).
  int min_actions = 3;
};

class TransitionLearner : public Agent {
 public:
  /// Throws std::invalid_argument for parameters out of range.
  explicit TransitionLearner(LearnerConfig config = {});

  std::string name() const override;
  std::string settings() const override;
  std::vector<double> LearnedTransition() const override { return counts_.Probabilities(); }
  /// Reading().removal: ρ_j, the rates the working rule plans with.
  std::vector<double> LearnedRemoval() const override { return Reading().removal; }

  const model::TransitionCounts& model() const { return counts_; }
  const LearnerConfig& config() const { return config_; }
  /// The α in use: the override, else the env's (valid after Reset).
  double alpha() const { return config_.alpha.value_or(spec().reward_alpha); }

  /// The stop statistic of the configured rule: eq. 11's λ for the printed and weighted
  /// forms (for the table state `obs`); for kExcess the expected removable dirt left as a
  /// fraction of what the first observation showed (from the readings observed so far).
  double StopStatistic(const core::Observation& obs) const;

  /// The cell's class distribution as the agent believes it now: its reading, or while its
  /// outcome is pending, the prediction (k entries).
  std::vector<float> CellBelief(const core::Observation& obs, int cell) const;
  /// [n] 1 for the cells the agent chooses among, given each cell's expected change `gain`
  /// (Gains): allowed by the mask, not pending and seen now; once Informed(), also the hidden
  /// ones that are not pending when no cell in view promises useful_share of the best hidden
  /// cell's gain; the pending ones only when no other cell is allowed.
  std::vector<uint8_t> Choosable(const core::StepResult& latest, std::span<const double> gain) const;
  /// Informed(), where cells the camera does not see now (pending cleans, cells under the arm's
  /// links) hold more of the stop bound's uncertainty (z·sd each) than any choosable cell
  /// promises to remove: the choosable cell of most gain plus what the camera would see of that
  /// uncertainty with the tool there (as it saw the table with the tool there, or at the
  /// nearest cell the tool has been at), so that the clean that moves the arm uncovers what
  /// keeps the stop away. -1 otherwise.
  int Uncover(const core::StepResult& latest, const std::vector<double>& gain) const;
  /// Cleans owed per cell: cleaned, and not seen since.
  const std::vector<int>& pending() const { return belief_.pending(); }
  /// Steps whose observation delivered clean outcomes (cell_transitions not all zero).
  int seen_cleans() const { return seen_cleans_; }
  /// What cleaning does, from the counts (see kExcess): removal ρ_j net of noise (over the
  /// pixels truly j, with the last update's noise floors), its variance from how the seen
  /// outcomes scatter about it, and the pixels per cell that the seen outcomes counted.
  ReadingModel Reading() const;
  /// The belief of every cell's removable dirt after the latest observation (kExcess).
  const DirtBelief::Expectation& dirt() const { return dirt_; }

 protected:
  /// Expected eq. 6 reward of cleaning `cell` from the tool's cell, with `gain` its expected change.
  double Value(const core::Observation& obs, int cell, double gain) const;
  bool ShouldStop(const core::Observation& obs) const;
  /// Whether the working rule's belief drives the choice now (kExcess, min_actions outcomes seen).
  bool Informed() const;
  /// Per cell, the expected change of a clean the agent plans with: E[u] of the belief when
  /// Informed(), else eq. 6's expected change of CellBelief.
  std::vector<double> Gains(const core::StepResult& latest) const;
  /// Informed(): `choice`, or the choosable cell of most gain when `choice` promises under
  /// useful_share of it (STOP when no choosable cell promises anything).
  int Worthwhile(const core::StepResult& latest, int choice, const std::vector<double>& gain) const;
  /// [n] 1 for the choosable cells that promise at least useful_share of the best one's gain.
  std::vector<uint8_t> Useful(const core::StepResult& latest, const std::vector<double>& gain) const;

  void DoReset(const core::StepResult& first, uint64_t seed) override;
  /// Adds the observed cells' readings to their windows, and the open outcomes' "after" follows.
  void AddBaseline(const core::Observation& obs);
  /// An open outcome's "after" from cell c's window (without its latest frame if asked).
  void UpdateAfter(size_t c, bool exclude_latest);
  /// Ends cell c's window (its open outcome's "after" as UpdateAfter leaves it) and starts anew.
  void CloseWindow(size_t c, bool exclude_latest);
  /// Whether class j ≠ `first` (the most removable) is a surface's where it lies alone: its
  /// removal rate over the seen cleans of cells that showed `first` within its noise before
  /// (two or more of them) is a surface's by the evidence. A class that cleans take only
  /// together with the most removable one — a debris' shadow read as a stain's colour — is no
  /// dirt of its own; its rate over all cleans, applied to the stain's every pixel, promised
  /// what no clean of the stain removes. `pseudo`: the prior's pixels, as in Reading().
  bool SurfaceWhereAlone(int j, int first, double pseudo) const;
  /// What noise shows of class j on the pixels seen outcome `outcome` counted: each of its
  /// cells' pixels at that cell's floor of j (DirtBelief::Expectation::cell_floor, from the
  /// last update; the whole table's before there is one).
  double NoisePixels(size_t outcome, size_t j) const;
  core::Action DoAct(const core::StepResult& latest) override;
  void DoObserve(const core::StepResult& result) override;

 private:
  LearnerConfig config_;
  model::TransitionCounts counts_;
  int seen_cleans_ = 0;
  int rarest_ = -1;  // the class the first observation shows least of (of those it shows; -1: none)
  double pixels_sum_ = 0.0;  // pixels the seen outcomes counted, summed
  // per step that delivered outcomes: k pixels seen as each class before, k after, and the
  // pixels counted (2k + 1 numbers each), for the removal rates' uncertainty
  std::vector<double> outcomes_;
  // per entry of outcomes_: the cells it delivered and the pixels each counted (its share)
  std::vector<std::vector<std::pair<uint32_t, double>>> outcome_cells_;
  // The removal rates (not the counts) measure a clean against windows of frames: "before" the
  // cell's mean reading over the frames it was seen since its content last changed (a clean of
  // it or of a neighbour), except the frame the choice was made on; "after" the mean over the
  // frames from the outcome's until its content changes again (docs/mdp.md, "the frame a clean
  // is chosen on"). [n][k] the window's sums, [n] its frames, [n][k] the latest reading.
  std::vector<double> win_sum_;
  std::vector<int> win_frames_;
  std::vector<float> latest_;
  // a clean whose outcome is owed: [n] flag, [n][k] its baseline less its latest reading
  std::vector<uint8_t> owed_;
  std::vector<double> owed_shift_;
  // a seen outcome whose "after" window is open: [n] its entry in outcomes_ (-1: none), its
  // pixels, [n][k] the first frame's reading and what the window's mean adds to its "after"
  std::vector<int> open_at_;
  std::vector<double> open_pixels_;
  std::vector<double> open_first_;
  std::vector<double> open_contrib_;
  std::vector<double> before_shift_, after_shift_;  // [k] Σ over the seen outcomes, pixels
  double upper_z_ = 0.0;  // the normal quantile of stop_confidence
  std::vector<std::vector<uint8_t>> seen_from_;  // [n]: the latest observed mask with the tool at that cell
  DirtBelief belief_;
  DirtBelief::Expectation dirt_;
};

}  // namespace cleanarena::agents
