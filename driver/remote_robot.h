#pragma once

/// RemoteRobot: the Robot seam over the RobotDriver protocol (docs/robot-driver.md), so that
/// CleaningEnv — and every agent above it — runs a real arm through a driver unchanged.
///
/// Every command passes the safety layer (SafetyLimits) before it leaves the process; a path
/// that fails it is rejected with the reason and nothing is sent. Every call has a deadline.
/// While a path runs, a heartbeat renews the driver's lease every heartbeat_ms, and a watchdog
/// latches a fault (and sends Stop) when the driver has said nothing for watchdog_ms. A latched
/// stop or fault is cleared only by ClearStop(). In dry-run mode motion commands (paths,
/// retract, reset/homing) are validated and logged but never sent; captures are. Every
/// command, reply and frame's metadata goes to the append-only command log when one is given.
/// Failures are values (ExecStatus); nothing here throws on the control path.

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "cleanarena/v1/robot_driver.grpc.pb.h"
#include "driver/command_log.h"
#include "driver/safety_limits.h"
#include "driver/shared_frames.h"
#include "env/robot/robot.h"

namespace cleanarena::driver {

struct RemoteRobotOptions {
  SafetyLimits limits;
  bool dry_run = false;
  std::string log_path;         // "" : no command log
  int call_deadline_ms = 2000;  // unary calls
  int capture_deadline_ms = 10000;
  int watchdog_ms = 200;        // the driver quiet this long during a path: fault
  int heartbeat_ms = 50;        // lease renewal while a path runs
  /// Take frames through the driver's shared memory when it offers them and the target is
  /// on this host (a loopback address or a unix socket; docs/robot-driver.md#frames).
  bool shared_frames = true;
};

/// Whether a gRPC target names this host: 127.x.x.x, localhost, ::1 (with an optional ipv4:,
/// ipv6: or dns:/// scheme and a port), or a unix: socket.
bool IsLocalTarget(const std::string& target);

/// Throws std::invalid_argument naming the field.
void ValidateOptions(const RemoteRobotOptions& options);

class RemoteRobot final : public robot::Robot, public robot::GroundTruthSource {
 public:
  /// Connects and reads DriverInfo (validated). Throws std::invalid_argument for bad options
  /// and std::runtime_error naming the target when the driver does not answer or its info is
  /// unusable.
  static std::unique_ptr<RemoteRobot> Connect(const std::string& target, const RemoteRobotOptions& options);
  ~RemoteRobot() override;

  robot::ExecStatus Reset(uint64_t seed) override;
  robot::ExecStatus Capture(robot::RgbdFrame& frame) override;
  robot::ExecStatus Execute(const robot::ToolPath& path) override;
  robot::ExecStatus Retract() override;
  /// One ExecutePath with retract_after where the driver offers it (DriverInfo.retract_after_path),
  /// else Execute then Retract.
  robot::ExecStatus ExecuteThenRetract(const robot::ToolPath& path, robot::ExecStatus& retract) override;
  void Stop() override;
  robot::ExecStatus ClearStop() override;
  /// The driver's state no older than heartbeat_ms (a path's last message carries it; else a
  /// GetState), with the adapter's own latch on top.
  robot::RobotStatus Status() const override;
  void SetTable(const Eigen::Isometry3d& X_BT, double size_x_m, double size_y_m) override;
  const robot::GroundTruthSource* ground_truth() const override { return has_truth_ ? this : nullptr; }
  robot::ExecStatus Truth(robot::EvalTruth& truth) const override;

  const v1::DriverInfo& info() const { return info_; }
  /// How long the last watchdog latch took from the driver's last word, ms (-1: none yet).
  double last_watchdog_latch_ms() const { return last_latch_ms_; }
  /// Motion commands sent to the driver (paths, retracts, resets): 0 in a dry run.
  int motions_sent() const { return motions_sent_; }
  /// Frames received through shared memory (0 where the driver offers none, or it is remote).
  int shared_frames_received() const { return shared_frames_received_; }

 private:
  RemoteRobot(std::shared_ptr<grpc::Channel> channel, RemoteRobotOptions options);
  robot::ExecStatus Latch(robot::ExecStatus::Code code, const std::string& message);
  // The path's checks (latch, safety layer, dry run): true, with the status to return in *out,
  // when it is not to be sent.
  bool Refused(const robot::ToolPath& path, robot::ExecStatus* out);
  // A path (or, `retract`, a Retract) over a stream; with `after` set the path carries
  // retract_after and *after gets the retract's outcome.
  robot::ExecStatus RunStream(bool retract, const robot::ToolPath& path, robot::ExecStatus* after = nullptr);
  void Log(const std::string& kind, nlohmann::json body) const;
  void Remember(const v1::DriverState& s) const;
  std::unique_ptr<grpc::ClientContext> Context(int deadline_ms) const;

  const RemoteRobotOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::RobotDriver::Stub> stub_;
  std::unique_ptr<CommandLog> log_;
  v1::DriverInfo info_;
  Box driver_box_;
  std::optional<TableBox> table_;
  bool has_truth_ = false;
  uint64_t next_path_id_ = 1;
  // The ground truth that came with the last frame (a driver with truth sends it along), valid
  // while no motion was sent since: Truth() then needs no call.
  robot::EvalTruth truth_;
  bool truth_valid_ = false;
  int truth_motions_ = 0;
  std::unique_ptr<SharedFrameReader> shared_;  // the driver's frame file, when mapped
  int shared_frames_received_ = 0;
  v1::Frame frame_message_;  // Capture's, reused: a 2 MB frame's buffers are not allocated afresh each call
  mutable std::mutex mu_;  // what follows
  mutable v1::DriverState state_;
  /// When state_ was last read whole from the driver (GetState, a heartbeat, a path's end):
  /// Status() asks again only when it is older than heartbeat_ms.
  mutable std::optional<std::chrono::steady_clock::time_point> state_at_;
  std::string fault_;  // latched here (the driver's, or the adapter's own: a watchdog, a bad reply)
  std::atomic<bool> estopped_{false};
  double last_latch_ms_ = -1.0;
  int motions_sent_ = 0;
};

}  // namespace cleanarena::driver
