#include "agents/dirt_belief.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace cleanarena::agents {
namespace {

constexpr int kRows = 10, kCols = 10, kN = kRows * kCols;

// A 10 x 10 table, k = 2 (table, dirt): every cell reads `noise` dirt (varying by a pixel or
// two, as a binomial would) except those given.
struct Readings {
  std::vector<float> probs = std::vector<float>(2 * kN);
  explicit Readings(float noise) {
    for (int c = 0; c < kN; ++c) Set(c, noise * static_cast<float>(c % 3));  // 0, 1x, 2x the noise
  }
  void Set(int cell, float dirt) {
    probs[2 * cell] = 1.0f - dirt;
    probs[2 * cell + 1] = dirt;
  }
  core::Observation Observation(std::vector<uint8_t> observed = std::vector<uint8_t>(kN, 1)) const {
    core::Observation o;
    o.class_probs = probs;
    o.observed = std::move(observed);
    return o;
  }
};

ReadingModel Removes(double rho) { return ReadingModel{.removal = {0.0, rho}, .pixels = 100.0}; }

TEST(DirtBeliefTest, NoiseOnEveryCellIsNotDirt) {
  Readings r(0.01f);
  r.Set(55, 0.4f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_NEAR(e.floor[1], 0.01, 0.006) << "the lower half of the cells' readings";
  EXPECT_EQ(e.floor[0], 0.0) << "the table: what most cells show has no floor";
  // the dirty cell: its reading less the floor, through ρ
  EXPECT_NEAR(e.now[55], 0.9 * (0.4 - e.floor[1]), 0.02);
  double rest = 0.0;
  for (int c = 0; c < kN; ++c) rest += c == 55 ? 0.0 : e.now[c];
  EXPECT_LT(rest, 0.05 * e.now[55]) << "99 noisy cells together: a twentieth of one dirty cell at most";
  EXPECT_NEAR(e.at_reset, e.total, 1e-12) << "nothing cleaned yet";
}

// Sparse noise (most cells show no pixel of dirt): the floor is what makes that share show none,
// 1 - P(none)^(1/pixels); the mean of the lower half would say 0 and make every noise pixel dirt.
TEST(DirtBeliefTest, ASparseNoiseFloorComesFromTheCellsThatShowNone) {
  Readings r(0.0f);
  for (int c = 0; c < kN; c += 5) r.Set(c, 0.01f);  // a fifth of the cells show one pixel
  r.Set(55, 0.3f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_NEAR(e.floor[1], 1.0 - std::pow(80.0 / 100.0, 1.0 / 100.0), 1e-9) << "80 of 100 cells show none";
  EXPECT_LT(e.now[5], 0.005) << "one pixel of dirt is noise here";
}

TEST(DirtBeliefTest, ACleanIsPredictedUntilItsOutcomeIsSeen) {
  Readings r(0.0f);
  r.Set(55, 0.4f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const double before = belief.Update(Removes(0.9)).now[55];
  std::vector<uint8_t> hidden(kN, 1);
  hidden[55] = 0;
  belief.Observe(55, r.Observation(hidden));  // cleaned under the arm: the stale reading stays
  EXPECT_EQ(belief.pending()[55], 1);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_NEAR(e.now[55], 0.1 * before, 0.01) << "the prediction: 10 % stays";
  // seen: the reading tells (a clean cell), and the clean is no longer pending
  r.Set(55, 0.0f);
  belief.Observe(-1, r.Observation());
  EXPECT_EQ(belief.pending()[55], 0);
  EXPECT_LT(belief.Update(Removes(0.9)).now[55], 0.005);
  EXPECT_NEAR(belief.Update(Removes(0.9)).at_reset, before, 1e-3) << "what the table showed stays";
}

// After a clean, a reading the size of the noise in a cell that was dirty is partly a remnant:
// the prediction (10 % of what was there) and the reading are combined.
TEST(DirtBeliefTest, ARemnantIsPredictedNotReadAwayAsNoise) {
  Readings r(0.015f);
  r.Set(55, 0.5f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  r.Set(55, 0.03f);  // as noisy as the noisiest clean cells
  belief.Observe(55, r.Observation());
  const auto e = belief.Update(Removes(0.9));
  EXPECT_GT(e.now[55], 0.01) << "a remnant is expected";
  EXPECT_LT(e.now[55], 0.9 * 0.5 * 0.1 + 0.02);
  double most_noise = 0.0;
  for (int c = 0; c < kN; ++c) {
    if (c != 55 && (c / kCols < 4 || c / kCols > 6)) most_noise = std::max(most_noise, e.now[c]);
  }
  EXPECT_LT(most_noise, e.now[55]) << "far from the dirt, the same reading is noise";
}

TEST(DirtBeliefTest, AModelThatRemovesNothingSeesNoDirt) {
  Readings r(0.01f);
  r.Set(55, 0.4f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.0));
  EXPECT_EQ(e.total, 0.0);
  EXPECT_EQ(e.at_reset, 0.0);
}

TEST(DirtBeliefTest, ReadingsOfACellNotCleanedReplaceEachOther) {
  Readings r(0.0f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  r.Set(33, 0.3f);  // debris pushed in from a neighbour's clean
  belief.Observe(34, r.Observation());
  EXPECT_GT(belief.Update(Removes(0.9)).now[33], 0.2) << "the new reading, not the first one";
}

}  // namespace
}  // namespace cleanarena::agents
