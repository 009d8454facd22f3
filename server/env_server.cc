#include "server/env_server.h"

#include <atomic>
#include <condition_variable>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include "env/cleaning_env.h"
#include "env/core/errors.h"
#include "env/core/rng.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

template <typename T>
void Fill(v1::Tensor* t, const std::string& dtype, std::vector<int64_t> shape, const std::vector<T>& data) {
  t->set_dtype(dtype);
  t->clear_shape();
  for (int64_t d : shape) t->add_shape(d);
  t->set_data(reinterpret_cast<const char*>(data.data()), data.size() * sizeof(T));  // little-endian hosts
}

void Convert(const core::StepResult& r, int n, int k, bool reset, v1::EnvResult* out) {
  Fill(out->mutable_class_probs(), "float32", {n, k}, r.observation.class_probs);
  out->set_tool_cell(r.observation.tool_cell);
  Fill(out->mutable_observed(), "uint8", {n}, r.observation.observed);
  out->set_reward(r.reward);
  out->set_terminated(r.terminated);
  out->set_truncated(r.truncated);
  Fill(out->mutable_action_mask(), "uint8", {n + 1}, r.info.action_mask);
  Fill(out->mutable_cell_transitions(), "int32", {k, k}, r.info.cell_transitions);
  out->set_changed_fraction(r.info.changed_fraction);
  out->set_travel_m(r.info.travel_m);
  out->set_action_seconds(r.info.action_seconds);
  out->set_actions_taken(r.info.actions_taken);
  out->set_privileged_dirt_fraction(r.info.privileged.dirt_fraction);
  out->set_privileged_table_clean(r.info.privileged.table_clean);
  out->set_reset(reset);
}

void FillSpace(v1::Space* s, const core::BoxSpace& b) {
  s->set_dtype(std::string(core::DTypeName(b.dtype)));
  for (int64_t d : b.shape) s->add_shape(d);
  s->set_low(b.low);
  s->set_high(b.high);
}

void FillSpec(const core::Spec& spec, v1::EnvSpec* out) {
  out->set_scenario(spec.scenario);
  out->set_fidelity(spec.fidelity);
  out->set_rows(spec.grid.rows());
  out->set_cols(spec.grid.cols());
  out->set_cell_size_m(spec.grid.cell_size_m());
  out->set_distance_metric(std::string(core::DistanceMetricName(spec.grid.metric())));
  out->set_num_classes(spec.num_classes);
  out->set_max_actions(spec.max_actions);
  out->set_reward_alpha(spec.reward_alpha);
  out->set_num_actions(spec.action.n);
  FillSpace(out->mutable_class_probs(), spec.class_probs);
  FillSpace(out->mutable_tool_cell(), spec.tool_cell);
  FillSpace(out->mutable_observed(), spec.observed);
  out->set_reward_low(spec.reward_low);
  out->set_reward_high(spec.reward_high);
}

struct Session {
  std::mutex mutex;
  std::vector<std::unique_ptr<core::Env>> envs;
  v1::AutoReset autoreset = v1::AUTORESET_DISABLED;
  uint64_t seed = 0;
  bool parallel = false;               // step the envs on worker threads (physics)
  std::vector<uint64_t> resets;        // per env: resets so far (seeds seed + i + N * resets)
  bool ever_reset = false;
  std::vector<uint8_t> pending_reset;  // NEXT_STEP: this env resets on its next step
  std::chrono::steady_clock::time_point last_used = std::chrono::steady_clock::now();
};

}  // namespace

struct EnvServiceImpl::Impl {
  EnvServerOptions options;
  mutable std::mutex mutex;
  std::map<std::string, std::shared_ptr<Session>> sessions;  // shared: a request keeps its session alive
  core::Rng ids{static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count())};
  std::atomic<bool> stopping{false};
  std::mutex reaper_mutex;
  std::condition_variable reaper_cv;
  std::thread reaper;

  Status Authorize(grpc::ServerContext* ctx) const {
    if (options.token.empty()) return Status::OK;
    const auto& md = ctx->client_metadata();
    const auto it = md.find("authorization");
    if (it == md.end() || std::string(it->second.data(), it->second.size()) != "Bearer " + options.token) {
      return Status(StatusCode::UNAUTHENTICATED, "authorization: a valid \"Bearer <token>\" is required");
    }
    return Status::OK;
  }

  Status Find(const std::string& id, std::shared_ptr<Session>* out) {
    std::lock_guard lock(mutex);
    const auto it = sessions.find(id);
    if (it == sessions.end()) {
      return Status(StatusCode::NOT_FOUND, "session_id = \"" + id + "\": no such session (closed or reaped?)");
    }
    *out = it->second;
    return Status::OK;
  }

  Status DoStep(Session& s, const v1::StepRequest& req, v1::StepResponse* resp) {
    const int n_envs = static_cast<int>(s.envs.size());
    if (req.actions_size() != n_envs) {
      return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("actions", std::to_string(req.actions_size()) + " actions",
                                                                   "must have one per env: " + std::to_string(n_envs)));
    }
    if (!s.ever_reset) return Status(StatusCode::FAILED_PRECONDITION, "Step before Reset: call Reset first");
    const core::Spec& spec = s.envs.front()->spec();
    for (int i = 0; i < n_envs; ++i) {
      const int a = req.actions(i);
      if (a < 0 || a > spec.stop_action()) {
        return Status(StatusCode::INVALID_ARGUMENT,
                      core::FieldError("actions[" + std::to_string(i) + "]", a,
                                       "must be in [0, " + std::to_string(spec.stop_action()) + "] (" +
                                           std::to_string(spec.stop_action()) + " = STOP)"));
      }
      if (!s.envs[static_cast<size_t>(i)]->episode_running() && !s.pending_reset[static_cast<size_t>(i)]) {
        return Status(StatusCode::FAILED_PRECONDITION,
                      "env " + std::to_string(i) + ": the episode has ended and autoreset is disabled: call Reset");
      }
    }
    const int n = spec.num_cells(), k = spec.num_classes;
    for (int i = 0; i < n_envs; ++i) resp->add_results();
    std::vector<Status> status(static_cast<size_t>(n_envs));
    auto step_env = [&](int i) {
      core::Env& env = *s.envs[static_cast<size_t>(i)];
      v1::EnvResult* out = resp->mutable_results(i);
      const uint64_t next_seed = s.seed + static_cast<uint64_t>(i) +
                                 static_cast<uint64_t>(n_envs) * s.resets[static_cast<size_t>(i)];
      try {
        if (s.pending_reset[static_cast<size_t>(i)]) {  // NEXT_STEP: this step is the reset
          s.pending_reset[static_cast<size_t>(i)] = 0;
          ++s.resets[static_cast<size_t>(i)];
          Convert(env.Reset(next_seed), n, k, true, out);
          return;
        }
        const core::StepResult& r = env.Step({req.actions(i)});
        if (r.done() && s.autoreset == v1::SAME_STEP) {
          // Gymnasium's same-step autoreset: the reset observation with this step's reward and flags
          const bool terminated = r.terminated, truncated = r.truncated;
          const double reward = r.reward;
          ++s.resets[static_cast<size_t>(i)];
          Convert(env.Reset(next_seed), n, k, true, out);
          out->set_reward(reward);
          out->set_terminated(terminated);
          out->set_truncated(truncated);
        } else {
          Convert(r, n, k, false, out);
          if (r.done() && s.autoreset == v1::NEXT_STEP) s.pending_reset[static_cast<size_t>(i)] = 1;
        }
      } catch (const std::invalid_argument& e) {
        status[static_cast<size_t>(i)] = Status(StatusCode::INVALID_ARGUMENT, e.what());
      } catch (const core::FailedPrecondition& e) {
        status[static_cast<size_t>(i)] = Status(StatusCode::FAILED_PRECONDITION, e.what());
      } catch (const std::exception& e) {
        status[static_cast<size_t>(i)] = Status(StatusCode::INTERNAL, "env " + std::to_string(i) + ": " + e.what());
      }
    };
    // physics envs take milliseconds a step: spread them over the cores (each env is touched
    // by one thread; renderers release their contexts); grid envs are faster than a thread start
    const int workers = s.parallel ? std::min<int>(n_envs, static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))) : 1;
    if (workers <= 1) {
      for (int i = 0; i < n_envs; ++i) step_env(i);
    } else {
      std::vector<std::thread> threads;
      for (int w = 0; w < workers; ++w) {
        threads.emplace_back([&, w] {
          for (int i = w; i < n_envs; i += workers) step_env(i);
        });
      }
      for (auto& t : threads) t.join();
    }
    for (const Status& st : status) {
      if (!st.ok()) return st;
    }
    s.last_used = std::chrono::steady_clock::now();
    return Status::OK;
  }
};

EnvServiceImpl::EnvServiceImpl(EnvServerOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  impl_->reaper = std::thread([this] {
    std::unique_lock lock(impl_->reaper_mutex);
    while (!impl_->stopping) {
      impl_->reaper_cv.wait_for(lock, std::chrono::seconds(2));
      if (!impl_->stopping) ReapIdle();
    }
  });
}

EnvServiceImpl::~EnvServiceImpl() {
  impl_->stopping = true;
  impl_->reaper_cv.notify_all();
  impl_->reaper.join();
}

int EnvServiceImpl::num_sessions() const {
  std::lock_guard lock(impl_->mutex);
  return static_cast<int>(impl_->sessions.size());
}

int EnvServiceImpl::ReapIdle() {
  const auto now = std::chrono::steady_clock::now();
  std::vector<std::shared_ptr<Session>> reaped;  // destroyed outside the lock
  std::lock_guard lock(impl_->mutex);
  for (auto it = impl_->sessions.begin(); it != impl_->sessions.end();) {
    std::unique_lock session_lock(it->second->mutex, std::try_to_lock);
    if (session_lock.owns_lock() && now - it->second->last_used > impl_->options.idle_timeout) {
      session_lock.unlock();
      reaped.push_back(it->second);
      it = impl_->sessions.erase(it);
    } else {
      ++it;
    }
  }
  return static_cast<int>(reaped.size());
}

Status EnvServiceImpl::ListScenarios(grpc::ServerContext* ctx, const v1::ListScenariosRequest*,
                                     v1::ListScenariosResponse* resp) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  for (const std::string& name : core::ListScenarios()) {
    try {
      const core::Scenario s = core::LoadScenario(name);
      auto* info = resp->add_scenarios();
      info->set_name(name);
      info->set_description(s.description());
    } catch (const std::exception&) {
      // a broken file in the scenario directory is skipped, not fatal
    }
  }
  return Status::OK;
}

Status EnvServiceImpl::CreateSession(grpc::ServerContext* ctx, const v1::CreateSessionRequest* req,
                                     v1::CreateSessionResponse* resp) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  const int n_envs = req->num_envs() == 0 ? 1 : req->num_envs();
  if (n_envs < 1 || n_envs > impl_->options.max_envs_per_session) {
    return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("num_envs", req->num_envs(),
                                                                 "must be in [1, " + std::to_string(impl_->options.max_envs_per_session) + "]"));
  }
  if (req->send_images()) {
    return Status(StatusCode::INVALID_ARGUMENT, "send_images = true: images are not served by this version");
  }
  const std::string mode = req->observation_mode().empty() ? "retract" : req->observation_mode();
  if (mode != "retract" && mode != "occluded") {
    return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("observation_mode", mode, "must be retract or occluded"));
  }
  {
    std::lock_guard lock(impl_->mutex);
    if (static_cast<int>(impl_->sessions.size()) >= impl_->options.max_sessions) {
      return Status(StatusCode::RESOURCE_EXHAUSTED,
                    "max_sessions = " + std::to_string(impl_->options.max_sessions) + " reached: close a session first");
    }
  }
  auto session = std::make_shared<Session>();
  try {
    core::Scenario scenario;
    if (req->has_scenario()) {
      scenario = req->scenario();
      core::ValidateScenario(scenario);
    } else {
      const std::string& name = req->scenario_name().empty() ? std::string(core::kDefaultScenario) : req->scenario_name();
      if (name.find('/') != std::string::npos || name.ends_with(".textproto")) {
        return Status(StatusCode::INVALID_ARGUMENT, "scenario_name = \"" + name + "\": must be a shipped scenario's name, not a path");
      }
      scenario = core::LoadScenario(name);
    }
    for (int i = 0; i < n_envs; ++i) {
      if (req->fidelity() == v1::GRID) {
        session->envs.push_back(std::make_unique<env::GridEnv>(scenario));
      } else {
        session->envs.push_back(std::make_unique<env::CleaningEnv>(
            scenario, mode == "occluded" ? env::ObservationMode::kOccluded : env::ObservationMode::kRetract));
      }
    }
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    return Status(what.find("no such scenario") != std::string::npos ? StatusCode::NOT_FOUND : StatusCode::INVALID_ARGUMENT, what);
  } catch (const std::exception& e) {
    return Status(StatusCode::INTERNAL, e.what());
  }
  session->autoreset = req->autoreset();
  session->seed = req->seed();
  session->parallel = req->fidelity() != v1::GRID;
  session->pending_reset.assign(static_cast<size_t>(n_envs), 0);
  session->resets.assign(static_cast<size_t>(n_envs), 0);
  std::ostringstream id;
  {
    std::lock_guard lock(impl_->mutex);
    id << std::hex << impl_->ids.NextU64() << impl_->ids.NextU64();
    if (static_cast<int>(impl_->sessions.size()) >= impl_->options.max_sessions) {
      return Status(StatusCode::RESOURCE_EXHAUSTED, "max_sessions reached");
    }
    impl_->sessions[id.str()] = session;
  }
  resp->set_session_id(id.str());
  resp->set_num_envs(n_envs);
  FillSpec(session->envs.front()->spec(), resp->mutable_spec());
  return Status::OK;
}

Status EnvServiceImpl::GetSpec(grpc::ServerContext* ctx, const v1::SessionRequest* req, v1::CreateSessionResponse* resp) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  std::shared_ptr<Session> s;
  if (Status st = impl_->Find(req->session_id(), &s); !st.ok()) return st;
  std::lock_guard lock(s->mutex);
  resp->set_session_id(req->session_id());
  resp->set_num_envs(static_cast<int>(s->envs.size()));
  FillSpec(s->envs.front()->spec(), resp->mutable_spec());
  return Status::OK;
}

Status EnvServiceImpl::Reset(grpc::ServerContext* ctx, const v1::ResetRequest* req, v1::ResetResponse* resp) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  std::shared_ptr<Session> s;
  if (Status st = impl_->Find(req->session_id(), &s); !st.ok()) return st;
  std::lock_guard lock(s->mutex);
  const int n_envs = static_cast<int>(s->envs.size());
  if (req->seeds_size() != 0 && req->seeds_size() != n_envs) {
    return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("seeds", std::to_string(req->seeds_size()) + " seeds",
                                                                 "must be empty or one per env: " + std::to_string(n_envs)));
  }
  const core::Spec& spec = s->envs.front()->spec();
  try {
    for (int i = 0; i < n_envs; ++i) {
      const uint64_t seed = req->seeds_size() ? req->seeds(i)
                                              : s->seed + static_cast<uint64_t>(i) +
                                                    static_cast<uint64_t>(n_envs) * s->resets[static_cast<size_t>(i)];
      Convert(s->envs[static_cast<size_t>(i)]->Reset(seed), spec.num_cells(), spec.num_classes, true, resp->add_results());
      s->pending_reset[static_cast<size_t>(i)] = 0;
      ++s->resets[static_cast<size_t>(i)];
    }
  } catch (const std::exception& e) {
    return Status(StatusCode::INTERNAL, e.what());
  }
  s->ever_reset = true;
  s->last_used = std::chrono::steady_clock::now();
  return Status::OK;
}

Status EnvServiceImpl::Step(grpc::ServerContext* ctx, const v1::StepRequest* req, v1::StepResponse* resp) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  std::shared_ptr<Session> s;
  if (Status st = impl_->Find(req->session_id(), &s); !st.ok()) return st;
  std::lock_guard lock(s->mutex);
  return impl_->DoStep(*s, *req, resp);
}

Status EnvServiceImpl::StepStream(grpc::ServerContext* ctx,
                                  grpc::ServerReaderWriter<v1::StepResponse, v1::StepRequest>* stream) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  v1::StepRequest req;
  std::shared_ptr<Session> s;
  while (stream->Read(&req)) {
    if (!s || req.session_id() != "") {
      if (Status st = impl_->Find(req.session_id(), &s); !st.ok()) return st;
    }
    v1::StepResponse resp;
    {
      std::lock_guard lock(s->mutex);
      if (Status st = impl_->DoStep(*s, req, &resp); !st.ok()) return st;
    }
    if (!stream->Write(resp)) break;
  }
  return Status::OK;
}

Status EnvServiceImpl::CloseSession(grpc::ServerContext* ctx, const v1::SessionRequest* req, v1::CloseSessionResponse*) {
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  std::shared_ptr<Session> s;
  {
    std::lock_guard lock(impl_->mutex);
    const auto it = impl_->sessions.find(req->session_id());
    if (it == impl_->sessions.end()) {
      return Status(StatusCode::NOT_FOUND, "session_id = \"" + req->session_id() + "\": no such session");
    }
    s = it->second;
    impl_->sessions.erase(it);
  }
  return Status::OK;
}

}  // namespace cleanarena::server
