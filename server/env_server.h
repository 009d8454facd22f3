#pragma once

/// EnvServer: cleanarena envs behind the gRPC EnvService (proto/cleanarena/v1/env_service.proto).
/// Sessions hold N envs each (a vector session); every request is validated and answered with
/// a status code and a message naming the field; a request never takes the server down, and a
/// failing session does not disturb the others. Idle sessions are reaped.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "driver/remote_robot.h"
#include "server/session_worker.h"

#include "cleanarena/v1/env_service.grpc.pb.h"

namespace cleanarena::server {

struct EnvServerOptions {
  int max_sessions = 64;                        // more: RESOURCE_EXHAUSTED
  int max_envs_per_session = 1024;
  std::chrono::seconds idle_timeout{300};       // sessions unused this long are closed
  std::chrono::milliseconds reaper_period{2000};  // how often a thread reaps; 0: no thread (call ReapIdle)
  std::string token;                            // non-empty: "authorization: Bearer <token>" required
  int worker_threads = 0;                       // threads stepping vector sessions; 0: the cores
  int64_t max_reply_bytes = int64_t{64} << 20;  // sessions whose replies would be larger are refused
  /// Admission (server/admission.h): the memory all live sessions may hold together, and the
  /// longest a session's vector step may take, CPU seconds. 0: half the machine's memory.
  int64_t memory_budget_bytes = 0;
  double max_step_cpu_s = 60.0;
  /// The robot sessions of fidelity ROBOT drive (host:port of its RobotDriver); "" : none. Only
  /// the server's operator names it; clients cannot.
  std::string robot_driver;
  driver::RemoteRobotOptions robot_options;    // the safety limits, dry run and log for it
  /// Where sessions that ask (CreateSessionRequest.record) are recorded, one directory per
  /// session; "": recording refused. Only the server's operator names it.
  std::string record_dir;
  /// Physics sessions' envs in worker processes (server/session_worker.h): a crash, hang or
  /// blow-up in one ends that session's calls with ABORTED, never the server. The worker is
  /// `worker.executable` (the cleanarena binary) re-executed; `cleanarena serve` turns this on.
  bool physics_workers = false;
  WorkerOptions worker;
  /// CreateSessionRequest.test_fault taken (tests of isolation; `serve` allows it on loopback only).
  bool allow_test_faults = false;
};

class EnvServiceImpl final : public v1::EnvService::Service {
 public:
  explicit EnvServiceImpl(EnvServerOptions options);
  /// Destroy it after its server's Shutdown (which stops new calls); it waits for the calls
  /// still being handled, if any.
  ~EnvServiceImpl() override;

  grpc::Status ListScenarios(grpc::ServerContext* ctx, const v1::ListScenariosRequest* req,
                             v1::ListScenariosResponse* resp) override;
  grpc::Status CreateSession(grpc::ServerContext* ctx, const v1::CreateSessionRequest* req,
                             v1::CreateSessionResponse* resp) override;
  grpc::Status GetSpec(grpc::ServerContext* ctx, const v1::SessionRequest* req,
                       v1::CreateSessionResponse* resp) override;
  grpc::Status Reset(grpc::ServerContext* ctx, const v1::ResetRequest* req, v1::ResetResponse* resp) override;
  grpc::Status Step(grpc::ServerContext* ctx, const v1::StepRequest* req, v1::StepResponse* resp) override;
  grpc::Status StepStream(grpc::ServerContext* ctx,
                          grpc::ServerReaderWriter<v1::StepResponse, v1::StepRequest>* stream) override;
  grpc::Status CloseSession(grpc::ServerContext* ctx, const v1::SessionRequest* req,
                            v1::CloseSessionResponse* resp) override;

  /// Closes sessions idle longer than the timeout; returns how many. Called by a reaper thread
  /// every reaper_period, and by tests.
  int ReapIdle();
  int num_sessions() const;
  /// Memory reserved by the live sessions (admission), bytes.
  int64_t reserved_bytes() const;
  /// Whether a call of session `id` is running now (false for an unknown id): for tests that
  /// must order calls, and monitoring.
  bool SessionBusy(const std::string& id) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::server
