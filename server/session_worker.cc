#include "server/session_worker.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <new>
#include <thread>

#include "env/cleaning_env.h"
#include "env/core/errors.h"
#include "env/sim/sim_env.h"

extern char** environ;

namespace cleanarena::server {
namespace {

// The wire: each message is a u64 length and that many bytes; inside, PODs in the host's
// byte order (both ends are the same binary on the same machine) and vectors as a u64 count
// and their elements.
constexpr uint64_t kMaxMessage = uint64_t{1} << 31;  // 2 GiB: far above any frame

enum Op : uint8_t { kReset = 1, kStep = 2 };
enum Reply : uint8_t { kOk = 0, kInvalidArgument = 1, kFailedPrecondition = 2, kRobotFault = 3, kError = 4, kFatal = 5 };

class Writer {
 public:
  template <typename T>
  void Pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    bytes_.append(p, sizeof v);
  }
  template <typename T>
  void Vec(const std::vector<T>& v) {
    Pod<uint64_t>(v.size());
    bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void Str(const std::string& s) {
    Pod<uint64_t>(s.size());
    bytes_.append(s);
  }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

class Reader {
 public:
  explicit Reader(const std::string& bytes) : bytes_(bytes) {}
  template <typename T>
  T Pod() {
    static_assert(std::is_trivially_copyable_v<T>);
    Need(sizeof(T));
    T v;
    std::memcpy(&v, bytes_.data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  template <typename T>
  void Vec(std::vector<T>& v) {
    const uint64_t n = Pod<uint64_t>();
    if (n > (bytes_.size() - at_) / sizeof(T)) throw std::runtime_error("a vector longer than its message");
    v.resize(static_cast<size_t>(n));
    std::memcpy(v.data(), bytes_.data() + at_, static_cast<size_t>(n) * sizeof(T));
    at_ += static_cast<size_t>(n) * sizeof(T);
  }
  std::string Str() {
    const uint64_t n = Pod<uint64_t>();
    Need(n);
    std::string s = bytes_.substr(at_, static_cast<size_t>(n));
    at_ += static_cast<size_t>(n);
    return s;
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  void Need(uint64_t n) const {
    if (n > bytes_.size() - at_) throw std::runtime_error("a message shorter than its fields");
  }
  const std::string& bytes_;
  size_t at_ = 0;
};

void WriteBox(Writer& w, const core::BoxSpace& b) {
  w.Pod(static_cast<uint8_t>(b.dtype));
  w.Vec(b.shape);
  w.Pod(b.low);
  w.Pod(b.high);
}
core::BoxSpace ReadBox(Reader& r) {
  core::BoxSpace b;
  b.dtype = static_cast<core::DType>(r.Pod<uint8_t>());
  r.Vec(b.shape);
  b.low = r.Pod<double>();
  b.high = r.Pod<double>();
  return b;
}

void WriteSpec(Writer& w, const core::Spec& s) {
  w.Str(s.scenario);
  w.Str(s.fidelity);
  w.Pod<int32_t>(s.grid.rows());
  w.Pod<int32_t>(s.grid.cols());
  w.Pod(s.grid.cell_size_m());
  w.Pod(static_cast<uint8_t>(s.grid.metric()));
  w.Pod<int32_t>(s.num_classes);
  w.Pod<int32_t>(s.max_actions);
  w.Pod(s.reward_alpha);
  w.Pod<uint8_t>(s.rgb.has_value());
  if (s.rgb) WriteBox(w, *s.rgb);
  w.Pod<uint8_t>(s.depth.has_value());
  if (s.depth) WriteBox(w, *s.depth);
}
core::Spec ReadSpec(Reader& r) {
  std::string scenario = r.Str(), fidelity = r.Str();
  const int rows = r.Pod<int32_t>(), cols = r.Pod<int32_t>();
  const double cell = r.Pod<double>();
  const auto metric = static_cast<core::DistanceMetric>(r.Pod<uint8_t>());
  const int k = r.Pod<int32_t>(), max_actions = r.Pod<int32_t>();
  const double alpha = r.Pod<double>();
  core::Spec s = core::MakeSpec(std::move(scenario), std::move(fidelity), core::CellGrid(rows, cols, cell, metric), k,
                                max_actions, alpha);
  if (r.Pod<uint8_t>()) s.rgb = ReadBox(r);
  if (r.Pod<uint8_t>()) s.depth = ReadBox(r);
  return s;
}

template <typename T>
void WriteImage(Writer& w, const core::Image<T>& img) {
  w.Pod<int32_t>(img.width);
  w.Pod<int32_t>(img.height);
  w.Pod<int32_t>(img.channels);
  w.Vec(img.data);
}
template <typename T>
void ReadImage(Reader& r, core::Image<T>& img) {
  img.width = r.Pod<int32_t>();
  img.height = r.Pod<int32_t>();
  img.channels = r.Pod<int32_t>();
  r.Vec(img.data);
  if (img.width < 0 || img.height < 0 || img.channels < 0 ||
      img.data.size() != static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * static_cast<size_t>(img.channels)) {
    throw std::runtime_error("an image whose size does not match its data");
  }
}

// Everything of a StepResult (the frames only with `frames`), and the env's extras after it.
void WriteResult(Writer& w, const core::Env& env, const core::StepResult& r, bool frames) {
  const core::Observation& o = r.observation;
  w.Vec(o.class_probs);
  w.Pod(o.tool_cell);
  w.Vec(o.observed);
  WriteImage(w, frames ? o.rgb : core::Image<uint8_t>{});
  WriteImage(w, frames ? o.depth : core::Image<float>{});
  w.Pod(r.reward);
  w.Pod<uint8_t>(r.terminated);
  w.Pod<uint8_t>(r.truncated);
  const core::Info& i = r.info;
  w.Vec(i.action_mask);
  w.Pod(i.acted_cell);
  w.Vec(i.cell_transitions);
  w.Pod(i.changed_fraction);
  w.Pod(i.travel_m);
  w.Pod(i.action_seconds);
  w.Pod(i.actions_taken);
  w.Str(i.fault);
  const core::GroundTruth& g = i.privileged;
  w.Pod<uint8_t>(g.available);
  w.Pod(g.dirt_fraction);
  w.Vec(g.dirt_per_cell);
  w.Vec(g.dirt_classes);
  w.Pod(g.unreachable_fraction);
  w.Pod<uint8_t>(g.table_clean);
  w.Vec(g.true_transitions);
  w.Vec(env.class_colors());
  const std::optional<uint64_t> hash = env.StateHash();
  w.Pod<uint8_t>(hash.has_value());
  w.Pod<uint64_t>(hash.value_or(0));
  const std::span<const int32_t> cells = env.PixelCells();
  w.Vec(std::vector<int32_t>(cells.begin(), cells.end()));
}

// The parent's copy of the result; truncation and actions_taken are the base class's (the
// worker's env did the same).
void ReadResult(Reader& r, core::StepResult& out, std::vector<float>& colors, std::optional<uint64_t>& hash,
                std::vector<int32_t>& pixel_cells) {
  core::Observation& o = out.observation;
  r.Vec(o.class_probs);
  o.tool_cell = r.Pod<int32_t>();
  r.Vec(o.observed);
  ReadImage(r, o.rgb);
  ReadImage(r, o.depth);
  out.reward = r.Pod<double>();
  out.terminated = r.Pod<uint8_t>() != 0;
  out.truncated = r.Pod<uint8_t>() != 0;
  core::Info& i = out.info;
  r.Vec(i.action_mask);
  i.acted_cell = r.Pod<int32_t>();
  r.Vec(i.cell_transitions);
  i.changed_fraction = r.Pod<double>();
  i.travel_m = r.Pod<double>();
  i.action_seconds = r.Pod<double>();
  r.Pod<int32_t>();  // actions_taken: the base class counts
  i.fault = r.Str();
  core::GroundTruth& g = i.privileged;
  g.available = r.Pod<uint8_t>() != 0;
  g.dirt_fraction = r.Pod<double>();
  r.Vec(g.dirt_per_cell);
  r.Vec(g.dirt_classes);
  g.unreachable_fraction = r.Pod<double>();
  g.table_clean = r.Pod<uint8_t>() != 0;
  r.Vec(g.true_transitions);
  r.Vec(colors);
  const bool has_hash = r.Pod<uint8_t>() != 0;
  const uint64_t h = r.Pod<uint64_t>();
  hash = has_hash ? std::optional<uint64_t>(h) : std::nullopt;
  r.Vec(pixel_cells);
  if (!r.done()) throw std::runtime_error("bytes after the result");
}

// Writes all of `bytes` (false: the peer is gone).
bool WriteAll(int fd, const char* data, size_t size) {
  while (size > 0) {
    const ssize_t n = ::send(fd, data, size, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}
bool Send(int fd, const std::string& message) {
  const uint64_t size = message.size();
  return WriteAll(fd, reinterpret_cast<const char*>(&size), sizeof size) && WriteAll(fd, message.data(), message.size());
}

// Reads exactly `size` bytes by `deadline` (a negative timeout: none). "" on success, else why not.
std::string ReadAll(int fd, char* data, size_t size, std::chrono::steady_clock::time_point deadline, bool timed) {
  while (size > 0) {
    if (timed) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return "timeout";
      pollfd p{fd, POLLIN, 0};
      const int ready = ::poll(&p, 1, static_cast<int>(std::min<int64_t>(left.count(), 1 << 30)));
      if (ready < 0 && errno == EINTR) continue;
      if (ready == 0) return "timeout";
    }
    const ssize_t n = ::recv(fd, data, size, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n == 0) return "closed";
    if (n < 0) return std::strerror(errno);
    data += n;
    size -= static_cast<size_t>(n);
  }
  return "";
}
std::string Receive(int fd, std::string& message, std::chrono::milliseconds timeout, bool timed = true) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  uint64_t size = 0;
  if (std::string e = ReadAll(fd, reinterpret_cast<char*>(&size), sizeof size, deadline, timed); !e.empty()) return e;
  if (size > kMaxMessage) return "a message of " + std::to_string(size) + " bytes";
  message.resize(static_cast<size_t>(size));
  return ReadAll(fd, message.data(), message.size(), deadline, timed);
}

struct Fault {
  std::string kind;  // "" = none
  int step = 0;
};
// RssAnon of /proc/PID/status, bytes (0 where it cannot be read).
int64_t PrivateResidentBytes(pid_t pid) {
  if (pid <= 0) return 0;
  std::FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/status").c_str(), "re");
  if (!f) return 0;
  char line[256];
  long long kib = 0;
  while (std::fgets(line, sizeof line, f)) {
    if (std::sscanf(line, "RssAnon: %lld kB", &kib) == 1) break;
  }
  std::fclose(f);
  return static_cast<int64_t>(kib) * 1024;
}

Fault ParseFault(const std::string& text) {
  if (text.empty()) return {};
  const size_t at = text.find('@');
  const std::string kind = text.substr(0, at);
  int step = -1;
  if (at != std::string::npos) {
    try {
      size_t used = 0;
      step = std::stoi(text.substr(at + 1), &used);
      if (used != text.size() - at - 1) step = -1;
    } catch (const std::exception&) {
      step = -1;
    }
  }
  if ((kind != "crash" && kind != "hang" && kind != "nan" && kind != "alloc" && kind != "grow") || step < 1 || step > 100000) {
    throw std::invalid_argument(core::FieldError("test_fault", text, "must be \"\" or KIND@STEP with KIND crash, hang, nan, alloc or grow and STEP in [1, 100000]"));
  }
  return {kind, step};
}

std::string Describe(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return "killed by signal " + std::to_string(sig) + " (" + (strsignal(sig) ? strsignal(sig) : "?") + ")";
  }
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  return "ended";
}

// Waits up to `grace` for the child, then kills it and reaps it. What became of it.
std::string Reap(pid_t pid, std::chrono::milliseconds grace) {
  if (pid <= 0) return "";
  int status = 0;
  const auto until = std::chrono::steady_clock::now() + grace;
  while (std::chrono::steady_clock::now() < until) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return Describe(status);
    if (r < 0 && errno != EINTR) return "";
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, SIGKILL);
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return "did not end: killed";
}

}  // namespace

void ValidateTestFault(const std::string& fault) { ParseFault(fault); }

WorkerEnv::Started WorkerEnv::Start(const core::Scenario& scenario, const std::string& mode, const WorkerOptions& options) {
  if (mode != "retract" && mode != "occluded") {
    throw std::invalid_argument(core::FieldError("observation_mode", mode, "must be retract or occluded"));
  }
  ParseFault(options.test_fault);
  int fds[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) {
    throw WorkerLost(std::string("session worker: socketpair: ") + std::strerror(errno));
  }
  // the child's end as its fd 3 (dup2 clears close-on-exec); posix_spawn, not fork: the server
  // is multi-threaded
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 3);
  std::string exe = options.executable.empty() ? "/proc/self/exe" : options.executable;
  std::string sub = "session-worker", fd = "3";
  char* argv[] = {exe.data(), sub.data(), fd.data(), nullptr};
  pid_t pid = -1;
  const int rc = ::posix_spawn(&pid, exe.c_str(), &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[1]);
  if (rc != 0) {
    ::close(fds[0]);
    throw WorkerLost("session worker: cannot start " + exe + ": " + std::strerror(rc));
  }
  Started s;
  s.pid = pid;
  s.fd = fds[0];
  auto fail = [&](const std::string& why) {
    ::close(s.fd);
    const std::string end = Reap(pid, std::chrono::milliseconds(200));
    throw WorkerLost("session worker " + std::to_string(pid) + ": " + why + (end.empty() ? "" : " (" + end + ")"));
  };
  Writer w;
  w.Str(scenario.SerializeAsString());
  w.Str(mode);
  w.Str(options.test_fault);
  w.Pod<uint8_t>(options.frames);
  if (!Send(s.fd, w.bytes())) fail("gone before it was sent its scenario");
  std::string reply;
  if (std::string e = Receive(s.fd, reply, options.start_timeout); !e.empty()) fail("no answer while building its env: " + e);
  try {
    Reader r(reply);
    const uint8_t status = r.Pod<uint8_t>();
    if (status != kOk) {
      const std::string what = r.Str();
      ::close(s.fd);
      Reap(pid, std::chrono::milliseconds(1000));
      if (status == kInvalidArgument) throw std::invalid_argument(what);
      throw WorkerLost("session worker " + std::to_string(pid) + ": building its env: " + what);
    }
    s.spec = ReadSpec(r);
  } catch (const std::runtime_error& e) {
    if (dynamic_cast<const WorkerLost*>(&e)) throw;
    fail(std::string("a malformed answer: ") + e.what());
  }
  return s;
}

WorkerEnv::WorkerEnv(const core::Scenario& scenario, const std::string& mode, const WorkerOptions& options)
    : WorkerEnv(Start(scenario, mode, options), options) {}

WorkerEnv::WorkerEnv(Started s, const WorkerOptions& options)
    : core::Env(std::move(s.spec)),
      pid_(s.pid),
      fd_(s.fd),
      call_timeout_(options.call_timeout),
      memory_limit_(options.memory_limit_bytes) {}

WorkerEnv::~WorkerEnv() {
  if (fd_ >= 0) ::close(fd_);  // the worker ends at end of file
  Reap(pid_, std::chrono::milliseconds(2000));
}

void WorkerEnv::Lose(const std::string& what) {
  if (fd_ >= 0) ::close(fd_), fd_ = -1;
  if (pid_ > 0) ::kill(pid_, SIGKILL);  // never kill(-1): that would be every process we may signal
  const std::string end = Reap(pid_, std::chrono::milliseconds(2000));
  pid_ = -1;
  lost_ = "the session's physics worker " + what + (end.empty() ? "" : " (" + end + ")") + ": the session cannot go on; close it";
  throw WorkerLost(lost_);
}

void WorkerEnv::Call(const std::string& request, core::StepResult& result) {
  if (!lost_.empty()) throw WorkerLost(lost_);
  if (!Send(fd_, request)) Lose("is gone");
  std::string reply;
  if (std::string e = Receive(fd_, reply, call_timeout_); !e.empty()) {
    Lose(e == "timeout" ? "did not answer within " + std::to_string(call_timeout_.count()) + " ms" : "is gone (" + e + ")");
  }
  uint8_t status = kError;
  std::string what;
  try {
    Reader r(reply);
    status = r.Pod<uint8_t>();
    if (status == kOk) {
      ReadResult(r, result, class_colors_, state_hash_, pixel_cells_);
    } else {
      what = r.Str();
    }
  } catch (const std::runtime_error& e) {
    Lose(std::string("answered garbage: ") + e.what());
  }
  switch (status) {
    case kOk:
      break;
    case kInvalidArgument:
      throw std::invalid_argument(what);
    case kFailedPrecondition:
      throw core::FailedPrecondition(what);
    case kRobotFault:
      throw env::RobotFault(what);
    case kError:
      throw std::runtime_error(what);
    default:
      Lose("failed: " + what);
  }
  // a worker whose physics blew up says so in its numbers: never hand them on
  if (!std::isfinite(result.reward)) Lose("returned a reward of " + std::to_string(result.reward));
  if (const std::string bad = core::CheckObservation(spec(), result.observation); !bad.empty()) {
    Lose("returned a bad observation: " + bad);
  }
  const size_t n = static_cast<size_t>(spec().num_cells()), k = static_cast<size_t>(spec().num_classes);
  if (result.info.action_mask.size() != n + 1 || result.info.cell_transitions.size() != k * k) {
    Lose("returned a result of the wrong size");
  }
  // what it holds now: a session does not get more of the server than it was admitted for
  resident_bytes_ = PrivateResidentBytes(pid_);
  if (memory_limit_ > 0 && resident_bytes_ > memory_limit_) {
    Lose("held " + std::to_string(resident_bytes_ >> 20) + " MiB of private memory, over the " +
         std::to_string(memory_limit_ >> 20) + " MiB its session may (twice what it was admitted for)");
  }
}

void WorkerEnv::DoReset(uint64_t seed, core::StepResult& result) {
  Writer w;
  w.Pod<uint8_t>(kReset);
  w.Pod(seed);
  Call(w.bytes(), result);
}

void WorkerEnv::DoStep(int cell, core::StepResult& result) {
  Writer w;
  w.Pod<uint8_t>(kStep);
  w.Pod<int32_t>(cell);
  Call(w.bytes(), result);
}

int RunSessionWorker(int fd) {
  // the parent's stop signals are not the worker's: it ends when its socket closes
  signal(SIGPIPE, SIG_IGN);
  sigset_t none;
  sigemptyset(&none);
  pthread_sigmask(SIG_SETMASK, &none, nullptr);
  signal(SIGINT, SIG_IGN);
  signal(SIGTERM, SIG_DFL);
  std::string message;
  if (!Receive(fd, message, std::chrono::milliseconds(0), false).empty()) return 2;
  std::unique_ptr<core::Env> env;
  Fault fault;
  bool frames = true;
  auto reply_error = [&](Reply kind, const std::string& what) {
    Writer w;
    w.Pod<uint8_t>(kind);
    w.Str(what);
    return Send(fd, w.bytes());
  };
  try {
    Reader r(message);
    core::Scenario scenario;
    if (!scenario.ParseFromString(r.Str())) throw std::invalid_argument("scenario: not a Scenario message");
    const std::string mode = r.Str();
    fault = ParseFault(r.Str());
    frames = r.Pod<uint8_t>() != 0;
    env = sim::MakeSimCleaningEnv(scenario, mode == "occluded" ? env::ObservationMode::kOccluded : env::ObservationMode::kRetract);
  } catch (const std::invalid_argument& e) {
    reply_error(kInvalidArgument, e.what());
    return 1;
  } catch (const std::exception& e) {
    reply_error(kError, e.what());
    return 1;
  }
  {
    Writer w;
    w.Pod<uint8_t>(kOk);
    WriteSpec(w, env->spec());
    if (!Send(fd, w.bytes())) return 0;
  }
  int steps = 0;
  for (;;) {
    if (!Receive(fd, message, std::chrono::milliseconds(0), false).empty()) return 0;  // the parent let go
    Writer w;
    try {
      Reader r(message);
      const uint8_t op = r.Pod<uint8_t>();
      const core::StepResult* result = nullptr;
      if (op == kReset) {
        result = &env->Reset(r.Pod<uint64_t>());
      } else if (op == kStep) {
        const int cell = r.Pod<int32_t>();
        if (!fault.kind.empty() && ++steps == fault.step) {
          if (fault.kind == "crash") std::abort();
          if (fault.kind == "hang") {
            for (;;) pause();
          }
          if (fault.kind == "alloc") throw std::bad_alloc();
          if (fault.kind == "grow") {  // a leak the worker survives: kept, every page touched
            static std::vector<char> kept;
            kept.assign(size_t{256} << 20, 1);  // with its own ~72 MiB at 640x480, over twice its admitted 72 MiB
          }
        }
        result = &env->Step({cell});
      } else {
        throw std::runtime_error("unknown call " + std::to_string(op));
      }
      w.Pod<uint8_t>(kOk);
      if (fault.kind == "nan" && steps == fault.step) {
        core::StepResult broken = *result;
        broken.reward = std::nan("");
        WriteResult(w, *env, broken, frames);
      } else {
        WriteResult(w, *env, *result, frames);
      }
    } catch (const std::invalid_argument& e) {
      if (!reply_error(kInvalidArgument, e.what())) return 0;
      continue;
    } catch (const core::FailedPrecondition& e) {
      if (!reply_error(kFailedPrecondition, e.what())) return 0;
      continue;
    } catch (const env::RobotFault& e) {
      if (!reply_error(kRobotFault, e.what())) return 0;
      continue;
    } catch (const std::bad_alloc&) {
      reply_error(kFatal, "out of memory");  // the env's state is not to be trusted after it
      return 3;
    } catch (const std::exception& e) {
      if (!reply_error(kError, e.what())) return 0;
      continue;
    }
    if (!Send(fd, w.bytes())) return 0;
  }
}

}  // namespace cleanarena::server
