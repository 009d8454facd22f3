#pragma once

/// Building the gRPC server around an EnvServiceImpl: listening address, TLS, message limits,
/// the grpc.health.v1 health service and, when asked, server reflection; it also tunes the
/// process's allocator for large replies (serve.cc). One place for `cleanarena serve`, the
/// tests and the benchmarks.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "server/env_server.h"

namespace cleanarena::server {

struct ServeOptions {
  std::string address = "127.0.0.1:50051";  // host:port; port 0 picks a free one
  int max_message_mb = 64;                  // largest request or reply, MiB
  // TLS, PEM contents (not paths). cert and key both set: TLS; client_ca set as well: clients
  // must present a certificate signed by it (mutual TLS). All empty: plaintext.
  std::string tls_cert;
  std::string tls_key;
  std::string tls_client_ca;
  /// gRPC's own limits: handler threads (a ResourceQuota; calls beyond them get
  /// RESOURCE_EXHAUSTED), concurrent streams per connection, request metadata (bytes).
  /// Keepalive pings from clients more often than every 10 s without calls are refused, and a
  /// client that keeps sending them is disconnected.
  int max_threads = 256;
  int max_concurrent_streams = 100;
  int max_metadata_bytes = 16 << 10;
  bool reflection = false;  // serve grpc.reflection.v1alpha (grpcurl, grpc_cli); once on, on for
                            // every later server of the process
};

/// Starts serving `service` (which must outlive the server). Returns the server and sets
/// *port to the port it listens on. Throws std::invalid_argument naming the option when the
/// options are inconsistent, std::runtime_error when it cannot listen.
std::unique_ptr<grpc::Server> StartServer(const ServeOptions& options, EnvServiceImpl& service, int* port);

}  // namespace cleanarena::server
