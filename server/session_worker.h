#pragma once

/// Physics sessions in worker processes (docs/protocol.md#isolation): each env of a physics
/// session runs in a child process (`cleanarena session-worker FD`, the server's own binary
/// re-executed), so that a crash, a hang, a NaN or an allocation failure in one session's
/// physics ends that session's calls with a clear status, never the server or another session.
///
/// WorkerEnv is the Env seam over one worker: its Reset and Step send the call over a Unix
/// socket and take the worker's whole StepResult back (frames included). The worker answers
/// one call at a time; a worker that dies, answers garbage, or does not answer within the call
/// timeout is killed, and every later call of its env throws WorkerLost.

#include <sys/types.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

#include "env/core/env.h"
#include "env/core/scenario.h"

namespace cleanarena::server {

/// The env's worker is gone (died, hung past the timeout, answered garbage, or was killed for
/// a fault): the session cannot go on. The message names the worker and what happened.
class WorkerLost : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct WorkerOptions {
  std::string executable;  // the cleanarena binary (re-executed as `session-worker FD`)
  std::chrono::milliseconds start_timeout{60000};  // building the env: Bullet, EGL, perception
  std::chrono::milliseconds call_timeout{60000};   // one Reset or Step
  /// The observations' camera frame and depth come back too (2.1 MB a step at 640x480); off,
  /// they are left empty (a session that sends no images needs none: 5 ms a step less).
  bool frames = true;
  /// The most private memory (resident anonymous pages: its own heap, Bullet's world, the
  /// renderer's buffers — not the shared libraries' pages) the worker may hold, bytes, checked
  /// after every call; beyond it the worker is killed and the env lost. 0: no limit. The server
  /// sets it to twice the env's admitted estimate (docs/protocol.md#admission).
  int64_t memory_limit_bytes = 0;
  /// Test hook (a server started with --allow-test-faults, loopback only): "" or KIND@STEP with
  /// KIND crash (abort), hang (never answers), nan (a NaN reward), alloc (std::bad_alloc), grow
  /// (the worker takes and touches 256 MiB it keeps, and answers as usual) at the worker's
  /// STEP-th Step call (1-based).
  std::string test_fault;
};

/// Parses a test fault ("" or KIND@STEP); throws std::invalid_argument naming `test_fault`.
void ValidateTestFault(const std::string& fault);

class WorkerEnv final : public core::Env {
 public:
  /// Starts the worker and builds the env there (sim::MakeSimCleaningEnv with `mode`,
  /// "retract" or "occluded"). Throws std::invalid_argument for what the worker refuses (the
  /// scenario), WorkerLost when it cannot be started or dies building.
  WorkerEnv(const core::Scenario& scenario, const std::string& mode, const WorkerOptions& options);
  ~WorkerEnv() override;

  std::vector<float> class_colors() const override { return class_colors_; }
  std::optional<uint64_t> StateHash() const override { return state_hash_; }
  std::span<const int32_t> PixelCells() const override { return pixel_cells_; }
  pid_t pid() const { return pid_; }
  /// The worker's private resident memory after the last call, bytes (0 before one, or where
  /// /proc cannot tell).
  int64_t resident_bytes() const { return resident_bytes_; }

 private:
  struct Started {
    pid_t pid = -1;
    int fd = -1;
    core::Spec spec;
  };
  static Started Start(const core::Scenario& scenario, const std::string& mode, const WorkerOptions& options);
  WorkerEnv(Started started, const WorkerOptions& options);

  void DoReset(uint64_t seed, core::StepResult& result) override;
  void DoStep(int cell, core::StepResult& result) override;
  // Sends a call, takes its reply into `result` (and the env's extras); throws as the worker's
  // env threw, or WorkerLost.
  void Call(const std::string& request, core::StepResult& result);
  [[noreturn]] void Lose(const std::string& what);

  pid_t pid_ = -1;
  int fd_ = -1;
  std::chrono::milliseconds call_timeout_;
  int64_t memory_limit_ = 0;
  int64_t resident_bytes_ = 0;
  std::string lost_;  // why the worker is gone ("": it is not)
  std::vector<float> class_colors_;
  std::optional<uint64_t> state_hash_;
  std::vector<int32_t> pixel_cells_;
};

/// The worker's side: serves the calls on `fd` until it closes. Returns the exit status.
int RunSessionWorker(int fd);

}  // namespace cleanarena::server
