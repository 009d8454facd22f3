#include "server/env_server.h"

#include "server/admission.h"

#include <google/protobuf/text_format.h>
#include <sys/random.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <string_view>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <deque>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include "env/cleaning_env.h"
#include "env/sim/sim_env.h"
#include "env/core/check.h"
#include "env/core/errors.h"
#include "env/core/log.h"
#include "env/core/rng.h"
#include "env/core/scenario.h"
#include "env/core/scenario_family.h"
#include "env/grid_env.h"
#include "record/recording.h"
#include "server/probs_encoding.h"
#include "server/work_pool.h"

namespace cleanarena::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

// Writes the N results of a reply straight into its tensors, one per field with a leading N
// axis: env i fills slice i, so envs stepped on different threads write disjoint bytes.
class ResultsWriter {
 public:
  // encoders: the session's, one per env (class_probs in their encoding)
  ResultsWriter(v1::Results* out, int num_envs, const core::Spec& spec, bool images, std::vector<ProbsEncoder>& encoders)
      : n_(static_cast<size_t>(spec.num_cells())), k_(static_cast<size_t>(spec.num_classes)), encoders_(encoders) {
    out->set_num_envs(num_envs);
    const int64_t N = num_envs, n = spec.num_cells(), k = spec.num_classes;
    const ProbsEncoding probs = encoders.front().encoding();
    probs_bytes_ = ProbsEncodingBytes(probs);
    class_probs_ = Shape(out->mutable_class_probs(), ProbsEncodingName(probs), {N, n, k}, probs_bytes_);
    tool_cell_ = Shape(out->mutable_tool_cell(), "int32", {N}, sizeof(int32_t));
    observed_ = Shape(out->mutable_observed(), "uint8", {N, n}, 1);
    reward_ = Shape(out->mutable_reward(), "float64", {N}, sizeof(double));
    terminated_ = Shape(out->mutable_terminated(), "uint8", {N}, 1);
    truncated_ = Shape(out->mutable_truncated(), "uint8", {N}, 1);
    reset_ = Shape(out->mutable_reset(), "uint8", {N}, 1);
    action_mask_ = Shape(out->mutable_action_mask(), "uint8", {N, n + 1}, 1);
    cell_transitions_ = Shape(out->mutable_cell_transitions(), "int32", {N, k, k}, sizeof(int32_t));
    changed_fraction_ = Shape(out->mutable_changed_fraction(), "float64", {N}, sizeof(double));
    travel_m_ = Shape(out->mutable_travel_m(), "float64", {N}, sizeof(double));
    action_seconds_ = Shape(out->mutable_action_seconds(), "float64", {N}, sizeof(double));
    actions_taken_ = Shape(out->mutable_actions_taken(), "int32", {N}, sizeof(int32_t));
    dirt_fraction_ = Shape(out->mutable_privileged_dirt_fraction(), "float64", {N}, sizeof(double));
    table_clean_ = Shape(out->mutable_privileged_table_clean(), "uint8", {N}, 1);
    available_ = Shape(out->mutable_privileged_available(), "uint8", {N}, 1);
    for (int i = 0; i < num_envs; ++i) out->add_fault();  // one string per env: disjoint writes
    fault_ = out->mutable_fault();
    if (images && spec.rgb) {
      image_bytes_ = static_cast<size_t>(spec.rgb->num_elements());
      image_ = Shape(out->mutable_image(), "uint8", {N, spec.rgb->shape[0], spec.rgb->shape[1], 3}, 1);
    }
  }

  // Env i's result; `reset` marks the first observation of an episode.
  void Put(int i, const core::StepResult& r, bool reset) {
    const size_t e = static_cast<size_t>(i);
    encoders_[e].Encode(r.observation.class_probs.data(), n_, k_, class_probs_ + e * n_ * k_ * probs_bytes_);
    Slot(tool_cell_, e, &r.observation.tool_cell, 1);
    Slot(observed_, e, r.observation.observed.data(), n_);
    Slot(action_mask_, e, r.info.action_mask.data(), n_ + 1);
    Slot(cell_transitions_, e, r.info.cell_transitions.data(), k_ * k_);
    const uint8_t flag = reset, clean = r.info.privileged.table_clean, available = r.info.privileged.available;
    *fault_->Mutable(i) = r.info.fault;
    Slot(available_, e, &available, 1);
    const int32_t taken = r.info.actions_taken;
    Slot(reset_, e, &flag, 1);
    Slot(changed_fraction_, e, &r.info.changed_fraction, 1);
    Slot(travel_m_, e, &r.info.travel_m, 1);
    Slot(action_seconds_, e, &r.info.action_seconds, 1);
    Slot(actions_taken_, e, &taken, 1);
    Slot(dirt_fraction_, e, &r.info.privileged.dirt_fraction, 1);
    Slot(table_clean_, e, &clean, 1);
    if (image_) {
      if (r.observation.rgb.data.size() != image_bytes_) {
        throw std::runtime_error("env " + std::to_string(i) + ": camera frame of " +
                                 std::to_string(r.observation.rgb.data.size()) + " bytes, the spec says " +
                                 std::to_string(image_bytes_));
      }
      Slot(image_, e, r.observation.rgb.data.data(), image_bytes_);
    }
    Outcome(i, r.reward, r.terminated, r.truncated);
  }

  // Env i's reward and flags (SAME_STEP autoreset: the ending step's, with the reset's observation).
  void Outcome(int i, double reward, bool terminated, bool truncated) {
    const size_t e = static_cast<size_t>(i);
    const uint8_t term = terminated, trunc = truncated;
    Slot(reward_, e, &reward, 1);
    Slot(terminated_, e, &term, 1);
    Slot(truncated_, e, &trunc, 1);
  }

 private:
  // Sizes the tensor and returns its bytes (they stay put: nothing resizes them afterwards).
  static char* Shape(v1::Tensor* t, const char* dtype, std::initializer_list<int64_t> shape, size_t itemsize) {
    t->set_dtype(dtype);
    size_t count = 1;
    for (int64_t d : shape) {
      t->add_shape(d);
      count *= static_cast<size_t>(d);
    }
    std::string* data = t->mutable_data();
    data->resize(count * itemsize);
    return data->data();
  }
  template <typename T>
  static void Slot(char* base, size_t env, const T* src, size_t count) {  // little-endian hosts
    std::memcpy(base + env * count * sizeof(T), src, count * sizeof(T));
  }

  size_t n_, k_;
  std::vector<ProbsEncoder>& encoders_;
  size_t probs_bytes_ = 4;
  size_t image_bytes_ = 0;
  char *class_probs_, *tool_cell_, *observed_, *reward_, *terminated_, *truncated_, *reset_, *action_mask_,
      *cell_transitions_, *changed_fraction_, *travel_m_, *action_seconds_, *actions_taken_, *dirt_fraction_,
      *table_clean_, *available_, *image_ = nullptr;
  google::protobuf::RepeatedPtrField<std::string>* fault_;
};

void FillSpace(v1::Space* s, const core::BoxSpace& b) {
  s->set_dtype(std::string(core::DTypeName(b.dtype)));
  for (int64_t d : b.shape) s->add_shape(d);
  s->set_low(b.low);
  s->set_high(b.high);
}

void FillSpec(const core::Spec& spec, bool images, ProbsEncoding probs, v1::EnvSpec* out) {
  out->set_class_probs_encoding(ProbsEncodingName(probs));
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
  if (images && spec.rgb) FillSpace(out->mutable_image(), *spec.rgb);
}

// 128 bits from the kernel's CSPRNG, as 32 hex digits: a session id cannot be guessed.
std::string NewSessionId() {
  uint8_t bytes[16];
  size_t got = 0;
  while (got < sizeof bytes) {
    const ssize_t r = getrandom(bytes + got, sizeof bytes - got, 0);
    if (r < 0 && errno == EINTR) continue;
    CLEANARENA_CHECK(r > 0);  // getrandom never fails on Linux >= 3.17 once the pool is ready
    got += static_cast<size_t>(r);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id(32, '0');
  for (size_t i = 0; i < sizeof bytes; ++i) {
    id[2 * i] = kHex[bytes[i] >> 4];
    id[2 * i + 1] = kHex[bytes[i] & 15];
  }
  return id;
}

// Equal strings in time that depends only on their lengths (a token is not found byte by byte).
bool ConstantTimeEqual(std::string_view a, std::string_view b) {
  uint8_t diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < std::max(a.size(), b.size()); ++i) {
    const uint8_t x = i < a.size() ? static_cast<uint8_t>(a[i]) : 0, y = i < b.size() ? static_cast<uint8_t>(b[i]) : 0;
    diff |= static_cast<uint8_t>(x ^ y);
  }
  return diff == 0;
}

// Assembles closed sessions' datasets (record::AssembleDataset) on a thread of its own, in the
// order they closed: a CloseSession, a reaper pass or a cancelled request never waits for a
// session's episodes to be merged. Its destructor assembles what is still queued, then joins.
class DatasetAssembler {
 public:
  DatasetAssembler() : thread_([this] { Run(); }) {}
  ~DatasetAssembler() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  DatasetAssembler(const DatasetAssembler&) = delete;
  DatasetAssembler& operator=(const DatasetAssembler&) = delete;
  void Enqueue(std::string dir) {
    {
      std::lock_guard lock(mutex_);
      queue_.push_back(std::move(dir));
    }
    wake_.notify_one();
  }

 private:
  void Run() {
    std::unique_lock lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, and nothing left
      const std::string dir = std::move(queue_.front());
      queue_.pop_front();
      lock.unlock();
      try {
        record::AssembleDataset(dir);
      } catch (const std::exception& e) {
        core::Log(core::LogLevel::kWarning, std::string("recording: ") + e.what());
      }
      lock.lock();
    }
  }
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::string> queue_;
  bool stop_ = false;
  std::thread thread_;  // last: started once the rest is built
};

struct Session {
  std::string owner;                   // the creator's authenticated identity ("" : none): only it may use the session
  std::shared_ptr<void> admission;     // its reservation of the server's budget: released last
  std::shared_ptr<void> robot_lease;   // a ROBOT session's lease on the robot: released last
  std::timed_mutex mutex;              // one request at a time; waited for until the call's deadline
  std::vector<std::unique_ptr<core::Env>> envs;
  v1::AutoReset autoreset = v1::AUTORESET_DISABLED;
  bool images = false;                 // results carry the camera frames
  ProbsEncoding probs = ProbsEncoding::kFloat32;  // how class_probs travels
  std::vector<ProbsEncoder> encoders;  // one per env, in that encoding
  int grain = 1;                       // envs per work-pool task
  // per env: the seed of its stream (seed + i, or the last seed a Reset named) and its resets
  // since that seed; an unseeded reset continues the stream (NextSeed)
  std::vector<uint64_t> stream_seed;
  std::vector<uint64_t> resets;
  bool ever_reset = false;
  std::vector<uint8_t> pending_reset;  // NEXT_STEP: this env resets on its next step
  // Why the session is over ("" while it is not): one of its envs' physics worker was lost
  // (ABORTED). A vector session ends as a whole — its other envs may have stepped in the call
  // that lost one — and every later call is answered ABORTED with this, touching no env.
  std::string lost;
  std::chrono::steady_clock::time_point last_used = std::chrono::steady_clock::now();
  // recording (CreateSessionRequest.record): the session's directory, env_args, and per env the
  // recorder of its episode in progress (null between episodes)
  std::string record_dir, env_args;
  std::vector<std::unique_ptr<record::EpisodeRecorder>> recorders;
  std::shared_ptr<DatasetAssembler> assembler;  // assembles record_dir's dataset once the session goes

  // After env i's Reset(seed): a new episode's recorder (an unfinished one is dropped).
  void RecordReset(size_t i, uint64_t seed, const core::StepResult& first) {
    if (record_dir.empty()) return;
    const core::Env& env = *envs[i];
    recorders[i] = std::make_unique<record::EpisodeRecorder>(
        record::EpisodePath(record_dir, env.spec().scenario, "env" + std::to_string(i), seed), env_args);
    recorders[i]->OnReset(env, seed, first);
  }
  // After env i's Step: recorded, and the episode's file written when it ended.
  void RecordStep(size_t i, int action, const core::StepResult& r) {
    if (record_dir.empty() || !recorders[i]) return;
    recorders[i]->OnStep(*envs[i], {action}, r);
    if (!r.done()) return;
    agents::EpisodeRecord end;
    end.agent = "env" + std::to_string(i);
    end.agent_settings = "a remote client's session";
    end.class_colors = envs[i]->class_colors();
    try {
      recorders[i]->OnEnd(end);
    } catch (const std::exception& e) {  // a full disk: the session goes on, the episode is not kept
      core::Log(core::LogLevel::kWarning, std::string("recording: ") + e.what());
    }
    recorders[i].reset();
  }

  ~Session() {
    if (!record_dir.empty() && assembler) assembler->Enqueue(record_dir);
  }
};

}  // namespace

struct EnvServiceImpl::Impl {
  explicit Impl(EnvServerOptions o)
      : options(std::move(o)),
        admission(options.memory_budget_bytes > 0 ? options.memory_budget_bytes : DefaultMemoryBudget(), options.max_step_cpu_s) {}

  EnvServerOptions options;
  // before `sessions`: destroyed after them, it assembles the datasets their destructors queue
  std::shared_ptr<DatasetAssembler> assembler;
  std::atomic<bool> robot_leased{false};  // a ROBOT session holds the robot (outlives the sessions)
  Admission admission;
  mutable std::mutex mutex;
  std::map<std::string, std::shared_ptr<Session>> sessions;  // shared: a request keeps its session alive
  std::atomic<bool> stopping{false};
  // Calls being handled. The destructor waits until none is: gRPC's Server::Shutdown has already
  // waited for them, but inside libgrpc, where ThreadSanitizer cannot see it (Debian's gRPC is
  // not instrumented); the release of each call's count and the destructor's acquire are what
  // order a call's last access to the service before the service is destroyed.
  std::atomic<int> in_flight{0};
  struct Call {
    explicit Call(Impl& i) : impl(i) { impl.in_flight.fetch_add(1, std::memory_order_relaxed); }
    ~Call() { impl.in_flight.fetch_sub(1, std::memory_order_release); }
    Call(const Call&) = delete;
    Call& operator=(const Call&) = delete;
    Impl& impl;
  };
  std::mutex reaper_mutex;
  std::condition_variable reaper_cv;
  std::thread reaper;
  std::unique_ptr<WorkPool> pool;  // steps the envs of vector sessions

  // Calls fn(i) for each env of the session on the pool; exceptions become the status of the
  // first env that failed (INVALID_ARGUMENT, FAILED_PRECONDITION, else INTERNAL).
  Status ForEachEnv(const Session& s, const std::function<void(int)>& fn) {
    std::mutex failure_mutex;  // guards the first failure
    int failed = static_cast<int>(s.envs.size());
    Status first;
    auto fail = [&](int i, Status st) {
      std::lock_guard lock(failure_mutex);
      if (i < failed) failed = i, first = std::move(st);
    };
    pool->ParallelFor(static_cast<int>(s.envs.size()), s.grain, [&](int i) {
      try {
        fn(i);
      } catch (const std::invalid_argument& e) {
        fail(i, Status(StatusCode::INVALID_ARGUMENT, e.what()));
      } catch (const core::FailedPrecondition& e) {
        fail(i, Status(StatusCode::FAILED_PRECONDITION, e.what()));
      } catch (const env::RobotFault& e) {  // a latched stop, a driver gone: the robot's state, not a bug
        fail(i, Status(StatusCode::FAILED_PRECONDITION, e.what()));
      } catch (const WorkerLost& e) {  // this session's physics is gone, nobody else's
        fail(i, Status(StatusCode::ABORTED, "env " + std::to_string(i) + ": " + e.what()));
      } catch (const std::exception& e) {
        fail(i, Status(StatusCode::INTERNAL, "env " + std::to_string(i) + ": " + e.what()));
      }
    });
    return first;
  }

  // The seed of env i's next unseeded reset (autoreset, or Reset without seeds): its stream's
  // seed for the stream's first reset, then DeriveSeed(stream seed, resets since). As in
  // Gymnasium, a seed seeds a stream that later unseeded resets continue, so env i of a vector
  // session follows the same seeds as a single-env session given env i's seed.
  static uint64_t NextSeed(const Session& s, int i) {
    const size_t e = static_cast<size_t>(i);
    return s.resets[e] == 0 ? s.stream_seed[e] : core::DeriveSeed(s.stream_seed[e], s.resets[e]);
  }

  Status Authorize(grpc::ServerContext* ctx) const {
    if (options.token.empty()) return Status::OK;
    const auto& md = ctx->client_metadata();
    const auto it = md.find("authorization");
    const std::string expected = "Bearer " + options.token;
    if (it == md.end() || !ConstantTimeEqual(std::string_view(it->second.data(), it->second.size()), expected)) {
      return Status(StatusCode::UNAUTHENTICATED, "authorization: a valid \"Bearer <token>\" is required");
    }
    return Status::OK;
  }

  // Who calls: the subject of a verified client certificate (mutual TLS), else "" (a bearer
  // token is shared by every client, so it names no one).
  static std::string Identity(const grpc::ServerContext* ctx) {
    const std::shared_ptr<const grpc::AuthContext> auth = ctx->auth_context();
    if (!auth || !auth->IsPeerAuthenticated()) return "";
    std::string id;
    for (const grpc::string_ref& part : auth->GetPeerIdentity()) id += (id.empty() ? "" : "/") + std::string(part.data(), part.size());
    return id;
  }

  // Locks the session for a call. A call that cannot have it before its deadline (another call
  // of the session is running) or whose client has gone while it waited is not run at all.
  // Whether the client has gone is asked only after a wait: ServerContext::IsCancelled polls the
  // call's completion queue, 33 µs a call on this VM — most of a GridEnv step's serving cost.
  static Status Lock(grpc::ServerContext* ctx, Session& s, std::unique_lock<std::timed_mutex>& lock) {
    lock = std::unique_lock(s.mutex, std::try_to_lock);
    if (!lock.owns_lock()) {
      const auto deadline = ctx->deadline();
      if (deadline == std::chrono::system_clock::time_point::max()) {
        lock.lock();
      } else if (!lock.try_lock_until(deadline)) {
        return Status(StatusCode::DEADLINE_EXCEEDED,
                      "the session was busy with another call until this call's deadline: not run");
      }
      if (ctx->IsCancelled()) return Status(StatusCode::CANCELLED, "the client cancelled the call: not run");
    }
    if (!s.lost.empty()) return Status(StatusCode::ABORTED, s.lost);
    return Status::OK;
  }

  // A call whose env's worker was lost ends the session (Session::lost).
  static Status Ended(Session& s, Status st) {
    if (st.error_code() == StatusCode::ABORTED && s.lost.empty()) {
      s.lost = st.error_message() + "; the session is over (its other envs are not stepped again): close it and create another";
    }
    return st;
  }

  // Non-OK once the client has given up on the call (cancelled it, or its deadline passed): what
  // the call made is not kept. A session built for a client gone would hold its memory until
  // reaped, and a client that cancels large CreateSessions could so starve admission.
  static Status GaveUp(grpc::ServerContext* ctx) {
    if (ctx->IsCancelled()) return Status(StatusCode::CANCELLED, "the client gave up on the call: nothing kept");
    if (std::chrono::system_clock::now() > ctx->deadline()) {
      return Status(StatusCode::DEADLINE_EXCEEDED, "the call's deadline passed while the session was built: nothing kept");
    }
    return Status::OK;
  }

  // The preamble of every call on a session: authorized, the session found and locked.
  Status Admit(grpc::ServerContext* ctx, const std::string& id, std::shared_ptr<Session>* s,
               std::unique_lock<std::timed_mutex>& lock) {
    if (Status st = Authorize(ctx); !st.ok()) return st;
    if (Status st = Find(ctx, id, s); !st.ok()) return st;
    return Lock(ctx, **s, lock);
  }

  // The session `id` of the caller: another identity's session is answered as unknown (its
  // existence is not revealed). Erases it from the table when `erase`.
  Status Find(const grpc::ServerContext* ctx, const std::string& id, std::shared_ptr<Session>* out, bool erase = false) {
    const std::string caller = Identity(ctx);
    std::lock_guard lock(mutex);
    const auto it = sessions.find(id);
    if (it == sessions.end() || it->second->owner != caller) {
      return Status(StatusCode::NOT_FOUND, core::FieldError("session_id", "\"" + id + "\"", "no such session (closed or reaped?)"));
    }
    *out = it->second;
    if (erase) sessions.erase(it);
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
    for (int i = 0; i < n_envs; ++i) {  // validate all before stepping any: a bad request changes nothing
      const int a = req.actions(i);
      if (a < 0 || a > spec.stop_action()) {
        return Status(StatusCode::INVALID_ARGUMENT,
                      core::FieldError("actions[" + std::to_string(i) + "]", a,
                                       "must be in [0, " + std::to_string(spec.stop_action()) + "] (" +
                                           std::to_string(spec.stop_action()) + " = STOP)"));
      }
      const core::Env& env = *s.envs[static_cast<size_t>(i)];
      if (s.pending_reset[static_cast<size_t>(i)]) continue;  // its action is ignored
      if (!env.episode_running()) {
        return Status(StatusCode::FAILED_PRECONDITION,
                      "env " + std::to_string(i) + ": the episode has ended and autoreset is disabled: call Reset");
      }
      if (!env.last().info.action_mask[static_cast<size_t>(a)]) {
        return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("actions[" + std::to_string(i) + "]", a,
                                                                     "is masked out (info.action_mask) at this step"));
      }
    }
    ResultsWriter out(resp->mutable_results(), n_envs, spec, s.images, s.encoders);
    const Status st = ForEachEnv(s, [&](int i) {
      const size_t e = static_cast<size_t>(i);
      core::Env& env = *s.envs[e];
      if (s.pending_reset[e]) {  // NEXT_STEP: this step is the reset, its action ignored
        s.pending_reset[e] = 0;
        const uint64_t seed = NextSeed(s, i);
        ++s.resets[e];
        const core::StepResult& first = env.Reset(seed);
        s.RecordReset(e, seed, first);
        out.Put(i, first, true);
        return;
      }
      const core::StepResult& r = env.Step({req.actions(i)});
      s.RecordStep(e, req.actions(i), r);
      if (r.done() && s.autoreset == v1::SAME_STEP) {
        // Gymnasium's same-step autoreset: the reset observation with this step's reward and flags
        const bool terminated = r.terminated, truncated = r.truncated;
        const double reward = r.reward;
        const uint64_t seed = NextSeed(s, i);
        ++s.resets[e];
        const core::StepResult& first = env.Reset(seed);
        s.RecordReset(e, seed, first);
        out.Put(i, first, true);
        out.Outcome(i, reward, terminated, truncated);
      } else {
        out.Put(i, r, false);
        if (r.done() && s.autoreset == v1::NEXT_STEP) s.pending_reset[e] = 1;
      }
    });
    if (!st.ok()) return Ended(s, st);
    s.last_used = std::chrono::steady_clock::now();
    return Status::OK;
  }
};

EnvServiceImpl::EnvServiceImpl(EnvServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  const int threads = impl_->options.worker_threads > 0 ? impl_->options.worker_threads
                                                        : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  impl_->pool = std::make_unique<WorkPool>(threads);
  if (impl_->options.reaper_period.count() > 0) {
    impl_->reaper = std::thread([this] {
      std::unique_lock lock(impl_->reaper_mutex);
      while (!impl_->stopping) {
        impl_->reaper_cv.wait_for(lock, impl_->options.reaper_period);
        if (!impl_->stopping) ReapIdle();
      }
    });
  }
}

EnvServiceImpl::~EnvServiceImpl() {
  while (impl_->in_flight.load(std::memory_order_acquire) != 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  {
    std::lock_guard lock(impl_->reaper_mutex);  // no wake-up lost between its check and its wait
    impl_->stopping = true;
  }
  impl_->reaper_cv.notify_all();
  if (impl_->reaper.joinable()) impl_->reaper.join();
}

bool EnvServiceImpl::SessionBusy(const std::string& id) const {
  std::lock_guard lock(impl_->mutex);
  const auto it = impl_->sessions.find(id);
  if (it == impl_->sessions.end()) return false;
  std::unique_lock session_lock(it->second->mutex, std::try_to_lock);
  return !session_lock.owns_lock();
}

int64_t EnvServiceImpl::reserved_bytes() const { return impl_->admission.reserved_bytes(); }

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
      core::Log(core::LogLevel::kInfo, "session " + it->first + ": reaped, idle longer than " +
                                           std::to_string(impl_->options.idle_timeout.count()) + " s");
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
  const Impl::Call call(*impl_);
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
  const Impl::Call call(*impl_);
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  const int n_envs = req->num_envs() == 0 ? 1 : req->num_envs();
  if (n_envs < 1 || n_envs > impl_->options.max_envs_per_session) {
    return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("num_envs", req->num_envs(),
                                                                 "must be in [1, " + std::to_string(impl_->options.max_envs_per_session) + "]"));
  }
  // an unknown value would otherwise build a physics env in the server's own process, outside
  // the workers that isolate physics sessions
  if (!v1::Fidelity_IsValid(req->fidelity())) {
    return Status(StatusCode::INVALID_ARGUMENT,
                  core::FieldError("fidelity", req->fidelity(), "must be PHYSICS (1, or 0 unset), GRID (2) or ROBOT (3)"));
  }
  if (req->fidelity() == v1::ROBOT) {
    if (impl_->options.robot_driver.empty()) {
      return Status(StatusCode::FAILED_PRECONDITION,
                    "fidelity = ROBOT: this server drives no robot (its operator starts it with --robot-driver)");
    }
    if (n_envs != 1) {
      return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("num_envs", n_envs, "must be 1 for fidelity ROBOT (one robot)"));
    }
  }
  if (req->record() && impl_->options.record_dir.empty()) {
    return Status(StatusCode::FAILED_PRECONDITION, "record = true: this server records no sessions (its operator starts it with --record-dir)");
  }
  if (req->send_images() && req->fidelity() == v1::GRID) {
    return Status(StatusCode::INVALID_ARGUMENT, "send_images = true: fidelity GRID has no camera (use PHYSICS)");
  }
  ProbsEncoding probs = ProbsEncoding::kFloat32;
  if (!req->probs_encoding().empty() && !ParseProbsEncoding(req->probs_encoding(), &probs)) {
    return Status(StatusCode::INVALID_ARGUMENT,
                  core::FieldError("probs_encoding", req->probs_encoding(), "must be float32, float16 or uint8"));
  }
  const std::string mode = req->observation_mode().empty() ? "retract" : req->observation_mode();
  if (mode != "retract" && mode != "occluded") {
    return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("observation_mode", mode, "must be retract or occluded"));
  }
  const bool in_workers = impl_->options.physics_workers && (req->fidelity() == v1::PHYSICS || req->fidelity() == v1::FIDELITY_UNSPECIFIED);
  if (!req->test_fault().empty()) {
    if (!impl_->options.allow_test_faults || !in_workers) {
      return Status(StatusCode::FAILED_PRECONDITION,
                    "test_fault: this server takes none (it needs physics sessions in workers and --allow-test-faults)");
    }
    try {
      ValidateTestFault(req->test_fault());
    } catch (const std::invalid_argument& e) {
      return Status(StatusCode::INVALID_ARGUMENT, e.what());
    }
  }
  {
    std::lock_guard lock(impl_->mutex);
    if (static_cast<int>(impl_->sessions.size()) >= impl_->options.max_sessions) {
      return Status(StatusCode::RESOURCE_EXHAUSTED,
                    "max_sessions = " + std::to_string(impl_->options.max_sessions) + " reached: close a session first");
    }
  }
  auto session = std::make_shared<Session>();
  if (req->fidelity() == v1::ROBOT) {
    // the exclusive lease: held by the session object, released when it goes (closed, reaped)
    bool expected = false;
    if (!impl_->robot_leased.compare_exchange_strong(expected, true)) {
      return Status(StatusCode::RESOURCE_EXHAUSTED, "the robot is leased to another session: try again when it is closed");
    }
    session->robot_lease = std::shared_ptr<void>(nullptr, [impl = impl_.get()](void*) { impl->robot_leased = false; });
  }
  core::Scenario recorded_scenario;  // as built: what a recording's env_args name
  try {
    core::Scenario scenario;
    if (req->has_scenario()) {
      scenario = req->scenario();
      core::ValidateScenario(scenario);
      // a client's scenario names only files the server ships
      const std::vector<std::string> robots = core::ShippedRobotFiles();
      if (std::find(robots.begin(), robots.end(), scenario.arm().urdf()) == robots.end()) {
        std::string list;
        for (const std::string& r : robots) list += (list.empty() ? "" : ", ") + r;
        return Status(StatusCode::INVALID_ARGUMENT,
                      core::FieldError("scenario.arm.urdf", "\"" + scenario.arm().urdf() + "\"",
                                       "must be one of the server's robot files: " + list));
      }
    } else if (req->has_family_scenario()) {
      // a shipped family only (never a path): the client names no file
      const std::string& family = req->family_scenario().family();
      const std::vector<std::string> families = core::ListFamilies();
      if (std::find(families.begin(), families.end(), family) == families.end()) {
        std::string list;
        for (const std::string& f : families) list += (list.empty() ? "" : ", ") + f;
        return Status(StatusCode::INVALID_ARGUMENT,
                      core::FieldError("family_scenario.family", "\"" + family + "\"", "must be a shipped family: " + list));
      }
      const core::Family f = core::LoadFamily(family);
      const uint64_t seeds = uint64_t{f.train_seeds()} + f.test_seeds();
      if (req->family_scenario().seed() >= seeds) {
        return Status(StatusCode::INVALID_ARGUMENT,
                      core::FieldError("family_scenario.seed", req->family_scenario().seed(),
                                       "must be in [0, " + std::to_string(seeds) + ") (train [0, " + std::to_string(f.train_seeds()) +
                                           "), test [" + std::to_string(f.train_seeds()) + ", " + std::to_string(seeds) + "))"));
      }
      scenario = core::GenerateFromFamily(f, req->family_scenario().seed());
    } else {
      const std::string& name = req->scenario_name().empty() ? std::string(core::kDefaultScenario) : req->scenario_name();
      if (name.find('/') != std::string::npos || name.ends_with(".textproto")) {
        return Status(StatusCode::INVALID_ARGUMENT, "scenario_name = \"" + name + "\": must be a shipped scenario's name, not a path");
      }
      scenario = core::LoadScenario(name);
    }
    // admission: what the session costs, before anything is built. A reply carries every env's
    // results (and frames): sessions whose replies could not be sent are refused
    const SessionCost cost = EstimateCost(scenario, req->fidelity(), n_envs, req->send_images(), in_workers);
    if (cost.reply_bytes > impl_->options.max_reply_bytes) {
      return Status(StatusCode::INVALID_ARGUMENT,
                    core::FieldError("num_envs", n_envs,
                                     "gives replies of " + std::to_string(cost.reply_bytes >> 10) + " KiB" +
                                         (req->send_images() ? " with images" : "") + ", more than the server's largest message, " +
                                         std::to_string(impl_->options.max_reply_bytes >> 10) + " KiB: use fewer envs"));
    }
    if (Status st = impl_->admission.Reserve(cost, &session->admission); !st.ok()) return st;
    recorded_scenario = scenario;
    for (int i = 0; i < n_envs; ++i) {
      // a client that gave up (its deadline, a cancel) while its envs were built gets nothing
      // built further and nothing kept: the reservation goes with `session`
      if (Status st = Impl::GaveUp(ctx); !st.ok()) return st;
      if (req->fidelity() == v1::GRID) {
        session->envs.push_back(std::make_unique<env::GridEnv>(scenario));
      } else if (req->fidelity() == v1::ROBOT) {
        std::unique_ptr<driver::RemoteRobot> robot;
        try {
          robot = driver::RemoteRobot::Connect(impl_->options.robot_driver, impl_->options.robot_options);
        } catch (const std::runtime_error& e) {
          core::Log(core::LogLevel::kWarning, std::string("robot session: ") + e.what());
          return Status(StatusCode::UNAVAILABLE, "the robot's driver does not answer; ask the server's operator");
        }
        session->envs.push_back(std::make_unique<env::CleaningEnv>(
            scenario, std::move(robot), mode == "occluded" ? env::ObservationMode::kOccluded : env::ObservationMode::kRetract));
      } else if (in_workers) {
        WorkerOptions worker = impl_->options.worker;
        worker.test_fault = i == 0 ? req->test_fault() : "";
        worker.frames = req->send_images();  // the session's replies are all that read them
        worker.memory_limit_bytes = 2 * cost.env_bytes;  // what it was admitted for, with room to grow
        try {
          session->envs.push_back(std::make_unique<WorkerEnv>(scenario, mode, worker));
        } catch (const WorkerLost& e) {
          core::Log(core::LogLevel::kWarning, std::string("physics session: ") + e.what());
          return Status(StatusCode::UNAVAILABLE, "a physics worker could not be started; ask the server's operator");
        }
      } else {
        session->envs.push_back(sim::MakeSimCleaningEnv(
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
  session->images = req->send_images();
  session->probs = probs;
  session->encoders.assign(static_cast<size_t>(n_envs), ProbsEncoder(probs));
  // a physics step takes milliseconds: one env per task; a grid step ~0.1 µs: batches of envs
  session->grain = req->fidelity() == v1::GRID ? 64 : 1;
  session->pending_reset.assign(static_cast<size_t>(n_envs), 0);
  session->resets.assign(static_cast<size_t>(n_envs), 0);
  session->stream_seed.resize(static_cast<size_t>(n_envs));
  for (int i = 0; i < n_envs; ++i) session->stream_seed[static_cast<size_t>(i)] = req->seed() + static_cast<uint64_t>(i);
  session->owner = Impl::Identity(ctx);
  if (Status st = Impl::GaveUp(ctx); !st.ok()) return st;
  std::string id;
  {
    std::lock_guard lock(impl_->mutex);
    if (static_cast<int>(impl_->sessions.size()) >= impl_->options.max_sessions) {
      return Status(StatusCode::RESOURCE_EXHAUSTED, "max_sessions reached");
    }
    do id = NewSessionId(); while (impl_->sessions.count(id));
    if (req->record()) {  // before the session is visible: its first Reset records
      std::error_code ec;
      const std::string dir = impl_->options.record_dir + "/" + id;
      std::filesystem::create_directories(dir + "/episodes", ec);
      if (ec) {
        core::Log(core::LogLevel::kWarning, "recording: cannot create " + dir + ": " + ec.message());
        return Status(StatusCode::UNAVAILABLE, "record = true: the server cannot record now (its record directory is not writable)");
      }
      std::string text;
      google::protobuf::TextFormat::PrintToString(recorded_scenario, &text);
      session->env_args = record::EnvArgsJson(recorded_scenario.name(), text,
                                              req->fidelity() == v1::GRID ? "grid" : req->fidelity() == v1::ROBOT ? "robot" : "physics", mode);
      session->recorders.resize(static_cast<size_t>(n_envs));
      session->record_dir = dir;
      if (!impl_->assembler) impl_->assembler = std::make_shared<DatasetAssembler>();  // under impl_->mutex
      session->assembler = impl_->assembler;
    }
    impl_->sessions[id] = session;
  }
  resp->set_session_id(id);
  resp->set_num_envs(n_envs);
  const core::Spec& spec = session->envs.front()->spec();
  FillSpec(spec, session->images, session->probs, resp->mutable_spec());
  core::Log(core::LogLevel::kInfo, "session " + id + ": created for " + ctx->peer() + ": " + spec.scenario +
                                       ", " + spec.fidelity + ", " + std::to_string(n_envs) + " env(s)" +
                                       (session->images ? ", with images" : ""));
  return Status::OK;
}

Status EnvServiceImpl::GetSpec(grpc::ServerContext* ctx, const v1::SessionRequest* req, v1::CreateSessionResponse* resp) {
  const Impl::Call call(*impl_);
  std::shared_ptr<Session> s;
  std::unique_lock<std::timed_mutex> lock;
  if (Status st = impl_->Admit(ctx, req->session_id(), &s, lock); !st.ok()) return st;
  resp->set_session_id(req->session_id());
  resp->set_num_envs(static_cast<int>(s->envs.size()));
  FillSpec(s->envs.front()->spec(), s->images, s->probs, resp->mutable_spec());
  return Status::OK;
}

Status EnvServiceImpl::Reset(grpc::ServerContext* ctx, const v1::ResetRequest* req, v1::ResetResponse* resp) {
  const Impl::Call call(*impl_);
  std::shared_ptr<Session> s;
  std::unique_lock<std::timed_mutex> lock;
  if (Status st = impl_->Admit(ctx, req->session_id(), &s, lock); !st.ok()) return st;
  const int n_envs = static_cast<int>(s->envs.size());
  if (req->seeds_size() != 0 && req->seeds_size() != n_envs) {
    return Status(StatusCode::INVALID_ARGUMENT, core::FieldError("seeds", std::to_string(req->seeds_size()) + " seeds",
                                                                 "must be empty or one per env: " + std::to_string(n_envs)));
  }
  ResultsWriter out(resp->mutable_results(), n_envs, s->envs.front()->spec(), s->images, s->encoders);
  const Status st = impl_->ForEachEnv(*s, [&](int i) {
    const size_t e = static_cast<size_t>(i);
    if (req->seeds_size()) {  // a new stream
      s->stream_seed[e] = req->seeds(i);
      s->resets[e] = 0;
    }
    const uint64_t seed = Impl::NextSeed(*s, i);
    const core::StepResult& first = s->envs[e]->Reset(seed);
    s->RecordReset(e, seed, first);
    out.Put(i, first, true);
    s->pending_reset[e] = 0;
    ++s->resets[e];
  });
  if (!st.ok()) return Impl::Ended(*s, st);
  s->ever_reset = true;
  s->last_used = std::chrono::steady_clock::now();
  return Status::OK;
}

Status EnvServiceImpl::Step(grpc::ServerContext* ctx, const v1::StepRequest* req, v1::StepResponse* resp) {
  const Impl::Call call(*impl_);
  std::shared_ptr<Session> s;
  std::unique_lock<std::timed_mutex> lock;
  if (Status st = impl_->Admit(ctx, req->session_id(), &s, lock); !st.ok()) return st;
  return impl_->DoStep(*s, *req, resp);
}

Status EnvServiceImpl::StepStream(grpc::ServerContext* ctx,
                                  grpc::ServerReaderWriter<v1::StepResponse, v1::StepRequest>* stream) {
  const Impl::Call call(*impl_);
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  v1::StepRequest req;
  std::shared_ptr<Session> s;
  while (stream->Read(&req)) {
    if (!s || req.session_id() != "") {
      if (Status st = impl_->Find(ctx, req.session_id(), &s); !st.ok()) return st;
    }
    v1::StepResponse resp;
    {
      std::unique_lock<std::timed_mutex> lock;
      if (Status st = Impl::Lock(ctx, *s, lock); !st.ok()) return st;
      if (Status st = impl_->DoStep(*s, req, &resp); !st.ok()) return st;
    }
    if (!stream->Write(resp)) break;
  }
  return Status::OK;
}

Status EnvServiceImpl::CloseSession(grpc::ServerContext* ctx, const v1::SessionRequest* req, v1::CloseSessionResponse*) {
  const Impl::Call call(*impl_);
  if (Status s = impl_->Authorize(ctx); !s.ok()) return s;
  std::shared_ptr<Session> s;
  if (Status st = impl_->Find(ctx, req->session_id(), &s, /*erase=*/true); !st.ok()) return st;
  core::Log(core::LogLevel::kInfo, "session " + req->session_id() + ": closed by its client");
  return Status::OK;
}

}  // namespace cleanarena::server
