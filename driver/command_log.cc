#include "driver/command_log.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace cleanarena::driver {

uint64_t Fnv1a64(const std::string& bytes) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

CommandLog::CommandLog(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("command log " + path + ": cannot open for appending: " + std::strerror(errno));
}

CommandLog::~CommandLog() {
  if (fd_ >= 0) ::close(fd_);
}

void CommandLog::Append(const std::string& kind, nlohmann::json body) {
  const double t = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const nlohmann::json record = {{"seq", seq_++}, {"t", t}, {"kind", kind}, {"body", std::move(body)}};
  const std::string json = record.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  char sum[24];
  std::snprintf(sum, sizeof sum, "\t%016llx\n", static_cast<unsigned long long>(Fnv1a64(json)));
  const std::string line = json + sum;
  // one write: a kill leaves the record whole or cut at the end, never interleaved
  size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ++failures_;
      return;
    }
    done += static_cast<size_t>(n);
  }
}

std::vector<nlohmann::json> ReadCommandLog(const std::string& path, size_t* dropped) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("command log " + path + ": cannot read");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string all = ss.str();
  std::vector<nlohmann::json> records;
  size_t at = 0;
  while (at < all.size()) {
    const size_t end = all.find('\n', at);
    if (end == std::string::npos) break;  // cut by a kill
    const std::string line = all.substr(at, end - at);
    const size_t tab = line.rfind('\t');
    if (tab == std::string::npos) break;
    const std::string json = line.substr(0, tab);
    char want[24];
    std::snprintf(want, sizeof want, "%016llx", static_cast<unsigned long long>(Fnv1a64(json)));
    if (line.substr(tab + 1) != want) break;
    try {
      records.push_back(nlohmann::json::parse(json));
    } catch (const nlohmann::json::exception&) {
      break;
    }
    at = end + 1;
  }
  if (dropped) *dropped = all.size() - at;
  return records;
}

}  // namespace cleanarena::driver
