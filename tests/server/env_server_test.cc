// EnvService in-process over loopback: a table of malformed requests, each with its status,
// while the server stays healthy; sessions, limits, reaping, streaming, auth.
#include "server/env_server.h"

#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "server/remote_env.h"

#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include <thread>

namespace cleanarena::server {
namespace {

class EnvServerTest : public ::testing::Test {
 protected:
  void Start(EnvServerOptions options = {}) {
    service_ = std::make_unique<EnvServiceImpl>(options);
    grpc::EnableDefaultHealthCheckService(true);
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    ASSERT_GT(port, 0);
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials());
    stub_ = v1::EnvService::NewStub(channel_);
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
  }
  std::string Create(int envs = 1, v1::AutoReset autoreset = v1::AUTORESET_DISABLED) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_scenario_name("paper-env-1");
    req.set_fidelity(v1::GRID);
    req.set_num_envs(envs);
    req.set_autoreset(autoreset);
    v1::CreateSessionResponse resp;
    const grpc::Status st = stub_->CreateSession(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return resp.session_id();
  }
  grpc::Status Step(const std::string& id, std::vector<int> actions, v1::StepResponse* resp = nullptr) {
    grpc::ClientContext ctx;
    v1::StepRequest req;
    req.set_session_id(id);
    for (int a : actions) req.add_actions(a);
    v1::StepResponse local;
    return stub_->Step(&ctx, req, resp ? resp : &local);
  }
  grpc::Status Reset(const std::string& id) {
    grpc::ClientContext ctx;
    v1::ResetRequest req;
    req.set_session_id(id);
    v1::ResetResponse resp;
    return stub_->Reset(&ctx, req, &resp);
  }
  // still serving: a fresh call succeeds
  bool Healthy() {
    grpc::ClientContext ctx;
    v1::ListScenariosRequest req;
    v1::ListScenariosResponse resp;
    return stub_->ListScenarios(&ctx, req, &resp).ok() && resp.scenarios_size() >= 2;
  }
  std::unique_ptr<EnvServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::EnvService::Stub> stub_;
};

TEST_F(EnvServerTest, EpisodeOverTheWireMatchesTheSpec) {
  Start();
  const std::string id = Create();
  ASSERT_TRUE(Reset(id).ok());
  v1::StepResponse resp;
  ASSERT_TRUE(Step(id, {4}, &resp).ok());
  ASSERT_EQ(resp.results_size(), 1);
  const v1::EnvResult& r = resp.results(0);
  EXPECT_EQ(r.class_probs().dtype(), "float32");
  EXPECT_EQ(r.class_probs().shape_size(), 2);
  EXPECT_EQ(r.class_probs().data().size(), 135u * 3u * 4u);
  EXPECT_EQ(r.tool_cell(), 4);
  EXPECT_EQ(r.cell_transitions().data().size(), 9u * 4u);
}

TEST_F(EnvServerTest, MalformedRequestsGetTheirStatusAndTheServerStaysHealthy) {
  Start();
  const std::string id = Create(2);
  EXPECT_EQ(Step(id, {0, 0}).error_code(), grpc::StatusCode::FAILED_PRECONDITION) << "before Reset";
  ASSERT_TRUE(Reset(id).ok());
  struct Case {
    std::string what;
    grpc::Status status;
    grpc::StatusCode expected;
    std::string text;
  };
  std::vector<Case> cases;
  cases.push_back({"unknown session", Step("nope", {0}), grpc::StatusCode::NOT_FOUND, "session_id = \"nope\""});
  cases.push_back({"wrong action count", Step(id, {0}), grpc::StatusCode::INVALID_ARGUMENT, "must have one per env: 2"});
  cases.push_back({"action out of range", Step(id, {0, 136}), grpc::StatusCode::INVALID_ARGUMENT, "actions[1] = 136"});
  cases.push_back({"negative action", Step(id, {-1, 0}), grpc::StatusCode::INVALID_ARGUMENT, "actions[0] = -1"});
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_scenario_name("no-such-scenario");
    v1::CreateSessionResponse resp;
    cases.push_back({"unknown scenario", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::NOT_FOUND, "no-such-scenario"});
  }
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.mutable_scenario()->set_name("inline");
    req.mutable_scenario()->mutable_grid()->set_rows(-4);
    req.set_fidelity(v1::GRID);
    v1::CreateSessionResponse resp;
    cases.push_back({"bad inline scenario", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT,
                     "grid.rows = -4"});
  }
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_num_envs(5000);
    v1::CreateSessionResponse resp;
    cases.push_back({"too many envs", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT, "num_envs = 5000"});
  }
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_scenario_name("../../etc/passwd");
    v1::CreateSessionResponse resp;
    cases.push_back({"path as scenario", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT, "not a path"});
  }
  {
    grpc::ClientContext ctx;
    v1::ResetRequest req;
    req.set_session_id(id);
    req.add_seeds(1);
    v1::ResetResponse resp;
    cases.push_back({"wrong seed count", stub_->Reset(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT, "seeds = 1 seeds"});
  }
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    EXPECT_EQ(c.status.error_code(), c.expected) << c.status.error_message();
    EXPECT_NE(c.status.error_message().find(c.text), std::string::npos) << c.status.error_message();
  }
  // stepping a finished episode without autoreset
  ASSERT_TRUE(Step(id, {135, 135}).ok());
  EXPECT_EQ(Step(id, {0, 0}).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_TRUE(Healthy());
  EXPECT_TRUE(Reset(id).ok()) << "the session survived its bad requests";
}

TEST_F(EnvServerTest, SessionLimitsReapingAndAutoreset) {
  EnvServerOptions opt;
  opt.max_sessions = 2;
  opt.idle_timeout = std::chrono::seconds(0);
  Start(opt);
  Create();
  const std::string b = Create(1, v1::NEXT_STEP);
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.set_fidelity(v1::GRID);
  v1::CreateSessionResponse resp;
  EXPECT_EQ(stub_->CreateSession(&ctx, req, &resp).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // a client that vanished mid-episode: its idle session is reaped
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(service_->ReapIdle(), 2);
  EXPECT_EQ(service_->num_sessions(), 0);
  EXPECT_EQ(Step(b, {0}).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(EnvServerTest, NextStepAutoresetAndStreaming) {
  Start();
  const std::string id = Create(1, v1::NEXT_STEP);
  ASSERT_TRUE(Reset(id).ok());
  v1::StepResponse r;
  ASSERT_TRUE(Step(id, {135}, &r).ok());
  EXPECT_TRUE(r.results(0).terminated());
  ASSERT_TRUE(Step(id, {3}, &r).ok());
  EXPECT_TRUE(r.results(0).reset()) << "NEXT_STEP: the step after the end is the reset";
  grpc::ClientContext ctx;
  auto stream = stub_->StepStream(&ctx);
  for (int i = 0; i < 20; ++i) {
    v1::StepRequest req;
    req.set_session_id(id);
    req.add_actions(i % 135);
    ASSERT_TRUE(stream->Write(req));
  }
  stream->WritesDone();
  int replies = 0;
  v1::StepResponse resp;
  while (stream->Read(&resp)) {
    EXPECT_EQ(resp.results(0).tool_cell(), replies % 135);
    ++replies;
  }
  EXPECT_EQ(replies, 20);
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(EnvServerTest, BearerTokenIsRequiredWhenConfigured) {
  EnvServerOptions opt;
  opt.token = "s3cret";
  Start(opt);
  grpc::ClientContext bare;
  v1::ListScenariosResponse resp;
  EXPECT_EQ(stub_->ListScenarios(&bare, {}, &resp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::ClientContext authed;
  authed.AddMetadata("authorization", "Bearer s3cret");
  EXPECT_TRUE(stub_->ListScenarios(&authed, {}, &resp).ok());
}

// A physics vector session steps its envs on worker threads, each env with its own renderer.
TEST_F(EnvServerTest, PhysicsVectorSessionStepsInParallel) {
  Start();
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.set_scenario_name("paper-env-1");
  req.set_fidelity(v1::PHYSICS);
  req.set_num_envs(2);
  v1::CreateSessionResponse resp;
  ASSERT_TRUE(stub_->CreateSession(&ctx, req, &resp).ok());
  ASSERT_TRUE(Reset(resp.session_id()).ok());
  v1::StepResponse a, b;
  ASSERT_TRUE(Step(resp.session_id(), {60, 61}, &a).ok());
  ASSERT_TRUE(Step(resp.session_id(), {74, 74}, &b).ok());
  ASSERT_EQ(b.results_size(), 2);
  EXPECT_EQ(b.results(0).tool_cell(), 74);
  EXPECT_EQ(b.results(1).tool_cell(), 74);
  EXPECT_LT(b.results(0).privileged_dirt_fraction(), 1.0);
}

// The same agent on a RemoteEnv and on the local env: the same episode, bit for bit.
TEST_F(EnvServerTest, RemoteEnvRunsTheSameEpisodeAsTheLocalEnv) {
  Start();
  RemoteEnv remote(channel_, "paper-env-1", "grid");
  env::GridEnv local(core::LoadScenario("paper-env-1"));
  agents::TransitionLearner a, b;
  const agents::EpisodeRecord r = agents::RunEpisode(remote, a, 7), l = agents::RunEpisode(local, b, 7);
  EXPECT_EQ(r.actions, l.actions);
  EXPECT_EQ(r.dirt_fraction, l.dirt_fraction);
  EXPECT_EQ(r.total_reward, l.total_reward);
  EXPECT_EQ(remote.spec().num_cells(), 135);
  EXPECT_THROW(RemoteEnv(channel_, "no-such-scenario", "grid"), std::runtime_error);
}

}  // namespace
}  // namespace cleanarena::server
