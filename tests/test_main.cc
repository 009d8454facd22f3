#include "tests/test_main.h"

#include <gtest/gtest.h>

#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "env/core/log.h"

namespace cleanarena::testing {
namespace {

struct Expected {
  std::string substring;
  int seen = 0;
};

std::mutex g_mutex;
std::vector<Expected> g_expected;

void FailOnUnexpected(core::LogLevel level, std::string_view message) {
  if (level < core::LogLevel::kWarning) return;
  {
    std::lock_guard lock(g_mutex);
    for (Expected& e : g_expected) {
      if (message.find(e.substring) != std::string_view::npos) {
        ++e.seen;
        return;
      }
    }
  }
  ADD_FAILURE() << "unexpected " << (level == core::LogLevel::kWarning ? "warning" : "error")
                << " logged: " << message;
}

}  // namespace

ExpectLog::ExpectLog(std::string substring) : substring_(std::move(substring)) {
  std::lock_guard lock(g_mutex);
  g_expected.push_back({substring_, 0});
}

ExpectLog::~ExpectLog() {
  std::lock_guard lock(g_mutex);
  for (auto it = g_expected.begin(); it != g_expected.end(); ++it) {
    if (it->substring == substring_) {
      EXPECT_GT(it->seen, 0) << "expected a log message containing \"" << substring_ << "\"";
      g_expected.erase(it);
      break;
    }
  }
}

}  // namespace cleanarena::testing

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  cleanarena::core::SetLogSink(cleanarena::testing::FailOnUnexpected);
  return RUN_ALL_TESTS();
}
