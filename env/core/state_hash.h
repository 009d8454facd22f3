#pragma once

/// StateHasher: a 64-bit fingerprint of a simulator's state, for verified replay (a recorded
/// episode re-run must reach the same state after every step). FNV-1a over 8-byte words (each
/// product folded), with a final avalanche; not cryptographic — it detects divergence, it does
/// not resist forgery. Doubles are hashed by their bits (−0.0 and 0.0 differ, as they may in the
/// next step).

#include <cstdint>
#include <cstring>
#include <span>
#include <type_traits>

namespace cleanarena::core {

class StateHasher {
 public:
  void Bytes(const void* data, size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    // eight bytes at a time (FNV-1a over words, then over the tail's bytes): a GridEnv state is
    // a few kilobytes, hashed at every recorded step
    for (; size >= 8; p += 8, size -= 8) {
      uint64_t word;
      std::memcpy(&word, p, 8);
      h_ = (h_ ^ word) * 0x100000001b3ULL;
      h_ ^= h_ >> 29;
    }
    for (; size > 0; ++p, --size) h_ = (h_ ^ *p) * 0x100000001b3ULL;
  }
  template <typename T>
  void Add(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    Bytes(&value, sizeof value);
  }
  template <typename T>
  void Add(std::span<const T> values) {
    static_assert(std::is_trivially_copyable_v<T>);
    Add(values.size());
    Bytes(values.data(), values.size_bytes());
  }
  /// The fingerprint of everything added so far.
  uint64_t Digest() const {
    uint64_t x = h_;  // SplitMix64's finaliser: nearby states give unrelated digests
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
  }

 private:
  uint64_t h_ = 0xcbf29ce484222325ULL;
};

}  // namespace cleanarena::core
