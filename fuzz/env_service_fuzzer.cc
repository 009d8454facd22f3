// Fuzz target: EnvService request handling — what a remote client can send `cleanarena serve`.
// The input is a sequence of calls (fuzz/byte_reader.h): CreateSession (shipped names, unknown
// ones, inline scenarios parsed from the input's bytes or a shipped one with fields set to
// fuzzed values), Step, Reset, GetSpec, CloseSession and ListScenarios, against the ids it
// created and made-up ones, through a real gRPC server in this process (in-process channel).
// Sessions are GRID fidelity (a physics env costs ~0.3 s to build: the physics paths are
// covered by the bad-input table, tests/server). A finding: a crash, a sanitizer report, a
// hang, a status the server does not give on purpose (UNKNOWN: an exception escaped a
// handler; INTERNAL), a result whose tensors disagree with the session's size, or admission
// that keeps memory reserved once every session is closed.
//   scripts/dev fuzz [seconds]   libFuzzer, clang 14, ASan + UBSan
//   ctest -R fuzz.               replays fuzz/corpus/env_service (any compiler)
#include <grpcpp/grpcpp.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "env/core/log.h"
#include "env/core/scenario.h"
#include "fuzz/byte_reader.h"
#include "server/env_server.h"

namespace {

using cleanarena::server::EnvServerOptions;
using cleanarena::server::EnvServiceImpl;
namespace v1 = cleanarena::v1;

struct Server {
  std::unique_ptr<EnvServiceImpl> service;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<v1::EnvService::Stub> stub;
  Server() {
    // a log line per session otherwise
    cleanarena::core::SetLogSink([](cleanarena::core::LogLevel level, std::string_view message) {
      if (level == cleanarena::core::LogLevel::kError) std::fprintf(stderr, "%.*s\n", static_cast<int>(message.size()), message.data());
    });
    EnvServerOptions o;
    o.max_sessions = 4;
    o.max_envs_per_session = 8;
    o.reaper_period = std::chrono::milliseconds(0);
    o.worker_threads = 1;
    o.memory_budget_bytes = int64_t{512} << 20;
    // a session whose calls are estimated to take more than this is refused, so that inputs
    // stay fast (physics envs take 0.3 s each to build; an input that got six of them through
    // an unknown fidelity value took 28 s under ASan: corpus unknown-fidelity-built-physics-in-process)
    o.max_step_cpu_s = 0.02;
    o.max_reply_bytes = int64_t{8} << 20;
    service = std::make_unique<EnvServiceImpl>(o);
    grpc::ServerBuilder b;
    b.RegisterService(service.get());
    server = b.BuildAndStart();
    if (!server) std::abort();
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(-1);
    stub = v1::EnvService::NewStub(server->InProcessChannel(args));
  }
};

// CLEANARENA_FUZZ_VERBOSE=1: each call and its status on stderr (to read what an input does)
void Check(const grpc::Status& st, const char* call) {
  static const bool verbose = std::getenv("CLEANARENA_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "%s: %d %s\n", call, static_cast<int>(st.error_code()), st.error_message().substr(0, 160).c_str());
  if (st.error_code() == grpc::StatusCode::UNKNOWN || st.error_code() == grpc::StatusCode::INTERNAL) {
    std::fprintf(stderr, "%s: status %d: %s\n", call, static_cast<int>(st.error_code()), st.error_message().c_str());
    std::abort();
  }
}

// A result's tensors all describe num_envs envs.
void CheckResults(const v1::Results& r, int envs, const char* call) {
  auto leading = [&](const v1::Tensor& t) { return t.shape_size() > 0 && t.shape(0) == envs; };
  if (r.num_envs() != envs || !leading(r.class_probs()) || !leading(r.reward()) || !leading(r.action_mask())) {
    std::fprintf(stderr, "%s: results for %d envs, the session has %d\n", call, r.num_envs(), envs);
    std::abort();
  }
}

// The env count of session `id` if this input created it, else -1.
int EnvsOf(const std::vector<std::string>& ids, const std::vector<int>& envs, const std::string& id) {
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] == id) return envs[i];
  }
  return -1;
}

std::string SessionId(cleanarena::fuzz::ByteReader& in, const std::vector<std::string>& ids) {
  if (!ids.empty() && in.Bool()) return ids[in.Int<size_t>(0, ids.size() - 1)];
  return in.Text(40);
}

void CreateRequest(cleanarena::fuzz::ByteReader& in, v1::CreateSessionRequest& req) {
  switch (in.Int(0, 3)) {
    case 0:
      req.set_scenario_name(in.Pick<const char*>({"paper-env-1", "paper-env-2", "mixed-debris"}));
      break;
    case 1:
      req.set_scenario_name(in.Text(64));  // unknown names, paths, ../
      break;
    case 2: {  // bytes, parsed as a scenario (mostly refused, sometimes nearly valid)
      const std::string bytes = in.String(4096);
      if (!req.mutable_scenario()->ParseFromString(bytes)) req.mutable_scenario()->Clear();
      break;
    }
    default: {  // a shipped scenario with fields set to fuzzed values
      v1::Scenario s = cleanarena::core::LoadScenario(in.Pick<const char*>({"paper-env-1", "mixed-debris"}));
      const int edits = in.Int(0, 6);
      for (int e = 0; e < edits; ++e) {
        switch (in.Int(0, 9)) {
          case 0: s.mutable_grid()->set_rows(in.Any<int32_t>()); break;
          case 1: s.mutable_grid()->set_cols(in.Any<int32_t>()); break;
          case 2: s.mutable_mdp()->set_max_actions(in.Any<int32_t>()); break;
          case 3: s.mutable_mdp()->set_alpha(in.Double()); break;
          case 4: s.mutable_grid_fidelity()->set_pixels_per_cell(in.Any<int32_t>()); break;
          case 5: s.mutable_grid_fidelity()->set_observation_noise(in.Double()); break;
          case 6: s.mutable_mdp()->set_num_classes(in.Any<int32_t>()); break;
          case 7: s.mutable_camera()->set_width_px(in.Any<int32_t>()); break;
          case 8: s.mutable_arm()->set_urdf(in.Text(64)); break;
          default:
            if (s.debris_size() > 0) s.mutable_debris(0)->set_count(in.Any<int32_t>());
            break;
        }
      }
      *req.mutable_scenario() = s;
      break;
    }
  }
  // GRID, or a fidelity refused before anything is built (ROBOT: this server drives none);
  // never PHYSICS (see the header)
  req.set_fidelity(in.Pick<v1::Fidelity>({v1::GRID, v1::GRID, v1::ROBOT, static_cast<v1::Fidelity>(7), static_cast<v1::Fidelity>(-1)}));
  req.set_num_envs(in.Int(-2, 10));
  req.set_seed(in.Any<uint64_t>());
  req.set_autoreset(static_cast<v1::AutoReset>(in.Int(0, 3)));
  req.set_send_images(in.Bool());
  if (in.Bool()) req.set_observation_mode(in.Text(16));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static Server* const s = new Server();  // one server for the process, as a deployment has
  cleanarena::fuzz::ByteReader in(data, size);
  std::vector<std::string> ids;
  std::vector<int> envs;  // per id
  for (int call = 0; call < 24 && in.remaining() > 0; ++call) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    switch (in.Int(0, 5)) {
      case 0: {
        v1::CreateSessionRequest req;
        CreateRequest(in, req);
        v1::CreateSessionResponse resp;
        const grpc::Status st = s->stub->CreateSession(&ctx, req, &resp);
        Check(st, "CreateSession");
        if (st.ok()) {
          ids.push_back(resp.session_id());
          envs.push_back(resp.num_envs());
        }
        break;
      }
      case 1: {
        v1::StepRequest req;
        req.set_session_id(SessionId(in, ids));
        const int known = EnvsOf(ids, envs, req.session_id());
        int n = in.Int(0, 12);
        if (known >= 0 && in.Bool()) n = known;  // mostly the right count
        for (int i = 0; i < n; ++i) req.add_actions(in.Int(-3, 140));
        v1::StepResponse resp;
        const grpc::Status st = s->stub->Step(&ctx, req, &resp);
        Check(st, "Step");
        if (st.ok() && known >= 0) CheckResults(resp.results(), known, "Step");
        break;
      }
      case 2: {
        v1::ResetRequest req;
        req.set_session_id(SessionId(in, ids));
        const int n = in.Int(0, 10);
        for (int i = 0; i < n; ++i) req.add_seeds(in.Any<uint64_t>());
        v1::ResetResponse resp;
        const grpc::Status st = s->stub->Reset(&ctx, req, &resp);
        Check(st, "Reset");
        if (const int known = EnvsOf(ids, envs, req.session_id()); st.ok() && known >= 0) {
          CheckResults(resp.results(), known, "Reset");
        }
        break;
      }
      case 3: {
        v1::SessionRequest req;
        req.set_session_id(SessionId(in, ids));
        v1::CreateSessionResponse resp;
        Check(s->stub->GetSpec(&ctx, req, &resp), "GetSpec");
        break;
      }
      case 4: {
        v1::SessionRequest req;
        req.set_session_id(SessionId(in, ids));
        v1::CloseSessionResponse resp;
        Check(s->stub->CloseSession(&ctx, req, &resp), "CloseSession");
        break;
      }
      default: {
        v1::ListScenariosRequest req;
        v1::ListScenariosResponse resp;
        Check(s->stub->ListScenarios(&ctx, req, &resp), "ListScenarios");
        break;
      }
    }
  }
  // every session this input made, closed: nothing stays reserved
  for (const std::string& id : ids) {
    grpc::ClientContext ctx;
    v1::SessionRequest req;
    req.set_session_id(id);
    v1::CloseSessionResponse resp;
    s->stub->CloseSession(&ctx, req, &resp);
  }
  // a CreateSession whose deadline passed may still be building (it keeps nothing once it sees
  // the client gone): its reservation goes when it ends
  const auto patience = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (s->service->reserved_bytes() != 0 && std::chrono::steady_clock::now() < patience) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (s->service->num_sessions() != 0 || s->service->reserved_bytes() != 0) {
    std::fprintf(stderr, "after closing every session: %d sessions, %lld bytes reserved\n", s->service->num_sessions(),
                 static_cast<long long>(s->service->reserved_bytes()));
    std::abort();
  }
  return 0;
}
