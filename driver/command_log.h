#pragma once

/// An append-only log of every command a RemoteRobot sends and every answer it gets
/// (docs/robot-driver.md#the-command-log). One record per line: a JSON object, a tab, and the
/// FNV-1a 64 checksum of the JSON in hex. Each record is one write(2) to a file opened with
/// O_APPEND, so a process killed at any moment leaves every record before the last one whole;
/// ReadCommandLog returns the records up to the last complete one with a valid checksum.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace cleanarena::driver {

class CommandLog {
 public:
  /// Opens (creates) `path` for appending; throws std::runtime_error naming the path and errno.
  explicit CommandLog(const std::string& path);
  ~CommandLog();
  CommandLog(const CommandLog&) = delete;
  CommandLog& operator=(const CommandLog&) = delete;

  /// Appends {"seq", "t" (wall clock, s), "kind", "body"}. Never throws: a failed write is
  /// counted (failures()) and reported by the caller.
  void Append(const std::string& kind, nlohmann::json body);
  int failures() const { return failures_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  uint64_t seq_ = 0;
  int failures_ = 0;
};

uint64_t Fnv1a64(const std::string& bytes);

/// The records of a log, up to the last complete one whose checksum matches. `dropped` (if not
/// null): the trailing bytes that did not form one (a record cut by a kill).
std::vector<nlohmann::json> ReadCommandLog(const std::string& path, size_t* dropped = nullptr);

}  // namespace cleanarena::driver
