#include "server/remote_env.h"

#include <arpa/inet.h>

#include <algorithm>
#include <cstring>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#include "env/core/errors.h"
#include "env/core/log.h"
#include "server/probs_encoding.h"

namespace cleanarena::server {
namespace {

std::string Describe(const grpc::Status& st) {
  return "EnvService: status " + std::to_string(static_cast<int>(st.error_code())) + ": " + st.error_message();
}

void Throw(const grpc::Status& st) {
  switch (st.error_code()) {
    case grpc::StatusCode::INVALID_ARGUMENT:
      throw std::invalid_argument(Describe(st));
    case grpc::StatusCode::FAILED_PRECONDITION:
      throw core::FailedPrecondition(Describe(st));
    default:
      throw std::runtime_error(Describe(st));
  }
}

// Copies env 0's slice of a one-env reply's tensor after checking its dtype and size.
template <typename T>
void Decode(const v1::Tensor& t, const char* dtype, size_t count, const char* field, T* out) {
  if (t.dtype() != dtype || t.data().size() != count * sizeof(T)) {
    throw std::runtime_error(std::string("server reply: ") + field + " is " + t.dtype() + " of " +
                             std::to_string(t.data().size()) + " bytes, expected " + dtype + " of " +
                             std::to_string(count * sizeof(T)));
  }
  std::memcpy(out, t.data().data(), t.data().size());
}

void Fill(const v1::Results& r, const char* rpc, const core::Spec& spec, const std::string& probs_encoding,
          core::StepResult& out) {
  if (r.num_envs() != 1) {
    throw std::runtime_error(std::string("server reply: ") + rpc + " returned " + std::to_string(r.num_envs()) +
                             " results, expected 1");
  }
  const size_t n = static_cast<size_t>(spec.num_cells()), k = static_cast<size_t>(spec.num_classes);
  {
    ProbsEncoding enc;
    if (!ParseProbsEncoding(probs_encoding, &enc)) {
      throw std::runtime_error("server reply: class_probs_encoding \"" + probs_encoding + "\" is not float32, float16 or uint8");
    }
    const v1::Tensor& t = r.class_probs();
    if (t.dtype() != ProbsEncodingName(enc) || t.data().size() != n * k * ProbsEncodingBytes(enc)) {
      throw std::runtime_error("server reply: class_probs is " + t.dtype() + " of " + std::to_string(t.data().size()) +
                               " bytes, expected " + ProbsEncodingName(enc) + " of " +
                               std::to_string(n * k * ProbsEncodingBytes(enc)));
    }
    DecodeProbs(enc, t.data().data(), n, k, out.observation.class_probs.data());
  }
  Decode(r.observed(), "uint8", n, "observed", out.observation.observed.data());
  Decode(r.action_mask(), "uint8", n + 1, "action_mask", out.info.action_mask.data());
  Decode(r.cell_transitions(), "int32", k * k, "cell_transitions", out.info.cell_transitions.data());
  int32_t tool = 0, taken = 0;
  uint8_t terminated = 0, truncated = 0, clean = 0, available = 1;
  Decode(r.tool_cell(), "int32", 1, "tool_cell", &tool);
  Decode(r.actions_taken(), "int32", 1, "actions_taken", &taken);
  Decode(r.reward(), "float64", 1, "reward", &out.reward);
  Decode(r.terminated(), "uint8", 1, "terminated", &terminated);
  Decode(r.truncated(), "uint8", 1, "truncated", &truncated);
  if (r.has_privileged_available()) Decode(r.privileged_available(), "uint8", 1, "privileged_available", &available);
  out.info.fault = r.fault_size() == 1 ? r.fault(0) : "";
  Decode(r.changed_fraction(), "float64", 1, "changed_fraction", &out.info.changed_fraction);
  Decode(r.travel_m(), "float64", 1, "travel_m", &out.info.travel_m);
  Decode(r.action_seconds(), "float64", 1, "action_seconds", &out.info.action_seconds);
  Decode(r.privileged_dirt_fraction(), "float64", 1, "privileged_dirt_fraction", &out.info.privileged.dirt_fraction);
  Decode(r.privileged_table_clean(), "uint8", 1, "privileged_table_clean", &clean);
  if (tool < 0 || tool >= spec.num_cells()) {
    throw std::runtime_error("server reply: tool_cell = " + std::to_string(tool) + " outside the grid");
  }
  out.observation.tool_cell = tool;
  out.terminated = terminated != 0;
  // the base class adds truncation at max_actions and sets actions_taken; a robot failure
  // ends the episode truncated on the server, and so here
  out.truncated = truncated != 0 && !out.info.fault.empty();
  out.info.privileged.available = available != 0;
  out.info.privileged.table_clean = clean != 0;
  // EnvService sends only the dirt fraction and the clean flag of the ground truth: the
  // per-cell and per-class parts are unavailable here, and empty says so (not zeros, which
  // would read as a clean table)
  out.info.privileged.dirt_per_cell.clear();
  out.info.privileged.dirt_classes.clear();
  out.info.privileged.true_transitions.clear();
  out.info.privileged.unreachable_fraction = 0.0;  // not sent either
  out.info.action_mask[n] = 1;
  // the camera frame, where the session sends one: [1, H, W, 3] uint8
  core::Image<uint8_t>& rgb = out.observation.rgb;
  if (!r.has_image()) {
    rgb = {};
    return;
  }
  const v1::Tensor& t = r.image();
  const bool shaped = t.shape_size() == 4 && t.shape(0) == 1 && t.shape(1) >= 1 && t.shape(1) <= 8192 &&
                      t.shape(2) >= 1 && t.shape(2) <= 8192 && t.shape(3) == 3;
  if (t.dtype() != "uint8" || !shaped ||
      t.data().size() != static_cast<size_t>(t.shape(1)) * static_cast<size_t>(t.shape(2)) * 3) {
    std::string shape;
    for (int i = 0; i < t.shape_size(); ++i) shape += (i ? ", " : "") + std::to_string(t.shape(i));
    throw std::runtime_error("server reply: image is " + t.dtype() + " [" + shape + "] of " + std::to_string(t.data().size()) +
                             " bytes, expected uint8 [1, H, W, 3] with H and W in [1, 8192]");
  }
  rgb.height = static_cast<int>(t.shape(1));
  rgb.width = static_cast<int>(t.shape(2));
  rgb.channels = 3;
  rgb.data.assign(t.data().begin(), t.data().end());
}

core::DistanceMetric Metric(const std::string& name) {
  for (auto m : {core::DistanceMetric::kEuclidean, core::DistanceMetric::kManhattan, core::DistanceMetric::kChebyshev}) {
    if (core::DistanceMetricName(m) == name) return m;
  }
  throw std::runtime_error("server reply: spec.distance_metric = \"" + name + "\" is unknown");
}

// "ipv4:a:p,b:p" (or ipv6:) for a list of IP literals; a single target as given.
std::string ResolveTargets(const std::string& targets) {
  if (targets.empty()) throw std::invalid_argument("--remote = \"\": give host:port, a gRPC target or ip:port,ip:port,...");
  if (targets.find(',') == std::string::npos) return targets;
  std::string scheme, list;
  size_t begin = 0;
  while (begin <= targets.size()) {
    const size_t end = std::min(targets.find(',', begin), targets.size());
    const std::string item = targets.substr(begin, end - begin);
    const size_t colon = item.rfind(':');
    std::string host = colon == std::string::npos ? "" : item.substr(0, colon);
    const std::string port = colon == std::string::npos ? "" : item.substr(colon + 1);
    const bool v6 = host.size() > 2 && host.front() == '[' && host.back() == ']';
    if (v6) host = host.substr(1, host.size() - 2);
    unsigned char addr[16];
    const bool ip = inet_pton(v6 ? AF_INET6 : AF_INET, host.c_str(), addr) == 1;
    char* rest = nullptr;
    const long p = port.empty() ? 0 : std::strtol(port.c_str(), &rest, 10);
    if (!ip || p < 1 || p > 65535 || *rest != '\0') {
      throw std::invalid_argument("--remote: \"" + item + "\" in a list must be ip:port (IPv4, or [IPv6]:port) with a "
                                  "port in [1, 65535]; for host names give one dns:/// target resolving to them all");
    }
    const std::string this_scheme = v6 ? "ipv6:" : "ipv4:";
    if (!scheme.empty() && scheme != this_scheme) {
      throw std::invalid_argument("--remote = \"" + targets + "\": a list must be all IPv4 or all IPv6");
    }
    scheme = this_scheme;
    list += (list.empty() ? "" : ",") + item;
    begin = end + 1;
  }
  return scheme + list;
}

// The host part of a target, for checking a TLS certificate: "dns:///svc.ns:50051" → svc.ns,
// "ipv4:10.0.0.7:50051,10.0.0.8:50051" → 10.0.0.7, "[::1]:50051" → ::1.
std::string HostOf(const std::string& target) {
  std::string t = target.substr(0, target.find(','));
  if (const size_t slash = t.rfind('/'); slash != std::string::npos) t = t.substr(slash + 1);
  for (const char* scheme : {"ipv4:", "ipv6:", "dns:"}) {
    if (t.rfind(scheme, 0) == 0) t = t.substr(std::strlen(scheme));
  }
  if (!t.empty() && t.front() == '[') return t.substr(1, t.find(']') - 1);
  return t.substr(0, t.rfind(':'));
}

}  // namespace

Remote::Remote(const std::string& targets, RemoteOptions options) : options_(std::move(options)) {
  const std::string target = ResolveTargets(targets);
  if (options_.tls_client_cert.empty() != options_.tls_client_key.empty()) {
    throw std::invalid_argument("--tls-client-cert and --tls-client-key: give both or neither");
  }
  if (!options_.tls_client_cert.empty() && options_.tls_root_certs.empty()) {
    throw std::invalid_argument("--tls-client-cert: needs --tls-ca (a client certificate is only sent over TLS)");
  }
  if (options_.tls_root_certs.empty()) {
    credentials_ = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = options_.tls_root_certs;
    ssl.pem_cert_chain = options_.tls_client_cert;
    ssl.pem_private_key = options_.tls_client_key;
    credentials_ = grpc::SslCredentials(ssl);
    server_name_ = options_.tls_server_name.empty() ? HostOf(target) : options_.tls_server_name;
  }
  balancer_ = Make(target, true);
  if (target.find(',') != std::string::npos) AwaitRotation(static_cast<size_t>(std::count(target.begin(), target.end(), ',') + 1));
}

void Remote::AwaitRotation(size_t servers) {
  // round_robin picks among connected servers only: sessions made while some are still
  // connecting would all land on the first. Cheap calls through the balancer (GetSpec of no
  // session: NOT_FOUND) show which servers it picks, by their peers, until all have been seen.
  const auto stub = v1::EnvService::NewStub(balancer_);
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  std::set<std::string> seen;
  while (seen.size() < servers && std::chrono::steady_clock::now() < until) {
    grpc::ClientContext ctx;
    Prepare(ctx);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(200));
    v1::SessionRequest req;
    v1::CreateSessionResponse resp;
    stub->GetSpec(&ctx, req, &resp);
    if (ctx.peer().empty()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    } else {
      seen.insert(ctx.peer());
    }
  }
  if (seen.size() < servers) {
    core::Log(core::LogLevel::kWarning, "--remote: " + std::to_string(seen.size()) + " of " + std::to_string(servers) +
                                            " servers answered within 2 s; sessions go to those that did");
  }
}

std::shared_ptr<grpc::Channel> Remote::Make(const std::string& target, bool round_robin) const {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(-1);  // image replies of vector sessions are large
  if (round_robin) args.SetLoadBalancingPolicyName("round_robin");
  if (!server_name_.empty()) args.SetSslTargetNameOverride(server_name_);
  return grpc::CreateCustomChannel(target, credentials_, args);
}

std::shared_ptr<grpc::Channel> Remote::ChannelTo(const std::string& peer) {
  std::lock_guard lock(mutex_);
  std::shared_ptr<grpc::Channel>& channel = servers_[peer];
  if (!channel) channel = Make(peer, false);
  return channel;
}

void Remote::Prepare(grpc::ClientContext& ctx) const {
  if (!options_.token.empty()) ctx.AddMetadata("authorization", "Bearer " + options_.token);
  ctx.set_deadline(std::chrono::system_clock::now() + options_.deadline);
}

core::Spec RemoteEnv::SpecFrom(const v1::EnvSpec& s) {
  return core::MakeSpec(s.scenario(), s.fidelity(),
                        core::CellGrid(s.rows(), s.cols(), s.cell_size_m(), Metric(s.distance_metric())),
                        s.num_classes(), s.max_actions(), s.reward_alpha());
}

RemoteEnv::Connection RemoteEnv::Connect(Remote& remote, const core::Scenario& scenario, const std::string& fidelity,
                                         const std::string& mode) {
  if (fidelity != "physics" && fidelity != "grid") {
    throw std::invalid_argument(core::FieldError("fidelity", fidelity, "must be physics or grid"));
  }
  Connection c;
  grpc::ClientContext ctx;
  remote.Prepare(ctx);
  v1::CreateSessionRequest req;
  *req.mutable_scenario() = scenario;
  req.set_fidelity(fidelity == "grid" ? v1::GRID : v1::PHYSICS);
  req.set_observation_mode(mode);
  req.set_probs_encoding(remote.options().probs_encoding);
  req.set_send_images(remote.options().send_images && fidelity == "physics");  // GridEnv has no camera
  const auto stub = v1::EnvService::NewStub(remote.balancer());
  if (const grpc::Status st = stub->CreateSession(&ctx, req, &c.session); !st.ok()) Throw(st);
  c.peer = ctx.peer();  // the server round_robin picked: the session lives there
  if (c.peer.empty()) throw std::runtime_error("EnvService: the created session's server is unknown (no peer)");
  return c;
}

RemoteEnv::RemoteEnv(std::shared_ptr<Remote> remote, const core::Scenario& scenario, const std::string& fidelity,
                     const std::string& mode)
    : RemoteEnv(remote, Connect(*remote, scenario, fidelity, mode)) {}

RemoteEnv::RemoteEnv(std::shared_ptr<Remote> remote, Connection c)
    : core::Env(SpecFrom(c.session.spec())), remote_(std::move(remote)), peer_(c.peer),
      stub_(v1::EnvService::NewStub(remote_->ChannelTo(c.peer))), session_(c.session.session_id()),
      // a server from before encodings sends float32 and says nothing
      probs_encoding_(c.session.spec().class_probs_encoding().empty() ? "float32" : c.session.spec().class_probs_encoding()) {}

RemoteEnv::~RemoteEnv() {
  grpc::ClientContext ctx;
  remote_->Prepare(ctx);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));  // never hang on the way out
  v1::SessionRequest req;
  req.set_session_id(session_);
  v1::CloseSessionResponse resp;
  stub_->CloseSession(&ctx, req, &resp);  // best effort: the server reaps what is left
}

void RemoteEnv::DoReset(uint64_t seed, core::StepResult& result) {
  grpc::ClientContext ctx;
  remote_->Prepare(ctx);
  v1::ResetRequest req;
  req.set_session_id(session_);
  req.add_seeds(seed);
  v1::ResetResponse resp;
  if (const grpc::Status st = stub_->Reset(&ctx, req, &resp); !st.ok()) Throw(st);
  Fill(resp.results(), "Reset", spec(), probs_encoding_, result);
}

void RemoteEnv::DoStep(int cell, core::StepResult& result) {
  grpc::ClientContext ctx;
  remote_->Prepare(ctx);
  v1::StepRequest req;
  req.set_session_id(session_);
  req.add_actions(cell);
  v1::StepResponse resp;
  if (const grpc::Status st = stub_->Step(&ctx, req, &resp); !st.ok()) Throw(st);
  Fill(resp.results(), "Step", spec(), probs_encoding_, result);
}

}  // namespace cleanarena::server
