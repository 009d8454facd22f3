#pragma once

/// GridEnv: the paper's MDP without physics or rendering — the fast mode for algorithm work
/// and tests (fidelity "grid"). The Bullet CleaningEnv is the default of everything
/// user-facing; GridEnv is always labelled as what it is.
///
/// Model. Each cell holds m = grid_fidelity.pixels_per_cell pixels laid out on a regular
/// sub-grid. At reset their true classes come from the scenario's geometry: the table's
/// surface class, stains painted over it, and debris footprints (positions drawn from the
/// clusters with the episode seed) on top. Cleaning cell a moves each of its pixels from
/// true class i to j with probability grid_fidelity.true_transition[i][j]. An observation of
/// a cell reports each pixel's true class, flipped with probability observation_noise to a
/// uniformly drawn other class. The whole table is observed at reset; after that, the acted
/// cell is re-observed with fresh noise after each clean, and the other cells keep their
/// last reading (a static scene under a fixed camera) — or, with grid_fidelity.reobserve =
/// EVERY_CELL, every cell is re-read with fresh noise after each step, as a camera taking a
/// new frame does. Travel and reward follow eq. 5.
///
/// Speed. A cell is held as counts of pixels per (true class, observed class), and every
/// change is sampled as counts, never pixel by pixel: true transitions as binomials (by
/// table-driven inversion) per group, observation noise as a Binomial(pixels, noise) number of
/// flips per true class (pixels flip independently), each flip to a uniform other class; where
/// the previous labels are paired with the new ones (the acted cell's cell_transitions), which
/// pixels flipped is drawn without replacement, one draw per flip (per previous label that is
/// a Binomial(pixels, noise) too). A step costs O(k² + expected flips) plus the update of one
/// cell of the observation (of every cell, O(n·(k² + expected flips)), with EVERY_CELL).

#include <cstdint>
#include <vector>

#include "env/core/env.h"
#include "env/core/rng.h"
#include "env/core/scenario.h"

namespace cleanarena::env {

class GridEnv final : public core::Env {
 public:
  /// Validates the scenario (std::invalid_argument naming the field otherwise).
  explicit GridEnv(const core::Scenario& scenario);

  const core::Scenario& scenario() const { return scenario_; }

  std::vector<float> class_colors() const override;
  /// The pixels' (true, observed) classes of every cell, the generator, the tool's cell.
  std::optional<uint64_t> StateHash() const override;

  /// Pixels of `cell` whose true class is `cls` now (privileged; for tests and evaluation).
  int TruePixels(int cell, int cls) const;

 private:
  void DoReset(uint64_t seed, core::StepResult& result) override;
  void DoStep(int cell, core::StepResult& result) override;

  // One stage of a sequential-binomial multinomial draw over a true-transition row.
  struct Stage {
    int to;       // class the drawn pixels go to
    int sampler;  // index into samplers_, or -1: all remaining pixels go to `to`
  };

  int AddSampler(double p);
  // Paints class `cls` into every pixel within `radius` (m) of `centre` (table frame, m) for
  // which inside(offset from centre) holds, into `pixels` (n*m) and its per-cell class counts
  // `counts` (n*k). Only the pixels of each cell that can lie within the radius are tested.
  template <typename Inside>
  void Paint(core::Vec2 centre, double radius, uint8_t cls, Inside inside, std::vector<uint8_t>& pixels,
             std::vector<int32_t>& counts) const;
  // Paints the true classes of every pixel of the grid for a new episode (pixel_class_ and
  // true_count_): the stains' image, painted once (stain_class_), and the debris placed anew.
  void PaintTruth();
  // The hot loops, compiled for each k = K (SelectKernels picks them for the scenario's k).
  void SelectKernels();
  template <int K>
  void StepK(int cell, core::StepResult& result);
  // A fresh observation of one cell. joint: in, pixels per (true class, previous observed
  // class); out, pixels per (true class, new observed class). Adds previous -> new observed
  // class counts to `transitions` (k x k) unless it is null.
  template <int K>
  void ReobserveK(uint16_t* joint, int32_t* transitions);
  // Writes the cell's observed distribution and dirt fraction from its joint counts.
  template <int K>
  void PublishK(int cell, core::StepResult& result);
  // Writes the table's dirt fraction and table_clean, once the step's cells are published.
  void PublishTotals(core::StepResult& result) const;

  void (GridEnv::*step_)(int, core::StepResult&) = nullptr;
  void (GridEnv::*reobserve_)(uint16_t*, int32_t*) = nullptr;
  void (GridEnv::*publish_)(int, core::StepResult&) = nullptr;

  core::Scenario scenario_;
  int n_ = 0;
  int k_ = 0;
  int m_ = 0;  // pixels per cell
  double alpha_ = 0.5;
  bool terminate_when_clean_ = false;
  bool every_cell_ = false;  // grid_fidelity.reobserve: every cell re-read after each step
  std::vector<uint8_t> dirt_class_;       // k
  std::vector<uint8_t> immutable_;        // k: row i of the true transition is the identity
  std::vector<std::vector<Stage>> rows_;  // k: how to draw a row of the true transition
  std::vector<core::BinomialSampler> samplers_;
  int noise_sampler_ = -1;                // flipped pixels of a cell: Binomial(m, noise)
  std::vector<core::Vec2> pixel_offset_;  // m: pixel position relative to its cell's centre, m

  core::Rng rng_;
  int pixel_cols_ = 0, pixel_rows_ = 0;  // the pixel sub-grid of a cell (m of its cols x rows)
  std::vector<uint8_t> stain_class_;   // n*m: the table and its stains, which no seed changes
  std::vector<int32_t> stain_count_;   // n*k: its pixels per cell and class
  std::vector<uint8_t> pixel_class_;   // n*m, scratch for PaintTruth: stains and debris
  std::vector<int32_t> true_count_;    // n*k: pixel_class_'s pixels per cell and class
  std::vector<uint16_t> joint_;       // n*k*k: pixels per (true class, observed class)
  std::vector<int32_t> dirt_pixels_;  // n
  int64_t dirt_total_ = 0;
  int64_t dirt_initial_ = 0;
};

}  // namespace cleanarena::env
