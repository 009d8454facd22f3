#pragma once

/// One log sink for the whole library. Components log through Log(); the default sink
/// writes warnings and errors to stderr. Tests install a sink that fails the test on any
/// warning it did not expect (tests/test_main.cc).

#include <functional>
#include <string_view>

namespace cleanarena::core {

enum class LogLevel { kDebug, kInfo, kWarning, kError };

using LogSink = std::function<void(LogLevel, std::string_view message)>;

/// Replaces the sink; returns the previous one. Thread-safe.
LogSink SetLogSink(LogSink sink);

/// Sends a message to the sink. Thread-safe.
void Log(LogLevel level, std::string_view message);

}  // namespace cleanarena::core
