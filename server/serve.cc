#include "server/serve.h"

#include <dlfcn.h>
#include <grpcpp/health_check_service_interface.h>

#include <stdexcept>

#include "env/core/allocator.h"

namespace cleanarena::server {
namespace {

// gRPC's reflection library registers its server plugin from a static initializer, so linking
// it would serve reflection on every server. It is loaded at run time, only when asked; from
// then on, servers built in this process serve reflection.
void LoadReflection() {
  static void* const library = dlopen(CLEANARENA_GRPC_REFLECTION_LIBRARY, RTLD_NOW | RTLD_GLOBAL);
  if (!library) {
    throw std::runtime_error(std::string("--reflection: cannot load gRPC's reflection library ") +
                             CLEANARENA_GRPC_REFLECTION_LIBRARY + ": " + dlerror());
  }
}


}  // namespace

std::unique_ptr<grpc::Server> StartServer(const ServeOptions& options, EnvServiceImpl& service, int* port) {
  if (options.tls_cert.empty() != options.tls_key.empty()) {
    throw std::invalid_argument("--tls-cert and --tls-key: give both or neither");
  }
  if (!options.tls_client_ca.empty() && options.tls_cert.empty()) {
    throw std::invalid_argument("--tls-client-ca: needs --tls-cert and --tls-key (mutual TLS is TLS first)");
  }
  if (options.max_message_mb < 1 || options.max_message_mb > 1024) {
    throw std::invalid_argument("--max-message-mb = " + std::to_string(options.max_message_mb) + ": must be in [1, 1024]");
  }
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!options.tls_cert.empty()) {
    grpc::SslServerCredentialsOptions ssl(options.tls_client_ca.empty()
                                              ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                              : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    ssl.pem_root_certs = options.tls_client_ca;
    ssl.pem_key_cert_pairs.push_back({options.tls_key, options.tls_cert});
    credentials = grpc::SslServerCredentials(ssl);
  }
  core::KeepLargeBuffersInHeap();               // process-wide, like the next two
  grpc::EnableDefaultHealthCheckService(true);  // read by the next BuildAndStart
  if (options.reflection) LoadReflection();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.address, credentials, port);
  builder.SetMaxReceiveMessageSize(options.max_message_mb * 1024 * 1024);
  builder.SetMaxSendMessageSize(options.max_message_mb * 1024 * 1024);
  if (options.max_threads < 4 || options.max_concurrent_streams < 1 || options.max_metadata_bytes < 1024) {
    throw std::invalid_argument("server limits: max_threads >= 4, max_concurrent_streams >= 1, max_metadata_bytes >= 1024");
  }
  grpc::ResourceQuota quota("cleanarena-serve");
  quota.SetMaxThreads(options.max_threads);
  builder.SetResourceQuota(quota);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, options.max_concurrent_streams);
  builder.AddChannelArgument(GRPC_ARG_MAX_METADATA_SIZE, options.max_metadata_bytes);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 2);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 60000);  // half-open client connections are found
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20000);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || *port == 0) {
    throw std::runtime_error("--address = " + options.address + ": cannot listen there (in use, or a bad address?)" +
                             (options.tls_cert.empty() ? "" : " or the TLS certificate and key do not match"));
  }
  return server;
}

}  // namespace cleanarena::server
