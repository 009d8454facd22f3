#include "apps/process.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <new>

#include "record/recording.h"

extern char** environ;

namespace cleanarena::apps {

int RunProgram(const std::vector<std::string>& argv, bool quiet) {
  if (argv.empty()) return -1;
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (quiet) posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return -1;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

namespace {

void ReadRecordingWhole(const std::string& path) {
  record::Recording rec;
  try {
    rec = record::OpenRecording(path);
  } catch (const std::exception&) {
    return;  // a file it refuses: the caller reads it again and says why
  }
  for (const std::string& demo : rec.demos) {
    try {
      record::ReadDemo(path, demo);
    } catch (const std::exception&) {
    }
  }
}

}  // namespace

std::string ReadRecordingIsolated(const std::string& path) {
  return RunIsolated([&] { ReadRecordingWhole(path); }, int64_t{4} << 30, 600);
}

std::string RunIsolated(const std::function<void()>& fn, int64_t memory_bytes, int seconds) {
  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC) != 0) return std::string("could not be isolated: pipe: ") + std::strerror(errno);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(pipe_fds[0]), ::close(pipe_fds[1]);
    return std::string("could not be isolated: fork: ") + std::strerror(errno);
  }
  if (pid == 0) {  // the child: limits, the work, and what happened down the pipe
    ::close(pipe_fds[0]);
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
    // (sanitizers reserve terabytes of address space for their shadow: no limit under them)
    const rlimit as{static_cast<rlim_t>(memory_bytes), static_cast<rlim_t>(memory_bytes)};
    ::setrlimit(RLIMIT_AS, &as);
#endif
    ::alarm(static_cast<unsigned>(seconds));
    std::string what;
    int code = 0;
    try {
      fn();
    } catch (const std::bad_alloc&) {
      what = "ran out of memory (over " + std::to_string(memory_bytes >> 20) + " MiB)";
      code = 3;
    } catch (const std::exception& e) {
      what = std::string("threw: ") + e.what();
      code = 3;
    }
    for (size_t at = 0; at < what.size();) {
      const ssize_t n = ::write(pipe_fds[1], what.data() + at, what.size() - at);
      if (n <= 0) break;
      at += static_cast<size_t>(n);
    }
    ::_exit(code);
  }
  ::close(pipe_fds[1]);
  std::string what;
  char buf[512];
  for (;;) {
    const ssize_t n = ::read(pipe_fds[0], buf, sizeof buf);
    if (n > 0) {
      what.append(buf, static_cast<size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  ::close(pipe_fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return std::string("could not be isolated: waitpid: ") + std::strerror(errno);
  }
  if (WIFEXITED(status)) {
    if (WEXITSTATUS(status) == 0) return "";
    return what.empty() ? "exited with status " + std::to_string(WEXITSTATUS(status)) : what;
  }
  const int sig = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  if (sig == SIGALRM) return "did not finish within " + std::to_string(seconds) + " s";
  return "was killed by signal " + std::to_string(sig) + " (" + ::strsignal(sig) + ")";
}

}  // namespace cleanarena::apps
