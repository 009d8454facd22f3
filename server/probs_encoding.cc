#include "server/probs_encoding.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

namespace cleanarena::server {

const char* ProbsEncodingName(ProbsEncoding e) {
  switch (e) {
    case ProbsEncoding::kFloat16:
      return "float16";
    case ProbsEncoding::kUint8:
      return "uint8";
    case ProbsEncoding::kFloat32:
      break;
  }
  return "float32";
}

size_t ProbsEncodingBytes(ProbsEncoding e) {
  return e == ProbsEncoding::kFloat32 ? 4 : e == ProbsEncoding::kFloat16 ? 2 : 1;
}

bool ParseProbsEncoding(const std::string& name, ProbsEncoding* out) {
  for (ProbsEncoding e : {ProbsEncoding::kFloat32, ProbsEncoding::kFloat16, ProbsEncoding::kUint8}) {
    if (name == ProbsEncodingName(e)) {
      *out = e;
      return true;
    }
  }
  return false;
}

uint16_t FloatToHalf(float f) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  const uint32_t sign = (x >> 16) & 0x8000u;
  const uint32_t exp = (x >> 23) & 0xffu;
  uint32_t mant = x & 0x7fffffu;
  if (exp == 0xff) return static_cast<uint16_t>(sign | 0x7c00u | (mant ? 0x200u : 0u));  // inf, NaN
  int e = static_cast<int>(exp) - 127 + 15;
  if (e >= 0x1f) return static_cast<uint16_t>(sign | 0x7c00u);  // overflow: inf
  if (e <= 0) {  // subnormal half (or zero)
    if (e < -10) return static_cast<uint16_t>(sign);
    mant |= 0x800000u;
    const int shift = 14 - e;
    uint32_t h = mant >> shift;
    const uint32_t rest = mant & ((1u << shift) - 1u), half = 1u << (shift - 1);
    if (rest > half || (rest == half && (h & 1u))) ++h;
    return static_cast<uint16_t>(sign | h);
  }
  uint32_t h = (static_cast<uint32_t>(e) << 10) | (mant >> 13);
  const uint32_t rest = mant & 0x1fffu;
  if (rest > 0x1000u || (rest == 0x1000u && (h & 1u))) ++h;  // may carry into the exponent: right
  return static_cast<uint16_t>(sign | h);
}

float HalfToFloat(uint16_t h) {
  const uint32_t sign = (static_cast<uint32_t>(h) & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  const uint32_t mant = h & 0x3ffu;
  uint32_t x;
  if (exp == 0) {
    if (mant == 0) {
      x = sign;
    } else {  // subnormal: value = mant · 2^-24
      const float v = std::ldexp(static_cast<float>(mant), -24);
      return sign ? -v : v;
    }
  } else if (exp == 0x1f) {
    x = sign | 0x7f800000u | (mant << 13);
  } else {
    x = sign | ((exp - 15 + 127) << 23) | (mant << 13);
  }
  float f;
  std::memcpy(&f, &x, 4);
  return f;
}

void EncodeProbs(ProbsEncoding e, const float* probs, size_t rows, size_t k, char* out) {
  const size_t count = rows * k;
  if (e == ProbsEncoding::kFloat32) {
    std::memcpy(out, probs, count * sizeof(float));  // little-endian hosts
    return;
  }
  if (e == ProbsEncoding::kFloat16) {
    for (size_t i = 0; i < count; ++i) {
      const uint16_t h = FloatToHalf(probs[i]);
      std::memcpy(out + 2 * i, &h, 2);
    }
    return;
  }
  // uint8: each row scaled to 255 units, floored, and the units its floors lost (fewer than k)
  // given to the values with the largest remainders (ties: the lower class), so that the row
  // sums to 255. No allocation or sort: a row has at most a few classes (k <= 8 on a valid
  // scenario; a larger k takes a copy per row).
  std::vector<float> wide(k > 8 ? k : 0);
  for (size_t r = 0; r < rows; ++r) {
    const float* p = probs + r * k;
    uint8_t* q = reinterpret_cast<uint8_t*>(out) + r * k;
    float local[8];
    float* rest = k > 8 ? wide.data() : local;
    float sum = 0.0f;
    for (size_t j = 0; j < k; ++j) sum += std::isfinite(p[j]) ? std::clamp(p[j], 0.0f, 1.0f) : 0.0f;
    if (!(sum > 0.0f)) {  // no mass at all: all of it on the first class
      for (size_t j = 0; j < k; ++j) q[j] = j == 0 ? 255 : 0;
      continue;
    }
    const float scale = 255.0f / sum;
    int units = 0;
    for (size_t j = 0; j < k; ++j) {
      const float v = (std::isfinite(p[j]) ? std::clamp(p[j], 0.0f, 1.0f) : 0.0f) * scale;
      const int f = std::min(static_cast<int>(v), 255);  // v >= 0: truncation is the floor
      q[j] = static_cast<uint8_t>(f);
      rest[j] = v - static_cast<float>(f);
      units += f;
    }
    // the `deficit` (< k) largest remainders get a unit each: a value's rank among them, without
    // branches (a row has few classes; the rounds of a selection loop mispredict)
    const int deficit = 255 - units;
    for (size_t j = 0; j < k; ++j) {
      int rank = 0;
      for (size_t i = 0; i < k; ++i) rank += (rest[i] > rest[j]) | ((rest[i] == rest[j]) & (i < j));
      q[j] = static_cast<uint8_t>(q[j] + (rank < deficit));
    }
  }
}

void ProbsEncoder::Encode(const float* probs, size_t rows, size_t k, char* out) {
  const size_t bytes = ProbsEncodingBytes(e_), count = rows * k;
  if (e_ == ProbsEncoding::kFloat32) {
    EncodeProbs(e_, probs, rows, k, out);
    return;
  }
  if (seen_.size() != count) {  // the first call (or a table of another size)
    seen_.assign(probs, probs + count);
    sent_.resize(count * bytes);
    EncodeProbs(e_, probs, rows, k, sent_.data());
  } else {
    for (size_t r = 0; r < rows; ++r) {
      const float* row = probs + r * k;
      float* last = seen_.data() + r * k;
      if (std::memcmp(row, last, k * sizeof(float)) == 0) continue;
      std::memcpy(last, row, k * sizeof(float));
      EncodeProbs(e_, row, 1, k, sent_.data() + r * k * bytes);
    }
  }
  std::memcpy(out, sent_.data(), count * bytes);
}

void DecodeProbs(ProbsEncoding e, const char* in, size_t rows, size_t k, float* out) {
  const size_t count = rows * k;
  if (e == ProbsEncoding::kFloat32) {
    std::memcpy(out, in, count * sizeof(float));
  } else if (e == ProbsEncoding::kFloat16) {
    for (size_t i = 0; i < count; ++i) {
      uint16_t h;
      std::memcpy(&h, in + 2 * i, 2);
      out[i] = HalfToFloat(h);
    }
  } else {
    const uint8_t* q = reinterpret_cast<const uint8_t*>(in);
    for (size_t i = 0; i < count; ++i) out[i] = static_cast<float>(q[i]) / 255.0f;
  }
}

}  // namespace cleanarena::server
