// The compact encodings of class probabilities (server/probs_encoding.h): exact where the
// maths is (row sums, half-precision bit patterns), bounded where it rounds.
#include "server/probs_encoding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace cleanarena::server {
namespace {

TEST(ProbsEncodingTest, Uint8RowsSumTo255AndEachValueIsWithinOneUnit) {
  std::mt19937 rng(7);
  std::vector<std::vector<float>> rows = {{1.0f, 0.0f, 0.0f}, {1.0f / 3, 1.0f / 3, 1.0f / 3}, {0.5f, 0.5f},
                                          {1e-6f, 1.0f - 2e-6f, 1e-6f}, {0.0f, 0.0f, 0.0f, 1.0f}};
  for (int r = 0; r < 2000; ++r) {  // random rows of 2..8 classes, some with many tiny values
    std::vector<float> row(2 + rng() % 7);
    float sum = 0.0f;
    for (float& v : row) sum += v = std::pow(std::uniform_real_distribution<float>(0.0f, 1.0f)(rng), 1.0f + static_cast<float>(r % 5));
    for (float& v : row) v /= sum;
    rows.push_back(row);
  }
  for (const auto& p : rows) {
    std::vector<char> q(p.size());
    EncodeProbs(ProbsEncoding::kUint8, p.data(), 1, p.size(), q.data());
    int total = 0;
    std::vector<float> back(p.size());
    DecodeProbs(ProbsEncoding::kUint8, q.data(), 1, p.size(), back.data());
    for (size_t j = 0; j < p.size(); ++j) {
      total += static_cast<uint8_t>(q[j]);
      EXPECT_LT(std::abs(back[j] - p[j]), 1.0f / 255 + 1e-6f) << "class " << j;
    }
    EXPECT_EQ(total, 255) << "the row's units";
  }
}

TEST(ProbsEncodingTest, HalfPrecisionHasIeeeBitsAndRoundsToNearest) {
  EXPECT_EQ(FloatToHalf(0.0f), 0x0000);
  EXPECT_EQ(FloatToHalf(1.0f), 0x3c00);
  EXPECT_EQ(FloatToHalf(0.5f), 0x3800);
  EXPECT_EQ(FloatToHalf(65504.0f), 0x7bff);
  EXPECT_EQ(FloatToHalf(1e6f), 0x7c00) << "overflow: infinity";
  EXPECT_EQ(FloatToHalf(std::ldexp(1.0f, -24)), 0x0001) << "the smallest subnormal";
  EXPECT_EQ(FloatToHalf(1e-9f), 0x0000) << "underflow: zero";
  EXPECT_EQ(FloatToHalf(1.0f + std::ldexp(1.0f, -11)), 0x3c00) << "a tie goes to even";
  EXPECT_EQ(FloatToHalf(1.0f + 3 * std::ldexp(1.0f, -11)), 0x3c02) << "a tie goes to even";
  EXPECT_TRUE(std::isnan(HalfToFloat(FloatToHalf(std::numeric_limits<float>::quiet_NaN()))));
  EXPECT_EQ(HalfToFloat(0x0001), std::ldexp(1.0f, -24));
  for (int i = 0; i <= 10000; ++i) {  // probabilities: within half a unit in the last place
    const float p = static_cast<float>(i) / 10000.0f;
    EXPECT_LE(std::abs(HalfToFloat(FloatToHalf(p)) - p), std::ldexp(1.0f, -12)) << p;
  }
}

// The encoder that re-encodes only changed rows writes what a full encode would, every call.
TEST(ProbsEncodingTest, AnEncoderThatKeepsUnchangedRowsWritesWhatAFullEncodeWould) {
  std::mt19937 rng(3);
  const size_t rows = 40, k = 4;
  std::vector<float> table(rows * k, 0.25f);
  for (ProbsEncoding e : {ProbsEncoding::kFloat16, ProbsEncoding::kUint8, ProbsEncoding::kFloat32}) {
    ProbsEncoder encoder(e);
    const size_t bytes = rows * k * ProbsEncodingBytes(e);
    for (int step = 0; step < 50; ++step) {
      for (int changes = static_cast<int>(rng() % 4); changes > 0; --changes) {  // a few rows change a step
        float* row = &table[(rng() % rows) * k];
        float sum = 0.0f;
        for (size_t j = 0; j < k; ++j) sum += row[j] = std::uniform_real_distribution<float>(0.0f, 1.0f)(rng);
        for (size_t j = 0; j < k; ++j) row[j] /= sum;
      }
      std::vector<char> kept(bytes), full(bytes);
      encoder.Encode(table.data(), rows, k, kept.data());
      EncodeProbs(e, table.data(), rows, k, full.data());
      ASSERT_EQ(kept, full) << ProbsEncodingName(e) << ", step " << step;
    }
  }
}

}  // namespace
}  // namespace cleanarena::server
