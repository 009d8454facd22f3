#include "env/perception/cell_state_estimator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cleanarena::perception {

CellStateEstimator::CellStateEstimator(const robot::RgbdFrame& geometry, const TableEstimate& table,
                                       const core::CellGrid& grid, double occlusion_height_m,
                                       double min_visible_fraction)
    : intrinsics_(geometry.intrinsics),
      table_(table),
      grid_(grid),
      occlusion_height_m_(occlusion_height_m),
      min_visible_fraction_(min_visible_fraction) {
  const auto& k = intrinsics_;
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0) || !(k.fy > 0)) {
    throw std::invalid_argument("frame.intrinsics: must be a positive size and focal lengths");
  }
  const size_t pixels = static_cast<size_t>(k.width) * k.height;
  pixel_cell_.assign(pixels, -1);
  plane_depth_.assign(pixels, 0.0f);
  height_per_depth_.assign(pixels, 0.0f);
  cell_pixels_.assign(static_cast<size_t>(grid.num_cells()), {});
  const Eigen::Isometry3d X_TC = table.X_BT.inverse() * geometry.X_BC;
  const Eigen::Vector3d o_T = X_TC.translation();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      // the ray through the pixel centre, at depth 1 along C's z, in T
      const Eigen::Vector3d r_T = X_TC.linear() * Eigen::Vector3d((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1.0);
      if (r_T.z() >= -1e-9) continue;  // parallel to or away from the plane
      const double depth = -o_T.z() / r_T.z();
      if (depth <= 0) continue;
      const Eigen::Vector3d p = o_T + depth * r_T;
      const size_t i = static_cast<size_t>(v) * k.width + u;
      plane_depth_[i] = static_cast<float>(depth);
      height_per_depth_[i] = static_cast<float>(-r_T.z());
      const int cell = grid.CellAt({p.x(), p.y()});
      if (cell < 0) continue;
      pixel_cell_[i] = cell;
      cell_pixels_[static_cast<size_t>(cell)].push_back(static_cast<int32_t>(i));
    }
  }
}

void CellStateEstimator::Estimate(const robot::RgbdFrame& frame, const ColorClassifier& classes,
                                  CellObservation& out) const {
  const auto& k = intrinsics_;
  if (frame.rgb.width != k.width || frame.rgb.height != k.height || frame.depth.width != k.width ||
      frame.depth.height != k.height ||
      frame.rgb.data.size() != static_cast<size_t>(k.width) * k.height * 3 ||
      frame.depth.data.size() != static_cast<size_t>(k.width) * k.height) {
    throw std::invalid_argument("frame: " + std::to_string(frame.rgb.width) + "x" +
                                std::to_string(frame.rgb.height) + ", the estimator was built for " +
                                std::to_string(k.width) + "x" + std::to_string(k.height));
  }
  const int n = grid_.num_cells(), nk = classes.num_classes();
  out.class_probs.assign(static_cast<size_t>(n) * nk, 0.0f);
  out.observed.assign(static_cast<size_t>(n), 0);
  out.labels.assign(pixel_cell_.size(), kNoLabel);
  std::vector<int> counts(static_cast<size_t>(nk));
  for (int cell = 0; cell < n; ++cell) {
    const auto& pixels = cell_pixels_[static_cast<size_t>(cell)];
    if (pixels.empty()) continue;
    std::fill(counts.begin(), counts.end(), 0);
    int visible = 0;
    for (int32_t i : pixels) {
      const size_t p = static_cast<size_t>(i);
      const float d = frame.depth.data[p];
      // hidden: no depth, or the measured point stands above the plane (the arm)
      if (!(d > 0.0f) || (plane_depth_[p] - d) * height_per_depth_[p] > occlusion_height_m_) continue;
      const uint8_t* rgb = &frame.rgb.data[p * 3];
      const uint8_t label = classes.Classify(rgb[0], rgb[1], rgb[2]);
      out.labels[p] = label;
      ++counts[label];
      ++visible;
    }
    if (visible < min_visible_fraction_ * static_cast<double>(pixels.size()) || visible == 0) continue;
    out.observed[static_cast<size_t>(cell)] = 1;
    for (int j = 0; j < nk; ++j) {
      out.class_probs[static_cast<size_t>(cell) * nk + j] = static_cast<float>(counts[static_cast<size_t>(j)]) / visible;
    }
  }
}

std::vector<uint8_t> CellStateEstimator::CellColours(const robot::RgbdFrame& frame) const {
  std::vector<uint8_t> samples;
  for (const auto& pixels : cell_pixels_) {
    for (int32_t i : pixels) {
      const uint8_t* px = &frame.rgb.data[static_cast<size_t>(i) * 3];
      samples.insert(samples.end(), px, px + 3);
    }
  }
  return samples;
}

void CellStateEstimator::CountTransitions(const CellObservation& before, const CellObservation& after, int cell,
                                          int k, std::vector<int32_t>& counts) const {
  counts.assign(static_cast<size_t>(k) * k, 0);
  for (int32_t i : cell_pixels_.at(static_cast<size_t>(cell))) {
    const uint8_t a = before.labels[static_cast<size_t>(i)], b = after.labels[static_cast<size_t>(i)];
    if (a == kNoLabel || b == kNoLabel) continue;
    ++counts[static_cast<size_t>(a) * k + b];
  }
}

}  // namespace cleanarena::perception
