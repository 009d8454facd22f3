#pragma once

/// Helpers of the project's test main (tests/test_main.cc), which fails a test on any
/// warning or error logged through core::Log that the test did not announce.

#include <string>

namespace cleanarena::testing {

/// While alive, log messages at warning level or above that contain `substring` are
/// expected: they do not fail the test. The test fails if none arrived.
class ExpectLog {
 public:
  explicit ExpectLog(std::string substring);
  ~ExpectLog();
  ExpectLog(const ExpectLog&) = delete;
  ExpectLog& operator=(const ExpectLog&) = delete;

 private:
  std::string substring_;
};

}  // namespace cleanarena::testing
