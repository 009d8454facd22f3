#include "apps/process.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace cleanarena::apps {
namespace {

// What a child running a parse can do to itself is reported, never done to the caller: it
// returns (""), throws, crashes, hangs past its deadline, or runs past its memory.
TEST(RunIsolatedTest, ACrashHangOrBlowUpEndsTheChildAndIsNamed) {
  constexpr int64_t kMemory = int64_t{512} << 20;
  EXPECT_EQ(RunIsolated([] {}, kMemory, 10), "");
  EXPECT_EQ(RunIsolated([] { throw std::runtime_error("bad attribute"); }, kMemory, 10), "threw: bad attribute");
  const std::string crash = RunIsolated([] { std::abort(); }, kMemory, 10);
  EXPECT_NE(crash.find("was killed by signal 6"), std::string::npos) << crash;
  const std::string hang = RunIsolated([] {
    for (;;) ::pause();  // until a signal: the deadline's
  }, kMemory, 1);
  EXPECT_EQ(hang, "did not finish within 1 s");
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
  const std::string blown = RunIsolated([] {
    std::vector<char> big(size_t{2} << 30, 1);  // 2 GiB against a 512 MiB limit
    if (big[12345] != 1) std::abort();
  }, kMemory, 10);
  EXPECT_EQ(blown, "ran out of memory (over 512 MiB)");
#endif
}

}  // namespace
}  // namespace cleanarena::apps
