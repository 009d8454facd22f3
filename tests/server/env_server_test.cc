// EnvService in-process over loopback: a table of malformed requests, each with its status,
// while the server stays healthy; sessions, limits, reaping, streaming, auth, images, TLS,
// and sessions spread over two servers by round_robin.
#include "server/env_server.h"

#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "server/admission.h"
#include "server/probs_encoding.h"
#include "server/remote_env.h"
#include "server/serve.h"
#include "tests/test_main.h"

#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <type_traits>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <filesystem>
#include <functional>
#include <thread>

#include "env/core/atomic_file.h"
#include "record/recording.h"
#include "record/replay.h"

namespace cleanarena::server {
namespace {

class EnvServerTest : public ::testing::Test {
 protected:
  void Start(EnvServerOptions options = {}, ServeOptions serve = Loopback()) {
    service_ = std::make_unique<EnvServiceImpl>(options);
    server_ = StartServer(serve, *service_, &port_);
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port_), grpc::InsecureChannelCredentials());
    stub_ = v1::EnvService::NewStub(channel_);
  }
  static ServeOptions Loopback() {
    ServeOptions s;
    s.address = "127.0.0.1:0";
    return s;
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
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
    const grpc::Status st = stub_->Reset(&ctx, req, &resp);
    EXPECT_TRUE(st.ok() || st.error_code() == grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
    return st;
  }

  // A physics session of paper-env-1, reset once, now busy with a second reset on `slow` (a
  // physics reset — world, settling, camera, EM fit — takes a few hundred ms; it is waited for
  // to start, not guessed with a sleep: a loaded machine starts the thread late). "" if it
  // never started (`slow` then joined).
  std::string BusyPhysicsSession(std::thread& slow) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_scenario_name("paper-env-1");
    req.set_fidelity(v1::PHYSICS);
    v1::CreateSessionResponse created;
    if (!stub_->CreateSession(&ctx, req, &created).ok()) return "";
    const std::string id = created.session_id();
    if (!Reset(id).ok()) return "";
    slow = std::thread([this, id] { EXPECT_TRUE(Reset(id).ok()); });
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!service_->SessionBusy(id) && std::chrono::steady_clock::now() < give_up) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    if (service_->SessionBusy(id)) return id;
    slow.join();
    return "";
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
  int port_ = 0;
};

// Env i's slice of a batched tensor, as bytes.
std::string Slice(const v1::Tensor& t, int i, int num_envs) {
  const size_t bytes = t.data().size() / static_cast<size_t>(num_envs);
  return t.data().substr(static_cast<size_t>(i) * bytes, bytes);
}
template <typename T>
T At(const v1::Tensor& t, int i) {
  T v;
  std::memcpy(&v, t.data().data() + static_cast<size_t>(i) * sizeof(T), sizeof(T));
  return v;
}
std::string Bytes(const std::vector<float>& v) { return {reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)}; }

TEST_F(EnvServerTest, EpisodeOverTheWireMatchesTheSpec) {
  Start();
  const std::string id = Create();
  ASSERT_TRUE(Reset(id).ok());
  v1::StepResponse resp;
  ASSERT_TRUE(Step(id, {4}, &resp).ok());
  const v1::Results& r = resp.results();
  EXPECT_EQ(r.num_envs(), 1);
  EXPECT_EQ(r.class_probs().dtype(), "float32");
  EXPECT_EQ(std::vector<int64_t>(r.class_probs().shape().begin(), r.class_probs().shape().end()),
            (std::vector<int64_t>{1, 135, 3}));
  EXPECT_EQ(r.class_probs().data().size(), 135u * 3u * 4u);
  EXPECT_EQ(At<int32_t>(r.tool_cell(), 0), 4);
  EXPECT_EQ(r.cell_transitions().data().size(), 9u * 4u);
  EXPECT_EQ(r.action_mask().data().size(), 136u);
  EXPECT_EQ(At<uint8_t>(r.reset(), 0), 0);
  EXPECT_EQ(At<int32_t>(r.actions_taken(), 0), 1);
  EXPECT_FALSE(r.has_image()) << "grid sessions send no images";
}

// A vector session's env i is the local env reset with seed + i, stepped with action i, to
// the byte, whichever pool thread stepped it.
TEST_F(EnvServerTest, VectorSessionEnvsAreTheLocalEnvsWithTheirSeeds) {
  EnvServerOptions opt;
  opt.worker_threads = 3;
  Start(opt);
  constexpr int kEnvs = 150;  // more than one pool chunk
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.set_scenario_name("paper-env-1");
  req.set_fidelity(v1::GRID);
  req.set_num_envs(kEnvs);
  req.set_seed(40);
  v1::CreateSessionResponse created;
  ASSERT_TRUE(stub_->CreateSession(&ctx, req, &created).ok());
  ASSERT_TRUE(Reset(created.session_id()).ok());
  std::vector<int> actions;
  for (int i = 0; i < kEnvs; ++i) actions.push_back((i * 7) % 135);
  v1::StepResponse resp;
  ASSERT_TRUE(Step(created.session_id(), actions, &resp).ok());
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  for (int i : {0, 1, 63, 64, 100, kEnvs - 1}) {
    SCOPED_TRACE(i);
    env::GridEnv local(scenario);
    local.Reset(40 + static_cast<uint64_t>(i));
    const core::StepResult& l = local.Step({actions[static_cast<size_t>(i)]});
    EXPECT_EQ(Slice(resp.results().class_probs(), i, kEnvs), Bytes(l.observation.class_probs));
    EXPECT_EQ(At<double>(resp.results().reward(), i), l.reward);
    EXPECT_EQ(At<int32_t>(resp.results().tool_cell(), i), actions[static_cast<size_t>(i)]);
  }
}

TEST_F(EnvServerTest, MalformedRequestsGetTheirStatusAndTheServerStaysHealthy) {
  ServeOptions serve = Loopback();
  serve.max_message_mb = 1;
  EnvServerOptions options;
  options.max_reply_bytes = 1 << 20;
  Start(options, serve);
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
  // a 100 kB id: the status message stays small (it travels in gRPC's metadata)
  cases.push_back({"huge session id", Step(std::string(100000, 'x'), {0}), grpc::StatusCode::NOT_FOUND, "... (100002 bytes)"});
  cases.push_back({"wrong action count", Step(id, {0}), grpc::StatusCode::INVALID_ARGUMENT, "must have one per env: 2"});
  cases.push_back({"action out of range", Step(id, {0, 136}), grpc::StatusCode::INVALID_ARGUMENT, "actions[1] = 136"});
  cases.push_back({"negative action", Step(id, {-1, 0}), grpc::StatusCode::INVALID_ARGUMENT, "actions[0] = -1"});
  // an unknown fidelity was served as physics in the server's own process, outside the workers
  for (int fidelity : {7, -1}) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_fidelity(static_cast<v1::Fidelity>(fidelity));
    v1::CreateSessionResponse resp;
    cases.push_back({"unknown fidelity", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT,
                     "fidelity = " + std::to_string(fidelity)});
  }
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
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_fidelity(v1::GRID);
    req.set_send_images(true);
    v1::CreateSessionResponse resp;
    cases.push_back({"images from a grid env", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT,
                     "fidelity GRID has no camera"});
  }
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_observation_mode("x-ray");
    v1::CreateSessionResponse resp;
    cases.push_back({"unknown observation mode", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT,
                     "observation_mode = x-ray"});
  }
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_fidelity(v1::GRID);
    req.set_num_envs(1000);  // 1000 x 1.9 KB replies: over the 1 MiB limit
    v1::CreateSessionResponse resp;
    cases.push_back({"replies too large", stub_->CreateSession(&ctx, req, &resp), grpc::StatusCode::INVALID_ARGUMENT,
                     "num_envs = 1000: gives replies of"});
  }
  // an oversized request (the server is started with a 1 MiB limit below)
  cases.push_back({"oversized request", Step(id, std::vector<int>(600000, 100000)), grpc::StatusCode::RESOURCE_EXHAUSTED, ""});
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

// Admission: a session is costed from its request before anything is built, against the
// server's memory budget across live sessions and its CPU limit per step.
TEST_F(EnvServerTest, SessionsThatTheServerCannotAffordAreRefusedBeforeAnythingIsBuilt) {
  const core::Scenario paper = core::LoadScenario("paper-env-1");
  const SessionCost grid100 = EstimateCost(paper, v1::GRID, 100, false);
  EnvServerOptions options;
  options.memory_budget_bytes = grid100.memory_bytes * 5 / 2;  // two such sessions, not three
  options.max_step_cpu_s = 1.0;
  Start(options);
  auto create = [&](v1::Fidelity fidelity, int envs, const core::Scenario* inline_scenario, std::string* id) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    if (inline_scenario) *req.mutable_scenario() = *inline_scenario; else req.set_scenario_name("paper-env-1");
    req.set_fidelity(fidelity);
    req.set_num_envs(envs);
    v1::CreateSessionResponse resp;
    const grpc::Status st = stub_->CreateSession(&ctx, req, &resp);
    if (id) *id = resp.session_id();
    return st;
  };
  std::string a, b;
  ASSERT_TRUE(create(v1::GRID, 100, nullptr, &a).ok());
  ASSERT_TRUE(create(v1::GRID, 100, nullptr, &b).ok());
  EXPECT_EQ(service_->reserved_bytes(), 2 * grid100.memory_bytes);
  const grpc::Status full = create(v1::GRID, 100, nullptr, nullptr);
  EXPECT_EQ(full.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << full.error_message();
  EXPECT_NE(full.error_message().find("memory: this session needs about"), std::string::npos) << full.error_message();
  EXPECT_NE(full.error_message().find("budget left"), std::string::npos) << full.error_message();
  {
    grpc::ClientContext ctx;
    v1::SessionRequest req;
    req.set_session_id(a);
    v1::CloseSessionResponse resp;
    ASSERT_TRUE(stub_->CloseSession(&ctx, req, &resp).ok());
  }
  EXPECT_EQ(service_->reserved_bytes(), grid100.memory_bytes) << "closing released the reservation";
  EXPECT_TRUE(create(v1::GRID, 100, nullptr, nullptr).ok()) << "room again";
  // never affordable: more than the whole budget, or a step over the CPU limit
  const grpc::Status huge = create(v1::PHYSICS, 64, nullptr, nullptr);
  EXPECT_EQ(huge.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << huge.error_message();
  EXPECT_TRUE(huge.error_message().find("CPU seconds, more than the server's limit of 1.0 s") != std::string::npos)
      << huge.error_message();
  const grpc::Status big = create(v1::PHYSICS, 8, nullptr, nullptr);
  EXPECT_EQ(big.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << big.error_message();
  EXPECT_NE(big.error_message().find("physics env(s) of"), std::string::npos) << big.error_message();
  EXPECT_NE(big.error_message().find("more than the server's whole budget"), std::string::npos) << big.error_message();
  // inline scenarios name only the server's robot files, and hold what it can simulate
  core::Scenario hostile = paper;
  hostile.set_name("hostile");
  hostile.mutable_arm()->set_urdf("/dev/zero");
  grpc::Status st = create(v1::PHYSICS, 1, &hostile, nullptr);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("arm.urdf = \"/dev/zero\": must be relative"), std::string::npos) << st.error_message();
  hostile.mutable_arm()->set_urdf("scenarios/paper-env-1.textproto");
  st = create(v1::PHYSICS, 1, &hostile, nullptr);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("must be one of the server's robot files: robots/cleanarena_arm.urdf"), std::string::npos)
      << st.error_message();
  hostile = paper;
  hostile.set_name("hostile");
  for (auto& cluster : *hostile.mutable_debris()) cluster.set_count(5000);
  st = create(v1::PHYSICS, 1, &hostile, nullptr);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("must be at most 5000 debris bodies in all"), std::string::npos) << st.error_message();
  EXPECT_TRUE(Healthy());
  EXPECT_EQ(service_->num_sessions(), 2);
}

// Every field of an inline scenario, set to hostile values (extremes, NaN, infinities, empty
// and oversized strings, paths): each request is refused with INVALID_ARGUMENT naming the
// field or served (and then steps), never a crash, a hang or another status, and the server
// stays healthy through all of them. The reliability suite (CLEANARENA_HOSTILE_PHYSICS=1) also
// builds, resets and steps every accepted one as a physics session (minutes).
TEST_F(EnvServerTest, EveryScenarioFieldAtHostileValuesIsRefusedOrServed) {
  Start();
  using google::protobuf::FieldDescriptor;
  using google::protobuf::Message;
  const core::Scenario base = core::LoadScenario("paper-env-1");
  struct Mutation {
    std::string what;
    std::function<void(Message&)> apply;
  };
  std::vector<Mutation> mutations;
  // walk the schema: every scalar field of every message reachable from Scenario (the first
  // element of repeated fields, which paper-env-1 has where it matters)
  std::function<void(const std::string&, const google::protobuf::Descriptor*, std::function<Message*(Message&)>)> walk;
  walk = [&](const std::string& prefix, const google::protobuf::Descriptor* d, std::function<Message*(Message&)> reach) {
    for (int i = 0; i < d->field_count(); ++i) {
      const FieldDescriptor* f = d->field(i);
      const std::string name = prefix + f->name();
      if (f->type() == FieldDescriptor::TYPE_MESSAGE) {
        if (prefix.size() > 60) continue;
        walk(name + ".", f->message_type(), [reach, f](Message& m) -> Message* {
          Message* parent = reach(m);
          if (!parent) return nullptr;
          const auto* r = parent->GetReflection();
          if (f->is_repeated()) return r->FieldSize(*parent, f) ? r->MutableRepeatedMessage(parent, f, 0) : nullptr;
          return r->MutableMessage(parent, f);
        });
        continue;
      }
      auto set = [reach, f](auto value) {
        return [reach, f, value](Message& m) {
          Message* target = reach(m);
          if (!target) return;
          const auto* r = target->GetReflection();
          using V = decltype(value);
          if constexpr (std::is_same_v<V, double>) {
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) {
              f->is_repeated() ? (r->FieldSize(*target, f) ? r->SetRepeatedDouble(target, f, 0, value) : r->AddDouble(target, f, value))
                               : r->SetDouble(target, f, value);
            } else if (f->cpp_type() == FieldDescriptor::CPPTYPE_FLOAT) {
              f->is_repeated() ? (r->FieldSize(*target, f) ? r->SetRepeatedFloat(target, f, 0, static_cast<float>(value))
                                                           : r->AddFloat(target, f, static_cast<float>(value)))
                               : r->SetFloat(target, f, static_cast<float>(value));
            }
          } else if constexpr (std::is_same_v<V, int64_t>) {
            if (f->is_repeated()) return;
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_INT32) r->SetInt32(target, f, static_cast<int32_t>(value));
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_INT64) r->SetInt64(target, f, value);
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_UINT32) r->SetUInt32(target, f, static_cast<uint32_t>(value));
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_UINT64) r->SetUInt64(target, f, static_cast<uint64_t>(value));
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_ENUM) r->SetEnumValue(target, f, static_cast<int>(value));
            if (f->cpp_type() == FieldDescriptor::CPPTYPE_BOOL) r->SetBool(target, f, value != 0);
          } else {
            if (f->cpp_type() != FieldDescriptor::CPPTYPE_STRING || f->is_repeated()) return;
            r->SetString(target, f, value);
          }
        };
      };
      switch (f->cpp_type()) {
        case FieldDescriptor::CPPTYPE_DOUBLE:
        case FieldDescriptor::CPPTYPE_FLOAT:
          for (double v : {-1.0, 0.0, 1e-300, 1e9, -1e9, std::nan(""), HUGE_VAL, -HUGE_VAL}) {
            mutations.push_back({name + " = " + std::to_string(v), set(v)});
          }
          break;
        case FieldDescriptor::CPPTYPE_STRING:
          for (std::string v : {std::string(), std::string(100000, 'x'), std::string("../../../../etc/passwd"),
                                std::string("/dev/zero"), std::string("\0\xff", 2)}) {
            mutations.push_back({name + " = (" + std::to_string(v.size()) + " bytes)", set(v)});
          }
          break;
        default:
          for (int64_t v : {int64_t{-1}, int64_t{0}, int64_t{1} << 31, int64_t{-2147483647} - 1, int64_t{2147483647}, int64_t{99}}) {
            mutations.push_back({name + " = " + std::to_string(v), set(v)});
          }
          break;
      }
    }
  };
  walk("", core::Scenario::descriptor(), [](Message& m) { return &m; });
  ASSERT_GE(mutations.size(), 200u);
  const bool physics = std::getenv("CLEANARENA_HOSTILE_PHYSICS") != nullptr;
  int refused = 0, served = 0, physics_served = 0, physics_refused = 0, physics_unusable = 0;
  auto close = [&](const std::string& id) {
    grpc::ClientContext ctx;
    v1::SessionRequest req;
    req.set_session_id(id);
    v1::CloseSessionResponse resp;
    return stub_->CloseSession(&ctx, req, &resp);
  };
  for (const Mutation& m : mutations) {
    SCOPED_TRACE(m.what);
    core::Scenario s = base;
    m.apply(s);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::CreateSessionRequest req;
    *req.mutable_scenario() = s;
    req.set_fidelity(v1::GRID);
    v1::CreateSessionResponse resp;
    const grpc::Status st = stub_->CreateSession(&ctx, req, &resp);
    if (st.ok()) {
      ++served;
      EXPECT_TRUE(Reset(resp.session_id()).ok());
      EXPECT_TRUE(Step(resp.session_id(), {0}).ok());
      EXPECT_TRUE(close(resp.session_id()).ok());
      if (physics) {
        grpc::ClientContext pctx;
        pctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
        req.set_fidelity(v1::PHYSICS);
        v1::CreateSessionResponse presp;
        const grpc::Status pst = stub_->CreateSession(&pctx, req, &presp);
        if (pst.ok()) {
          ++physics_served;
          // in range yet unusable (a camera that sees no table, a retract point the arm cannot
          // reach): the reset says so (FAILED_PRECONDITION, Reset's own check), the server stays up
          if (Reset(presp.session_id()).ok()) {
            EXPECT_TRUE(Step(presp.session_id(), {0}).ok());
          } else {
            ++physics_unusable;
          }
          EXPECT_TRUE(close(presp.session_id()).ok());
        } else {
          ++physics_refused;
          EXPECT_EQ(pst.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << pst.error_message();
        }
      }
    } else {
      ++refused;
      EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
      EXPECT_FALSE(st.error_message().empty());
    }
  }
  std::printf("hostile scenario fields: %zu requests, %d refused, %d served", mutations.size(), refused, served);
  if (physics) {
    std::printf("; as physics sessions: %d served (%d of them refused at Reset), %d refused", physics_served,
                physics_unusable, physics_refused);
  }
  std::printf("\n");
  EXPECT_GT(refused, static_cast<int>(mutations.size()) / 2);
  EXPECT_TRUE(Healthy());
  EXPECT_EQ(service_->num_sessions(), 0);
}

TEST(AdmissionTest, ReservationsAddUpAndAreReleasedWithTheirLastToken) {
  Admission admission(1000, 10.0);
  SessionCost cost;
  cost.memory_bytes = 400;
  cost.step_cpu_s = 1.0;
  std::shared_ptr<void> a, b, c;
  ASSERT_TRUE(admission.Reserve(cost, &a).ok());
  ASSERT_TRUE(admission.Reserve(cost, &b).ok());
  EXPECT_EQ(admission.reserved_bytes(), 800);
  EXPECT_EQ(admission.Reserve(cost, &c).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(c, nullptr);
  std::shared_ptr<void> copy = a;
  a.reset();
  EXPECT_EQ(admission.reserved_bytes(), 800) << "a copy still holds it";
  copy.reset();
  EXPECT_EQ(admission.reserved_bytes(), 400);
  cost.memory_bytes = 1001;
  EXPECT_EQ(admission.Reserve(cost, &c).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  cost.memory_bytes = 1;
  cost.step_cpu_s = 11.0;
  EXPECT_EQ(admission.Reserve(cost, &c).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST(AdmissionTest, TheCostGrowsWithEnvsPixelsAndBodies) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  const SessionCost one = EstimateCost(s, v1::PHYSICS, 1, false);
  EXPECT_EQ(EstimateCost(s, v1::PHYSICS, 4, false).memory_bytes - 2 * EstimateCost(s, v1::PHYSICS, 4, false).reply_bytes,
            4 * (one.memory_bytes - 2 * one.reply_bytes));
  s.mutable_debris(0)->set_count(s.debris(0).count() + 100);
  EXPECT_EQ(EstimateCost(s, v1::PHYSICS, 1, false).memory_bytes - one.memory_bytes, 100 * (80 << 10));
  s.mutable_camera()->set_width_px(s.camera().width_px() * 2);
  EXPECT_GT(EstimateCost(s, v1::PHYSICS, 1, true).reply_bytes, one.reply_bytes + 3 * 640 * 480);
  EXPECT_LT(EstimateCost(s, v1::GRID, 1, false).memory_bytes, one.memory_bytes / 100);
  // a pile's bumps: a KiB each, and each body costs more among close bumps
  core::Scenario piled = core::LoadScenario("paper-env-1");
  piled.mutable_table()->mutable_pile()->set_height_m(0.002);
  piled.mutable_table()->mutable_pile()->set_spacing_m(0.003);  // 110 x 170 bumps
  const SessionCost pile = EstimateCost(piled, v1::PHYSICS, 1, false);
  EXPECT_EQ(pile.memory_bytes - one.memory_bytes, 110 * 170 * 1024);
  EXPECT_NEAR(pile.step_cpu_s - one.step_cpu_s, 8 * 1e-4 * 52, 1e-12);  // 9x the per-body term at 3 mm
  EXPECT_NE(pile.breakdown.find("a pile of 18700 bumps"), std::string::npos) << pile.breakdown;
  // a GridEnv keeps two bytes per pixel (the stains' image and the episode's), and re-reads
  // them all each step with EVERY_CELL: 40 000 cells of 1000 pixels hold 80 MB an env and take
  // ~0.1 s a Reset (10 000 cells of 1000 pixels measured 14 MB of resident memory over a
  // paper-env-1 run's, 4 MB before the stains' image was kept)
  core::Scenario grid = core::LoadScenario("paper-env-1");
  const SessionCost small = EstimateCost(grid, v1::GRID, 1, false);
  grid.mutable_grid_fidelity()->set_pixels_per_cell(1000);
  // two bytes per pixel, and 96 bytes per pixel count for each of its three binomial samplers
  // (the noise's; the bean row's first two stages of three)
  EXPECT_EQ(EstimateCost(grid, v1::GRID, 1, false).memory_bytes - small.memory_bytes, 2 * 135 * 900 + 3 * 96 * 900);
  grid.mutable_grid()->set_rows(200);
  grid.mutable_grid()->set_cols(200);
  const SessionCost huge = EstimateCost(grid, v1::GRID, 10, false);
  EXPECT_GT(huge.memory_bytes, 10 * 80'000'000LL);
  EXPECT_GT(huge.step_cpu_s, 10 * 0.1);
  grid.mutable_grid_fidelity()->set_reobserve(v1::GridFidelity::ACTED_CELL);
  EXPECT_LT(EstimateCost(grid, v1::GRID, 10, false).step_cpu_s, huge.step_cpu_s * 1.01) << "the Reset still counts";
}

TEST_F(EnvServerTest, SessionLimitsReapingAndAutoreset) {
  EnvServerOptions opt;
  opt.max_sessions = 2;
  opt.idle_timeout = std::chrono::seconds(0);
  opt.reaper_period = std::chrono::milliseconds(0);  // this test reaps, not a thread at its own time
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
  EXPECT_EQ(At<uint8_t>(r.results().terminated(), 0), 1);
  ASSERT_TRUE(Step(id, {3}, &r).ok());
  EXPECT_EQ(At<uint8_t>(r.results().reset(), 0), 1) << "NEXT_STEP: the step after the end is the reset";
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
    EXPECT_EQ(At<int32_t>(resp.results().tool_cell(), 0), replies % 135);
    ++replies;
  }
  EXPECT_EQ(replies, 20);
  EXPECT_TRUE(stream->Finish().ok());
}

// Recording a session (CreateSessionRequest.record): refused where the operator gave no
// directory; else every finished episode of every env is recorded under the session's own
// directory (a reset cutting one short records nothing of it), assembled into the session's
// dataset when it closes, and replays bit-equal.
TEST_F(EnvServerTest, ARecordedSessionsEpisodesReplayBitEqual) {
  Start();
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_fidelity(v1::GRID);
    req.set_record(true);
    v1::CreateSessionResponse resp;
    const grpc::Status st = stub_->CreateSession(&ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(st.error_message().find("--record-dir"), std::string::npos) << st.error_message();
  }
  server_->Shutdown();
  const std::string dir = ::testing::TempDir() + "/server_record";
  std::filesystem::remove_all(dir);
  EnvServerOptions options;
  options.record_dir = dir;
  Start(options);
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.set_scenario_name("paper-env-1");
  req.set_fidelity(v1::GRID);
  req.set_num_envs(2);
  req.set_seed(40);
  req.set_autoreset(v1::SAME_STEP);
  req.set_record(true);
  v1::CreateSessionResponse created;
  ASSERT_TRUE(stub_->CreateSession(&ctx, req, &created).ok());
  const std::string id = created.session_id();
  ASSERT_TRUE(Reset(id).ok());
  // env 0 cleans 3 cells and stops (an episode); env 1 cleans 4 and is reset before it ends
  for (int t = 0; t < 4; ++t) ASSERT_TRUE(Step(id, {t < 3 ? 10 + t : 135, 20 + t}).ok());
  ASSERT_TRUE(Reset(id).ok());
  ASSERT_TRUE(Step(id, {135, 135}).ok());  // both stop: two more episodes
  grpc::ClientContext close_ctx;
  v1::SessionRequest close;
  close.set_session_id(id);
  v1::CloseSessionResponse closed;
  ASSERT_TRUE(stub_->CloseSession(&close_ctx, close, &closed).ok());
  for (int i = 0; i < 100 && !std::filesystem::exists(dir + "/" + id + "/dataset.hdf5"); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the session goes with its last request
  }
  const std::string dataset = dir + "/" + id + "/dataset.hdf5";
  ASSERT_TRUE(std::filesystem::exists(dataset));
  const record::Recording rec = record::OpenRecording(dataset);
  ASSERT_EQ(rec.demos.size(), 3u) << "env 0's two episodes and env 1's second; not the one cut short";
  std::vector<size_t> lengths;
  for (const std::string& demo : rec.demos) {
    const record::Trace t = record::ReadDemo(dataset, demo);
    lengths.push_back(t.steps());
    env::GridEnv local(core::LoadScenario("paper-env-1"));
    const record::ReplayResult r = record::Replay(local, t);
    EXPECT_TRUE(r.equal) << demo << ": step " << r.step << " " << r.field << ": " << r.detail;
  }
  std::sort(lengths.begin(), lengths.end());
  EXPECT_EQ(lengths, (std::vector<size_t>{1, 1, 4}));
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

// A physics vector session steps its envs on worker threads, each env with its own renderer,
// and sends the camera frames it perceived when asked.
TEST_F(EnvServerTest, PhysicsVectorSessionStepsInParallelAndSendsImages) {
  Start();
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.set_scenario_name("paper-env-1");
  req.set_fidelity(v1::PHYSICS);
  req.set_num_envs(2);
  req.set_send_images(true);
  v1::CreateSessionResponse resp;
  ASSERT_TRUE(stub_->CreateSession(&ctx, req, &resp).ok());
  EXPECT_EQ(std::vector<int64_t>(resp.spec().image().shape().begin(), resp.spec().image().shape().end()),
            (std::vector<int64_t>{480, 640, 3}));
  ASSERT_TRUE(Reset(resp.session_id()).ok());
  v1::StepResponse a, b;
  ASSERT_TRUE(Step(resp.session_id(), {60, 61}, &a).ok());
  ASSERT_TRUE(Step(resp.session_id(), {74, 74}, &b).ok());
  const v1::Results& r = b.results();
  ASSERT_EQ(r.num_envs(), 2);
  EXPECT_EQ(At<int32_t>(r.tool_cell(), 0), 74);
  EXPECT_EQ(At<int32_t>(r.tool_cell(), 1), 74);
  EXPECT_LT(At<double>(r.privileged_dirt_fraction(), 0), 1.0);
  ASSERT_EQ(r.image().data().size(), 2u * 480u * 640u * 3u);
  EXPECT_EQ(r.image().dtype(), "uint8");
  // a real picture: the table and its surroundings, not a blank frame; env 0 and 1 differ (seeds)
  const std::string img0 = Slice(r.image(), 0, 2), img1 = Slice(r.image(), 1, 2);
  EXPECT_GT(std::set<char>(img0.begin(), img0.end()).size(), 50u);
  EXPECT_NE(img0, img1);
}

// A call queued behind a long one of the same session whose client cancels it meanwhile is not
// run (the server asks whether the client is still there only after such a wait).
TEST_F(EnvServerTest, ACallCancelledWhileWaitingForTheSessionIsNotRun) {
  Start();
  std::thread slow;
  const std::string id = BusyPhysicsSession(slow);
  ASSERT_FALSE(id.empty()) << "the slow reset never started";
  grpc::ClientContext cancelled;
  v1::StepRequest step;
  step.set_session_id(id);
  step.add_actions(60);
  grpc::StatusCode code = grpc::StatusCode::OK;
  std::thread waiting([&] {
    v1::StepResponse ignored;
    code = stub_->Step(&cancelled, step, &ignored).error_code();
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  cancelled.TryCancel();
  waiting.join();
  EXPECT_EQ(code, grpc::StatusCode::CANCELLED);
  ASSERT_TRUE(service_->SessionBusy(id)) << "the reset ended before the cancel: the step did not wait";
  slow.join();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the server's handler saw the cancel
  v1::StepResponse r;
  ASSERT_TRUE(Step(id, {61}, &r).ok());
  EXPECT_EQ(At<int32_t>(r.results().actions_taken(), 0), 1) << "the cancelled step ran";
}

// A call queued behind a long one of the same session is not run once its deadline has passed.
TEST_F(EnvServerTest, ACallThatMissesItsDeadlineWaitingForTheSessionIsNotRun) {
  Start();
  std::thread slow;
  const std::string id = BusyPhysicsSession(slow);
  ASSERT_FALSE(id.empty()) << "the slow reset never started";
  grpc::ClientContext hurried;
  hurried.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(50));
  v1::StepRequest step;
  step.set_session_id(id);
  step.add_actions(60);
  v1::StepResponse ignored;
  EXPECT_EQ(stub_->Step(&hurried, step, &ignored).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  slow.join();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the server saw the deadline pass
  v1::StepResponse r;
  ASSERT_TRUE(Step(id, {61}, &r).ok());
  EXPECT_EQ(At<int32_t>(r.results().actions_taken(), 0), 1) << "the hurried step never ran";
}

// A client that gives up while its session is built (found by fuzz/env_service_fuzzer: its
// reservation stayed, and the session it would never close was registered once built) leaves
// nothing behind.
TEST_F(EnvServerTest, ASessionWhoseClientGaveUpWhileItWasBuiltIsNotKept) {
  Start();
  grpc::ClientContext ctx;
  // well inside the 4 builds: 300 ms gave an unloaded machine time to finish them, and the
  // session was kept (a flaky failure)
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(100));
  v1::CreateSessionRequest req;
  req.set_scenario_name("paper-env-1");
  req.set_fidelity(v1::PHYSICS);  // a few hundred ms per env to build
  req.set_num_envs(4);
  v1::CreateSessionResponse created;
  EXPECT_EQ(stub_->CreateSession(&ctx, req, &created).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  // the handler goes on until it sees the client gone: wait for its end (its reservation)
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (service_->reserved_bytes() > 0 && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // a session registered late would show now
  EXPECT_EQ(service_->reserved_bytes(), 0);
  EXPECT_EQ(service_->num_sessions(), 0);
  EXPECT_TRUE(Healthy());
}

// class_probs in float16 and uint8: the same observation within the encoding's rounding, rows
// of uint8 summing to exactly 255, a half / a quarter of the bytes; the rest of the reply (the
// server's own computation) unchanged; RemoteEnv decodes them; an unknown encoding is refused.
TEST_F(EnvServerTest, CompactEncodingsCarryTheSameObservation) {
  Start();
  auto create = [&](const std::string& encoding, v1::CreateSessionResponse* out) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_scenario_name("paper-env-1");
    req.set_fidelity(v1::GRID);
    req.set_num_envs(4);
    req.set_seed(11);
    req.set_probs_encoding(encoding);
    return stub_->CreateSession(&ctx, req, out);
  };
  std::map<std::string, v1::StepResponse> replies;
  for (const std::string encoding : {"float32", "float16", "uint8"}) {
    v1::CreateSessionResponse created;
    ASSERT_TRUE(create(encoding, &created).ok()) << encoding;
    EXPECT_EQ(created.spec().class_probs_encoding(), encoding);
    Reset(created.session_id());
    ASSERT_TRUE(Step(created.session_id(), {3, 17, 60, 100}, &replies[encoding]).ok()) << encoding;
  }
  const v1::Results& f32 = replies["float32"].results();
  const size_t values = f32.class_probs().data().size() / sizeof(float);
  const int64_t k = f32.class_probs().shape(2);
  EXPECT_EQ(replies["float16"].results().class_probs().data().size(), values * 2);
  EXPECT_EQ(replies["uint8"].results().class_probs().data().size(), values);
  std::vector<float> want(values), half(values), fixed(values);
  DecodeProbs(ProbsEncoding::kFloat32, f32.class_probs().data().data(), values / static_cast<size_t>(k), static_cast<size_t>(k), want.data());
  DecodeProbs(ProbsEncoding::kFloat16, replies["float16"].results().class_probs().data().data(), values / static_cast<size_t>(k),
              static_cast<size_t>(k), half.data());
  DecodeProbs(ProbsEncoding::kUint8, replies["uint8"].results().class_probs().data().data(), values / static_cast<size_t>(k),
              static_cast<size_t>(k), fixed.data());
  const auto* q = reinterpret_cast<const uint8_t*>(replies["uint8"].results().class_probs().data().data());
  for (size_t i = 0; i < values; ++i) {
    EXPECT_LE(std::abs(half[i] - want[i]), std::ldexp(1.0f, -12));
    EXPECT_LT(std::abs(fixed[i] - want[i]), 1.0f / 255 + 1e-6f);
  }
  for (size_t row = 0; row < values / static_cast<size_t>(k); ++row) {
    int units = 0;
    for (int64_t j = 0; j < k; ++j) units += q[row * static_cast<size_t>(k) + static_cast<size_t>(j)];
    ASSERT_EQ(units, 255) << "row " << row;
  }
  for (const auto& [encoding, r] : replies) {
    EXPECT_EQ(r.results().reward().data(), f32.reward().data()) << encoding;
    EXPECT_EQ(r.results().cell_transitions().data(), f32.cell_transitions().data()) << encoding;
  }
  v1::CreateSessionResponse refused;
  const grpc::Status bad = create("int4", &refused);
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad.error_message().find("probs_encoding"), std::string::npos) << bad.error_message();
  // RemoteEnv: uint8 decoded to the local env's observation within 1/255
  RemoteOptions o;
  o.probs_encoding = "uint8";
  auto remote = std::make_shared<Remote>(address(), o);
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  RemoteEnv there(remote, scenario, "grid");
  env::GridEnv here(scenario);
  const core::StepResult& a = there.Reset(5);
  const core::StepResult& b = here.Reset(5);
  ASSERT_EQ(a.observation.class_probs.size(), b.observation.class_probs.size());
  for (size_t i = 0; i < a.observation.class_probs.size(); ++i) {
    EXPECT_LT(std::abs(a.observation.class_probs[i] - b.observation.class_probs[i]), 1.0f / 255 + 1e-6f);
  }
}

// The same agent on a RemoteEnv and on the local env: the same episode, bit for bit.
TEST_F(EnvServerTest, RemoteEnvRunsTheSameEpisodeAsTheLocalEnv) {
  Start();
  const auto remote = std::make_shared<Remote>(address());
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  RemoteEnv env(remote, scenario, "grid");
  env::GridEnv local(scenario);
  agents::TransitionLearner a, b;
  const agents::EpisodeRecord r = agents::RunEpisode(env, a, 7), l = agents::RunEpisode(local, b, 7);
  EXPECT_EQ(r.actions, l.actions);
  EXPECT_EQ(r.dirt_fraction, l.dirt_fraction);
  EXPECT_EQ(r.total_reward, l.total_reward);
  EXPECT_EQ(env.spec().num_cells(), 135);
  core::Scenario bad = scenario;
  bad.mutable_grid()->set_rows(0);
  EXPECT_THROW(RemoteEnv(remote, bad, "grid"), std::invalid_argument);
}

// A physics session asked for images hands each observation's camera frame on (what records
// and videos of remote episodes are made of); one not asked sends none, and GridEnv never.
TEST_F(EnvServerTest, RemoteEnvHandsOnTheSessionsCameraFrames) {
  Start();
  server::RemoteOptions with_images;
  with_images.send_images = true;
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  RemoteEnv framed(std::make_shared<Remote>(address(), with_images), scenario, "physics");
  const core::StepResult& first = framed.Reset(3);
  EXPECT_EQ(first.observation.rgb.width, scenario.camera().width_px());
  EXPECT_EQ(first.observation.rgb.height, scenario.camera().height_px());
  EXPECT_EQ(first.observation.rgb.data.size(), static_cast<size_t>(640 * 480 * 3));
  EXPECT_EQ(framed.Step({40}).observation.rgb.width, 640);
  RemoteEnv plain(std::make_shared<Remote>(address()), scenario, "physics");
  EXPECT_TRUE(plain.Reset(3).observation.rgb.data.empty());
  RemoteEnv grid(std::make_shared<Remote>(address(), with_images), scenario, "grid");
  EXPECT_TRUE(grid.Reset(3).observation.rgb.data.empty()) << "GridEnv has no camera";
}

// A server whose replies break the protocol: RemoteEnv refuses them with a message naming the field.
class BrokenService final : public v1::EnvService::Service {
 public:
  explicit BrokenService(v1::CreateSessionResponse session) : session_(std::move(session)) {}
  grpc::Status CreateSession(grpc::ServerContext*, const v1::CreateSessionRequest*, v1::CreateSessionResponse* r) override {
    *r = session_;
    return grpc::Status::OK;
  }
  grpc::Status Reset(grpc::ServerContext*, const v1::ResetRequest*, v1::ResetResponse* r) override {
    std::lock_guard lock(mutex_);
    *r = reply_;
    return grpc::Status::OK;
  }
  grpc::Status CloseSession(grpc::ServerContext*, const v1::SessionRequest*, v1::CloseSessionResponse*) override {
    return grpc::Status::OK;
  }
  // The reply the next Reset gets. Set on the test's thread, read on a handler's: the call
  // orders the two, but inside gRPC, where ThreadSanitizer cannot see it — the lock it can.
  void SetReply(v1::ResetResponse reply) {
    std::lock_guard lock(mutex_);
    reply_ = std::move(reply);
  }

 private:
  v1::CreateSessionResponse session_;
  std::mutex mutex_;
  v1::ResetResponse reply_;
};

TEST_F(EnvServerTest, RemoteEnvRefusesRepliesThatBreakTheProtocol) {
  Start();  // a real server, for a valid spec and a valid reply to break
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  req.set_fidelity(v1::GRID);
  v1::CreateSessionResponse created;
  ASSERT_TRUE(stub_->CreateSession(&ctx, req, &created).ok());
  grpc::ClientContext rctx;
  v1::ResetRequest reset;
  reset.set_session_id(created.session_id());
  v1::ResetResponse good;
  ASSERT_TRUE(stub_->Reset(&rctx, reset, &good).ok());

  BrokenService broken(created);
  int port = 0;
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&broken);
  const auto broken_server = builder.BuildAndStart();
  RemoteEnv env(std::make_shared<Remote>("127.0.0.1:" + std::to_string(port)), core::LoadScenario("paper-env-1"), "grid");
  struct Case {
    std::string what;
    std::function<void(v1::Results&)> mutate;
    std::string text;
  };
  const std::vector<Case> cases = {
      {"wrong dtype", [](v1::Results& r) { r.mutable_class_probs()->set_dtype("float64"); }, "class_probs is float64"},
      {"wrong size", [](v1::Results& r) { r.mutable_observed()->mutable_data()->resize(7); }, "observed is uint8 of 7 bytes"},
      {"two envs", [](v1::Results& r) { r.set_num_envs(2); }, "returned 2 results, expected 1"},
      {"image of the wrong shape",
       [](v1::Results& r) {
         v1::Tensor* t = r.mutable_image();
         t->set_dtype("uint8");
         for (int64_t d : {1, 2, 2, 4}) t->add_shape(d);
         t->set_data(std::string(16, '\0'));
       },
       "image is uint8 [1, 2, 2, 4] of 16 bytes"},
      {"tool outside the grid",
       [](v1::Results& r) {
         const int32_t bad = 135;
         r.mutable_tool_cell()->set_data(std::string(reinterpret_cast<const char*>(&bad), 4));
       },
       "tool_cell = 135 outside the grid"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    v1::ResetResponse reply = good;
    c.mutate(*reply.mutable_results());
    broken.SetReply(std::move(reply));
    try {
      env.Reset(1);
      ADD_FAILURE() << "accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(c.text), std::string::npos) << e.what();
    }
  }
  broken.SetReply(good);
  EXPECT_EQ(env.Reset(1).observation.tool_cell, 0) << "an intact reply is taken";
  broken_server->Shutdown();
}

// Sessions spread over two servers by gRPC's round_robin; each session's calls stay on its
// server, so every episode is still the local one.
TEST(RoundRobin, TwoServersBothReceiveSessionsAndEachSessionStaysOnItsServer) {
  EnvServiceImpl a_service{EnvServerOptions{}}, b_service{EnvServerOptions{}};
  ServeOptions serve;
  serve.address = "127.0.0.1:0";
  int a_port = 0, b_port = 0;
  const auto a = StartServer(serve, a_service, &a_port);
  const auto b = StartServer(serve, b_service, &b_port);
  const auto remote = std::make_shared<Remote>("127.0.0.1:" + std::to_string(a_port) + ",127.0.0.1:" + std::to_string(b_port));
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  std::vector<std::unique_ptr<RemoteEnv>> envs;
  std::set<std::string> servers;
  for (int i = 0; i < 6; ++i) {
    envs.push_back(std::make_unique<RemoteEnv>(remote, scenario, "grid"));
    servers.insert(envs.back()->server());
  }
  EXPECT_GE(a_service.num_sessions(), 1);
  EXPECT_GE(b_service.num_sessions(), 1);
  EXPECT_EQ(a_service.num_sessions() + b_service.num_sessions(), 6);
  EXPECT_EQ(servers.size(), 2u);
  for (size_t i = 0; i < envs.size(); ++i) {
    env::GridEnv local(scenario);
    agents::TransitionLearner x, y;
    EXPECT_EQ(agents::RunEpisode(*envs[i], x, i).actions, agents::RunEpisode(local, y, i).actions);
  }
  envs.clear();  // closing them frees their sessions on their servers
  EXPECT_EQ(a_service.num_sessions() + b_service.num_sessions(), 0);
  a->Shutdown();
  b->Shutdown();
  // a listed server that is down: warned about, and the sessions go to the others
  {
    EnvServiceImpl c_service{EnvServerOptions{}};
    int c_port = 0;
    const auto c = StartServer(serve, c_service, &c_port);
    const cleanarena::testing::ExpectLog warning("1 of 2 servers answered within 2 s");
    const auto half = std::make_shared<Remote>("127.0.0.1:" + std::to_string(c_port) + ",127.0.0.1:" + std::to_string(a_port));
    RemoteEnv e1(half, scenario, "grid"), e2(half, scenario, "grid");
    EXPECT_EQ(c_service.num_sessions(), 2);
    c->Shutdown();
  }
  EXPECT_THROW(Remote("127.0.0.1:1,example.org:50051"), std::invalid_argument);
  EXPECT_THROW(Remote("127.0.0.1:1,127.0.0.1:99999"), std::invalid_argument);
  EXPECT_THROW(Remote("127.0.0.1:1,[::1]:2"), std::invalid_argument);
}

// TLS with certificates made for the test: the right CA connects, plaintext and a wrong CA do
// not; with a client CA, only clients with a certificate it signed.
TEST(Tls, ServesTlsToClientsThatTrustItsCertificate) {
  const std::string dir = ::testing::TempDir() + "/cleanarena_tls";
  std::filesystem::create_directories(dir);
  for (const char* name : {"a", "b"}) {
    const std::string cmd = std::string("openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 ") +
                            "-subj /CN=localhost -addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " + dir +
                            "/" + name + ".key -out " + dir + "/" + name + ".crt 2>/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << "openssl (Debian's openssl package) is needed: " << cmd;
  }
  EnvServiceImpl service{EnvServerOptions{}};
  ServeOptions serve;
  serve.address = "127.0.0.1:0";
  serve.tls_cert = core::ReadFile(dir + "/a.crt", "cert");
  serve.tls_key = core::ReadFile(dir + "/a.key", "key");
  int port = 0;
  const auto server = StartServer(serve, service, &port);
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const core::Scenario scenario = core::LoadScenario("paper-env-1");
  RemoteOptions trusted;
  trusted.tls_root_certs = serve.tls_cert;
  trusted.deadline = std::chrono::seconds(5);
  RemoteEnv env(std::make_shared<Remote>(address, trusted), scenario, "grid");
  EXPECT_EQ(env.Reset(3).observation.class_probs.size(), 135u * 3u);
  EXPECT_EQ(service.num_sessions(), 1);

  RemoteOptions plaintext;
  plaintext.deadline = std::chrono::seconds(5);
  EXPECT_THROW(RemoteEnv(std::make_shared<Remote>(address, plaintext), scenario, "grid"), std::runtime_error);
  RemoteOptions wrong_ca = trusted;
  wrong_ca.tls_root_certs = core::ReadFile(dir + "/b.crt", "cert");
  EXPECT_THROW(RemoteEnv(std::make_shared<Remote>(address, wrong_ca), scenario, "grid"), std::runtime_error);
  EXPECT_EQ(service.num_sessions(), 1);
  server->Shutdown();

  ServeOptions half = serve;
  half.tls_key.clear();
  EXPECT_THROW(StartServer(half, service, &port), std::invalid_argument);

  // mutual TLS: the server takes only clients with a certificate its client CA signed (b's)
  ServeOptions mutual = serve;
  mutual.tls_client_ca = core::ReadFile(dir + "/b.crt", "cert");
  const auto mutual_server = StartServer(mutual, service, &port);
  const std::string mutual_address = "127.0.0.1:" + std::to_string(port);
  RemoteOptions with_cert = trusted;
  with_cert.tls_client_cert = core::ReadFile(dir + "/b.crt", "cert");
  with_cert.tls_client_key = core::ReadFile(dir + "/b.key", "key");
  RemoteEnv mutual_env(std::make_shared<Remote>(mutual_address, with_cert), scenario, "grid");
  EXPECT_EQ(mutual_env.Reset(3).observation.class_probs.size(), 135u * 3u);
  EXPECT_THROW(RemoteEnv(std::make_shared<Remote>(mutual_address, trusted), scenario, "grid"), std::runtime_error)
      << "no client certificate";
  mutual_server->Shutdown();
  RemoteOptions key_only = trusted;
  key_only.tls_client_key = with_cert.tls_client_key;
  EXPECT_THROW(Remote(mutual_address, key_only), std::invalid_argument);
}

#if defined(__SANITIZE_THREAD__)
// The suppressions (tests/tsan.supp) hide only reports whose top frame is in an uninstrumented
// library: a race planted in a gRPC handler of ours — every handler runs below libgrpc++'s
// frames — is still reported. Built only under ThreadSanitizer.
class RacyDriver final : public v1::RobotDriver::Service {
 public:
  grpc::Status GetState(grpc::ServerContext*, const v1::GetStateRequest*, v1::DriverState* out) override {
    calls_ = calls_ + 1;  // the planted race: a plain int written by two handler threads
    out->set_time_s(calls_);
    return grpc::Status::OK;
  }

 private:
  int calls_ = 0;
};

void CallRacyHandlerFromTwoThreads() {
  RacyDriver service;
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  const auto server = builder.BuildAndStart();
  auto call = [port] {
    auto stub = v1::RobotDriver::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
    for (int i = 0; i < 200; ++i) {
      grpc::ClientContext ctx;
      v1::DriverState s;
      stub->GetState(&ctx, v1::GetStateRequest(), &s);
    }
  };
  std::thread a(call), b(call);
  a.join();
  b.join();
  server->Shutdown();
}

TEST(TsanCanary, ARaceInAHandlerIsReportedDespiteTheSuppressions) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const char* options = std::getenv("TSAN_OPTIONS");
  // (report_mutex_bugs=0: libGLX unlocks an unlocked mutex at start-up — libglvnd's, loaded with
  // the renderer — and with halt_on_error that report, which no suppression type matches, would
  // end the child before the race; data races are still reported)
  const std::string with_halt = std::string(options ? options : "") + " halt_on_error=1 report_mutex_bugs=0";
  setenv("TSAN_OPTIONS", with_halt.c_str(), 1);  // the death test's child reads it at start
  EXPECT_DEATH(CallRacyHandlerFromTwoThreads(), "ThreadSanitizer: data race.*GetState.*env_server_test.cc");
}
#endif

// Session ids cannot be guessed, and under mutual TLS a session belongs to the certificate
// that created it: another client's calls on it are answered as for an unknown session.
TEST(SessionIds, AreUnguessableAndBelongToTheirCreatorsCertificate) {
  const std::string dir = ::testing::TempDir() + "/cleanarena_owner";
  std::filesystem::create_directories(dir);
  const std::string ec = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes ";
  std::vector<std::string> cmds = {
      "openssl req -x509 " + ec + "-days 2 -subj /CN=localhost -addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
          dir + "/server.key -out " + dir + "/server.crt",
      "openssl req -x509 " + ec + "-days 2 -subj /CN=clients-ca -keyout " + dir + "/ca.key -out " + dir + "/ca.crt"};
  for (const char* who : {"alice", "bob"}) {
    const std::string d = dir + "/" + who;
    cmds.push_back("openssl req -new " + ec + "-subj /CN=" + who + " -keyout " + d + ".key -out " + d + ".csr");
    cmds.push_back("openssl x509 -req -in " + d + ".csr -CA " + dir + "/ca.crt -CAkey " + dir + "/ca.key -CAcreateserial -days 2 -out " +
                   d + ".crt");
  }
  for (const std::string& cmd : cmds) ASSERT_EQ(std::system((cmd + " 2>/dev/null >/dev/null").c_str()), 0) << cmd;
  EnvServiceImpl service{EnvServerOptions{}};
  ServeOptions serve;
  serve.address = "127.0.0.1:0";
  serve.tls_cert = core::ReadFile(dir + "/server.crt", "cert");
  serve.tls_key = core::ReadFile(dir + "/server.key", "key");
  serve.tls_client_ca = core::ReadFile(dir + "/ca.crt", "cert");
  int port = 0;
  const auto server = StartServer(serve, service, &port);
  auto stub = [&](const char* who) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = serve.tls_cert;
    ssl.pem_cert_chain = core::ReadFile(dir + "/" + who + ".crt", "cert");
    ssl.pem_private_key = core::ReadFile(dir + "/" + who + ".key", "key");
    return v1::EnvService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::SslCredentials(ssl)));
  };
  const auto alice = stub("alice"), bob = stub("bob");
  std::set<std::string> ids;
  for (int i = 0; i < 20; ++i) {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_fidelity(v1::GRID);
    v1::CreateSessionResponse resp;
    ASSERT_TRUE(alice->CreateSession(&ctx, req, &resp).ok());
    ASSERT_EQ(resp.session_id().size(), 32u);
    EXPECT_EQ(resp.session_id().find_first_not_of("0123456789abcdef"), std::string::npos);
    ids.insert(resp.session_id());
  }
  EXPECT_EQ(ids.size(), 20u);
  const std::string id = *ids.begin();
  auto reset = [&](v1::EnvService::Stub& s) {
    grpc::ClientContext ctx;
    v1::ResetRequest req;
    req.set_session_id(id);
    v1::ResetResponse resp;
    return s.Reset(&ctx, req, &resp);
  };
  EXPECT_EQ(reset(*bob).error_code(), grpc::StatusCode::NOT_FOUND) << "bob may not use alice's session";
  {
    grpc::ClientContext ctx;
    v1::SessionRequest req;
    req.set_session_id(id);
    v1::CloseSessionResponse resp;
    EXPECT_EQ(bob->CloseSession(&ctx, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND) << "nor close it";
  }
  EXPECT_TRUE(reset(*alice).ok());
  EXPECT_EQ(service.num_sessions(), 20);
  server->Shutdown();
}

}  // namespace
}  // namespace cleanarena::server
