#pragma once

/// SimDriver: the RobotDriver protocol served by the simulator (Bullet and the EGL camera) —
/// what `cleanarena serve-robot-sim` runs, and what RemoteRobot is tested against. It keeps
/// the protocol's watchdog (docs/robot-driver.md#the-watchdog) and can inject faults. It also
/// answers the evaluation-only EvalTruth call, so that an episode driven over the network
/// records its dirt exactly as an in-process one does.

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "cleanarena/v1/robot_driver.grpc.pb.h"
#include "env/core/scenario.h"
#include "driver/shared_frames.h"
#include "env/sim/sim_robot.h"

namespace cleanarena::driver {

/// Faults to inject, each at the n-th call of its kind (0-based; -1: never).
struct SimDriverFaults {
  int latency_ms = 0;        // added to every call, [0, 10000]
  int stall_path = -1;       // this ExecutePath goes quiet and never ends (a wedged stream)
  int nan_frame = -1;        // this Capture has a NaN depth
  int malformed_frame = -1;  // this Capture's rgb is cut short (sent in the message)
  int die_in_path = -1;      // the process exits (status 3) during this ExecutePath
};

struct SimDriverOptions {
  int lease_ms = 200;  // the watchdog lease, [10, 10000]
  /// Offer frames through shared memory to clients on this host (DriverInfo.shared_frames;
  /// docs/robot-driver.md#frames). Where the platform has no sealed memfds, frames travel in
  /// their messages only.
  bool shared_frames = true;
  /// Honour ExecutePathRequest.retract_after (DriverInfo.retract_after_path): a path and the
  /// retract after it in one call.
  bool retract_after_path = true;
  SimDriverFaults faults;
};

/// Parses "latency_ms=50,stall_path=2" into faults; throws std::invalid_argument naming the
/// key and what is allowed.
SimDriverFaults ParseFaults(const std::string& spec);

class SimDriver final : public v1::RobotDriver::Service {
 public:
  /// Throws std::invalid_argument for bad options or a bad scenario.
  SimDriver(const core::Scenario& scenario, uint64_t seed, SimDriverOptions options);
  ~SimDriver() override;

  grpc::Status GetInfo(grpc::ServerContext*, const v1::GetInfoRequest*, v1::DriverInfo*) override;
  grpc::Status GetState(grpc::ServerContext*, const v1::GetStateRequest*, v1::DriverState*) override;
  grpc::Status Heartbeat(grpc::ServerContext*, const v1::HeartbeatRequest*, v1::DriverState*) override;
  grpc::Status Reset(grpc::ServerContext*, const v1::ResetRobotRequest*, v1::DriverState*) override;
  grpc::Status Capture(grpc::ServerContext*, const v1::CaptureRequest*, v1::Frame*) override;
  grpc::Status ExecutePath(grpc::ServerContext*, const v1::ExecutePathRequest*,
                           grpc::ServerWriter<v1::PathProgress>*) override;
  grpc::Status Retract(grpc::ServerContext*, const v1::RetractRequest*, grpc::ServerWriter<v1::PathProgress>*) override;
  grpc::Status Stop(grpc::ServerContext*, const v1::StopRequest*, v1::DriverState*) override;
  grpc::Status ClearFault(grpc::ServerContext*, const v1::ClearFaultRequest*, v1::DriverState*) override;
  grpc::Status EvalTruth(grpc::ServerContext*, const v1::EvalTruthRequest*, v1::EvalTruthReply*) override;

  /// Paths the watchdog halted (for tests).
  int watchdog_halts() const { return watchdog_halts_; }
  /// Motion calls received: paths, retracts and resets (for tests: a dry run sends none).
  int motions_received() const { return paths_ + resets_; }
  /// EvalTruth calls received (for tests: a client that asks for truth with its frames needs
  /// none but the first).
  int eval_truth_calls() const { return eval_truth_calls_; }
  /// Retract calls received (for tests: the retracts that came with their paths are not).
  int retract_calls() const { return retract_calls_; }

 private:
  void Contact();   // a call from the client: renews the lease, applies the latency fault
  void FillState(v1::DriverState* out);
  // retract: this is a Retract call; retract_after: an ExecutePath whose path, once ok, is
  // followed by a retract in the same stream
  grpc::Status Run(grpc::ServerContext* ctx, uint64_t path_id, uint64_t epoch, bool retract, bool retract_after,
                   const robot::ToolPath& path,
                   grpc::ServerWriter<v1::PathProgress>* writer);
  void Watchdog();

  const SimDriverOptions options_;
  std::mutex sim_mu_;  // the simulator: one call at a time (Bullet is not thread-safe)
  sim::SimRobot robot_;
  std::mutex state_mu_;  // what follows, besides the atomics
  std::string fault_;
  uint64_t epoch_ = 1;
  Eigen::Isometry3d X_BTool_ = Eigen::Isometry3d::Identity();  // after the last motion
  double time_s_ = 0.0;
  std::atomic<bool> moving_{false};
  std::atomic<int64_t> contact_ns_{0};
  std::atomic<int> paths_{0}, captures_{0}, resets_{0}, watchdog_halts_{0}, eval_truth_calls_{0}, retract_calls_{0};
  std::atomic<bool> quit_{false};
  std::thread watchdog_;
  // under sim_mu_: the last frame (kept, so that its buffers' pages are reused) and the shared
  // frame file (null: frames travel in their messages only)
  robot::RgbdFrame frame_;
  std::unique_ptr<SharedFrameWriter> shared_;
};

/// Serves `driver` on `address` (port 0: a free one, written to *port). Frames of 640x480 are
/// 2.15 MB: messages up to 64 MiB; keepalive pings every 10 s so that half-open connections
/// are found.
std::unique_ptr<grpc::Server> StartDriverServer(const std::string& address, SimDriver& driver, int* port);

}  // namespace cleanarena::driver
