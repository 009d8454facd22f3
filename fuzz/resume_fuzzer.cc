// Fuzz target: a tournament's episodes.jsonl as found on disk (torn by a kill, edited, from
// another version or program) resumed by `cleanarena tournament` (apps::RunTournamentCommand,
// a short GridEnv run). Any contents must resume: lines it can count are counted once, the
// rest are kept or dropped and their episodes run again; an exception, a crash, a sanitizer
// report or a hang is a finding (docs/architecture.md#errors).
//   scripts/dev fuzz [seconds]   libFuzzer, clang 14, ASan + UBSan
//   ctest -R fuzz.               replays fuzz/corpus/resume (any compiler)
#include <fcntl.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "apps/tournament_report.h"

namespace {
const std::string* made_dir = nullptr;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    // the tournament's table goes to stdout: not the fuzzer's
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, STDOUT_FILENO);
    // in memory where there is a tmpfs: the tournament writes its files atomically (fsync each),
    // and on a disk that is most of an input's time (under ASan on this VM, beside a 2-thread
    // tournament: 30 → 75 inputs/s; alone, 155)
    for (const char* base : {"/dev/shm", "/tmp"}) {
      std::string pattern = std::string(base) + "/cleanarena-resume-fuzz-XXXXXX";
      if (const char* made = mkdtemp(pattern.data())) {
        // memory, on a tmpfs: not left behind (a copy the exit handler owns: the static below
        // is destroyed before handlers registered during its initialisation run). A run stopped
        // by a signal exits without the handlers: its directory stays (the name says whose)
        made_dir = new std::string(made);
        std::atexit([] { std::filesystem::remove_all(*made_dir); });
        return *made_dir;
      }
    }
    std::abort();
  }();
  {
    std::ofstream out(dir + "/episodes.jsonl", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  cleanarena::apps::TournamentOptions opt;
  opt.scenarios = {"paper-env-1"};
  opt.agents = {"random", "oracle"};
  opt.seeds = 2;
  opt.fidelity = "grid";
  opt.max_actions = 4;
  opt.threads = 1;
  opt.out = dir;
  cleanarena::apps::RunTournamentCommand(opt);  // throws only for bad options, which these are not
  return 0;
}
