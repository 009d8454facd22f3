#include "env/core/rng.h"

#include <cmath>
#include <stdexcept>

#include "env/core/check.h"
#include "env/core/errors.h"

namespace cleanarena::core {
namespace {

__extension__ typedef unsigned __int128 U128;

uint64_t SplitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

uint64_t DeriveSeed(uint64_t seed, uint64_t stream) {
  uint64_t state = seed ^ (0xD1B54A32D192ED03ull * (stream + 1));
  SplitMix64(state);
  return SplitMix64(state);
}

void Rng::Seed(uint64_t seed) {
  uint64_t state = seed;
  for (uint64_t& word : s_) word = SplitMix64(state);
}

uint64_t Rng::UniformInt(uint64_t bound) {
  CLEANARENA_CHECK(bound > 0);
  U128 m = static_cast<U128>(NextU64()) * bound;
  uint64_t low = static_cast<uint64_t>(m);
  if (low < bound) {
    const uint64_t threshold = -bound % bound;
    while (low < threshold) {
      m = static_cast<U128>(NextU64()) * bound;
      low = static_cast<uint64_t>(m);
    }
  }
  return static_cast<uint64_t>(m >> 64);
}

double Rng::Normal() {
  double u, v, s;
  do {
    u = Uniform(-1.0, 1.0);
    v = Uniform(-1.0, 1.0);
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  return u * std::sqrt(-2.0 * std::log(s) / s);
}

BinomialSampler::BinomialSampler(double p, int max_n) : p_(p) {
  if (!(p >= 0.0 && p <= 1.0)) throw std::invalid_argument(FieldError("p", p, "must be in [0, 1]"));
  if (max_n < 0 || max_n > 100000) {
    throw std::invalid_argument(FieldError("max_n", max_n, "must be in [0, 100000]"));
  }
  flipped_ = p > 0.5;
  small_p_ = flipped_ ? 1.0 - p : p;
  ratio_ = small_p_ < 1.0 ? small_p_ / (1.0 - small_p_) : 0.0;
  q_pow_.resize(static_cast<size_t>(max_n) + 1);
  step_.resize(static_cast<size_t>(max_n) + 1);
  for (int x = 0; x <= max_n; ++x) step_[static_cast<size_t>(x)] = ratio_ / (x + 1);
  double q_n = 1.0;
  for (int n = 0; n <= max_n; ++n) {
    q_pow_[static_cast<size_t>(n)] = q_n;
    q_n *= 1.0 - small_p_;
  }
  // inversion starts from (1 - p)^n: it must not underflow
  if (q_pow_.back() < 1e-300) {
    throw std::invalid_argument(FieldError("max_n", max_n, "too large for p = " +
                                           std::to_string(p) + ": (1 - p)^max_n underflows"));
  }
}

}  // namespace cleanarena::core
