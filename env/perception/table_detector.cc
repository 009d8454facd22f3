#include "env/perception/table_detector.h"

#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "env/core/rng.h"

namespace cleanarena::perception {
namespace {

Eigen::Vector3d PointB(const robot::RgbdFrame& f, int u, int v, float depth) {
  const auto& k = f.intrinsics;
  const Eigen::Vector3d p_C((u + 0.5 - k.cx) / k.fx * depth, (v + 0.5 - k.cy) / k.fy * depth, depth);
  return f.X_BC * p_C;
}

}  // namespace

std::string CheckFrame(const robot::RgbdFrame& f) {
  std::ostringstream m;
  const auto& k = f.intrinsics;
  if (f.rgb.empty() || f.depth.empty()) return "frame: empty (no rgb or no depth)";
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0) || !(k.fy > 0) || !std::isfinite(k.cx) || !std::isfinite(k.cy)) {
    m << "frame.intrinsics = " << k.width << "x" << k.height << " fx " << k.fx << " fy " << k.fy
      << ": must be a positive size and focal lengths";
    return m.str();
  }
  if (f.rgb.width != k.width || f.rgb.height != k.height || f.rgb.channels != 3 ||
      f.rgb.data.size() != static_cast<size_t>(k.width) * k.height * 3) {
    m << "frame.rgb = " << f.rgb.width << "x" << f.rgb.height << "x" << f.rgb.channels << " ("
      << f.rgb.data.size() << " bytes): must be " << k.width << "x" << k.height << "x3 like the intrinsics";
    return m.str();
  }
  if (f.depth.width != k.width || f.depth.height != k.height ||
      f.depth.data.size() != static_cast<size_t>(k.width) * k.height) {
    m << "frame.depth = " << f.depth.width << "x" << f.depth.height << ": must be " << k.width << "x"
      << k.height << " like the intrinsics";
    return m.str();
  }
  for (size_t i = 0; i < f.depth.data.size(); ++i) {
    const float d = f.depth.data[i];
    if (!std::isfinite(d) || d < 0) {
      m << "frame.depth[" << i / static_cast<size_t>(k.width) << "][" << i % static_cast<size_t>(k.width)
        << "] = " << d << ": must be finite and >= 0 (0 = no measurement)";
      return m.str();
    }
  }
  if (!f.X_BC.matrix().allFinite()) return "frame.X_BC: not finite";
  return "";
}

TableEstimate DetectTable(const robot::RgbdFrame& frame, const TableDetectorOptions& opt) {
  if (std::string why = CheckFrame(frame); !why.empty()) throw std::invalid_argument(why);
  const int w = frame.intrinsics.width, h = frame.intrinsics.height;
  // subsampled cloud for RANSAC
  std::vector<Eigen::Vector3d> cloud;
  for (int v = 0; v < h; v += opt.sample_stride) {
    for (int u = 0; u < w; u += opt.sample_stride) {
      const float d = frame.depth.data[static_cast<size_t>(v) * w + u];
      if (d > 0) cloud.push_back(PointB(frame, u, v, d));
    }
  }
  if (cloud.size() < 3) throw std::invalid_argument("frame: no plane in view (no depth measurements)");
  const double cos_tilt = std::cos(opt.max_tilt_deg * std::numbers::pi / 180.0);
  core::Rng rng(opt.seed);
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  double best_d = 0.0;
  int best_count = 0;
  for (int it = 0; it < opt.ransac_iterations; ++it) {
    const Eigen::Vector3d& a = cloud[rng.UniformInt(cloud.size())];
    const Eigen::Vector3d& b = cloud[rng.UniformInt(cloud.size())];
    const Eigen::Vector3d& c = cloud[rng.UniformInt(cloud.size())];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    if (n.z() < 0) n = -n;
    if (n.z() < cos_tilt) continue;
    const double d = -n.dot(a);
    int count = 0;
    for (const Eigen::Vector3d& p : cloud) count += std::abs(n.dot(p) + d) < opt.inlier_distance_m;
    if (count > best_count) {
      best_count = count;
      best_n = n;
      best_d = d;
    }
  }
  if (best_count * opt.sample_stride * opt.sample_stride < opt.min_inliers) {
    std::ostringstream m;
    m << "frame: no plane in view (the best plane with a normal within " << opt.max_tilt_deg
      << " deg of up has " << best_count * opt.sample_stride * opt.sample_stride << " pixels, fewer than "
      << opt.min_inliers << ")";
    throw std::invalid_argument(m.str());
  }
  // all inlier pixels: least-squares refit, then the hull
  std::vector<Eigen::Vector3d> inliers;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float d = frame.depth.data[static_cast<size_t>(v) * w + u];
      if (d <= 0) continue;
      const Eigen::Vector3d p = PointB(frame, u, v, d);
      if (std::abs(best_n.dot(p) + best_d) < opt.inlier_distance_m) inliers.push_back(p);
    }
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : inliers) mean += p;
  mean /= static_cast<double>(inliers.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : inliers) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  // plane coordinates: e1, e2 span the plane
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - n * n.x();
  e1.normalize();
  const Eigen::Vector3d e2 = n.cross(e1);
  std::vector<cv::Point2f> pts;
  pts.reserve(inliers.size());
  for (const auto& p : inliers) {
    const Eigen::Vector3d q = p - mean;
    pts.emplace_back(static_cast<float>(q.dot(e1)), static_cast<float>(q.dot(e2)));
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(pts, hull);
  const cv::RotatedRect rect = cv::minAreaRect(hull);
  const double angle = rect.angle * std::numbers::pi / 180.0;
  Eigen::Vector2d ax(std::cos(angle), std::sin(angle)), ay(-std::sin(angle), std::cos(angle));
  double sx = rect.size.width, sy = rect.size.height;
  if (sx > sy) {  // x along the shorter side
    std::swap(sx, sy);
    std::swap(ax, ay);
  }
  Eigen::Vector3d x_B = ax.x() * e1 + ax.y() * e2;
  const Eigen::Vector3d centre = mean + rect.center.x * e1 + rect.center.y * e2;
  Eigen::Vector3d away = centre - n * n.dot(centre);  // B's origin to the centre, in the plane
  if (x_B.dot(away) < 0) x_B = -x_B;
  const Eigen::Vector3d y_B = n.cross(x_B);
  TableEstimate t;
  t.X_BT.linear().col(0) = x_B;
  t.X_BT.linear().col(1) = y_B;
  t.X_BT.linear().col(2) = n;
  t.X_BT.translation() = centre;
  t.size_x_m = sx;
  t.size_y_m = sy;
  t.inliers = static_cast<int>(inliers.size());
  int i = 0;
  for (double cx : {-0.5, 0.5}) {
    for (double cy : {-0.5, 0.5}) t.corners_B[static_cast<size_t>(i++)] = t.X_BT * Eigen::Vector3d(cx * sx, cy * sy, 0);
  }
  return t;
}

}  // namespace cleanarena::perception
