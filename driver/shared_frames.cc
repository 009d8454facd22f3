#include "driver/shared_frames.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <random>

namespace cleanarena::driver {
namespace {

constexpr char kMagic[8] = {'C', 'A', 'F', 'R', 'A', 'M', 'E', '1'};
constexpr int64_t kMaxBytes = int64_t{1} << 30;
constexpr unsigned kSeals = F_SEAL_SHRINK | F_SEAL_GROW;

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

// "/proc/<digits>/fd/<digits>", nothing else
bool IsProcFdPath(const std::string& p) {
  auto digits = [&](size_t& i) {
    const size_t start = i;
    while (i < p.size() && p[i] >= '0' && p[i] <= '9') ++i;
    return i > start && i - start <= 10;
  };
  size_t i = 0;
  if (p.compare(0, 6, "/proc/") != 0) return false;
  i = 6;
  if (!digits(i) || p.compare(i, 4, "/fd/") != 0) return false;
  i += 4;
  return digits(i) && i == p.size();
}

std::atomic_ref<uint64_t> Seq(const SharedFrameHeader* h) { return std::atomic_ref<uint64_t>(const_cast<uint64_t&>(h->seq)); }

}  // namespace

std::unique_ptr<SharedFrameWriter> SharedFrameWriter::Create(int width, int height, std::string* why) {
  if (width < 1 || height < 1 || width > 8192 || height > 8192) {
    *why = "frame size " + std::to_string(width) + "x" + std::to_string(height) + " must be within 1..8192 a side";
    return nullptr;
  }
  const int64_t px = int64_t{width} * height;
  const int64_t size = static_cast<int64_t>(sizeof(SharedFrameHeader)) + px * 3 + px * 4 + 8;
  std::unique_ptr<SharedFrameWriter> w(new SharedFrameWriter());
  w->fd_ = memfd_create("cleanarena-frames", MFD_CLOEXEC | MFD_ALLOW_SEALING);
  if (w->fd_ < 0) {
    *why = Errno("memfd_create");
    return nullptr;
  }
  if (ftruncate(w->fd_, size) != 0) {
    *why = Errno("ftruncate");
    return nullptr;
  }
  if (fcntl(w->fd_, F_ADD_SEALS, kSeals | F_SEAL_SEAL) != 0) {
    *why = Errno("sealing the frame file");
    return nullptr;
  }
  void* base = mmap(nullptr, static_cast<size_t>(size), PROT_READ | PROT_WRITE, MAP_SHARED, w->fd_, 0);
  if (base == MAP_FAILED) {
    *why = Errno("mmap");
    return nullptr;
  }
  w->base_ = base;
  w->size_ = size;
  w->width_ = width;
  w->height_ = height;
  std::random_device rd;
  w->token_ = (uint64_t{rd()} << 32) ^ rd() ^ (uint64_t{1} << 63);  // never 0
  w->path_ = "/proc/" + std::to_string(getpid()) + "/fd/" + std::to_string(w->fd_);
  auto* h = static_cast<SharedFrameHeader*>(base);
  std::memcpy(h->magic, kMagic, sizeof kMagic);
  h->token = w->token_;
  h->seq = 0;
  h->width = width;
  h->height = height;
  h->rgb_offset = sizeof(SharedFrameHeader);
  h->depth_offset = (sizeof(SharedFrameHeader) + static_cast<uint64_t>(px) * 3 + 7) / 8 * 8;  // float-aligned
  return w;
}

SharedFrameWriter::~SharedFrameWriter() {
  if (base_ != nullptr) munmap(base_, static_cast<size_t>(size_));
  if (fd_ >= 0) close(fd_);
}

uint64_t SharedFrameWriter::Write(const robot::RgbdFrame& frame) {
  const size_t px = static_cast<size_t>(width_) * static_cast<size_t>(height_);
  if (frame.rgb.width != width_ || frame.rgb.height != height_ || frame.rgb.data.size() != px * 3 ||
      frame.depth.width != width_ || frame.depth.height != height_ || frame.depth.data.size() != px) {
    return 0;
  }
  auto* h = static_cast<SharedFrameHeader*>(base_);
  const uint64_t s = ++sequence_;
  Seq(h).store(2 * s - 1, std::memory_order_relaxed);  // writing
  std::atomic_thread_fence(std::memory_order_release);
  char* bytes = static_cast<char*>(base_);
  std::memcpy(bytes + h->rgb_offset, frame.rgb.data.data(), px * 3);
  std::memcpy(bytes + h->depth_offset, frame.depth.data.data(), px * sizeof(float));
  Seq(h).store(2 * s, std::memory_order_release);  // whole
  return s;
}

std::unique_ptr<SharedFrameReader> SharedFrameReader::Open(const std::string& path, int64_t size_bytes, uint64_t token,
                                                           std::string* why) {
  if (!IsProcFdPath(path)) {
    *why = "shared_frames.path = \"" + path.substr(0, 64) + "\" must be /proc/<pid>/fd/<fd>";
    return nullptr;
  }
  if (size_bytes < static_cast<int64_t>(sizeof(SharedFrameHeader)) || size_bytes > kMaxBytes) {
    *why = "shared_frames.size_bytes = " + std::to_string(size_bytes) + " must be in [64, 2^30]";
    return nullptr;
  }
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *why = Errno("opening " + path);
    return nullptr;
  }
  // sealed against shrinking and growing, so that no read of the mapping can fault; a file that
  // cannot be sealed (not a memfd) is refused
  const int seals = fcntl(fd, F_GET_SEALS);
  struct stat st {};
  const bool stat_ok = fstat(fd, &st) == 0;
  if (seals < 0 || (static_cast<unsigned>(seals) & kSeals) != kSeals || !stat_ok || st.st_size != size_bytes) {
    close(fd);
    *why = path + " is not a sealed frame file of " + std::to_string(size_bytes) + " bytes";
    return nullptr;
  }
  void* base = mmap(nullptr, static_cast<size_t>(size_bytes), PROT_READ, MAP_SHARED, fd, 0);
  close(fd);
  if (base == MAP_FAILED) {
    *why = Errno("mmap " + path);
    return nullptr;
  }
  std::unique_ptr<SharedFrameReader> r(new SharedFrameReader());
  r->base_ = base;
  r->size_ = size_bytes;
  const auto* h = static_cast<const SharedFrameHeader*>(base);
  if (std::memcmp(h->magic, kMagic, sizeof kMagic) != 0 || h->token != token) {
    *why = path + " is not this driver's frame file (magic or token differ)";
    return nullptr;
  }
  return r;
}

SharedFrameReader::~SharedFrameReader() {
  if (base_ != nullptr) munmap(const_cast<void*>(base_), static_cast<size_t>(size_));
}

std::string SharedFrameReader::Read(uint64_t sequence, int width, int height, robot::RgbdFrame& f) const {
  const auto* h = static_cast<const SharedFrameHeader*>(base_);
  const uint64_t before = Seq(h).load(std::memory_order_acquire);
  if (before != 2 * sequence) {
    return "shared frame " + std::to_string(sequence) + " is not in the file (its seqlock reads " + std::to_string(before) + ")";
  }
  // each header field read once: the driver may write the file at any time
  const int64_t w = h->width, hh = h->height;
  const uint64_t rgb_at = h->rgb_offset, depth_at = h->depth_offset;
  if (w != width || hh != height) {
    return "shared frame is " + std::to_string(w) + "x" + std::to_string(hh) + ", the reply says " + std::to_string(width) +
           "x" + std::to_string(height);
  }
  const uint64_t px = static_cast<uint64_t>(w) * static_cast<uint64_t>(hh);
  const uint64_t size = static_cast<uint64_t>(size_);
  if (rgb_at < sizeof(SharedFrameHeader) || rgb_at > size || px * 3 > size - rgb_at || depth_at < sizeof(SharedFrameHeader) ||
      depth_at > size || px * 4 > size - depth_at) {
    return "shared frame offsets (rgb " + std::to_string(rgb_at) + ", depth " + std::to_string(depth_at) +
           ") lie outside the file's " + std::to_string(size) + " bytes";
  }
  f.rgb.width = f.depth.width = static_cast<int>(w);
  f.rgb.height = f.depth.height = static_cast<int>(hh);
  f.rgb.channels = 3;
  f.depth.channels = 1;
  f.rgb.data.resize(px * 3);
  f.depth.data.resize(px);
  const char* bytes = static_cast<const char*>(base_);
  std::memcpy(f.rgb.data.data(), bytes + rgb_at, px * 3);
  std::memcpy(f.depth.data.data(), bytes + depth_at, px * sizeof(float));
  std::atomic_thread_fence(std::memory_order_acquire);
  if (Seq(h).load(std::memory_order_relaxed) != before) return "shared frame " + std::to_string(sequence) + " was overwritten while read";
  return "";
}

}  // namespace cleanarena::driver
