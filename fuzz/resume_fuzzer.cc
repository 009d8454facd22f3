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
#include <fstream>
#include <string>

#include "apps/tournament_report.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    // the tournament's table goes to stdout: not the fuzzer's
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, STDOUT_FILENO);
    char pattern[] = "/tmp/cleanarena-resume-fuzz-XXXXXX";
    const char* made = mkdtemp(pattern);
    if (!made) std::abort();
    return std::string(made);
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
