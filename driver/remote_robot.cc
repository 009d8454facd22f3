#include "driver/remote_robot.h"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "driver/proto_convert.h"
#include "env/core/errors.h"

namespace cleanarena::driver {
namespace {

using Clock = std::chrono::steady_clock;
using Code = robot::ExecStatus::Code;

double MsSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

nlohmann::json PathJson(const robot::ToolPath& path) {
  nlohmann::json w = nlohmann::json::array();
  for (const auto& p : path.waypoints) {
    w.push_back({{"p_B", {p.p_BTool.x(), p.p_BTool.y(), p.p_BTool.z()}},
                 {"axis_B", {p.z_BTool.x(), p.z_BTool.y(), p.z_BTool.z()}},
                 {"speed_mps", p.speed_mps},
                 {"vacuum_on", p.vacuum_on}});
  }
  return w;
}

// Seconds a path takes at its waypoints' speeds, from p0.
double Duration(const robot::ToolPath& path, Eigen::Vector3d p0) {
  double s = 0.0;
  for (const auto& w : path.waypoints) {
    if (w.speed_mps > 0) s += (w.p_BTool - p0).norm() / w.speed_mps;
    p0 = w.p_BTool;
  }
  return s;
}

}  // namespace

void ValidateOptions(const RemoteRobotOptions& o) {
  ValidateLimits(o.limits);
  auto range = [](const char* name, int v, int lo, int hi) {
    if (v < lo || v > hi) {
      throw std::invalid_argument(core::FieldError(name, v, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] ms"));
    }
  };
  range("call_deadline_ms", o.call_deadline_ms, 10, 600000);
  range("capture_deadline_ms", o.capture_deadline_ms, 10, 600000);
  range("watchdog_ms", o.watchdog_ms, 10, 60000);
  range("heartbeat_ms", o.heartbeat_ms, 5, o.watchdog_ms);
}

RemoteRobot::RemoteRobot(std::shared_ptr<grpc::Channel> channel, RemoteRobotOptions options)
    : options_(std::move(options)), channel_(std::move(channel)), stub_(v1::RobotDriver::NewStub(channel_)) {
  if (!options_.log_path.empty()) log_ = std::make_unique<CommandLog>(options_.log_path);
}

RemoteRobot::~RemoteRobot() = default;

bool IsLocalTarget(const std::string& target) {
  std::string t = target;
  if (t.rfind("unix:", 0) == 0) return true;
  for (const char* scheme : {"dns:///", "ipv4:", "ipv6:"}) {
    if (t.rfind(scheme, 0) == 0) t = t.substr(std::strlen(scheme));
  }
  std::string host;
  if (!t.empty() && t[0] == '[') {  // [v6]:port
    const size_t close = t.find(']');
    if (close == std::string::npos) return false;
    host = t.substr(1, close - 1);
  } else {
    const size_t colon = t.rfind(':');
    host = t.substr(0, colon);
    if (host.find(':') != std::string::npos) host = t;  // a bare v6 address without a port
  }
  if (host == "localhost" || host == "::1") return true;
  // 127.0.0.0/8, written as four decimal parts
  int parts[4];
  char tail;
  if (std::sscanf(host.c_str(), "%d.%d.%d.%d%c", &parts[0], &parts[1], &parts[2], &parts[3], &tail) != 4) return false;
  for (int p : parts) {
    if (p < 0 || p > 255) return false;
  }
  return parts[0] == 127;
}

std::unique_ptr<RemoteRobot> RemoteRobot::Connect(const std::string& target, const RemoteRobotOptions& options) {
  ValidateOptions(options);
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);  // frames: 640x480 RGB + float depth is 2.15 MB
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 10000);  // half-open connections are found
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 5000);
  args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  auto channel = grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args);
  std::unique_ptr<RemoteRobot> r(new RemoteRobot(channel, options));
  v1::DriverInfo info;
  const grpc::Status st = r->stub_->GetInfo(r->Context(options.call_deadline_ms).get(), v1::GetInfoRequest(), &info);
  if (!st.ok()) {
    throw std::runtime_error("robot driver " + target + ": GetInfo failed (" + std::to_string(st.error_code()) + "): " +
                             st.error_message());
  }
  // the driver's own limits, checked before anything is planned within them
  const Eigen::Vector3d lo = FromProto(info.workspace_min_b()), hi = FromProto(info.workspace_max_b());
  auto bad = [&](const std::string& what) { return std::runtime_error("robot driver " + target + ": DriverInfo " + what); };
  if (!lo.allFinite() || !hi.allFinite() || !(lo.array() < hi.array()).all()) throw bad("workspace box: min must be < max, finite");
  if (!(info.max_tool_speed_mps() > 0) || !std::isfinite(info.max_tool_speed_mps())) {
    throw bad("max_tool_speed_mps = " + std::to_string(info.max_tool_speed_mps()) + ": must be > 0");
  }
  if (info.lease_ms() < 10 || info.lease_ms() > 10000) throw bad("lease_ms = " + std::to_string(info.lease_ms()) + ": must be in [10, 10000]");
  if (options.heartbeat_ms * 2 > info.lease_ms()) {
    throw std::invalid_argument(core::FieldError("heartbeat_ms", options.heartbeat_ms,
                                                 "must be at most half the driver's lease of " + std::to_string(info.lease_ms()) + " ms"));
  }
  if (std::string why = CheckPose(info.x_bc(), "X_BC"); !why.empty()) throw bad(why);
  r->info_ = info;
  r->driver_box_ = Box{lo, hi};
  r->state_.set_epoch(info.epoch());
  v1::EvalTruthReply truth;
  const grpc::Status t = r->stub_->EvalTruth(r->Context(options.call_deadline_ms).get(), v1::EvalTruthRequest(), &truth);
  r->has_truth_ = t.ok();  // a real driver leaves it unimplemented
  std::string shared = "not offered";
  if (info.has_shared_frames()) {
    if (!options.shared_frames) {
      shared = "off (RemoteRobotOptions.shared_frames)";
    } else if (!IsLocalTarget(target)) {
      shared = "offered, but the driver is not on this host";
    } else {
      std::string why;
      r->shared_ = SharedFrameReader::Open(info.shared_frames().path(), info.shared_frames().size_bytes(),
                                           info.shared_frames().token(), &why);
      shared = r->shared_ ? "mapped " + info.shared_frames().path() : "refused: " + why;  // frames then come in messages
    }
  }
  r->Log("connect", {{"target", target}, {"driver_version", info.driver_version()}, {"base_frame", info.base_frame()},
                     {"lease_ms", info.lease_ms()}, {"dry_run", options.dry_run}, {"eval_truth", r->has_truth_},
                     {"shared_frames", shared}});
  v1::DriverState s;
  if (r->stub_->GetState(r->Context(options.call_deadline_ms).get(), v1::GetStateRequest(), &s).ok()) r->Remember(s);
  return r;
}

std::unique_ptr<grpc::ClientContext> RemoteRobot::Context(int deadline_ms) const {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(deadline_ms));
  return ctx;
}

void RemoteRobot::Log(const std::string& kind, nlohmann::json body) const {
  if (log_) log_->Append(kind, std::move(body));
}

void RemoteRobot::Remember(const v1::DriverState& s) const {
  std::lock_guard<std::mutex> lock(mu_);
  state_ = s;
  state_at_ = Clock::now();
}

robot::ExecStatus RemoteRobot::Latch(Code code, const std::string& message) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (fault_.empty()) fault_ = message;
  }
  estopped_ = true;
  Log("fault", {{"code", std::string(robot::ExecCodeName(code))}, {"message", message}});
  robot::ExecStatus st;
  st.code = code;
  st.message = message;
  return st;
}

robot::ExecStatus RemoteRobot::Reset(uint64_t seed) {
  if (estopped_) {
    robot::ExecStatus st;
    st.code = Code::kStopped;
    std::lock_guard<std::mutex> lock(mu_);
    st.message = "latched" + (fault_.empty() ? std::string(" stop") : " fault (" + fault_ + ")") + ": ClearStop() clears it, Reset does not";
    return st;
  }
  Log("reset", {{"seed", seed}, {"sent", !options_.dry_run}});
  if (options_.dry_run) return {};
  ++motions_sent_;
  v1::ResetRobotRequest req;
  req.set_seed(seed);
  v1::DriverState s;
  // homing moves the arm: a path's deadline, not a query's
  const grpc::Status st = stub_->Reset(Context(options_.call_deadline_ms * 30).get(), req, &s);
  if (!st.ok()) {
    robot::ExecStatus out;
    out.code = st.error_code() == grpc::StatusCode::FAILED_PRECONDITION ? Code::kStopped : Code::kFault;
    out.message = "driver Reset: " + st.error_message();
    Log("reset_failed", {{"message", out.message}});
    return out;
  }
  Remember(s);
  return {};
}

robot::ExecStatus RemoteRobot::Capture(robot::RgbdFrame& frame) {
  v1::Frame& m = frame_message_;  // reused: its buffers keep their pages from frame to frame
  const auto t0 = Clock::now();
  v1::CaptureRequest req;
  req.set_with_eval_truth(has_truth_);  // the truth of the frame's moment with it: one call less a step
  req.set_via_shared_memory(shared_ != nullptr);
  const grpc::Status st = stub_->Capture(Context(options_.capture_deadline_ms).get(), req, &m);
  robot::ExecStatus out;
  if (!st.ok()) {
    out.code = Code::kFault;
    out.message = "driver Capture (" + std::to_string(st.error_code()) + "): " + st.error_message();
    Log("capture_failed", {{"message", out.message}});
    return out;
  }
  if (std::string why = FromProto(m, frame, shared_.get()); !why.empty()) {
    out.code = Code::kFault;
    out.message = "capture: " + why;
    Log("capture_rejected", {{"message", out.message}});
    return out;
  }
  if (m.shared_sequence() != 0) ++shared_frames_received_;
  if (m.has_state() && CheckPose(m.state().x_btool(), "X_BTool").empty()) Remember(m.state());
  // evaluation-only: a bad one is not the frame's fault (Truth() then asks EvalTruth itself)
  truth_valid_ = false;
  if (m.has_eval_truth()) {
    if (std::string why = FromProto(m.eval_truth(), truth_); !why.empty()) {
      Log("eval_truth_rejected", {{"message", why}});
    } else {
      truth_valid_ = true;
      truth_motions_ = motions_sent_;
    }
  }
  Log("capture", {{"width", m.width()}, {"height", m.height()}, {"timestamp_s", m.timestamp_s()},
                  {"bytes", m.ByteSizeLong()}, {"ms", MsSince(t0)}, {"epoch", m.epoch()}});
  return out;
}

bool RemoteRobot::Refused(const robot::ToolPath& path, robot::ExecStatus* out) {
  if (estopped_) {
    *out = Latch(Code::kStopped, "the robot is stopped (latched): ClearStop() clears it");
    return true;
  }
  Eigen::Vector3d p0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    p0 = FromProto(state_.x_btool().p());
  }
  if (std::string why = CheckPath(path, p0, options_.limits, info_.max_tool_speed_mps(), driver_box_, table_); !why.empty()) {
    Log("path_rejected", {{"reason", why}, {"waypoints", PathJson(path)}});
    robot::ExecStatus st;
    st.code = Code::kInvalidPath;
    st.message = "safety: " + why;
    if (why.find("speed_mps") != std::string::npos) {
      st.message += " (the scenario's arm.travel_speed_mps and arm.clean_speed_mps set the path's speeds; the cap is "
                    "SafetyLimits.max_tool_speed_mps, `drive --max-tool-speed`)";
    }
    *out = st;
    return true;
  }
  if (options_.dry_run) {
    Log("path", {{"sent", false}, {"waypoints", PathJson(path)}});
    robot::ExecStatus st;
    st.waypoints_done = static_cast<int>(path.waypoints.size());
    st.seconds = Duration(path, p0);
    *out = st;
    return true;
  }
  return false;
}

robot::ExecStatus RemoteRobot::Execute(const robot::ToolPath& path) {
  robot::ExecStatus out;
  return Refused(path, &out) ? out : RunStream(false, path);
}

robot::ExecStatus RemoteRobot::ExecuteThenRetract(const robot::ToolPath& path, robot::ExecStatus& retract) {
  if (!info_.retract_after_path() || options_.dry_run) return Robot::ExecuteThenRetract(path, retract);
  robot::ExecStatus out;
  return Refused(path, &out) ? out : RunStream(false, path, &retract);
}

robot::ExecStatus RemoteRobot::Retract() {
  if (estopped_) return Latch(Code::kStopped, "the robot is stopped (latched): ClearStop() clears it");
  if (options_.dry_run) {
    Log("retract", {{"sent", false}});
    return {};
  }
  return RunStream(true, {});
}

robot::ExecStatus RemoteRobot::RunStream(bool retract, const robot::ToolPath& path, robot::ExecStatus* after) {
  const uint64_t id = next_path_id_++;
  uint64_t epoch;
  Eigen::Vector3d p0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    epoch = state_.epoch();
    p0 = FromProto(state_.x_btool().p());
  }
  const double expected_s = retract ? 10.0 : Duration(path, p0) + (after ? 10.0 : 0.0);
  auto ctx = Context(static_cast<int>(std::min(3.6e6, 1000.0 * (2.0 * expected_s + 10.0))));
  Log(retract ? "retract" : "path", {{"sent", true}, {"path_id", id}, {"epoch", epoch}, {"waypoints", PathJson(path)}});
  ++motions_sent_;
  std::unique_ptr<grpc::ClientReader<v1::PathProgress>> reader;
  if (retract) {
    v1::RetractRequest req;
    req.set_path_id(id);
    req.set_epoch(epoch);
    reader = stub_->Retract(ctx.get(), req);
  } else {
    v1::ExecutePathRequest req;
    req.set_path_id(id);
    req.set_epoch(epoch);
    for (const auto& w : path.waypoints) ToProto(w, req.add_waypoints());
    req.set_retract_after(after != nullptr);
    reader = stub_->ExecutePath(ctx.get(), req);
  }
  // the lease (heartbeats) and the watchdog (the driver's silence), while the path runs: each
  // waits on `wake` for its own deadline (no polling), and the end of the path wakes both at
  // once
  std::atomic<bool> finished{false}, silent{false};
  std::atomic<int64_t> last_word_ns{Clock::now().time_since_epoch().count()};
  double quiet_ms = 0.0;
  std::mutex wake_mu;
  std::condition_variable wake;
  std::thread heartbeat([&] {
    std::unique_lock<std::mutex> lock(wake_mu);
    while (!wake.wait_for(lock, std::chrono::milliseconds(options_.heartbeat_ms), [&] { return finished.load(); })) {
      lock.unlock();
      v1::DriverState s;
      if (stub_->Heartbeat(Context(options_.heartbeat_ms * 2).get(), v1::HeartbeatRequest(), &s).ok()) Remember(s);
      lock.lock();
    }
  });
  std::thread watchdog([&] {
    const auto limit = std::chrono::milliseconds(options_.watchdog_ms);
    std::unique_lock<std::mutex> lock(wake_mu);
    while (!finished) {
      const Clock::time_point last{Clock::duration(last_word_ns.load())};
      if (Clock::now() - last > limit) {
        quiet_ms = std::chrono::duration<double, std::milli>(Clock::now() - last).count();
        silent = true;
        ctx->TryCancel();
        return;
      }
      wake.wait_until(lock, last + limit + std::chrono::microseconds(100));  // the next deadline, or the end
    }
  });
  v1::PathProgress p, last;
  bool ended = false;
  std::string bad;
  while (reader->Read(&p)) {
    last_word_ns = Clock::now().time_since_epoch().count();
    if (p.path_id() != id) bad = "progress for path " + std::to_string(p.path_id()) + " during path " + std::to_string(id);
    if (std::string why = p.has_x_btool() ? CheckPose(p.x_btool(), "progress X_BTool") : ""; !why.empty()) bad = why;
    if (p.done()) {
      last = p;
      ended = true;
    }
  }
  {
    std::lock_guard<std::mutex> lock(wake_mu);
    finished = true;
  }
  wake.notify_all();
  watchdog.join();
  heartbeat.join();
  const grpc::Status st = reader->Finish();
  if (silent) {
    last_latch_ms_ = quiet_ms;
    v1::StopRequest stop;
    stop.set_reason("watchdog");
    v1::DriverState s;
    stub_->Stop(Context(200).get(), stop, &s);  // best effort: the driver's own lease halts it too
    return Latch(Code::kFault, "watchdog: the driver said nothing for " + std::to_string(static_cast<int>(quiet_ms)) +
                                   " ms during path " + std::to_string(id) + " (limit " + std::to_string(options_.watchdog_ms) +
                                   " ms); Stop sent");
  }
  if (!bad.empty()) {
    Stop();
    return Latch(Code::kFault, "driver reply: " + bad);
  }
  if (!ended) {
    return Latch(Code::kFault, "driver: path " + std::to_string(id) + " ended without a status (" +
                                   std::to_string(st.error_code()) + ": " + st.error_message() + ")");
  }
  robot::ExecStatus out;
  out.code = FromProto(last.code());
  out.message = last.message();
  out.seconds = last.seconds();
  out.waypoints_done = last.waypoints_done();
  if (last.has_state() && CheckPose(last.state().x_btool(), "X_BTool").empty()) {
    Remember(last.state());  // the driver's whole state after the path: Status() need not ask
  } else {
    std::lock_guard<std::mutex> lock(mu_);
    if (last.has_x_btool()) *state_.mutable_x_btool() = last.x_btool();
    state_.set_time_s(last.time_s());
  }
  Log("path_done", {{"path_id", id}, {"code", std::string(robot::ExecCodeName(out.code))}, {"message", out.message},
                    {"waypoints_done", out.waypoints_done}, {"seconds", out.seconds}});
  if (last.code() == v1::PATH_STALE_EPOCH || out.code == Code::kFault || out.code == Code::kStopped) {
    Latch(out.code, out.message);
  }
  if (after != nullptr && out.ok()) {  // the retract that came with the path
    if (!last.has_retract()) {
      *after = Latch(Code::kFault, "driver: path " + std::to_string(id) + " ended ok without the retract it was asked for");
      return out;
    }
    const v1::PathProgress& r = last.retract();
    after->code = FromProto(r.code());
    after->message = r.message();
    after->seconds = r.seconds();
    after->waypoints_done = r.waypoints_done();
    Log("retract_done", {{"path_id", id}, {"code", std::string(robot::ExecCodeName(after->code))}, {"message", after->message},
                         {"seconds", after->seconds}});
    if (r.code() == v1::PATH_STALE_EPOCH || after->code == Code::kFault || after->code == Code::kStopped) {
      Latch(after->code, after->message);
    }
  }
  return out;
}

void RemoteRobot::Stop() {
  estopped_ = true;
  Log("stop", {});
  v1::StopRequest req;
  req.set_reason("client");
  v1::DriverState s;
  if (stub_->Stop(Context(options_.call_deadline_ms).get(), req, &s).ok()) Remember(s);
}

robot::ExecStatus RemoteRobot::ClearStop() {
  Log("clear_stop", {});
  v1::DriverState s;
  const grpc::Status st = stub_->ClearFault(Context(options_.call_deadline_ms).get(), v1::ClearFaultRequest(), &s);
  robot::ExecStatus out;
  if (!st.ok()) {
    out.code = Code::kFault;
    out.message = "driver ClearFault: " + st.error_message();
    return out;
  }
  Remember(s);
  {
    std::lock_guard<std::mutex> lock(mu_);
    fault_.clear();
  }
  estopped_ = false;
  return out;
}

robot::RobotStatus RemoteRobot::Status() const {
  robot::RobotStatus out;
  bool fresh;
  {
    std::lock_guard<std::mutex> lock(mu_);
    fresh = state_at_ && Clock::now() - *state_at_ <= std::chrono::milliseconds(options_.heartbeat_ms);
  }
  grpc::Status st;  // OK when the state is fresh enough not to ask
  if (!fresh) {
    v1::DriverState s;
    st = stub_->GetState(Context(options_.call_deadline_ms).get(), v1::GetStateRequest(), &s);
    if (st.ok() && CheckPose(s.x_btool(), "X_BTool").empty()) Remember(s);
  }
  std::lock_guard<std::mutex> lock(mu_);
  out.estopped = estopped_ || state_.estopped();
  out.fault = !fault_.empty() ? fault_ : state_.fault();
  if (!st.ok() && out.fault.empty()) out.fault = "driver unreachable: " + st.error_message();
  out.ready = !out.estopped && out.fault.empty() && state_.ready();
  out.X_BTool = FromProto(state_.x_btool());
  out.time_s = state_.time_s();
  return out;
}

void RemoteRobot::SetTable(const Eigen::Isometry3d& X_BT, double size_x_m, double size_y_m) {
  table_ = TableBox{X_BT, size_x_m, size_y_m};
  Log("table", {{"p_B", {X_BT.translation().x(), X_BT.translation().y(), X_BT.translation().z()}},
                {"size_x_m", size_x_m}, {"size_y_m", size_y_m}});
}

robot::ExecStatus RemoteRobot::Truth(robot::EvalTruth& truth) const {
  robot::ExecStatus out;
  if (truth_valid_ && truth_motions_ == motions_sent_) {  // the last frame's, and nothing moved since
    truth = truth_;
    return out;
  }
  v1::EvalTruthReply m;
  const grpc::Status st = stub_->EvalTruth(Context(options_.call_deadline_ms).get(), v1::EvalTruthRequest(), &m);
  std::string why = st.ok() ? FromProto(m, truth) : "";
  if (!st.ok() || !why.empty()) {
    out.code = Code::kFault;
    out.message = "driver EvalTruth: " + (st.ok() ? why : st.error_message());
  }
  return out;
}

}  // namespace cleanarena::driver
