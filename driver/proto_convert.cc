#include "driver/proto_convert.h"

#include <cmath>
#include <cstring>

#include "driver/shared_frames.h"

namespace cleanarena::driver {

void ToProto(const Eigen::Vector3d& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

void ToProto(const Eigen::Isometry3d& X, v1::Pose* out) {
  ToProto(Eigen::Vector3d(X.translation()), out->mutable_p());
  const Eigen::Quaterniond q(X.linear());
  out->set_qw(q.w());
  out->set_qx(q.x());
  out->set_qy(q.y());
  out->set_qz(q.z());
}

Eigen::Vector3d FromProto(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

Eigen::Isometry3d FromProto(const v1::Pose& p) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  const Eigen::Quaterniond q(p.qw(), p.qx(), p.qy(), p.qz());
  X.linear() = q.norm() > 0 ? q.normalized().toRotationMatrix() : Eigen::Matrix3d::Constant(NAN);
  X.translation() = FromProto(p.p());
  return X;
}

std::string CheckPose(const v1::Pose& p, const std::string& field) {
  const double v[] = {p.p().x(), p.p().y(), p.p().z(), p.qw(), p.qx(), p.qy(), p.qz()};
  for (double x : v) {
    if (!std::isfinite(x)) return field + " has a non-finite number (" + std::to_string(x) + "): must be finite";
  }
  const double n = std::sqrt(p.qw() * p.qw() + p.qx() * p.qx() + p.qy() * p.qy() + p.qz() * p.qz());
  if (std::abs(n - 1.0) > 1e-6) return field + " quaternion has norm " + std::to_string(n) + ": must be 1";
  return "";
}

void ToProto(const robot::CameraIntrinsics& c, v1::CameraIntrinsics* out) {
  out->set_width(c.width);
  out->set_height(c.height);
  out->set_fx(c.fx);
  out->set_fy(c.fy);
  out->set_cx(c.cx);
  out->set_cy(c.cy);
}

robot::CameraIntrinsics FromProto(const v1::CameraIntrinsics& c) {
  return {c.width(), c.height(), c.fx(), c.fy(), c.cx(), c.cy()};
}

void ToProto(const robot::Waypoint& w, v1::Waypoint* out) {
  ToProto(w.p_BTool, out->mutable_p_b());
  ToProto(w.z_BTool, out->mutable_axis_b());
  out->set_speed_mps(w.speed_mps);
  out->set_vacuum_on(w.vacuum_on);
}

robot::Waypoint FromProto(const v1::Waypoint& w) {
  robot::Waypoint out;
  out.p_BTool = FromProto(w.p_b());
  out.z_BTool = FromProto(w.axis_b());
  out.speed_mps = w.speed_mps();
  out.vacuum_on = w.vacuum_on();
  return out;
}

void ToProto(const robot::RgbdFrame& f, v1::Frame* out, bool with_pixels) {
  out->set_width(f.rgb.width);
  out->set_height(f.rgb.height);
  // one copy each (no zero-fill, no element loop): a frame is 2.15 MB
  if (with_pixels) {
    out->set_rgb(reinterpret_cast<const char*>(f.rgb.data.data()), f.rgb.data.size());
    out->set_depth(reinterpret_cast<const char*>(f.depth.data.data()), f.depth.data.size() * sizeof(float));  // little-endian hosts
  }
  ToProto(f.intrinsics, out->mutable_intrinsics());
  ToProto(f.X_BC, out->mutable_x_bc());
  out->set_timestamp_s(f.timestamp_s);
}

std::string FromProto(const v1::Frame& m, robot::RgbdFrame& f, const SharedFrameReader* shared) {
  const int64_t w = m.width(), h = m.height();
  if (w < 1 || h < 1 || w > 8192 || h > 8192) {
    return "frame size " + std::to_string(w) + "x" + std::to_string(h) + ": must be within 1..8192 pixels a side";
  }
  const size_t px = static_cast<size_t>(w * h);
  const bool in_shared = m.shared_sequence() != 0;
  if (in_shared && shared == nullptr) {
    return "frame shared_sequence = " + std::to_string(m.shared_sequence()) + ": the client asked for no shared-memory frame";
  }
  if (in_shared && (!m.rgb().empty() || !m.depth().empty())) {
    return "frame shared_sequence is set and rgb/depth are not empty: a frame travels one way";
  }
  if (!in_shared && m.rgb().size() != px * 3) {
    return "frame rgb has " + std::to_string(m.rgb().size()) + " bytes: must be width*height*3 = " + std::to_string(px * 3);
  }
  if (!in_shared && m.depth().size() != px * sizeof(float)) {
    return "frame depth has " + std::to_string(m.depth().size()) + " bytes: must be width*height*4 = " +
           std::to_string(px * sizeof(float));
  }
  if (std::string why = CheckPose(m.x_bc(), "frame X_BC"); !why.empty()) return why;
  const auto& c = m.intrinsics();
  if (c.width() != w || c.height() != h || !(c.fx() > 0) || !(c.fy() > 0) || !std::isfinite(c.fx()) ||
      !std::isfinite(c.fy()) || !std::isfinite(c.cx()) || !std::isfinite(c.cy())) {
    return "frame intrinsics (" + std::to_string(c.width()) + "x" + std::to_string(c.height()) + ", fx " +
           std::to_string(c.fx()) + ", fy " + std::to_string(c.fy()) + "): must match the frame size, fx and fy > 0";
  }
  if (!std::isfinite(m.timestamp_s())) return "frame timestamp_s is not finite";
  if (in_shared) {  // the pixels last, from the file, once the rest checked out
    if (std::string why = shared->Read(m.shared_sequence(), static_cast<int>(w), static_cast<int>(h), f); !why.empty()) return why;
    f.intrinsics = FromProto(c);
    f.X_BC = FromProto(m.x_bc());
    f.timestamp_s = m.timestamp_s();
    return "";
  }
  f.rgb.width = f.depth.width = static_cast<int>(w);
  f.rgb.height = f.depth.height = static_cast<int>(h);
  f.rgb.channels = 3;
  f.depth.channels = 1;
  f.rgb.data.resize(px * 3);
  std::memcpy(f.rgb.data.data(), m.rgb().data(), m.rgb().size());
  f.depth.data.resize(px);
  std::memcpy(f.depth.data.data(), m.depth().data(), m.depth().size());
  f.intrinsics = FromProto(c);
  f.X_BC = FromProto(m.x_bc());
  f.timestamp_s = m.timestamp_s();
  return "";
}

void ToProto(const robot::EvalTruth& t, v1::EvalTruthReply* out) {
  out->Clear();
  for (const auto& b : t.on_table) {
    auto* body = out->add_on_table();
    ToProto(b.p_B, body->mutable_p_b());
    body->set_area_m2(b.area_m2);
  }
  out->set_dirt_fraction(t.dirt_fraction);
  out->set_table_clean(t.table_clean);
  out->set_fallen_fraction(t.fallen_fraction);
}

std::string FromProto(const v1::EvalTruthReply& m, robot::EvalTruth& t) {
  if (!(m.dirt_fraction() >= 0.0 && m.dirt_fraction() <= 1.0)) {
    return "eval truth dirt_fraction = " + std::to_string(m.dirt_fraction()) + ": must be in [0, 1]";
  }
  if (!(m.fallen_fraction() >= 0.0 && m.fallen_fraction() <= m.dirt_fraction())) {
    return "eval truth fallen_fraction = " + std::to_string(m.fallen_fraction()) + ": must be in [0, dirt_fraction = " +
           std::to_string(m.dirt_fraction()) + "]";
  }
  t.on_table.clear();
  for (int i = 0; i < m.on_table_size(); ++i) {
    const auto& b = m.on_table(i);
    const Eigen::Vector3d p = FromProto(b.p_b());
    if (!p.allFinite() || !(b.area_m2() >= 0.0 && std::isfinite(b.area_m2()))) {
      return "eval truth on_table[" + std::to_string(i) + "]: p_B must be finite and area_m2 finite and >= 0 (area_m2 = " +
             std::to_string(b.area_m2()) + ")";
    }
    t.on_table.push_back({p, b.area_m2()});
  }
  t.dirt_fraction = m.dirt_fraction();
  t.table_clean = m.table_clean();
  t.fallen_fraction = m.fallen_fraction();
  return "";
}

robot::ExecStatus::Code FromProto(v1::PathCode code) {
  switch (code) {
    case v1::PATH_OK:
      return robot::ExecStatus::Code::kOk;
    case v1::PATH_INVALID:
      return robot::ExecStatus::Code::kInvalidPath;
    case v1::PATH_UNREACHABLE:
      return robot::ExecStatus::Code::kUnreachable;
    case v1::PATH_STOPPED:
      return robot::ExecStatus::Code::kStopped;
    default:
      return robot::ExecStatus::Code::kFault;  // faults, stale epochs, codes from a newer driver
  }
}

v1::PathCode ToProto(robot::ExecStatus::Code code) {
  switch (code) {
    case robot::ExecStatus::Code::kOk:
      return v1::PATH_OK;
    case robot::ExecStatus::Code::kInvalidPath:
      return v1::PATH_INVALID;
    case robot::ExecStatus::Code::kUnreachable:
      return v1::PATH_UNREACHABLE;
    case robot::ExecStatus::Code::kStopped:
      return v1::PATH_STOPPED;
    case robot::ExecStatus::Code::kFault:
      return v1::PATH_FAULT;
  }
  return v1::PATH_FAULT;
}

}  // namespace cleanarena::driver
