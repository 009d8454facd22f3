#include "env/core/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <tuple>
#include <vector>
#include <stdexcept>

namespace cleanarena::core {
namespace {

TEST(RngTest, SameSeedSameStreamOtherSeedOtherStream) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.NextU64();
    EXPECT_EQ(x, b.NextU64());
    differs |= x != c.NextU64();
  }
  EXPECT_TRUE(differs);
}

TEST(RngTest, DerivedSeedsDifferPerStream) {
  EXPECT_NE(DeriveSeed(7, 0), DeriveSeed(7, 1));
  EXPECT_NE(DeriveSeed(7, 0), DeriveSeed(8, 0));
  EXPECT_EQ(DeriveSeed(7, 3), DeriveSeed(7, 3));
}

TEST(RngTest, UniformsStayInRange) {
  Rng rng(1);
  int counts[5] = {};
  for (int i = 0; i < 50000; ++i) {
    const double u = rng.Uniform01();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    const uint64_t k = rng.UniformInt(5);
    ASSERT_LT(k, 5u);
    ++counts[k];
  }
  for (int c : counts) EXPECT_NEAR(c, 10000, 400);  // ~4.4 sigma
}

TEST(RngTest, NormalHasUnitMoments) {
  Rng rng(3);
  double sum = 0, sq = 0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double x = rng.Normal();
    sum += x;
    sq += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.02);
  EXPECT_NEAR(sq / n, 1.0, 0.02);
}

class BinomialTest : public ::testing::TestWithParam<double> {};

TEST_P(BinomialTest, MatchesMeanAndVariance) {
  const double p = GetParam();
  const int n = 100;
  BinomialSampler sampler(p, n);
  Rng rng(11);
  const int draws = 100000;
  double sum = 0, sq = 0;
  for (int i = 0; i < draws; ++i) {
    const int x = sampler.Sample(rng, n);
    ASSERT_GE(x, 0);
    ASSERT_LE(x, n);
    sum += x;
    sq += static_cast<double>(x) * x;
  }
  const double mean = sum / draws;
  const double var = sq / draws - mean * mean;
  const double true_var = n * p * (1 - p);
  EXPECT_NEAR(mean, n * p, 5 * std::sqrt(true_var / draws) + 1e-12);
  EXPECT_NEAR(var, true_var, 0.03 * true_var + 1e-12);
}

INSTANTIATE_TEST_SUITE_P(Probabilities, BinomialTest,
                         ::testing::Values(0.01, 0.03, 0.12, 0.5, 0.8, 0.97));

// Every value's frequency against the exact pmf, within 5 sd, small and large n and p on both
// sides of 1/2 (sampled as failures).
// Every way of drawing: inversion (n below max_n) from the tabled window of the cumulative
// distribution and past it (n < kWindow: the window is the whole range; means of 3 to 14: both)
// or, for n beyond kWindowMaxN, by the walk alone; and the alias table (n = max_n, up to
// kAliasMaxN).
TEST(BinomialSamplerTest, EachValueIsDrawnWithItsProbability) {
  static_assert(BinomialSampler::kWindowMaxN < 2000);
  for (const auto& [p, n, max_n] : std::vector<std::tuple<double, int, int>>{
           {0.3, 5, 600}, {0.3, 20, 600}, {0.03, 100, 600}, {0.6, 40, 600}, {0.02, 700, 800},  // inversion
           {0.002, 2000, 3000},  // inversion beyond the window's n
           {0.3, 5, 5}, {0.3, 20, 20}, {0.03, 100, 100}, {0.6, 40, 40}, {0.02, 700, 700}, {0.5, 1, 1}}) {  // alias
    BinomialSampler sampler(p, max_n);
    Rng rng(static_cast<uint64_t>(n + max_n));
    const int draws = 200000;
    std::vector<int> seen(static_cast<size_t>(n) + 1, 0);
    for (int i = 0; i < draws; ++i) ++seen[static_cast<size_t>(sampler.Sample(rng, n))];
    for (int x = 0; x <= n; ++x) {
      const double pmf = std::exp(std::lgamma(n + 1.0) - std::lgamma(x + 1.0) - std::lgamma(n - x + 1.0) +
                                  x * std::log(p) + (n - x) * std::log1p(-p));
      const double expected = draws * pmf, sd = std::sqrt(draws * pmf * (1 - pmf));
      EXPECT_NEAR(seen[static_cast<size_t>(x)], expected, 5 * sd + 1.0) << "p " << p << " n " << n << " of " << max_n << " x " << x;
    }
  }
}

static_assert(CountOnes(0) == 0 && CountOnes(~uint64_t{0}) == 64 && CountOnes(0b1011) == 3 &&
              CountOnes(uint64_t{1} << 63) == 1 && CountOnes(0x00ff00ff00ff00ffULL) == 32);

TEST(BinomialSamplerTest, EdgesAreExact) {
  Rng rng(5);
  BinomialSampler never(0.0, 50), always(1.0, 50);
  for (int n : {0, 1, 17, 50}) {
    EXPECT_EQ(never.Sample(rng, n), 0);
    EXPECT_EQ(always.Sample(rng, n), n);
  }
}

TEST(BinomialSamplerTest, RejectsBadArguments) {
  EXPECT_THROW(BinomialSampler(-0.1, 10), std::invalid_argument);
  EXPECT_THROW(BinomialSampler(1.5, 10), std::invalid_argument);
  EXPECT_THROW(BinomialSampler(0.5, -1), std::invalid_argument);
  EXPECT_THROW(BinomialSampler(0.5, 5000), std::invalid_argument);  // 0.5^5000 underflows
}

}  // namespace
}  // namespace cleanarena::core
