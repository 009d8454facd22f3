#pragma once

// ByteReader: a fuzz input read as a sequence of choices (integers in ranges, flags, strings,
// doubles), for targets that build structured requests from bytes. Past the end every read
// returns the smallest choice, so any input is a valid sequence. Header-only, no dependency
// (the replay binaries build with any compiler, without clang's FuzzedDataProvider).

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <cstring>
#include <initializer_list>
#include <string>

namespace cleanarena::fuzz {

class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}

  size_t remaining() const { return size_ - at_; }

  /// An integer in [lo, hi] (lo <= hi), from as many bytes as the range needs.
  template <class T>
  T Int(T lo, T hi) {
    const uint64_t range = static_cast<uint64_t>(hi) - static_cast<uint64_t>(lo);
    uint64_t v = 0;
    for (uint64_t left = range; left > 0 && at_ < size_; left >>= 8) v = (v << 8) | data_[at_++];
    return static_cast<T>(static_cast<uint64_t>(lo) + (range == UINT64_MAX ? v : v % (range + 1)));
  }
  /// Any value of T.
  template <class T>
  T Any() {
    T v{};
    const size_t n = std::min(sizeof(T), remaining());
    std::memcpy(&v, data_ + at_, n);
    at_ += n;
    return v;
  }
  bool Bool() { return Int<int>(0, 1) == 1; }
  /// A double: mostly the raw bits (NaN, infinities, denormals included), sometimes small.
  double Double() { return Bool() ? Any<double>() : static_cast<double>(Int<int>(-1000, 1000)) / 100.0; }
  /// Up to max_length bytes (the length first).
  std::string String(size_t max_length) {
    const size_t n = std::min(Int<size_t>(0, max_length), remaining());
    std::string s(reinterpret_cast<const char*>(data_ + at_), n);
    at_ += n;
    return s;
  }
  /// Up to max_length characters of valid UTF-8 (7-bit: proto3 strings must be UTF-8, and a
  /// message that is not does not parse at all — gRPC's answer, not the handler's).
  std::string Text(size_t max_length) {
    std::string s = String(max_length);
    for (char& c : s) c = static_cast<char>(c & 0x7f);
    return s;
  }
  template <class T>
  T Pick(std::initializer_list<T> values) {
    return *(values.begin() + Int<size_t>(0, values.size() - 1));
  }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t at_ = 0;
};

}  // namespace cleanarena::fuzz
