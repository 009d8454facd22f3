#pragma once

/// Paper §III.B steps 2–4: the grid of cell_size cells on the detected table rectangle, each
/// pixel assigned to a cell by intersecting its viewing ray with the table plane, and per-cell
/// class distributions P(s_i = j) from the colour classes of the cell's visible pixels. Pixels
/// whose measured point lies well above the plane (the arm) are hidden; a cell with too few
/// visible pixels is reported unobserved, not changed.

#include <cstdint>
#include <vector>

#include "env/core/cell_grid.h"
#include "env/perception/color_classifier.h"
#include "env/perception/table_detector.h"
#include "env/robot/rgbd_frame.h"

namespace cleanarena::perception {

struct CellObservation {
  std::vector<float> class_probs;  // [n][k]; rows of unobserved cells are all zero
  std::vector<uint8_t> observed;   // [n]
  /// Per pixel: its class, or kNoLabel off the grid or hidden. Pairs frames pixel by pixel.
  std::vector<uint8_t> labels;
};

inline constexpr uint8_t kNoLabel = 255;

class CellStateEstimator {
 public:
  /// Builds the pixel-to-cell map for frames of this camera (intrinsics and pose of
  /// `geometry`) over the detected table; the grid is centred on the table frame.
  /// occlusion_height_m: points higher above the plane are hidden; min_visible_fraction: a
  /// cell with fewer of its pixels visible is unobserved.
  CellStateEstimator(const robot::RgbdFrame& geometry, const TableEstimate& table,
                     const core::CellGrid& grid, double occlusion_height_m = 0.015,
                     double min_visible_fraction = 0.5);

  /// Classifies the frame's grid pixels. The frame must have the geometry's size
  /// (std::invalid_argument otherwise).
  void Estimate(const robot::RgbdFrame& frame, const ColorClassifier& classes, CellObservation& out) const;

  /// Observed class transitions of `cell` between two observations: counts[i * k + j] += pixels
  /// labelled i in `before` and j in `after` (both visible).
  void CountTransitions(const CellObservation& before, const CellObservation& after, int cell, int k,
                        std::vector<int32_t>& counts) const;

  /// The grid pixels of each cell (row-major pixel indices).
  const std::vector<std::vector<int32_t>>& cell_pixels() const { return cell_pixels_; }
  /// The colours (interleaved sRGB) of every grid pixel of a frame, cell by cell: the samples the
  /// colour classes are fitted on (ColorClassifier::Fit).
  std::vector<uint8_t> CellColours(const robot::RgbdFrame& frame) const;
  /// Pixel -> cell, -1 off the grid.
  const std::vector<int32_t>& pixel_cell() const { return pixel_cell_; }
  const TableEstimate& table() const { return table_; }

 private:
  robot::CameraIntrinsics intrinsics_;
  TableEstimate table_;
  core::CellGrid grid_;
  double occlusion_height_m_;
  double min_visible_fraction_;
  std::vector<int32_t> pixel_cell_;
  std::vector<std::vector<int32_t>> cell_pixels_;
  std::vector<float> plane_depth_;  // per pixel: the depth at which its ray meets the plane
  std::vector<float> height_per_depth_;  // per pixel: height above the plane per metre of depth shortfall
};

}  // namespace cleanarena::perception
