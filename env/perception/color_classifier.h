#pragma once

/// Paper §III.C: colours in CIE Lab, clustered by cv::ml::EM into k Gaussian classes, fitted
/// once per episode on a subsample; pixels are then labelled by a lookup table over quantised
/// RGB (6 bits a channel) filled with the Gaussians' maximum-posterior class — one load per
/// pixel, never a per-pixel predict2. The posterior allows for the light: a class's likelihood
/// is its Gaussian's at the colour relit by 1/s (linear RGB, read from the table's own grid of
/// scores: the table costs ~17 ms a fit, `bench_render em_fit`) for the likeliest light strength s
/// in [0.4, 1.5] under a log-normal prior (sd 0.25), so that a shadowed surface keeps its class
/// (docs/scenarios.md#lighting); at s = 1 it is the paper's. No class is tighter than 2 ΔE a
/// Lab axis (what a camera keeps a colour to from frame to frame): a class fitted on one frame
/// of a uniform surface otherwise loses its next frame's pixels to a broader class. A colour on
/// the segment between two classes' means (a border pixel mixing the two: blur) counts as the
/// nearer of the two, weighted as the rarer, not as a third class that is broad enough to
/// cover it (docs/scenarios.md#lighting). A surface within the sensor's noise of 255 (or 0) puts
/// a spike of pixels there, which EM would fit as a class of its own: the fit gives each clipped
/// channel a value beyond the limit drawn from a half-normal as wide as the clipped pixels'
/// spread in their other channels (their surface's noise), whatever share of the samples clip;
/// pixels are classified as seen.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace cleanarena::perception {

class ColorClassifier {
 public:
  /// Fits k classes (k in [1, 16]) to rgb_samples (interleaved sRGB bytes, 3 per pixel; at
  /// least 10 * k pixels), using at most max_samples of them drawn with `seed`. Classes are
  /// ordered by decreasing weight (the commonest first). Throws std::invalid_argument.
  static ColorClassifier Fit(const std::vector<uint8_t>& rgb_samples, int k, uint64_t seed,
                             int max_samples = 5000);

  /// The k of lowest BIC among [k_min, k_max] on the same samples (the paper's "k could be
  /// selected automatically").
  static int SelectK(const std::vector<uint8_t>& rgb_samples, int k_min, int k_max, uint64_t seed,
                     int max_samples = 5000);

  int num_classes() const { return static_cast<int>(weights_.size()); }

  uint8_t Classify(uint8_t r, uint8_t g, uint8_t b) const {
    return lut_[(static_cast<size_t>(r >> 2) << 12) | (static_cast<size_t>(g >> 2) << 6) | (b >> 2)];
  }

  /// Class mean colour, sRGB in [0, 1]; and in Lab.
  Eigen::Vector3f mean_rgb(int j) const { return mean_rgb_[static_cast<size_t>(j)]; }
  Eigen::Vector3d mean_lab(int j) const { return mean_lab_[static_cast<size_t>(j)]; }
  double weight(int j) const { return weights_[static_cast<size_t>(j)]; }

  /// Lab of an sRGB colour in [0, 1] (OpenCV's conversion: L in [0, 100]).
  static Eigen::Vector3d ToLab(const Eigen::Vector3f& rgb);

 private:
  std::vector<double> weights_;
  std::vector<Eigen::Vector3d> mean_lab_;
  std::vector<Eigen::Vector3f> mean_rgb_;
  std::vector<uint8_t> lut_;  // 64^3
};

}  // namespace cleanarena::perception
