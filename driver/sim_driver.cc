#include "driver/sim_driver.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "driver/proto_convert.h"
#include "env/core/allocator.h"
#include "env/core/errors.h"

namespace cleanarena::driver {
namespace {

using grpc::Status;
using grpc::StatusCode;
using Clock = std::chrono::steady_clock;

constexpr int kProgressMs = 40;  // a running path reports at least this often

int64_t NowNs() { return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count(); }

}  // namespace

SimDriverFaults ParseFaults(const std::string& spec) {
  SimDriverFaults f;
  std::stringstream in(spec);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    const size_t eq = item.find('=');
    const std::string key = item.substr(0, eq);
    int value = 0;
    try {
      if (eq == std::string::npos) throw std::invalid_argument("no value");
      size_t used = 0;
      value = std::stoi(item.substr(eq + 1), &used);
      if (used != item.size() - eq - 1) throw std::invalid_argument("trailing characters");
    } catch (const std::exception&) {
      throw std::invalid_argument(core::FieldError("--inject", item, "must be key=integer"));
    }
    if (key == "latency_ms") {
      if (value < 0 || value > 10000) throw std::invalid_argument(core::FieldError("--inject latency_ms", value, "must be in [0, 10000]"));
      f.latency_ms = value;
    } else if (key == "stall_path") {
      f.stall_path = value;
    } else if (key == "nan_frame") {
      f.nan_frame = value;
    } else if (key == "malformed_frame") {
      f.malformed_frame = value;
    } else if (key == "die_in_path") {
      f.die_in_path = value;
    } else {
      throw std::invalid_argument(core::FieldError("--inject", key, "must be latency_ms, stall_path, nan_frame, malformed_frame or die_in_path"));
    }
  }
  return f;
}

SimDriver::SimDriver(const core::Scenario& scenario, uint64_t seed, SimDriverOptions options)
    : options_(options), robot_(scenario) {
  if (options.lease_ms < 10 || options.lease_ms > 10000) {
    throw std::invalid_argument(core::FieldError("lease_ms", options.lease_ms, "must be in [10, 10000]"));
  }
  robot_.ResetWorld(seed);
  X_BTool_ = robot_.Status().X_BTool;
  if (options.shared_frames) {
    std::string why;
    shared_ = SharedFrameWriter::Create(robot_.camera().intrinsics.width, robot_.camera().intrinsics.height, &why);
    if (!shared_) std::fprintf(stderr, "serve-robot-sim: no shared-memory frames (%s): frames travel in their messages\n", why.c_str());
  }
  contact_ns_ = NowNs();
  watchdog_ = std::thread([this] { Watchdog(); });
}

SimDriver::~SimDriver() {
  quit_ = true;
  watchdog_.join();
}

void SimDriver::Contact() {
  contact_ns_ = NowNs();
  if (options_.faults.latency_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(options_.faults.latency_ms));
}

void SimDriver::Watchdog() {
  // halts the tool when the client has been quiet for a lease while the arm moves
  while (!quit_) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    if (!moving_) continue;
    const int64_t quiet_ms = (NowNs() - contact_ns_.load()) / 1000000;
    if (quiet_ms <= options_.lease_ms) continue;
    robot_.Stop();  // atomic: ends the running path at its next physics tick
    std::lock_guard<std::mutex> lock(state_mu_);
    if (fault_.empty()) {
      fault_ = "watchdog: no word from the client for " + std::to_string(quiet_ms) + " ms (lease " +
               std::to_string(options_.lease_ms) + " ms): tool halted, vacuum off";
      ++epoch_;
      ++watchdog_halts_;
    }
  }
}

void SimDriver::FillState(v1::DriverState* out) {
  const bool estopped = robot_.estopped();  // the latch (atomic); the pose is the cached one
  std::lock_guard<std::mutex> lock(state_mu_);
  out->set_estopped(estopped);
  out->set_fault(fault_);
  out->set_ready(!estopped && fault_.empty());
  ToProto(X_BTool_, out->mutable_x_btool());
  out->set_time_s(time_s_);
  out->set_epoch(epoch_);
  out->set_moving(moving_);
  out->set_vacuum_on(false);
}

Status SimDriver::GetInfo(grpc::ServerContext*, const v1::GetInfoRequest*, v1::DriverInfo* out) {
  Contact();
  std::lock_guard<std::mutex> lock(sim_mu_);
  const auto& world = robot_.world();
  out->set_driver_version("cleanarena-sim-driver 1");
  out->set_base_frame("cleanarena_base");
  // the arm's reach around its base, from the table's height to well above it
  const Eigen::Vector3d table = world.X_BT().translation();
  ToProto(Eigen::Vector3d(-0.3, -0.9, table.z() - 0.05), out->mutable_workspace_min_b());
  ToProto(Eigen::Vector3d(1.3, 0.9, 1.6), out->mutable_workspace_max_b());
  out->set_max_tool_speed_mps(1.0);
  for (int j = 0; j < world.arm().num_joints(); ++j) {
    v1::JointLimit* limit = out->add_joints();
    limit->set_name("joint_" + std::to_string(j));
  }
  ToProto(robot_.camera().intrinsics, out->mutable_camera());
  ToProto(robot_.camera().X_BC, out->mutable_x_bc());
  out->set_has_vacuum(true);
  out->set_lease_ms(options_.lease_ms);
  out->set_max_frame_bytes(64ll << 20);
  out->set_retract_after_path(options_.retract_after_path);
  if (shared_) {
    out->mutable_shared_frames()->set_path(shared_->path());
    out->mutable_shared_frames()->set_size_bytes(shared_->size_bytes());
    out->mutable_shared_frames()->set_token(shared_->token());
  }
  std::lock_guard<std::mutex> state(state_mu_);
  out->set_epoch(epoch_);
  return Status::OK;
}

Status SimDriver::GetState(grpc::ServerContext*, const v1::GetStateRequest*, v1::DriverState* out) {
  Contact();
  FillState(out);
  return Status::OK;
}

Status SimDriver::Heartbeat(grpc::ServerContext*, const v1::HeartbeatRequest*, v1::DriverState* out) {
  Contact();
  FillState(out);
  return Status::OK;
}

Status SimDriver::Reset(grpc::ServerContext*, const v1::ResetRobotRequest* req, v1::DriverState* out) {
  Contact();
  ++resets_;
  {
    std::lock_guard<std::mutex> state(state_mu_);
    if (!fault_.empty()) return Status(StatusCode::FAILED_PRECONDITION, "a fault is latched (" + fault_ + "): ClearFault first");
  }
  {
    std::lock_guard<std::mutex> lock(sim_mu_);
    const robot::ExecStatus st = robot_.Reset(req->seed());
    if (!st.ok()) return Status(StatusCode::FAILED_PRECONDITION, st.message);
    std::lock_guard<std::mutex> state(state_mu_);
    X_BTool_ = robot_.Status().X_BTool;
    time_s_ = robot_.Status().time_s;
    ++epoch_;
  }
  FillState(out);
  return Status::OK;
}

Status SimDriver::Capture(grpc::ServerContext*, const v1::CaptureRequest* request, v1::Frame* out) {
  Contact();
  const int n = captures_++;
  std::lock_guard<std::mutex> lock(sim_mu_);  // the simulator, and frame_
  robot::RgbdFrame& frame = frame_;
  robot_.Capture(frame);
  if (request->with_eval_truth()) {  // the same moment as the frame
    robot::EvalTruth truth;
    robot_.Truth(truth);
    ToProto(truth, out->mutable_eval_truth());
  }
  if (n == options_.faults.nan_frame && !frame.depth.data.empty()) frame.depth.data[frame.depth.data.size() / 2] = NAN;
  uint64_t in_shared = 0;
  if (request->via_shared_memory() && shared_ && n != options_.faults.malformed_frame) {
    in_shared = shared_->Write(frame);  // 0 (a frame of another size): in the message
  }
  ToProto(frame, out, /*with_pixels=*/in_shared == 0);
  out->set_shared_sequence(in_shared);
  if (n == options_.faults.malformed_frame) out->mutable_rgb()->resize(out->rgb().size() / 2);
  FillState(out->mutable_state());
  out->set_epoch(out->state().epoch());
  return Status::OK;
}

Status SimDriver::Run(grpc::ServerContext* ctx, uint64_t path_id, uint64_t epoch, bool retract, bool retract_after,
                      const robot::ToolPath& path, grpc::ServerWriter<v1::PathProgress>* writer) {
  const int n = paths_++;
  v1::PathProgress last;
  last.set_path_id(path_id);
  last.set_done(true);
  {
    std::lock_guard<std::mutex> state(state_mu_);
    if (epoch != epoch_) {
      last.set_code(v1::PATH_STALE_EPOCH);
      last.set_message("planned in epoch " + std::to_string(epoch) + ", the driver is in epoch " + std::to_string(epoch_) +
                       ": read the state and plan from the current pose");
    } else if (!fault_.empty()) {
      last.set_code(v1::PATH_FAULT);
      last.set_message("a fault is latched: " + fault_);
    }
  }
  if (last.code() == v1::PATH_OK && robot_.estopped()) {
    last.set_code(v1::PATH_STOPPED);
    last.set_message("the robot is stopped (latched): ClearFault clears it");
  }
  if (last.code() != v1::PATH_OK) {
    writer->Write(last);
    return Status::OK;
  }
  moving_ = true;
  std::optional<robot::ExecStatus> after;  // the retract after the path (retract_after)
  auto done = std::async(std::launch::async, [&] {
    std::lock_guard<std::mutex> lock(sim_mu_);
    if (retract) return robot_.Retract();
    robot::ExecStatus st = robot_.Execute(path);
    if (st.ok() && retract_after) after = robot_.Retract();
    return st;
  });
  const bool stall = n == options_.faults.stall_path && !retract;
  if (n == options_.faults.die_in_path) {  // the driver process dies with the arm moving
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::_Exit(3);
  }
  while (done.wait_for(std::chrono::milliseconds(kProgressMs)) != std::future_status::ready) {
    if (stall || ctx->IsCancelled()) continue;  // a wedged stream says nothing
    v1::PathProgress p;
    p.set_path_id(path_id);
    std::lock_guard<std::mutex> state(state_mu_);
    ToProto(X_BTool_, p.mutable_x_btool());
    p.set_time_s(time_s_);
    writer->Write(p);
  }
  const robot::ExecStatus st = done.get();
  moving_ = false;
  {
    std::lock_guard<std::mutex> lock(sim_mu_);
    std::lock_guard<std::mutex> state(state_mu_);
    X_BTool_ = robot_.Status().X_BTool;
    time_s_ = robot_.Status().time_s;
    ToProto(X_BTool_, last.mutable_x_btool());
    last.set_time_s(time_s_);
    last.set_waypoints_done(st.waypoints_done);
    last.set_seconds(st.seconds);
    last.set_code(ToProto(st.code));
    last.set_message(st.message);
    if (!fault_.empty() && !st.ok()) {  // the watchdog ended it
      last.set_code(v1::PATH_FAULT);
      last.set_message(fault_);
    }
    if (after) {
      v1::PathProgress* r = last.mutable_retract();
      r->set_waypoints_done(after->waypoints_done);
      r->set_seconds(after->seconds);
      r->set_code(ToProto(after->code));
      r->set_message(after->message);
      if (!fault_.empty() && !after->ok()) {
        r->set_code(v1::PATH_FAULT);
        r->set_message(fault_);
      }
    }
  }
  if (stall) {
    // wedged: never report; only a cancelled call (the client gave up) ends it
    while (!ctx->IsCancelled() && !quit_) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return Status(StatusCode::CANCELLED, "stalled (injected)");
  }
  FillState(last.mutable_state());
  writer->Write(last);
  return Status::OK;
}

Status SimDriver::ExecutePath(grpc::ServerContext* ctx, const v1::ExecutePathRequest* req,
                              grpc::ServerWriter<v1::PathProgress>* writer) {
  Contact();
  robot::ToolPath path;
  for (const v1::Waypoint& w : req->waypoints()) path.waypoints.push_back(FromProto(w));
  return Run(ctx, req->path_id(), req->epoch(), false, req->retract_after() && options_.retract_after_path, path, writer);
}

Status SimDriver::Retract(grpc::ServerContext* ctx, const v1::RetractRequest* req, grpc::ServerWriter<v1::PathProgress>* writer) {
  Contact();
  ++retract_calls_;
  return Run(ctx, req->path_id(), req->epoch(), true, false, {}, writer);
}

Status SimDriver::Stop(grpc::ServerContext*, const v1::StopRequest*, v1::DriverState* out) {
  Contact();
  robot_.Stop();  // atomic: works while a path holds the simulator
  FillState(out);
  return Status::OK;
}

Status SimDriver::ClearFault(grpc::ServerContext*, const v1::ClearFaultRequest*, v1::DriverState* out) {
  Contact();
  if (moving_) return Status(StatusCode::FAILED_PRECONDITION, "the arm is still moving: Stop, then ClearFault");
  robot_.ClearStop();
  {
    std::lock_guard<std::mutex> state(state_mu_);
    fault_.clear();
    ++epoch_;
  }
  FillState(out);
  return Status::OK;
}

Status SimDriver::EvalTruth(grpc::ServerContext*, const v1::EvalTruthRequest*, v1::EvalTruthReply* out) {
  Contact();
  ++eval_truth_calls_;
  robot::EvalTruth truth;
  {
    std::lock_guard<std::mutex> lock(sim_mu_);
    robot_.Truth(truth);
  }
  ToProto(truth, out);
  return Status::OK;
}

std::unique_ptr<grpc::Server> StartDriverServer(const std::string& address, SimDriver& driver, int* port) {
  core::KeepLargeBuffersInHeap();  // frames are built on gRPC's threads (process-wide)
  grpc::ServerBuilder builder;
  builder.AddListeningPort(address, grpc::InsecureServerCredentials(), port);
  builder.SetMaxReceiveMessageSize(64 << 20);
  builder.SetMaxSendMessageSize(64 << 20);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 5000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.RegisterService(&driver);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server) throw std::runtime_error("serve-robot-sim: cannot listen on " + address);
  return server;
}

}  // namespace cleanarena::driver
