// Serving costs against their floors, measured in the same run over loopback TCP:
//  step_unary: one GridEnv Step round trip vs a bare unary ping-pong with the same request and
//    reply sizes; step_stream: the same on a bidirectional stream, lock-step.
//  vector_N: one Step of a vector session of N GridEnvs over gRPC vs the same N envs stepped
//    in-process. Every server here is built after StartServer has tuned the allocator, so the
//    echo floor runs under the same settings.
//  vector_N_wire: the same gRPC step vs a bare echo of its request and reply sizes (what the
//    wire alone costs).
//  vector_N_stream: the same steps over one StepStream (how a throughput-minded client steps).
//  vector_N_uint8, vector_N_uint8_wire: vector_N and its wire floor with class_probs sent as
//    uint8 (CreateSessionRequest.probs_encoding; docs/protocol.md#compact-observations).
#include <benchmark/benchmark.h>
#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "benchmarks/echo.grpc.pb.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "server/env_server.h"
#include "server/serve.h"

namespace cleanarena {
namespace {

// Replies with a blob of the size it was built with, whatever the request.
class EchoService final : public bench::Echo::Service {
 public:
  explicit EchoService(size_t reply_bytes) { reply_.set_data(std::string(reply_bytes, 'x')); }
  grpc::Status Ping(grpc::ServerContext*, const bench::Blob*, bench::Blob* out) override {
    *out = reply_;
    return grpc::Status::OK;
  }
  grpc::Status PingStream(grpc::ServerContext*, grpc::ServerReaderWriter<bench::Blob, bench::Blob>* s) override {
    bench::Blob in;
    while (s->Read(&in)) {
      if (!s->Write(reply_)) break;
    }
    return grpc::Status::OK;
  }

 private:
  bench::Blob reply_;
};

// An in-process EnvService on loopback TCP with one GridEnv session of num_envs envs.
// The default scenario with GridEnv re-reading the acted cell only: the wire, not the env's
// noise draws, is what these benchmarks measure (every-cell re-reads cost ~10 µs a step, see
// bench_grid_env), in the session and in its in-process floor alike.
core::Scenario BenchScenario() {
  core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  s.mutable_grid_fidelity()->set_reobserve(v1::GridFidelity::ACTED_CELL);
  return s;
}

struct Fixture {
  server::EnvServiceImpl env_service{server::EnvServerOptions{}};
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<v1::EnvService::Stub> env_stub;
  std::string session;

  explicit Fixture(int num_envs, const std::string& probs_encoding = "float32") {
    server::ServeOptions serve;  // as `cleanarena serve` builds it (allocator tuning included)
    serve.address = "127.0.0.1:0";
    int port = 0;
    server = server::StartServer(serve, env_service, &port);
    env_stub = v1::EnvService::NewStub(
        grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    *req.mutable_scenario() = BenchScenario();
    req.set_fidelity(v1::GRID);
    req.set_num_envs(num_envs);
    req.set_autoreset(v1::NEXT_STEP);
    req.set_probs_encoding(probs_encoding);
    v1::CreateSessionResponse resp;
    env_stub->CreateSession(&ctx, req, &resp);
    session = resp.session_id();
    grpc::ClientContext rctx;
    v1::ResetRequest reset;
    reset.set_session_id(session);
    v1::ResetResponse rresp;
    env_stub->Reset(&rctx, reset, &rresp);
  }
  ~Fixture() { server->Shutdown(); }

  v1::StepRequest StepReq(int i, int num_envs) const {
    v1::StepRequest r;
    r.set_session_id(session);
    for (int e = 0; e < num_envs; ++e) r.add_actions((i * 37 + e * 11) % 135);
    return r;
  }
};

void StepUnaryOurs(benchmark::State& state) {
  Fixture f(1);
  int i = 0;
  for (auto _ : state) {
    grpc::ClientContext ctx;
    v1::StepResponse resp;
    if (!f.env_stub->Step(&ctx, f.StepReq(i++, 1), &resp).ok()) state.SkipWithError("step failed");
  }
}

// The sizes of one step's request and reply for a session of num_envs envs, bytes.
std::pair<size_t, size_t> StepSizes(int num_envs = 1, const std::string& probs_encoding = "float32") {
  Fixture f(num_envs, probs_encoding);
  grpc::ClientContext ctx;
  v1::StepResponse resp;
  f.env_stub->Step(&ctx, f.StepReq(0, num_envs), &resp);
  return {f.StepReq(0, num_envs).ByteSizeLong(), resp.ByteSizeLong()};
}

// A bare echo server replying with `reply_bytes`, and a request blob of `request_bytes`.
struct EchoFixture {
  EchoService echo;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<bench::Echo::Stub> stub;
  bench::Blob request;
  explicit EchoFixture(int num_envs = 1, const std::string& probs_encoding = "float32")
      : EchoFixture(StepSizes(num_envs, probs_encoding)) {}
  explicit EchoFixture(std::pair<size_t, size_t> sizes) : echo(sizes.second) {
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(&echo);
    server = builder.BuildAndStart();
    stub = bench::Echo::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
    request.set_data(std::string(sizes.first, 'q'));
  }
  ~EchoFixture() { server->Shutdown(); }
};

void StepUnaryFloor(benchmark::State& state) {
  EchoFixture f;
  for (auto _ : state) {
    grpc::ClientContext ctx;
    bench::Blob resp;
    f.stub->Ping(&ctx, f.request, &resp);
  }
}

void StepStreamOurs(benchmark::State& state) {
  Fixture f(1);
  grpc::ClientContext ctx;
  auto stream = f.env_stub->StepStream(&ctx);
  int i = 0;
  v1::StepResponse resp;
  for (auto _ : state) {
    stream->Write(f.StepReq(i++, 1));
    stream->Read(&resp);
  }
  stream->WritesDone();
  stream->Finish();
}

void StepStreamFloor(benchmark::State& state) {
  EchoFixture f;
  grpc::ClientContext ctx;
  auto stream = f.stub->PingStream(&ctx);
  bench::Blob resp;
  for (auto _ : state) {
    stream->Write(f.request);
    stream->Read(&resp);
  }
  stream->WritesDone();
  stream->Finish();
}

void VectorOurs(benchmark::State& state, int n, const std::string& probs_encoding = "float32") {
  Fixture f(n, probs_encoding);
  int i = 0;
  for (auto _ : state) {
    grpc::ClientContext ctx;
    v1::StepResponse resp;
    if (!f.env_stub->Step(&ctx, f.StepReq(i++, n), &resp).ok()) state.SkipWithError("step failed");
  }
  state.SetItemsProcessed(state.iterations() * n);
}

// A bare echo of a vector step's request and reply sizes: the wire's own cost.
void VectorWireFloor(benchmark::State& state, int n, const std::string& probs_encoding = "float32") {
  EchoFixture f(n, probs_encoding);
  for (auto _ : state) {
    grpc::ClientContext ctx;
    bench::Blob resp;
    f.stub->Ping(&ctx, f.request, &resp);
  }
  state.SetItemsProcessed(state.iterations() * n);
}

// The same over StepStream: one call for the whole run, one message each way per step.
void VectorStreamOurs(benchmark::State& state, int n) {
  Fixture f(n);
  grpc::ClientContext ctx;
  auto stream = f.env_stub->StepStream(&ctx);
  int i = 0;
  v1::StepResponse resp;
  for (auto _ : state) {
    if (!stream->Write(f.StepReq(i++, n)) || !stream->Read(&resp)) state.SkipWithError("stream broke");
  }
  stream->WritesDone();
  stream->Finish();
  state.SetItemsProcessed(state.iterations() * n);
}

void VectorFloor(benchmark::State& state, int n) {
  std::vector<std::unique_ptr<env::GridEnv>> envs;
  const core::Scenario s = BenchScenario();
  for (int e = 0; e < n; ++e) {
    envs.push_back(std::make_unique<env::GridEnv>(s));
    envs.back()->Reset(static_cast<uint64_t>(e));
  }
  int i = 0;
  for (auto _ : state) {
    for (int e = 0; e < n; ++e) {
      env::GridEnv& env = *envs[static_cast<size_t>(e)];
      if (!env.episode_running()) env.Reset(static_cast<uint64_t>(i));
      benchmark::DoNotOptimize(env.Step({(i * 37 + e * 11) % 135}).reward);
    }
    ++i;
  }
  state.SetItemsProcessed(state.iterations() * n);
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  benchmark::RegisterBenchmark("step_unary/ours", StepUnaryOurs)->Unit(benchmark::kMicrosecond)->UseRealTime();
  benchmark::RegisterBenchmark("step_unary/floor", StepUnaryFloor)->Unit(benchmark::kMicrosecond)->UseRealTime();
  benchmark::RegisterBenchmark("step_stream/ours", StepStreamOurs)->Unit(benchmark::kMicrosecond)->UseRealTime();
  benchmark::RegisterBenchmark("step_stream/floor", StepStreamFloor)->Unit(benchmark::kMicrosecond)->UseRealTime();
  for (int n : {64, 256}) {
    const std::string name = "vector_" + std::to_string(n);
    benchmark::RegisterBenchmark((name + "/ours").c_str(), [n](benchmark::State& s) { VectorOurs(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "/floor").c_str(), [n](benchmark::State& s) { VectorFloor(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_wire/ours").c_str(), [n](benchmark::State& s) { VectorOurs(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_wire/floor").c_str(), [n](benchmark::State& s) { VectorWireFloor(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_stream/ours").c_str(), [n](benchmark::State& s) { VectorStreamOurs(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_stream/floor").c_str(), [n](benchmark::State& s) { VectorFloor(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_uint8/ours").c_str(), [n](benchmark::State& s) { VectorOurs(s, n, "uint8"); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_uint8/floor").c_str(), [n](benchmark::State& s) { VectorFloor(s, n); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_uint8_wire/ours").c_str(), [n](benchmark::State& s) { VectorOurs(s, n, "uint8"); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "_uint8_wire/floor").c_str(),
                                 [n](benchmark::State& s) { VectorWireFloor(s, n, "uint8"); })
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
