#pragma once

/// The client side of EnvService: Remote (the servers a client's sessions run on) and
/// RemoteEnv (the Env seam over one session), so that the same agents and tournaments run
/// against servers (`cleanarena tournament --remote host:port[,host:port…]`).

#include <grpcpp/grpcpp.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "cleanarena/v1/env_service.grpc.pb.h"
#include "env/core/env.h"
#include "env/core/scenario.h"

namespace cleanarena::server {

struct RemoteOptions {
  std::string token;             // non-empty: sent as "authorization: Bearer <token>"
  std::string tls_root_certs;    // PEM; non-empty: TLS, the server's certificate checked against these
  std::string tls_server_name;   // the name the certificate must carry; "" = the target's host
  std::string tls_client_cert;   // PEM chain and key of this client, for servers that require
  std::string tls_client_key;    // client certificates (mutual TLS)
  std::chrono::seconds deadline{120};  // per call
  /// How the sessions' class probabilities travel: "float32", "float16" or "uint8"
  /// (server/probs_encoding.h); RemoteEnv decodes them to float32 either way.
  std::string probs_encoding = "float32";
  /// Physics sessions send each observation's camera frame (CreateSessionRequest.send_images),
  /// and RemoteEnv hands it on as Observation::rgb (recordings and videos of remote episodes).
  bool send_images = false;
};

/// The servers behind `targets`, one of:
///   "host:port" or any gRPC target URI ("dns:///cleanarena.ns.svc:50051" resolving to every
///   replica of a Kubernetes headless Service), or
///   "ip:port,ip:port,…" (IPv4 or bracketed IPv6 literals).
/// New sessions are spread over the resolved servers by gRPC's own round_robin policy. A
/// session lives on the server that created it, so its later calls go over a channel to that
/// server alone (the peer the balancer picked), shared by all sessions there. For a list, the
/// constructor waits (up to 2 s) until every server is in the balancer's rotation.
class Remote {
 public:
  /// Throws std::invalid_argument naming `--remote` for a malformed list.
  explicit Remote(const std::string& targets, RemoteOptions options = {});

  /// The round_robin channel sessions are created on.
  const std::shared_ptr<grpc::Channel>& balancer() const { return balancer_; }
  /// The channel to one server, by the peer URI of a call ("ipv4:10.0.0.7:50051").
  std::shared_ptr<grpc::Channel> ChannelTo(const std::string& peer);
  /// Adds the token and the deadline to a call's context.
  void Prepare(grpc::ClientContext& ctx) const;
  const RemoteOptions& options() const { return options_; }

 private:
  std::shared_ptr<grpc::Channel> Make(const std::string& target, bool round_robin) const;
  void AwaitRotation(size_t servers);

  RemoteOptions options_;
  std::shared_ptr<grpc::ChannelCredentials> credentials_;
  std::string server_name_;
  std::shared_ptr<grpc::Channel> balancer_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<grpc::Channel>> servers_;
};

/// One env of a one-env session. Replies are checked against the spec before they are used;
/// the server's refusals are rethrown as std::invalid_argument (INVALID_ARGUMENT),
/// core::FailedPrecondition (FAILED_PRECONDITION) or std::runtime_error with status and message.
class RemoteEnv final : public core::Env {
 public:
  /// A session for `scenario`, sent inline (so local files run remotely too), with fidelity
  /// "physics" or "grid" and, for physics, observation mode "retract" or "occluded".
  RemoteEnv(std::shared_ptr<Remote> remote, const core::Scenario& scenario, const std::string& fidelity,
            const std::string& mode = "retract");
  ~RemoteEnv() override;

  const std::string& session_id() const { return session_; }
  /// The server holding the session (its peer URI).
  const std::string& server() const { return peer_; }

 private:
  void DoReset(uint64_t seed, core::StepResult& result) override;
  void DoStep(int cell, core::StepResult& result) override;

  // The session is created before the Env base, which needs its spec.
  struct Connection {
    std::string peer;
    v1::CreateSessionResponse session;
  };
  static Connection Connect(Remote& remote, const core::Scenario& scenario, const std::string& fidelity,
                            const std::string& mode);
  RemoteEnv(std::shared_ptr<Remote> remote, Connection connection);
  static core::Spec SpecFrom(const v1::EnvSpec& spec);

  std::shared_ptr<Remote> remote_;
  std::string peer_;
  std::unique_ptr<v1::EnvService::Stub> stub_;
  std::string session_;
  std::string probs_encoding_;  // the spec's: how class_probs arrives
};

}  // namespace cleanarena::server
