#pragma once

/// Admission: what a session costs the server, estimated from its request before any env is
/// built, and the server-wide budget it must fit (docs/protocol.md#admission). Validation says
/// whether a request makes sense; admission says whether this server can afford it now.

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "cleanarena/v1/env_service.pb.h"
#include "env/core/scenario.h"

namespace cleanarena::server {

/// One session's cost (all its envs together).
struct SessionCost {
  int64_t memory_bytes = 0;  // resident memory of its envs plus two replies in flight
  int64_t env_bytes = 0;     // one env's share of it (a worker's, for physics in workers)
  int64_t reply_bytes = 0;   // one Reset/Step reply
  double step_cpu_s = 0.0;   // CPU seconds of one vector step
  std::string breakdown;     // how the memory was estimated, for messages
};

/// The cost model, measured on this project's envs (docs/protocol.md#admission): a physics env
/// holds 12 MiB plus 50 bytes per camera pixel plus 80 KiB per debris body (Bullet's bodies,
/// pair caches and meshes), and a step costs about 10 ms + 35 ns per pixel + 0.1 ms per body;
/// a robot session's env the same without the bodies; a GridEnv 16 KiB plus n·(2k² + 8k + 64)
/// bytes plus a byte per pixel (n cells of m pixels), and a call the longer of a step — 0.1 µs +
/// 5 ns per cell, or with every cell re-read (EVERY_CELL) n·(35 ns + 10 ns·m·noise) — and a
/// Reset, n·(66 ns + 3 ns·m). A physics env in a worker
/// process (`in_workers`) holds 50 MiB + 60 bytes per pixel + 80 KiB per body of private memory
/// (the process's own heap, the GL driver's and the JIT's state: measured as the worker's
/// RssAnon).
SessionCost EstimateCost(const core::Scenario& scenario, v1::Fidelity fidelity, int num_envs, bool images,
                         bool in_workers = false);

/// Half of the machine's physical memory, bytes (sysconf).
int64_t DefaultMemoryBudget();

/// The server's budget across live sessions. Thread-safe.
class Admission {
 public:
  /// memory_budget_bytes > 0; max_step_cpu_s > 0.
  Admission(int64_t memory_budget_bytes, double max_step_cpu_s);

  /// Reserves `cost` for a session: OK and a token that releases the reservation when the last
  /// copy of it goes (held by the session), or INVALID_ARGUMENT when the session could never
  /// fit this server (more than its whole budget, a step longer than max_step_cpu_s), or
  /// RESOURCE_EXHAUSTED when it does not fit beside the live sessions now. Messages name the
  /// quantity, its value and the limit.
  grpc::Status Reserve(const SessionCost& cost, std::shared_ptr<void>* token);

  int64_t reserved_bytes() const;
  int64_t budget_bytes() const { return budget_; }

 private:
  struct Ledger {
    std::mutex mu;
    int64_t reserved = 0;
  };
  const int64_t budget_;
  const double max_step_cpu_s_;
  std::shared_ptr<Ledger> ledger_ = std::make_shared<Ledger>();  // tokens may outlive this object
};

}  // namespace cleanarena::server
