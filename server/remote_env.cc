#include "server/remote_env.h"

#include <cstring>
#include <stdexcept>

#include "env/core/errors.h"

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

template <typename T>
void Decode(const v1::Tensor& t, const char* dtype, size_t count, const char* field, std::vector<T>& out) {
  if (t.dtype() != dtype || t.data().size() != count * sizeof(T)) {
    throw std::runtime_error(std::string("server reply: ") + field + " is " + t.dtype() + " of " +
                             std::to_string(t.data().size()) + " bytes, expected " + dtype + " of " +
                             std::to_string(count * sizeof(T)));
  }
  out.resize(count);
  std::memcpy(out.data(), t.data().data(), t.data().size());
}

void Fill(const v1::EnvResult& r, const core::Spec& spec, core::StepResult& out) {
  const size_t n = static_cast<size_t>(spec.num_cells()), k = static_cast<size_t>(spec.num_classes);
  Decode(r.class_probs(), "float32", n * k, "class_probs", out.observation.class_probs);
  Decode(r.observed(), "uint8", n, "observed", out.observation.observed);
  Decode(r.action_mask(), "uint8", n + 1, "action_mask", out.info.action_mask);
  Decode(r.cell_transitions(), "int32", k * k, "cell_transitions", out.info.cell_transitions);
  if (r.tool_cell() < 0 || r.tool_cell() >= spec.num_cells()) {
    throw std::runtime_error("server reply: tool_cell = " + std::to_string(r.tool_cell()) + " outside the grid");
  }
  out.observation.tool_cell = r.tool_cell();
  out.reward = r.reward();
  out.terminated = r.terminated();
  out.info.changed_fraction = r.changed_fraction();
  out.info.travel_m = r.travel_m();
  out.info.action_seconds = r.action_seconds();
  out.info.privileged.dirt_fraction = r.privileged_dirt_fraction();
  out.info.privileged.table_clean = r.privileged_table_clean();
  out.info.action_mask[n] = 1;
}

// A one-env session's reply holds exactly one result.
void FillOnly(const google::protobuf::RepeatedPtrField<v1::EnvResult>& results, const char* rpc,
              const core::Spec& spec, core::StepResult& out) {
  if (results.size() != 1) {
    throw std::runtime_error(std::string("server reply: ") + rpc + " returned " + std::to_string(results.size()) +
                             " results, expected 1");
  }
  Fill(results[0], spec, out);
}

core::DistanceMetric Metric(const std::string& name) {
  for (auto m : {core::DistanceMetric::kEuclidean, core::DistanceMetric::kManhattan, core::DistanceMetric::kChebyshev}) {
    if (core::DistanceMetricName(m) == name) return m;
  }
  throw std::runtime_error("server reply: spec.distance_metric = \"" + name + "\" is unknown");
}

}  // namespace

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target) {
  return grpc::CreateChannel(target, grpc::InsecureChannelCredentials());
}

core::Spec RemoteEnv::SpecFrom(const v1::EnvSpec& s) {
  return core::MakeSpec(s.scenario(), s.fidelity(),
                        core::CellGrid(s.rows(), s.cols(), s.cell_size_m(), Metric(s.distance_metric())),
                        s.num_classes(), s.max_actions(), s.reward_alpha());
}

void RemoteEnv::Context(grpc::ClientContext& ctx) const {
  if (!token_.empty()) ctx.AddMetadata("authorization", "Bearer " + token_);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
}

RemoteEnv::Connection RemoteEnv::Connect(std::shared_ptr<grpc::Channel> channel, const std::string& scenario,
                                         const std::string& fidelity, const std::string& token) {
  if (fidelity != "physics" && fidelity != "grid") {
    throw std::invalid_argument(core::FieldError("fidelity", fidelity, "must be physics or grid"));
  }
  Connection c;
  c.stub = v1::EnvService::NewStub(channel);
  grpc::ClientContext ctx;
  if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  v1::CreateSessionRequest req;
  req.set_scenario_name(scenario);
  req.set_fidelity(fidelity == "grid" ? v1::GRID : v1::PHYSICS);
  if (const grpc::Status st = c.stub->CreateSession(&ctx, req, &c.session); !st.ok()) Throw(st);
  return c;
}

RemoteEnv::RemoteEnv(std::shared_ptr<grpc::Channel> channel, const std::string& scenario, const std::string& fidelity,
                     const std::string& token)
    : RemoteEnv(Connect(std::move(channel), scenario, fidelity, token), token) {}

RemoteEnv::RemoteEnv(Connection c, std::string token)
    : core::Env(SpecFrom(c.session.spec())), stub_(std::move(c.stub)), session_(c.session.session_id()),
      token_(std::move(token)) {}

RemoteEnv::~RemoteEnv() {
  grpc::ClientContext ctx;
  Context(ctx);
  v1::SessionRequest req;
  req.set_session_id(session_);
  v1::CloseSessionResponse resp;
  stub_->CloseSession(&ctx, req, &resp);  // best effort: the server reaps what is left
}

void RemoteEnv::DoReset(uint64_t seed, core::StepResult& result) {
  grpc::ClientContext ctx;
  Context(ctx);
  v1::ResetRequest req;
  req.set_session_id(session_);
  req.add_seeds(seed);
  v1::ResetResponse resp;
  if (const grpc::Status st = stub_->Reset(&ctx, req, &resp); !st.ok()) Throw(st);
  FillOnly(resp.results(), "Reset", spec(), result);
}

void RemoteEnv::DoStep(int cell, core::StepResult& result) {
  grpc::ClientContext ctx;
  Context(ctx);
  v1::StepRequest req;
  req.set_session_id(session_);
  req.add_actions(cell);
  v1::StepResponse resp;
  if (const grpc::Status st = stub_->Step(&ctx, req, &resp); !st.ok()) Throw(st);
  FillOnly(resp.results(), "Step", spec(), result);
}

}  // namespace cleanarena::server
