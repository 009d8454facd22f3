#include "env/core/log.h"

#include <cstdio>
#include <mutex>
#include <utility>

namespace cleanarena::core {
namespace {

std::mutex& SinkMutex() {
  static std::mutex mutex;
  return mutex;
}

void DefaultSink(LogLevel level, std::string_view message) {
  if (level < LogLevel::kWarning) return;
  const char* tag = level == LogLevel::kWarning ? "warning" : "error";
  std::fprintf(stderr, "cleanarena %s: %.*s\n", tag, static_cast<int>(message.size()),
               message.data());
}

LogSink& Sink() {
  static LogSink sink = DefaultSink;
  return sink;
}

}  // namespace

LogSink SetLogSink(LogSink sink) {
  std::lock_guard lock(SinkMutex());
  return std::exchange(Sink(), sink ? std::move(sink) : LogSink(DefaultSink));
}

void Log(LogLevel level, std::string_view message) {
  std::lock_guard lock(SinkMutex());
  Sink()(level, message);
}

}  // namespace cleanarena::core
