// Physics sessions in worker processes: a fault injected into one session's worker (a crash, a
// hang, a NaN, an allocation failure, memory held past its admission) fails that session's calls with ABORTED while another
// physics session and a GridEnv session keep stepping, and the server stays up; an isolated
// session runs the same episode as an in-process one.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <signal.h>

#include <memory>
#include <string>

#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/sim/sim_env.h"
#include "server/env_server.h"
#include "server/serve.h"
#include "server/session_worker.h"

namespace cleanarena::server {
namespace {

class IsolationTest : public ::testing::Test {
 protected:
  void SetUp() override {
    EnvServerOptions options;
    options.physics_workers = true;
    options.worker.executable = CLEANARENA_BINARY;
    options.worker.call_timeout = std::chrono::milliseconds(3000);
    options.allow_test_faults = true;
    service_ = std::make_unique<EnvServiceImpl>(options);
    ServeOptions serve;
    serve.address = "127.0.0.1:0";
    server_ = StartServer(serve, *service_, &port_);
    stub_ = v1::EnvService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port_), grpc::InsecureChannelCredentials()));
  }
  void TearDown() override { server_->Shutdown(); }

  grpc::Status Create(v1::Fidelity fidelity, const std::string& fault, std::string* id) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_scenario_name("paper-env-1");
    req.set_fidelity(fidelity);
    req.set_test_fault(fault);
    v1::CreateSessionResponse resp;
    const grpc::Status st = stub_->CreateSession(&ctx, req, &resp);
    *id = resp.session_id();
    return st;
  }
  grpc::Status Reset(const std::string& id) {
    grpc::ClientContext ctx;
    v1::ResetRequest req;
    req.set_session_id(id);
    req.add_seeds(5);
    v1::ResetResponse resp;
    return stub_->Reset(&ctx, req, &resp);
  }
  grpc::Status Step(const std::string& id, int action, v1::StepResponse* resp = nullptr) {
    grpc::ClientContext ctx;
    v1::StepRequest req;
    req.set_session_id(id);
    req.add_actions(action);
    v1::StepResponse local;
    return stub_->Step(&ctx, req, resp ? resp : &local);
  }
  bool Serving() {
    grpc::ClientContext ctx;
    v1::ListScenariosRequest req;
    v1::ListScenariosResponse resp;
    return stub_->ListScenarios(&ctx, req, &resp).ok();
  }

  std::unique_ptr<EnvServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::EnvService::Stub> stub_;
  int port_ = 0;
};

TEST_F(IsolationTest, AFaultInOneSessionsWorkerEndsThatSessionAloneAndTheServerStaysUp) {
  for (const std::string kind : {"crash", "hang", "nan", "alloc", "grow"}) {
    SCOPED_TRACE(kind);
    std::string faulty, healthy, grid;
    ASSERT_TRUE(Create(v1::PHYSICS, kind + "@2", &faulty).ok());
    ASSERT_TRUE(Create(v1::PHYSICS, "", &healthy).ok());
    ASSERT_TRUE(Create(v1::GRID, "", &grid).ok());
    for (const std::string* id : {&faulty, &healthy, &grid}) ASSERT_TRUE(Reset(*id).ok());
    EXPECT_TRUE(Step(faulty, 40).ok()) << "the first step is fine";
    const grpc::Status st = Step(faulty, 41);  // the fault
    EXPECT_EQ(st.error_code(), grpc::StatusCode::ABORTED) << st.error_message();
    EXPECT_NE(st.error_message().find("physics worker"), std::string::npos) << st.error_message();
    if (kind == "grow") {  // it answered; what it held is what ended it
      EXPECT_NE(st.error_message().find("MiB of private memory, over the"), std::string::npos) << st.error_message();
    }
    const grpc::Status again = Step(faulty, 42);
    EXPECT_EQ(again.error_code(), grpc::StatusCode::ABORTED) << "the session stays failed";
    EXPECT_EQ(Reset(faulty).error_code(), grpc::StatusCode::ABORTED);
    // the others step on
    for (int a : {40, 41, 42}) {
      EXPECT_TRUE(Step(healthy, a).ok());
      EXPECT_TRUE(Step(grid, a).ok());
    }
    EXPECT_TRUE(Serving());
    for (const std::string* id : {&faulty, &healthy, &grid}) {
      grpc::ClientContext ctx;
      v1::SessionRequest req;
      req.set_session_id(*id);
      v1::CloseSessionResponse resp;
      EXPECT_TRUE(stub_->CloseSession(&ctx, req, &resp).ok());
    }
  }
}

// A vector session one of whose envs' worker is lost ends as a whole: the call that lost it and
// every later one are ABORTED naming that env, and no later call steps the others (their
// workers would otherwise go on from a step the client never saw).
TEST_F(IsolationTest, AVectorSessionThatLosesAnEnvEndsAsAWhole) {
  grpc::ClientContext create_ctx;
  v1::CreateSessionRequest create;
  create.set_scenario_name("paper-env-1");
  create.set_fidelity(v1::PHYSICS);
  create.set_num_envs(2);
  create.set_test_fault("crash@2");  // env 0's worker
  v1::CreateSessionResponse created;
  ASSERT_TRUE(stub_->CreateSession(&create_ctx, create, &created).ok());
  const std::string id = created.session_id();
  auto step = [&](std::string* message) {
    grpc::ClientContext ctx;
    v1::StepRequest req;
    req.set_session_id(id);
    req.add_actions(40);
    req.add_actions(41);
    v1::StepResponse resp;
    const grpc::Status st = stub_->Step(&ctx, req, &resp);
    *message = st.error_message();
    return st.error_code();
  };
  {
    grpc::ClientContext ctx;
    v1::ResetRequest req;
    req.set_session_id(id);
    v1::ResetResponse resp;
    ASSERT_TRUE(stub_->Reset(&ctx, req, &resp).ok());
  }
  std::string message;
  ASSERT_EQ(step(&message), grpc::StatusCode::OK) << message;
  ASSERT_EQ(step(&message), grpc::StatusCode::ABORTED);
  EXPECT_NE(message.find("env 0"), std::string::npos) << message;
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(step(&message), grpc::StatusCode::ABORTED);
    EXPECT_NE(message.find("env 0"), std::string::npos) << message;
    EXPECT_NE(message.find("the session is over"), std::string::npos) << message;
  }
  grpc::ClientContext ctx;
  v1::SessionRequest req;
  req.set_session_id(id);
  v1::CreateSessionResponse spec;
  EXPECT_EQ(stub_->GetSpec(&ctx, req, &spec).error_code(), grpc::StatusCode::ABORTED);
  EXPECT_TRUE(Serving());
}

TEST_F(IsolationTest, TestFaultsAreCheckedAndTakenOnlyForWorkers) {
  std::string id;
  EXPECT_EQ(Create(v1::PHYSICS, "explode@1", &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Create(v1::PHYSICS, "crash@0", &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Create(v1::GRID, "crash@1", &id).error_code(), grpc::StatusCode::FAILED_PRECONDITION) << "GridEnv runs in process";
  EXPECT_THROW(ValidateTestFault("hang"), std::invalid_argument);
  EXPECT_NO_THROW(ValidateTestFault("nan@3"));
}

// A worker killed from outside (the OOM killer, an operator): the session's next call says so.
TEST_F(IsolationTest, AWorkerKilledFromOutsideIsReportedNotWaitedFor) {
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  WorkerOptions options;
  options.executable = CLEANARENA_BINARY;
  WorkerEnv env(scenario, "retract", options);
  env.Reset(1);
  ASSERT_GT(env.pid(), 0);
  ::kill(env.pid(), SIGKILL);
  try {
    env.Step({40});
    ADD_FAILURE() << "a step on a killed worker";
  } catch (const WorkerLost& e) {
    EXPECT_NE(std::string(e.what()).find("signal 9"), std::string::npos) << e.what();
  }
  EXPECT_THROW(env.Step({41}), WorkerLost);
}

// The same agent and seed on a worker and in process: the same episode, bit for bit (the
// whole StepResult crosses the socket, frames included).
TEST_F(IsolationTest, AWorkerRunsTheSameEpisodeAsTheEnvInProcess) {
  core::Scenario scenario = core::LoadScenario("paper-env-1");
  scenario.mutable_mdp()->set_max_actions(4);
  WorkerOptions options;
  options.executable = CLEANARENA_BINARY;
  WorkerEnv worker(scenario, "retract", options);
  const auto local = sim::MakeSimCleaningEnv(scenario);
  agents::TransitionLearner a, b;
  const agents::EpisodeRecord w = agents::RunEpisode(worker, a, 9), l = agents::RunEpisode(*local, b, 9);
  EXPECT_EQ(w.actions, l.actions);
  EXPECT_EQ(w.dirt_fraction, l.dirt_fraction);
  EXPECT_EQ(w.total_reward, l.total_reward);
  EXPECT_EQ(worker.StateHash(), local->StateHash());
  EXPECT_EQ(worker.last().observation.rgb.data, local->last().observation.rgb.data);
  EXPECT_EQ(worker.class_colors(), local->class_colors());
}

}  // namespace
}  // namespace cleanarena::server
