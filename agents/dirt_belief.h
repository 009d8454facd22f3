#pragma once

/// DirtBelief: what each cell holds that a clean would remove, as a posterior from noisy
/// readings (docs/mdp.md#noise-aware-value-and-stopping).
///
/// A cell's reading is a class distribution p (k entries). What a clean removes of it is
/// measured, not assumed: the removal rate ρ_j of class j is the net fraction of the class's
/// pixels that cleans have taken away (ReadingModel). The removable dirt of a cell is then
/// u = Σ_j ρ_j x_j over its *true* class fractions x, a number in [0, max_j ρ_j]: the fraction of
/// its pixels a clean would change beyond noise. The reading measures it with noise:
///
///   z = Σ_j ρ_j p_j = gain·u + noise
///
/// where gain = 1 − Σ_j f_j (a dirt pixel read as itself, binomially) and the noise is what
/// the cell's other pixels show of the removable classes: each reads as class j with the
/// floor f_j, so the noise is a count of rare events — Poisson, with mean Σ_j ρ_j f_j (what
/// noise shows on a cell without dirt). The floors come from the first observation, seen
/// without acting: most cells of a table hold no dirt, and the cells that show few pixels of
/// j fit a Poisson truncated above them, so that the dirty cells do not count. A class most
/// cells show (the table itself) has no floor: it is not what a clean removes. The floors of
/// the classes a clean removes are fitted per surface (a class a clean does not remove), over
/// every cell's pixels of it at once, and a cell's floor is the mix of its surfaces': a noisy
/// camera reads a green patch's, or a small dark stain's, pixels as dirt far more often than a
/// white table's.
///
/// The posterior of each cell's u lives on a grid of bins of whole dirt pixels (a cell holds
/// a whole number of them, and a reading counts whole pixels), geometric beyond 31:
///   - the priors are fitted to the table (empirical Bayes: the nonparametric maximum-
///     likelihood mixture, by EM over every cell's readings), so that a table with few dirty
///     cells makes a cell reading a few noise pixels of dirt probably clean — one prior each
///     for the cells next to one whose first reading stands out of the noise across an edge,
///     across a corner only, and the rest (debris lies in clusters: a neighbour of a dirty
///     cell holds slivers of dirt more often than a cell far from any);
///   - each reading multiplies in its likelihood;
///   - each clean maps d dirt pixels to Binomial(d, 1 − ρ), mixed with a little of the prior
///     (debris can come back: pushed from a neighbour, or the model is wrong);
///   - a cell's reading is re-read as long as no clean came after it (readings of cells not
///     cleaned may change: debris pushed in), and a clean whose outcome the camera has not seen
///     yet (pending) has only its prediction;
///   - a cell the camera has not seen since a neighbour's clean (hidden by the arm) is its last
///     reading through the clean's reach, the share that stays, measured where the camera saw
///     such a clean's effect (Expectation::reach);
///   - the variance of the total adds the priors' own uncertainty (they are fitted to a few
///     dozen cells each) over the cells read once and never cleaned, whose dirt only a prior
///     and one reading tell: drawn from the Dirichlet posterior of the priors' weights;
///   - and, apart, the rate a clean leaves and its sd (Expectation::stay, stay_sd, from
///     ReadingModel::removal_variance): an error in the rate moves every cleaned cell's remnant
///     the same way, so Expectation::Upper adds what the cleaned cells would hold at the rate
///     one sd higher (rate_shift), each re-computed through its readings: a remnant read once
///     under noise that hides a pixel or two is mostly the model's stay^c of what it held, one
///     read many times (a camera re-reading every frame) is mostly what its readings show.
/// Everything is recomputed from the recorded readings under the current model at each
/// Update(): the model sharpens as cleans are seen, and the past is re-read with it. The prior's
/// fit starts from the previous one (EM is slow to converge, and the model changes little
/// between steps), so the result depends on the sequence of models, deterministically.

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "env/core/step.h"

namespace cleanarena::agents {

/// What cleaning does, as learned from the counts.
struct ReadingModel {
  std::vector<double> removal;  // [k] ρ_j in [0, 1]: net fraction of class j's pixels a clean removes
  double pixels = 0.0;          // pixels per cell (> 0 for a usable model)
  std::vector<double> removal_variance;  // [k] Var of each ρ_j as estimated (empty: known exactly)
  /// [k] the net rates as measured, before ρ_j is clamped to [0, 1] and a class no clean takes is
  /// given 0 (empty: not measured). What a bias in the measurement shows in (belief_trace).
  std::vector<double> measured;

  /// z = Σ_j ρ_j p_j of one cell's reading (k entries).
  double Reading(std::span<const float> probs) const;
  /// The largest u a cell can hold: max_j ρ_j.
  double MaxRemovable() const;
};

class DirtBelief {
 public:
  /// Bins of the posterior grid over [0, u_max] (denser near 0, where the decisions are).
  static constexpr int kBins = 96;
  /// Prior mass mixed into a cell's posterior by each clean.
  static constexpr double kComeBack = 0.02;

  /// Starts an episode from the first observation ([n][k] class_probs, n = rows·cols cells,
  /// row-major as core::CellGrid).
  void Reset(std::span<const float> class_probs, int k, int rows, int cols);

  /// Records a step: `acted` the cell cleaned (-1 for none), `obs` what the camera showed
  /// after it. The acted cell's outcome is seen when obs.observed[acted]; otherwise it is
  /// pending until a later observation sees the cell.
  void Observe(int acted, const core::Observation& obs);

  struct Expectation {
    std::vector<double> now;  // [n] E[u] per cell: the posterior's mean times the cell's efficacy
    std::vector<double> var;  // [n] Var[u] per cell (given the priors), likewise
    /// [n] in [0, 1]: how much of what the model expects this cell's own seen cleans removed
    /// (1: as expected, or never cleaned; k cleans that changed nothing: about 1/(1 + k)). Dirt
    /// a cell's cleans leave where it is is not dirt a clean removes.
    std::vector<double> efficacy;
    std::vector<double> efficacy_sd;  // [n] its sd (a Beta's, over the cell's seen outcomes)
    std::vector<double> unscaled;     // [n] E[u] before the efficacy
    double total = 0.0;       // Σ now
    double variance = 0.0;    // Var[Σ u]: Σ over cells of Var[u] (independent given the
                              // priors) plus prior_variance
    double prior_variance = 0.0;  // of Σ u over the cells read once, from the priors' uncertainty
    std::vector<double> by_cleans;  // [c] Σ E[u] over the cells cleaned c times (c ≥ 1; [0] is 0)
    double stay = 0.0;     // the share of a cell's removable dirt a clean leaves, Σρ²(1−ρ)/Σρ²
    double stay_sd = 0.0;  // its sd, from the removal rates' variances (0: known exactly)
    /// Σ over the cleaned cells of what their E[u] (efficacy included) would be more, were the
    /// rate a clean leaves one ([0]) and two ([1]) sd higher: each cell's posterior re-run
    /// through its cleans and readings at stay + s·stay_sd (0 when the rate is known exactly).
    double rate_shift[2] = {0.0, 0.0};

    /// The one-sided upper bound of Σ u at the normal quantile z ≥ 0: total + z·sd of the sum
    /// given the rates, plus what the cleaned cells would hold more were the rate a clean
    /// leaves z sd higher (the parabola through rate_shift's points), plus what each cell would
    /// hold more with its efficacy z sd higher — the bounds added, not in quadrature: at least
    /// as wide as the joint one.
    double Upper(double z) const;
    double at_reset = 0.0;    // Σ over cells of E[u] from the first readings alone
    std::vector<double> floor;  // [k] f_j over the whole table, from the first readings
    /// [n][k] each cell's own floors: the mix of its surfaces' (the whole table's for the
    /// classes a clean does not remove), as its readings are read with
    std::vector<double> cell_floor;
    double sd = 0.0;            // sd of z on a clean cell, likewise
    /// The share in [0, 1] of the noise that is drawn anew between two readings of a cell no
    /// clean touched: the squared changes of the noise classes' counts between readings that
    /// both lie in the noise (at most T_j pixels, the floor's truncation) on the cells whose
    /// first reading does not stand out, over what independent Poisson noise of the floors
    /// would give there (twice the variance of a Poisson(λ_j) truncated at T_j). Real changes
    /// (debris pushed out by a neighbour's clean, a cell half hidden) lie beyond T and do not
    /// count. 0 when readings repeat (a frozen noise: only the newest counts, as one reading),
    /// and where the camera shows no noise of any class (no floor of half a pixel: there is
    /// nothing to average, and what changes is real); 1 for independent frames. A state read n times then counts as
    /// n_eff = n / (1 + (n − 1)(1 − share)) readings (equicorrelated noise): the newest with
    /// weight 1, each earlier one with (n_eff − 1) / (n − 1), in the log-likelihood.
    double fresh_share = 0.0;
    /// The share of a cell's removable dirt that stays through one clean of a cell sharing an
    /// edge with it ([0]) or only a corner ([1]): the nozzle's reach and the airflow take
    /// debris beyond the cleaned cell's border. Measured from the cells read before and after
    /// exactly one such clean whose first of the two readings stands out of the noise: what they
    /// show above the noise's mean after, over before, shrunk to 1 (nothing taken) by one such
    /// reading's worth. It applies where the camera has not seen a cell since its neighbour's
    /// clean (the arm hides it, in occluded mode): the last reading, through this share once
    /// per such clean. 1 where no such reading pair was seen.
    double reach[2] = {1.0, 1.0};
    double reach_sd[2] = {0.0, 0.0};  // their sd (a Beta's, as the efficacy's)
    /// Σ over the cells not seen since a neighbour's clean of what their E[u] would be more,
    /// were each reach one sd higher (Upper adds it z times).
    double reach_shift = 0.0;
  };
  /// The expected removable dirt per cell under `model` (all zero when the model removes
  /// nothing: u_max = 0 or no pixels); refits the prior.
  Expectation Update(const ReadingModel& model);

  /// Cleans per cell whose outcome has not been seen yet.
  const std::vector<int>& pending() const { return pending_; }
  /// Whether the camera has seen the outcome of a clean of `cell`.
  bool OutcomeSeen(int cell) const { return history_.at(static_cast<size_t>(cell)).size() > 1; }

  /// One state of a cell between cleans: its newest reading, the earlier readings of the same
  /// state, and the cleans since.
  struct CellReading {
    std::vector<float> probs;  // k: the newest reading
    int cleans_after = 0;      // cleans since this reading
    /// The earlier readings of this state (no clean between), each distinct one with how often
    /// it was read. They count as far as the noise is drawn anew from frame to frame
    /// (Expectation::fresh_share): not at all under a frozen noise, fully under a camera whose
    /// every frame is independent.
    std::vector<std::pair<std::vector<float>, int>> earlier;
    int readings = 1;  // 1 + the earlier ones' multiplicities
    /// Cleans of the cells that share an edge ([0]) or only a corner ([1]) with this one since
    /// its newest reading: the camera has not seen what they did here yet (Expectation::reach).
    int neighbour_cleans[2] = {0, 0};
  };

 private:
  int k_ = 0;
  std::vector<std::vector<CellReading>> history_;  // [n]: the cell's readings in order
  // re-readings of a state: each pair of consecutive readings of a cell no clean came
  // between, class by class — what the noise does without a clean
  struct Reread {
    uint32_t cell;
    uint8_t cls;
    float before, after;  // the class's share of the cell's pixels
  };
  std::vector<Reread> rereads_;
  // the readings of a cell just before and after neighbour cleans (no clean of its own between):
  // what the cleans of the cells around it did to it (Expectation::reach)
  struct Reach {
    uint32_t cell;
    std::vector<float> before, after;
    int edge, corner;  // the neighbour cleans between
  };
  std::vector<Reach> reaches_;
  std::vector<int> pending_;                   // [n]
  // the priors' groups: cells whose first reading stands out of the noise, their neighbours,
  // the rest
  enum Group : uint8_t { kNear, kCorner, kFar };
  static constexpr int kGroups = 3;
  int rows_ = 0, cols_ = 0;
  std::vector<uint8_t> group_;                    // [n]
  uint64_t updates_ = 0;                          // Update() calls this episode (seeds its draws)
  std::vector<double> priors_[kGroups];           // [kBins] each: the last fits, over the bins' ranks
};

}  // namespace cleanarena::agents
