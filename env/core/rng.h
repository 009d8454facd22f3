#pragma once

/// The one random number generator of the project: every env and agent owns one, seeded
/// from its episode seed; there is no global generator. Algorithms are fixed (xoshiro256++
/// seeded by splitmix64, Lemire's bounded integers, inversion for binomials), so a seed
/// gives the same stream on every platform and standard library.

#include <cstdint>
#include <span>
#include <vector>

#include "env/core/check.h"

namespace cleanarena::core {

/// Mixes a seed with a stream id, so that one episode seed can feed several independent
/// generators (env, agent, noise) without correlation.
uint64_t DeriveSeed(uint64_t seed, uint64_t stream);

class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { Seed(seed); }

  void Seed(uint64_t seed);

  /// Uniform 64-bit value.
  uint64_t NextU64() {
    const uint64_t result = Rotl(s_[0] + s_[3], 23) + s_[0];
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  /// Uniform in [0, 1), 53 bits.
  double Uniform01() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }

  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }

  /// Uniform integer in [0, bound), bound > 0 (Lemire's nearly divisionless method).
  uint64_t UniformInt(uint64_t bound);

  /// Two independent uniform integers in [0, a) and [0, b), 0 < a, b < 2^32, from the two
  /// halves of one 64-bit draw (Lemire's method on each half, exact: a rejected half is
  /// redrawn on its own).
  void UniformInt2(uint32_t a, uint32_t b, uint32_t& ra, uint32_t& rb) {
    const uint64_t x = NextU64();
    if (!Lemire32(static_cast<uint32_t>(x), a, ra)) ra = static_cast<uint32_t>(UniformInt(a));
    if (!Lemire32(static_cast<uint32_t>(x >> 32), b, rb)) rb = static_cast<uint32_t>(UniformInt(b));
  }

  /// Standard normal (Marsaglia polar method).
  double Normal();

  /// The generator's state (for state fingerprints: two generators with the same state draw
  /// the same numbers).
  std::span<const uint64_t, 4> state() const { return s_; }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  // Maps 32 random bits to [0, bound); false when Lemire's method rejects them.
  static bool Lemire32(uint32_t bits, uint32_t bound, uint32_t& out) {
    const uint64_t m = static_cast<uint64_t>(bits) * bound;
    const uint32_t low = static_cast<uint32_t>(m);
    if (low < bound && low < static_cast<uint32_t>(-bound) % bound) return false;
    out = static_cast<uint32_t>(m >> 32);
    return true;
  }
  uint64_t s_[4];
};

/// The number of ones in x (std::popcount compiles to a library call without -mpopcnt).
constexpr int CountOnes(uint64_t x) {
  x = x - ((x >> 1) & 0x5555555555555555ULL);
  x = (x & 0x3333333333333333ULL) + ((x >> 2) & 0x3333333333333333ULL);
  x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0fULL;
  return static_cast<int>((x * 0x0101010101010101ULL) >> 56);
}

/// Exact Binomial(n, p) sampling for a fixed p and n <= max_n, by inversion: one uniform u
/// against the cumulative distribution. For n <= kWindowMaxN the first kWindow values of each
/// n's cumulative distribution are tabled, and u is compared with all of them at once
/// (branch-free: where the draw lands is not a branch to mispredict); only a u beyond them
/// (rare where n * min(p, 1 - p) is small, as pixel counts and noise rates make it) walks the
/// pmf from a table of (1 - p)^n: n * min(p, 1 - p) + 1 multiply-adds, no pow/log per sample.
/// For n = max_n (a whole cell's pixels, the count most draws have) with max_n <= kAliasMaxN,
/// from an alias table (Walker/Vose) instead: one 64-bit draw and one lookup.
class BinomialSampler {
 public:
  /// max_n up to which n = max_n draws use the alias table (its size: 16 bytes per value).
  static constexpr int kAliasMaxN = 4096;
  /// Values of the cumulative distribution tabled per n (8 doubles: a cache line a row).
  static constexpr int kWindow = 8;
  /// n up to which the window is tabled (its size: 64 bytes per n).
  static constexpr int kWindowMaxN = 1024;

  /// p in [0, 1], max_n in [0, 100000].
  BinomialSampler(double p, int max_n);

  double p() const { return p_; }
  int max_n() const { return static_cast<int>(q_pow_.size()) - 1; }

  /// A draw from Binomial(n, p); n in [0, max_n].
  int Sample(Rng& rng, int n) const {
    CLEANARENA_CHECK(n >= 0 && n <= max_n());
    if (n == max_n() && !alias_.empty()) {
      // column c uniform in [0, max_n], from the high half of u * (max_n + 1); the low half
      // (uniform given c, to within (max_n + 1) / 2^64) against the column's threshold
      __extension__ typedef unsigned __int128 U128;
      const U128 m = static_cast<U128>(rng.NextU64()) * alias_.size();
      const Alias& a = alias_[static_cast<size_t>(m >> 64)];
      const int x = static_cast<uint64_t>(m) < a.threshold ? static_cast<int>(m >> 64) : a.other;
      return flipped_ ? n - x : x;
    }
    return Invert(rng, n);
  }

 private:
  double p_;
  double small_p_;            // min(p, 1 - p)
  double ratio_;              // small_p / (1 - small_p)
  bool flipped_;              // p > 0.5: sample failures
  std::vector<double> q_pow_; // (1 - small_p)^n for n in [0, max_n]
  std::vector<double> step_;  // ratio / (x + 1) for x in [0, max_n): the pmf recurrence
  // window_[n * kWindow + x]: P(X <= x) of Binomial(n, small_p) for x < n, +inf for x >= n
  std::vector<double> window_;
  // inversion: u against the window, or past it the walk of the pmf f(x) = C(n, x) p^x q^(n-x)
  // until the cumulative sum passes u
  int Invert(Rng& rng, int n) const;
  struct Alias {
    uint64_t threshold;  // column x is x below it (of 2^64), `other` above
    int32_t other;
  };
  std::vector<Alias> alias_;  // [max_n + 1] for Binomial(max_n, small_p); empty beyond kAliasMaxN
};

}  // namespace cleanarena::core
