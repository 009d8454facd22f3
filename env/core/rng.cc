#include "env/core/rng.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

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

int BinomialSampler::Invert(Rng& rng, int n) const {
  int x = 0;
  if (small_p_ > 0.0 && n > 0) {
    double u = rng.Uniform01();
    if (static_cast<size_t>(n) * kWindow < window_.size()) {
      const double* cdf = &window_[static_cast<size_t>(n) * kWindow];
      for (int i = 0; i < kWindow; ++i) x += u >= cdf[i] ? 1 : 0;
      if (x < kWindow) return flipped_ ? n - x : x;
      x = 0;  // beyond the window: the walk, from the start, with the same u
    }
    double f = q_pow_[static_cast<size_t>(n)];
    while (u >= f && x < n) {
      u -= f;
      f *= static_cast<double>(n - x) * step_[static_cast<size_t>(x)];
      ++x;
    }
  }
  return flipped_ ? n - x : x;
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
  // the window: the first kWindow values of each n's cumulative distribution, summed in the
  // walk's order
  if (small_p_ > 0.0) {
    const int rows = std::min(max_n, kWindowMaxN) + 1;
    window_.assign(static_cast<size_t>(rows) * kWindow, std::numeric_limits<double>::infinity());
    for (int n = 1; n < rows; ++n) {
      double f = q_pow_[static_cast<size_t>(n)], cdf = 0.0;
      for (int x = 0; x < std::min(n, kWindow); ++x) {
        cdf += f;
        window_[static_cast<size_t>(n) * kWindow + static_cast<size_t>(x)] = cdf;
        f *= static_cast<double>(n - x) * step_[static_cast<size_t>(x)];
      }
    }
  }
  // the alias table of Binomial(max_n, small_p) (Vose): each column x holds 1/(max_n + 1) of
  // the mass, pmf(x) · (max_n + 1) of it x's own, the rest one other value's
  if (max_n > kAliasMaxN || !(small_p_ > 0.0)) return;
  const size_t N = static_cast<size_t>(max_n) + 1;
  std::vector<double> scaled(N);
  double f = q_pow_.back();
  for (size_t x = 0; x < N; ++x) {
    scaled[x] = f * static_cast<double>(N);
    if (x + 1 < N) f *= static_cast<double>(max_n - static_cast<int>(x)) * step_[x];
  }
  alias_.assign(N, Alias{~uint64_t{0}, 0});
  std::vector<size_t> small, large;
  for (size_t x = 0; x < N; ++x) (scaled[x] < 1.0 ? small : large).push_back(x);
  while (!small.empty() && !large.empty()) {
    const size_t s = small.back(), l = large.back();
    small.pop_back();
    alias_[s] = {static_cast<uint64_t>(std::ldexp(std::max(0.0, scaled[s]), 64)), static_cast<int32_t>(l)};
    scaled[l] -= 1.0 - scaled[s];
    if (scaled[l] < 1.0) {
      large.pop_back();
      small.push_back(l);
    }
  }
  // what is left holds a whole column (to rounding): always itself
  for (size_t x : large) alias_[x] = {~uint64_t{0}, static_cast<int32_t>(x)};
  for (size_t x : small) alias_[x] = {~uint64_t{0}, static_cast<int32_t>(x)};
}

}  // namespace cleanarena::core
