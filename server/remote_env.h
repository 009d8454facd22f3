#pragma once

/// RemoteEnv: the Env seam over a gRPC EnvService session, so that the same agents and
/// tournaments run against a server (`cleanarena tournament --remote host:port`). One session
/// (one env) per RemoteEnv; replies are checked against the spec before they are used.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "cleanarena/v1/env_service.grpc.pb.h"
#include "env/core/env.h"

namespace cleanarena::server {

class RemoteEnv final : public core::Env {
 public:
  /// Creates a session for `scenario` (a shipped name) with fidelity "physics" or "grid".
  /// Throws std::runtime_error with the server's status and message when it refuses.
  RemoteEnv(std::shared_ptr<grpc::Channel> channel, const std::string& scenario, const std::string& fidelity,
            const std::string& token = "");
  ~RemoteEnv() override;

  const std::string& session_id() const { return session_; }

 private:
  void DoReset(uint64_t seed, core::StepResult& result) override;
  void DoStep(int cell, core::StepResult& result) override;

  // The session is created before the Env base, which needs its spec.
  struct Connection {
    std::unique_ptr<v1::EnvService::Stub> stub;
    v1::CreateSessionResponse session;
  };
  static Connection Connect(std::shared_ptr<grpc::Channel> channel, const std::string& scenario,
                            const std::string& fidelity, const std::string& token);
  RemoteEnv(Connection connection, std::string token);
  static core::Spec SpecFrom(const v1::EnvSpec& spec);
  void Context(grpc::ClientContext& ctx) const;

  std::unique_ptr<v1::EnvService::Stub> stub_;
  std::string session_;
  std::string token_;
};

/// The channel for "host:port" (or any gRPC target, e.g. dns:///service:50051).
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target);

}  // namespace cleanarena::server
