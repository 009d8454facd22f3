#pragma once

/// Camera frames through shared memory, for a client on the driver's own host
/// (docs/robot-driver.md#frames). A 640x480 RGB-D frame is 2.15 MB; over loopback gRPC it is
/// copied into the message, through the kernel twice and out of the message again. Here the
/// driver writes it once into a memory file and the client copies it out once; the Capture
/// reply carries everything else (size, intrinsics, pose, timestamp) and the frame's sequence.
///
/// The file is a sealed memfd: its size cannot change once created (F_SEAL_SHRINK |
/// F_SEAL_GROW | F_SEAL_SEAL), so a reader's mapping can never fault on a file cut short. The
/// client opens it by the path DriverInfo.shared_frames names, /proc/<pid>/fd/<fd>, and
/// accepts only a sealed file of the stated size whose header carries the stated token (a
/// driver on another host names a path that means nothing here, or something else: never a
/// file that passes all three).
///
/// Layout: a 64-byte header (SharedFrameHeader), then rgb (height x width x 3 bytes) and depth
/// (height x width float32, metres) at the header's offsets. The header's `seq` is a seqlock:
/// odd while the driver writes frame s (2s − 1), 2s once it is whole; a reader checks it before
/// and after copying, so a frame overwritten while read (a second client, which the protocol's
/// single lease rules out) is refused, never half-used.

#include <cstdint>
#include <memory>
#include <string>

#include "env/robot/rgbd_frame.h"

namespace cleanarena::driver {

struct SharedFrameHeader {
  char magic[8];         // "CAFRAME1"
  uint64_t token;        // the driver's random token (DriverInfo.shared_frames.token)
  uint64_t seq;          // seqlock (above), read and written atomically
  int32_t width;         // pixels
  int32_t height;
  uint64_t rgb_offset;   // bytes from the file's start
  uint64_t depth_offset;
  uint64_t reserved[2];
};
static_assert(sizeof(SharedFrameHeader) == 64);

/// The driver's side: creates the sealed file for frames of width x height.
class SharedFrameWriter {
 public:
  /// nullptr and *why set when the platform has no sealed memfds (or the size is unreasonable).
  static std::unique_ptr<SharedFrameWriter> Create(int width, int height, std::string* why);
  ~SharedFrameWriter();
  SharedFrameWriter(const SharedFrameWriter&) = delete;
  SharedFrameWriter& operator=(const SharedFrameWriter&) = delete;

  /// /proc/<pid>/fd/<fd>: where a client on this host opens it.
  const std::string& path() const { return path_; }
  uint64_t token() const { return token_; }
  int64_t size_bytes() const { return size_; }
  /// Writes `frame` (width x height, as created; checked) and returns its sequence (>= 1), or 0
  /// when the frame has another size. Not thread-safe: one writer at a time.
  uint64_t Write(const robot::RgbdFrame& frame);

 private:
  SharedFrameWriter() = default;
  int fd_ = -1;
  void* base_ = nullptr;
  int64_t size_ = 0;
  int width_ = 0, height_ = 0;
  uint64_t token_ = 0;
  uint64_t sequence_ = 0;
  std::string path_;
};

/// The client's side: the driver's file, mapped read-only.
class SharedFrameReader {
 public:
  /// nullptr and *why set unless `path` is /proc/<pid>/fd/<fd> naming a sealed file (shrink
  /// and grow sealed) of exactly size_bytes (64 B .. 1 GiB) whose header has the magic and
  /// `token`.
  static std::unique_ptr<SharedFrameReader> Open(const std::string& path, int64_t size_bytes, uint64_t token,
                                                 std::string* why);
  ~SharedFrameReader();
  SharedFrameReader(const SharedFrameReader&) = delete;
  SharedFrameReader& operator=(const SharedFrameReader&) = delete;

  /// Copies frame `sequence` (width x height) into f.rgb / f.depth data and sizes: "" on
  /// success, else why not (another frame there, sizes or offsets outside the file, torn).
  std::string Read(uint64_t sequence, int width, int height, robot::RgbdFrame& f) const;

 private:
  SharedFrameReader() = default;
  const void* base_ = nullptr;
  int64_t size_ = 0;
};

}  // namespace cleanarena::driver
