#include "env/perception/color_classifier.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <stdexcept>
#include <string>

#include "env/core/errors.h"
#include "env/core/rng.h"

namespace cleanarena::perception {
namespace {

// The light's strength a pixel may have been seen under, relative to the light the classes
// were fitted in: from a shadow's ambient-only share (about half) to a brighter light, about
// 15 % apart (1 exactly among them); a log-normal prior of sd kShadingSd on it.
constexpr double kShadings[] = {0.40, 0.46, 0.53, 0.61, 0.70, 0.80, 0.90, 1.0, 1.15, 1.32, 1.52};
constexpr double kShadingSd = 0.25;
// The least sd of a class along each Lab axis (ΔE units).
constexpr double kMinClassSd = 2.0;

// Lab of n interleaved sRGB bytes, as an n x 3 CV_32F matrix.
cv::Mat LabRows(const uint8_t* rgb, int n) {
  cv::Mat img(1, n, CV_8UC3, const_cast<uint8_t*>(rgb));
  cv::Mat f, lab;
  img.convertTo(f, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(f, lab, cv::COLOR_RGB2Lab);
  return lab.reshape(1, n).clone();
}

cv::Mat Subsample(const std::vector<uint8_t>& rgb, int max_samples, uint64_t seed, std::vector<uint8_t>& picked) {
  const int n = static_cast<int>(rgb.size() / 3);
  core::Rng rng(seed);
  const int m = std::min(n, max_samples);
  picked.resize(static_cast<size_t>(m) * 3);
  for (int i = 0; i < m; ++i) {
    const size_t j = n <= max_samples ? static_cast<size_t>(i) : rng.UniformInt(static_cast<uint64_t>(n));
    std::copy_n(&rgb[j * 3], 3, &picked[static_cast<size_t>(i) * 3]);
  }
  return LabRows(picked.data(), m);
}

// One Gaussian of a colour mixture (Lab, ΔE units).
struct Component {
  double weight = 0.0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();
};

// An EM of k full-covariance Gaussians, as every fit here runs it.
cv::Ptr<cv::ml::EM> MakeEm(int k) {
  cv::Ptr<cv::ml::EM> em = cv::ml::EM::create();
  em->setClustersNumber(k);
  em->setCovarianceMatrixType(cv::ml::EM::COV_MAT_GENERIC);
  em->setTermCriteria(cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-4));
  return em;
}

// The trained EM, its samples' log-likelihood summed into `log_likelihood` (unless null).
cv::Ptr<cv::ml::EM> Trained(cv::Ptr<cv::ml::EM> em, bool converged, const cv::Mat& ll, double* log_likelihood) {
  if (!converged) throw std::runtime_error("ColorClassifier: EM did not converge");
  if (log_likelihood) *log_likelihood = cv::sum(ll)[0];
  return em;
}

cv::Ptr<cv::ml::EM> TrainEm(const cv::Mat& samples, int k, uint64_t seed, double* log_likelihood) {
  cv::theRNG().state = seed | 1;  // EM's k-means start draws from OpenCV's (thread-local) RNG
  cv::Ptr<cv::ml::EM> em = MakeEm(k);
  cv::Mat ll;
  const bool converged = em->trainEM(samples, ll, cv::noArray(), cv::noArray());
  return Trained(std::move(em), converged, ll, log_likelihood);
}

// EM from a given mixture (its E step first) instead of a k-means start.
cv::Ptr<cv::ml::EM> TrainEmFrom(const cv::Mat& samples, const std::vector<Component>& start, double* log_likelihood) {
  const int k = static_cast<int>(start.size());
  cv::Mat means(k, 3, CV_64F), weights(1, k, CV_64F);
  std::vector<cv::Mat> covs;
  for (int j = 0; j < k; ++j) {
    const Component& c = start[static_cast<size_t>(j)];
    for (int r = 0; r < 3; ++r) means.at<double>(j, r) = c.mean(r);
    weights.at<double>(0, j) = c.weight;
    cv::Mat cov(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int q = 0; q < 3; ++q) cov.at<double>(r, q) = c.cov(r, q);
    }
    covs.push_back(cov);
  }
  cv::Ptr<cv::ml::EM> em = MakeEm(k);
  cv::Mat ll;
  const bool converged = em->trainE(samples, means, covs, weights, ll, cv::noArray(), cv::noArray());
  return Trained(std::move(em), converged, ll, log_likelihood);
}

std::vector<Component> Components(const cv::ml::EM& em) {
  const cv::Mat means = em.getMeans(), weights = em.getWeights();
  std::vector<cv::Mat> covs;
  em.getCovs(covs);
  std::vector<Component> out(covs.size());
  for (size_t j = 0; j < out.size(); ++j) {
    const int i = static_cast<int>(j);
    out[j].weight = weights.at<double>(i);
    out[j].mean = Eigen::Vector3d(means.at<double>(i, 0), means.at<double>(i, 1), means.at<double>(i, 2));
    for (int r = 0; r < 3; ++r) {
      for (int q = 0; q < 3; ++q) out[j].cov(r, q) = covs[j].at<double>(r, q);
    }
  }
  return out;
}

// The Bhattacharyya coefficient of two Gaussians, in [0, 1]: 1 for the same one, about 0 for
// colours a classifier tells apart without error.
double Overlap(const Component& a, const Component& b) {
  const Eigen::Matrix3d S = 0.5 * (a.cov + b.cov);
  const Eigen::Vector3d d = a.mean - b.mean;
  const double distance = 0.125 * d.dot(S.ldlt().solve(d)) +
                          0.5 * std::log(S.determinant() / std::sqrt(a.cov.determinant() * b.cov.determinant()));
  return std::exp(-distance);
}

// Two classes a classifier cannot keep apart are one surface fitted twice — a white table whose
// noisy channels saturate at 255 is not one Gaussian, and a k-class fit spends two classes on it
// and merges two real ones (beans into a green patch).
constexpr double kSameSurfaceOverlap = 0.5;

// One Gaussian with the two's weight, mean and covariance (moment-matched).
Component Merged(const Component& a, const Component& b) {
  Component m;
  m.weight = a.weight + b.weight;
  m.mean = (a.weight * a.mean + b.weight * b.mean) / m.weight;
  m.cov.setZero();
  for (const Component* x : {&a, &b}) {
    const Eigen::Vector3d d = x->mean - m.mean;
    m.cov += x->weight * (x->cov + d * d.transpose());
  }
  m.cov /= m.weight;
  return m;
}

// The two most overlapping components (a < b; at least two) and their overlap.
double MostOverlappingPair(const std::vector<Component>& c, size_t& a, size_t& b) {
  double most = -1.0;
  a = 0, b = 1;
  for (size_t i = 0; i < c.size(); ++i) {
    for (size_t j = i + 1; j < c.size(); ++j) {
      if (const double o = Overlap(c[i], c[j]); o > most) most = o, a = i, b = j;
    }
  }
  return most;
}

// Merges the two most overlapping components (moment-matched) until `k` remain.
void MergeTo(std::vector<Component>& c, size_t k) {
  while (c.size() > k) {
    size_t a = 0, b = 1;
    MostOverlappingPair(c, a, b);
    c[a] = Merged(c[a], c[b]);
    c.erase(c.begin() + static_cast<std::ptrdiff_t>(b));
  }
}

double MostOverlap(const std::vector<Component>& c) {
  size_t a = 0, b = 1;
  return c.size() < 2 ? 0.0 : MostOverlappingPair(c, a, b);
}

// The log-likelihood of the samples (n x 3, Lab) under a mixture of the components.
double MixtureLogLikelihood(const std::vector<Component>& c, const cv::Mat& samples) {
  std::vector<Eigen::Matrix3d> inv(c.size());
  std::vector<double> norm(c.size()), l(c.size());
  for (size_t j = 0; j < c.size(); ++j) {
    inv[j] = c[j].cov.inverse();
    norm[j] = std::log(c[j].weight) - 0.5 * std::log(c[j].cov.determinant()) - 1.5 * std::log(2 * std::numbers::pi);
  }
  double total = 0.0;
  for (int i = 0; i < samples.rows; ++i) {
    const Eigen::Vector3d x(samples.at<float>(i, 0), samples.at<float>(i, 1), samples.at<float>(i, 2));
    double best = -std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < c.size(); ++j) {
      const Eigen::Vector3d d = x - c[j].mean;
      l[j] = norm[j] - 0.5 * d.dot(inv[j] * d);
      best = std::max(best, l[j]);
    }
    double sum = 0.0;
    for (double v : l) sum += std::exp(v - best);
    total += best + std::log(sum);
  }
  return total;
}

// Split-and-merge EM (Ueda et al., 2000) where two classes are one surface. EM from a k-means
// start can end with one broad surface fitted twice and two real ones in one class: a table
// whose pixels spread widely under a noisy sensor (ΔE 10 in a and b) draws two of k-means'
// starts, and a few beans (2 % of the pixels) fall to the stain's class — a local optimum,
// below the fit that gives the table one class (log-likelihood lower by 120–180 on 4000 samples).
// A move merges the two most overlapping classes and splits another along its widest axis
// (means ± one sd there, that axis's variance quartered), EM running from there; the best move
// by log-likelihood is kept where it raises it, and moves go on while they do (at most 3).
// `moved`: whether a move was kept.
std::vector<Component> SplitAndMerge(const cv::Mat& samples, std::vector<Component> fit, double log_likelihood,
                                     bool& moved) {
  moved = false;
  const size_t k = fit.size();
  if (k < 3) return fit;  // a merge and a split need three classes
  for (int round = 0; round < 3; ++round) {
    size_t a = 0, b = 1;
    if (MostOverlappingPair(fit, a, b) <= kSameSurfaceOverlap) break;
    std::vector<Component> best;
    double best_ll = log_likelihood;
    for (size_t split = 0; split < k; ++split) {
      if (split == a || split == b) continue;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(fit[split].cov);
      const Eigen::Vector3d axis = eig.eigenvectors().col(2) * std::sqrt(std::max(eig.eigenvalues()(2), 0.0));
      Component half = fit[split];
      half.weight /= 2;
      half.cov -= 0.75 * axis * axis.transpose();
      std::vector<Component> start;
      for (size_t i = 0; i < k; ++i) {
        if (i != a && i != b && i != split) start.push_back(fit[i]);
      }
      start.push_back(Merged(fit[a], fit[b]));
      half.mean = fit[split].mean + axis;
      start.push_back(half);
      half.mean = fit[split].mean - axis;
      start.push_back(half);
      double ll = 0.0;
      std::vector<Component> after;
      try {
        after = Components(*TrainEmFrom(samples, start, &ll));
      } catch (const std::exception&) {
        continue;  // a move EM cannot fit is not taken
      }
      if (ll > best_ll) best = std::move(after), best_ll = ll;
    }
    if (best.empty()) break;
    fit = std::move(best);
    log_likelihood = best_ll;
    moved = true;
  }
  return fit;
}

// The sRGB transfer function: an encoded channel value in [0, 1] (or beyond) to linear light.
double LinearFromSrgb(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }

// CIE Lab (D65, as OpenCV's RGB2Lab) of an sRGB colour given as floats, which may lie beyond
// [0, 1]: the value a clipped channel would have shown (Fittable).
Eigen::Vector3d LabOfUnclipped(const double rgb[3]) {
  const double lin[3] = {LinearFromSrgb(rgb[0]), LinearFromSrgb(rgb[1]), LinearFromSrgb(rgb[2])};
  const double x = (0.412453 * lin[0] + 0.357580 * lin[1] + 0.180423 * lin[2]) / 0.950456;
  const double y = 0.212671 * lin[0] + 0.715160 * lin[1] + 0.072169 * lin[2];
  const double z = (0.019334 * lin[0] + 0.119193 * lin[1] + 0.950227 * lin[2]) / 1.088754;
  auto f = [](double t) { return t > 0.008856 ? std::cbrt(t) : 7.787 * t + 16.0 / 116.0; };
  const double l = y > 0.008856 ? 116.0 * std::cbrt(y) - 16.0 : 903.3 * y;
  return {l, 500.0 * (f(x) - f(y)), 200.0 * (f(y) - f(z))};
}

// The samples the classes are fitted on, each clipped channel given back a value beyond the
// limit. A surface whose channel lies within the sensor's noise of 255 (or 0) shows a share of
// its pixels at 255 exactly: not a Gaussian's tail but a spike, which EM fits as a compact class
// of its own (one of the k), and two real classes merge (a bright green table at noise 12: its
// clipped quarter a class, the beans inside the stains'; a near-white table at noise 15 with 58 %
// of its pixels clipped: two classes, and the green patch and the beans one). Each clipped value
// becomes 255 + |e| (0 − |e|), e ~ N(0, σ): the tail a Gaussian centred at the limit has beyond
// it, σ the spread the pixels clipped in that channel show in their other channels (their
// surface's noise; robust: 1.4826 × the median absolute deviation). The surface is one blob
// again, whatever share of it clipped; one clipped whole stays a compact class of its own, at
// the limit. A channel whose clipped pixels show no spread elsewhere (a white surface: 255 in
// every channel) stays where it is. Only the fit sees this: every pixel is classified as the
// camera saw it. Nothing changes where nothing clips.
cv::Mat Fittable(const cv::Mat& samples, const std::vector<uint8_t>& rgb, uint64_t seed) {
  const size_t n = rgb.size() / 3;
  auto clipped = [](uint8_t v) { return v == 0 || v == 255; };
  if (std::none_of(rgb.begin(), rgb.end(), clipped)) return samples;
  // σ per (channel, limit): the other channels' spread over the pixels clipped there
  double sigma[3][2] = {};
  std::vector<double> v;
  for (int ch = 0; ch < 3; ++ch) {
    for (int end = 0; end < 2; ++end) {
      const uint8_t at = end == 0 ? 0 : 255;
      double spread = 0.0;
      int channels = 0;
      for (int other = 0; other < 3; ++other) {
        if (other == ch) continue;
        v.clear();
        for (size_t i = 0; i < n; ++i) {
          const uint8_t* px = &rgb[i * 3];
          if (px[ch] == at && !clipped(px[other])) v.push_back(px[other]);
        }
        if (v.size() < 2) continue;
        const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
        std::nth_element(v.begin(), mid, v.end());
        const double median = *mid;
        for (double& x : v) x = std::abs(x - median);
        std::nth_element(v.begin(), mid, v.end());
        spread += 1.4826 * *mid;
        ++channels;
      }
      sigma[ch][end] = channels > 0 ? spread / channels : 0.0;
    }
  }
  cv::Mat out = samples.clone();
  core::Rng rng(seed ^ 0x636c6970ULL);  // "clip": a stream of its own beside the subsample's
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* px = &rgb[i * 3];
    if (std::none_of(px, px + 3, clipped)) continue;
    double value[3];
    for (int ch = 0; ch < 3; ++ch) {
      value[ch] = px[ch];
      const double s = clipped(px[ch]) ? sigma[ch][px[ch] == 255 ? 1 : 0] : 0.0;
      if (s > 0.0) value[ch] += (px[ch] == 255 ? 1.0 : -1.0) * std::abs(rng.Normal()) * s;
      value[ch] /= 255.0;
    }
    const Eigen::Vector3d lab = LabOfUnclipped(value);
    for (int c = 0; c < 3; ++c) out.at<float>(static_cast<int>(i), c) = static_cast<float>(lab[c]);
  }
  return out;
}

void CheckSamples(const std::vector<uint8_t>& rgb, int k) {
  if (k < 1 || k > 16) throw std::invalid_argument(core::FieldError("k", k, "must be in [1, 16]"));
  if (rgb.size() % 3 != 0) {
    throw std::invalid_argument(core::FieldError("rgb_samples.size()", rgb.size(), "must be a multiple of 3"));
  }
  if (rgb.size() / 3 < static_cast<size_t>(10 * k)) {
    throw std::invalid_argument(core::FieldError("rgb_samples", std::to_string(rgb.size() / 3) + " pixels",
                                                 "need at least 10 per class"));
  }
}

}  // namespace

Eigen::Vector3d ColorClassifier::ToLab(const Eigen::Vector3f& rgb) {
  const uint8_t px[3] = {static_cast<uint8_t>(std::lround(std::clamp(rgb.x(), 0.f, 1.f) * 255)),
                         static_cast<uint8_t>(std::lround(std::clamp(rgb.y(), 0.f, 1.f) * 255)),
                         static_cast<uint8_t>(std::lround(std::clamp(rgb.z(), 0.f, 1.f) * 255))};
  const cv::Mat lab = LabRows(px, 1);
  return {lab.at<float>(0, 0), lab.at<float>(0, 1), lab.at<float>(0, 2)};
}

ColorClassifier ColorClassifier::Fit(const std::vector<uint8_t>& rgb, int k, uint64_t seed, int max_samples) {
  CheckSamples(rgb, k);
  std::vector<uint8_t> picked;
  const cv::Mat samples = Fittable(Subsample(rgb, max_samples, seed, picked), picked, seed);
  double log_likelihood = 0.0;
  std::vector<Component> fitted = Components(*TrainEm(samples, k, seed, &log_likelihood));
  // two of the k classes one surface: merge them and split another while that fits better;
  // where two still overlap, fit more components and merge the ones that overlap, until no two
  // classes left overlap that much (or three more did not part them)
  bool moved = false;
  fitted = SplitAndMerge(samples, std::move(fitted), log_likelihood, moved);
  // after a move the fit is a better optimum than EM's start found, and what still overlaps
  // two real surfaces alike (beans and a stain under a noisy sensor): a merged fit of more
  // components replaces it only where it also explains the pixels as well
  const double floor_ll = moved ? MixtureLogLikelihood(fitted, samples) : -std::numeric_limits<double>::infinity();
  double overlap = MostOverlap(fitted);
  for (int extra = 1; extra <= 3 && k > 1 && overlap > kSameSurfaceOverlap; ++extra) {
    if (samples.rows < 10 * (k + extra)) break;
    std::vector<Component> more = Components(*TrainEm(samples, k + extra, seed, nullptr));
    MergeTo(more, static_cast<size_t>(k));
    if (const double o = MostOverlap(more); o < overlap && (!moved || MixtureLogLikelihood(more, samples) >= floor_ll)) {
      fitted = std::move(more), overlap = o;
    }
  }

  // order classes by weight, commonest first
  std::vector<int> order(static_cast<size_t>(k));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return fitted[static_cast<size_t>(a)].weight > fitted[static_cast<size_t>(b)].weight; });
  ColorClassifier c;
  std::vector<Eigen::Matrix3d> inv_cov, cov;
  std::vector<double> log_norm;
  for (int j : order) {
    const Component& fit = fitted[static_cast<size_t>(j)];
    c.weights_.push_back(fit.weight);
    const Eigen::Vector3d mu = fit.mean;
    c.mean_lab_.push_back(mu);
    Eigen::Matrix3d S = fit.cov;
    // a class is never tighter than the camera keeps a colour from frame to frame (the sensor
    // noise and the light's flicker, a few ΔE): fitted on one frame, a class of a uniform
    // surface has the noise's spread alone, and its next frame's pixels a few sd away lost to
    // a broad class (the beans' with the blur's mixed pixels around them)
    S += kMinClassSd * kMinClassSd * Eigen::Matrix3d::Identity();
    cov.push_back(S);
    inv_cov.push_back(S.inverse());
    log_norm.push_back(std::log(fit.weight) - 0.5 * std::log(S.determinant()));
    // the mean colour back in sRGB
    cv::Mat lab(1, 1, CV_32FC3, cv::Scalar(mu.x(), mu.y(), mu.z())), back;
    cv::cvtColor(lab, back, cv::COLOR_Lab2RGB);
    const cv::Vec3f v = back.at<cv::Vec3f>(0, 0);
    c.mean_rgb_.push_back(Eigen::Vector3f(std::clamp(v[0], 0.f, 1.f), std::clamp(v[1], 0.f, 1.f),
                                          std::clamp(v[2], 0.f, 1.f)));
  }
  // the lookup table: each bin centre's class of highest posterior — under the light it was
  // seen in, which the classes were not fitted under: a surface in a shadow (the arm's, a
  // bean's) or under a brighter light reflects the same albedo scaled by the light's strength
  // s. Each class's likelihood is taken at the colour relit by 1/s (linear RGB, snapped to the
  // table's grid), over a grid of s with a prior on it (log-normal, sd kShadingSd):
  // p(x | j) ≈ max_s p(x / s | j) p(s). At
  // s = 1 that is the paper's classification; a shadowed white table is then the table, not the
  // dark class nearest its grey.
  constexpr int kBins = 64;
  const int bins = kBins * kBins * kBins;
  // every class's score at every bin centre, under the light the classes were fitted in
  std::vector<uint8_t> centres(static_cast<size_t>(bins) * 3);
  for (int r = 0; r < kBins; ++r) {
    for (int g = 0; g < kBins; ++g) {
      for (int b = 0; b < kBins; ++b) {
        const size_t i = (static_cast<size_t>(r) * kBins + g) * kBins + b;
        centres[i * 3 + 0] = static_cast<uint8_t>(r * 4 + 2);
        centres[i * 3 + 1] = static_cast<uint8_t>(g * 4 + 2);
        centres[i * 3 + 2] = static_cast<uint8_t>(b * 4 + 2);
      }
    }
  }
  const cv::Mat lab = LabRows(centres.data(), bins);
  std::vector<float> score(static_cast<size_t>(k) * static_cast<size_t>(bins));
  // a pixel on the border of two surfaces (blur, a sensor's footprint) shows a mix of their
  // colours: a class whose spread covers such mixes (the beans', fitted with their own blurred
  // rims) would take the border pixels of two other classes. Each pair's mixes count as the
  // nearer of the two: at the point of the segment between their means nearest the colour
  // (share t of b), a Gaussian of the covariances mixed alike, weighted as the rarer class
  struct Mix {
    int a, b;
    Eigen::Vector3d from, span;
    double span2;
  };
  std::vector<Mix> mixes;
  for (int a = 0; a < k; ++a) {
    for (int b = a + 1; b < k; ++b) {
      const Eigen::Vector3d span = c.mean_lab_[static_cast<size_t>(b)] - c.mean_lab_[static_cast<size_t>(a)];
      if (span.squaredNorm() > 0.0) mixes.push_back({a, b, c.mean_lab_[static_cast<size_t>(a)], span, span.squaredNorm()});
    }
  }
  for (int i = 0; i < bins; ++i) {
    const Eigen::Vector3d x(lab.at<float>(i, 0), lab.at<float>(i, 1), lab.at<float>(i, 2));
    for (int j = 0; j < k; ++j) {
      const Eigen::Vector3d d = x - c.mean_lab_[static_cast<size_t>(j)];
      score[static_cast<size_t>(j) * bins + i] =
          static_cast<float>(log_norm[static_cast<size_t>(j)] - 0.5 * d.dot(inv_cov[static_cast<size_t>(j)] * d));
    }
    for (const Mix& m : mixes) {
      const double t = std::clamp((x - m.from).dot(m.span) / m.span2, 0.0, 1.0);
      if (t <= 0.0 || t >= 1.0) continue;  // beyond an end: that class's own Gaussian
      const Eigen::Matrix3d S = (1.0 - t) * cov[static_cast<size_t>(m.a)] + t * cov[static_cast<size_t>(m.b)];
      const Eigen::Vector3d d = x - (m.from + t * m.span);
      const double w = std::min(c.weights_[static_cast<size_t>(m.a)], c.weights_[static_cast<size_t>(m.b)]);
      const float v = static_cast<float>(std::log(w) - 0.5 * std::log(S.determinant()) - 0.5 * d.dot(S.inverse() * d));
      float& nearer = score[static_cast<size_t>(t < 0.5 ? m.a : m.b) * bins + i];
      nearer = std::max(nearer, v);
    }
  }
  // under s times the light, a bin's colour is the relit bin's (linear RGB divided by s, snapped
  // to the lookup table's grid): its score there, plus the prior of s
  auto relit_bin = [](int v, double shading) {
    const double e = (v * 4 + 2) / 255.0;
    const double l = std::min(1.0, LinearFromSrgb(e) / shading);
    const double back = l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
    return std::clamp(static_cast<int>(std::lround((back * 255.0 - 2.0) / 4.0)), 0, kBins - 1);
  };
  std::vector<float> best(static_cast<size_t>(bins), -std::numeric_limits<float>::infinity());
  c.lut_.assign(static_cast<size_t>(bins), 0);
  int map[kBins];
  for (const double shading : kShadings) {
    const float log_prior = static_cast<float>(-0.5 * std::pow(std::log(shading) / kShadingSd, 2.0));
    for (int v = 0; v < kBins; ++v) map[v] = shading == 1.0 ? v : relit_bin(v, shading);
    for (int r = 0; r < kBins; ++r) {
      for (int g = 0; g < kBins; ++g) {
        for (int b = 0; b < kBins; ++b) {
          const size_t i = (static_cast<size_t>(r) * kBins + g) * kBins + b;
          const size_t seen = (static_cast<size_t>(map[r]) * kBins + map[g]) * kBins + map[b];
          for (int j = 0; j < k; ++j) {
            const float v = score[static_cast<size_t>(j) * bins + seen] + log_prior;
            if (v > best[i]) {
              best[i] = v;
              c.lut_[i] = static_cast<uint8_t>(j);
            }
          }
        }
      }
    }
  }
  return c;
}

int ColorClassifier::SelectK(const std::vector<uint8_t>& rgb, int k_min, int k_max, uint64_t seed,
                             int max_samples) {
  if (k_min < 1 || k_max < k_min || k_max > 16) {
    throw std::invalid_argument("k range [" + std::to_string(k_min) + ", " + std::to_string(k_max) +
                                "]: must satisfy 1 <= k_min <= k_max <= 16");
  }
  CheckSamples(rgb, k_max);
  std::vector<uint8_t> picked;
  const cv::Mat samples = Fittable(Subsample(rgb, max_samples, seed, picked), picked, seed);
  const double n = samples.rows;
  int best_k = k_min;
  double best_bic = std::numeric_limits<double>::infinity();
  for (int k = k_min; k <= k_max; ++k) {
    double ll = 0.0;
    TrainEm(samples, k, seed, &ll);
    const double params = k * (3 + 6) + (k - 1);  // means, full covariances, weights
    const double bic = -2.0 * ll + params * std::log(n);
    if (bic < best_bic) {
      best_bic = bic;
      best_k = k;
    }
  }
  return best_k;
}

}  // namespace cleanarena::perception
