#include "agents/dirt_belief.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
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

ReadingModel Removes(double rho) { return ReadingModel{.removal = {0.0, rho}, .pixels = 100.0, .removal_variance = {}, .measured = {}}; }

// A 10 x 10 table, k = 3: the table, a second surface (a patch, a stain), dirt; all zero until set.
struct ThreeClasses {
  std::vector<float> probs = std::vector<float>(3 * kN, 0.0f);
  void Set(int cell, float table, float surface, float dirt) {
    probs[static_cast<size_t>(3 * cell)] = table;
    probs[static_cast<size_t>(3 * cell + 1)] = surface;
    probs[static_cast<size_t>(3 * cell + 2)] = dirt;
  }
};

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

// Sparse noise (most cells show no pixel of dirt): noise counts are Poisson(λ) on the clean
// cells, λ fitted to the cells that show few pixels (here at most one: truncated there, the
// maximum-likelihood λ is exactly the cells showing one over those showing none). The mean of
// the lower half would say 0 and make every noise pixel dirt; the share showing none alone
// would count the dirty cell as noise.
TEST(DirtBeliefTest, ASparseNoiseFloorIsFittedToTheCellsThatShowLittle) {
  Readings r(0.0f);
  for (int c = 0; c < kN; c += 5) r.Set(c, 0.01f);  // a fifth of the cells show one pixel
  r.Set(55, 0.3f);                                    // ... but this one, which is dirty
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_NEAR(e.floor[1], 19.0 / 80.0 / 100.0, 1e-9) << "19 cells show one pixel, 80 none";
  EXPECT_LT(e.now[5], 0.005) << "one pixel of dirt is noise here";
}

// 100 cells whose dirt readings are Poisson(1.5) noise counts in proportion (22 cells show 0
// pixels, 33 one, 25 two, 13 three, 5 four, 1 five, 1 six), scattered over the table.
Readings PoissonNoise() {
  constexpr int kCounts[] = {22, 33, 25, 13, 5, 1, 1};
  Readings r(0.0f);
  int cell = 0;
  for (int pixels = 0; pixels < 7; ++pixels) {
    for (int i = 0; i < kCounts[pixels]; ++i, ++cell) r.Set((cell * 37) % kN, 0.01f * static_cast<float>(pixels));
  }
  return r;
}

// Noise so dense that few cells show none (Poisson(4) counts in proportion: 2 cells show 0
// pixels, 7 one, 15 two, ...) and ten dirty cells: the floor is still the noise's λ / pixels.
TEST(DirtBeliefTest, ADenseNoiseFloorIsTheNoisesRate) {
  constexpr int kCounts[] = {2, 7, 15, 19, 20, 16, 10, 6, 3, 1, 1};
  Readings r(0.0f);
  int cell = 0;
  for (int pixels = 0; pixels < 11; ++pixels) {
    for (int i = 0; i < kCounts[pixels]; ++i, ++cell) r.Set((cell * 37) % kN, 0.01f * static_cast<float>(pixels));
  }
  for (int c : {11, 12, 13, 21, 22, 23, 77, 78, 87, 88}) r.Set(c, 0.3f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_NEAR(e.floor[1] * 100.0, 4.0, 0.4);
}

// Noise is a count of rare events: the right tail of a Poisson, not of a normal of the same sd
// (a normal reads the cells that show 4–6 noise pixels as dirt).
TEST(DirtBeliefTest, NoiseCountsHaveAPoissonTail) {
  const Readings r = PoissonNoise();
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_NEAR(e.floor[1] * 100.0, 1.5, 0.25) << "λ fitted to the cells showing up to 3 pixels";
  const double pixel = 0.9 / 100.0;  // u of one dirt pixel
  EXPECT_LT(e.total, 2.0 * pixel) << "a table of noise holds under two pixels of dirt in all";
  for (int c = 0; c < kN; ++c) EXPECT_LT(e.now[c], 1.0 * pixel) << "cell " << c << ", even the one showing 6";
}

// A cell that reads no dirt after a clean is clean: the posterior is over whole pixels, and a
// reading of none nearly rules out one (a bin at half a pixel it could not rule out). What is
// left is the prediction's weight: 10 % of 50 pixels stay, and one of them may read as table.
TEST(DirtBeliefTest, ACleanedCellThatReadsNoDirtIsClean) {
  Readings r = PoissonNoise();
  r.Set(55, 0.5f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  r.Set(55, 0.0f);
  belief.Observe(55, r.Observation());
  const auto e = belief.Update(Removes(0.9));
  EXPECT_LT(e.now[55], 0.25 * 0.9 / 100.0) << "a quarter of a pixel at most";
}

// Cells next to dirty ones hold slivers of it: the priors are fitted per neighbourhood (set by
// the neighbours' readings, never the cell's own), and a cell sharing an edge with a dirty cell
// that reads a few pixels above the noise is believed to hold them.
TEST(DirtBeliefTest, SliversNextToDirtyCellsAreNotShrunkAway) {
  Readings r = PoissonNoise();
  const int dirty[] = {11, 17, 44, 71, 77, 88};
  std::vector<int> edges;
  for (int c : dirty) {
    r.Set(c, 0.4f);
    for (int n : {c - 1, c + 1, c - kCols, c + kCols}) edges.push_back(n);
  }
  for (int n : edges) r.Set(n, 0.06f);  // 4–5 pixels of dirt and the noise
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  const double pixel = 0.9 / 100.0;
  for (int n : edges) {
    EXPECT_GT(e.now[n], 3.0 * pixel) << "cell " << n;
    EXPECT_LT(e.now[n], 6.0 * pixel) << "cell " << n;
  }
  // the same reading far from any dirt is mostly noise
  Readings lone = PoissonNoise();
  lone.Set(55, 0.06f);
  DirtBelief other;
  other.Reset(lone.probs, 2, kRows, kCols);
  EXPECT_LT(other.Update(Removes(0.9)).now[55], 3.0 * pixel);
}

// The priors are fitted to few cells: the spread of the total counts their own uncertainty
// over the cells read once (and only those).
TEST(DirtBeliefTest, ThePriorsUncertaintyWidensTheSpreadOfTheTotal) {
  Readings r = PoissonNoise();
  for (int c : {11, 44, 77}) r.Set(c, 0.05f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const auto e = belief.Update(Removes(0.9));
  EXPECT_GT(e.prior_variance, 0.0);
  double within = 0.0;
  for (double v : e.var) within += v;
  EXPECT_NEAR(e.variance, within + e.prior_variance, 1e-15);
  // deterministic: the same readings, the same draws
  DirtBelief again;
  again.Reset(r.probs, 2, kRows, kCols);
  EXPECT_EQ(again.Update(Removes(0.9)).prior_variance, e.prior_variance);
}

// A class a clean hardly removes (learned ρ far below the dirt's) counts as a fraction of a
// pixel per pixel: a cell full of it is not whole pixels of dirt (physics camera: no flips,
// many pixels per cell).
TEST(DirtBeliefTest, AClassACleanHardlyRemovesIsNotCountedAsDirtPixels) {
  constexpr int k = 3;
  std::vector<float> probs(static_cast<size_t>(k * kN), 0.0f);
  for (int c = 0; c < kN; ++c) {
    const float red = (c % 2) ? 0.3f + 0.007f * static_cast<float>(c) : 0.0f;  // half the cells: 30–100 % red
    probs[static_cast<size_t>(k * c)] = 1.0f - red;
    probs[static_cast<size_t>(k * c + 1)] = red;
  }
  probs[static_cast<size_t>(k * 55)] = 0.6f;
  probs[static_cast<size_t>(k * 55 + 2)] = 0.4f;
  DirtBelief belief;
  belief.Reset(probs, k, kRows, kCols);
  const ReadingModel model{.removal = {0.0, 0.005, 0.99}, .pixels = 450.0, .removal_variance = {}, .measured = {}};
  const auto e = belief.Update(model);
  const double pixel = 0.99 / 450.0;
  for (int c = 1; c < kN; c += 2) {
    if (c == 55) continue;
    EXPECT_LT(e.now[c], 2.5 * pixel) << "cell " << c << ": its red is worth ≤ 2.25 pixels";
  }
  EXPECT_NEAR(e.now[55], 0.99 * 0.4, 0.01);
}

// A noisy camera reads a green patch's pixels as dirt far more often than a white table's:
// k = 3 (table, patch, dirt), the three left columns patch, the rest table, no dirt anywhere
// but cell 55. The patch cells show Poisson(10)-like counts of dirt pixels, the table cells a
// pixel in five. With one floor for the whole table (fitted to the table cells, most of them)
// every patch cell would hold ten pixels of dirt; the patch has its own, and a cell half patch
// half table the mix of the two.
TEST(DirtBeliefTest, EachSurfaceHasItsOwnNoiseFloor) {
  constexpr int k = 3;
  constexpr int kPatchCounts[] = {6, 7, 8, 8, 9, 9, 10, 10, 10, 11, 11, 12, 12, 13, 14};  // mean 10
  ThreeClasses r;
  for (int c = 0; c < kN; ++c) {
    if (c % kCols < 3) {
      const float dirt = 0.01f * static_cast<float>(kPatchCounts[(c * 7) % 15]);
      r.Set(c, 0.0f, 1.0f - dirt, dirt);
    } else {
      const float dirt = c % 5 == 0 ? 0.01f : 0.0f;
      r.Set(c, 1.0f - dirt, 0.0f, dirt);
    }
  }
  r.Set(55, 0.88f, 0.0f, 0.12f);   // twelve pixels of dirt on the table: dirt
  r.Set(30, 0.0f, 0.88f, 0.12f);   // twelve on the patch: its noise
  r.Set(33, 0.47f, 0.47f, 0.06f);  // half patch, half table, six: about the mix's noise (5.1)
  DirtBelief belief;
  belief.Reset(r.probs, k, kRows, kCols);
  const ReadingModel model{.removal = {0.0, 0.0, 0.9}, .pixels = 100.0, .removal_variance = {}, .measured = {}};
  const auto e = belief.Update(model);
  const double pixel = 0.9 / 100.0;
  EXPECT_NEAR(e.now[55], 0.9 * 0.12, 2.0 * pixel) << "the table's noise is a pixel in five";
  EXPECT_LT(e.now[30], 3.0 * pixel) << "twelve pixels on the patch are mostly its noise";
  EXPECT_LT(e.now[33], 3.0 * pixel) << "six on a cell half patch: the mix's noise";
  double patch = 0.0;
  for (int c = 0; c < kN; ++c) patch += c % kCols < 3 ? e.now[c] : 0.0;
  EXPECT_LT(patch, 0.25 * e.now[55]) << "thirty patch cells of noise: a quarter of the dirty cell at most";
}

// A dark stain of three cells and two halves whose pixels read as dirt ten times a hundred (the
// sensor's noise in dark colours), on a table that reads one pixel in five cells: far fewer
// cells than a surface of its own would need, yet its noise is its own, not dirt, while dirt on
// it still is.
TEST(DirtBeliefTest, ASmallStainsNoiseIsItsOwnNotDirt) {
  constexpr int k = 3;
  ThreeClasses r;
  for (int c = 0; c < kN; ++c) {
    const float dirt = c % 5 == 0 ? 0.01f : 0.0f;
    r.Set(c, 1.0f - dirt, 0.0f, dirt);
  }
  r.Set(44, 0.0f, 0.91f, 0.09f);
  r.Set(45, 0.0f, 0.89f, 0.11f);
  r.Set(54, 0.0f, 0.63f, 0.37f);   // thirty pixels of dirt on the stain, and its seventy pixels' noise
  r.Set(46, 0.47f, 0.47f, 0.06f);  // half stain: half its noise
  r.Set(34, 0.48f, 0.48f, 0.04f);
  r.Set(77, 0.90f, 0.0f, 0.10f);   // ten pixels on the table: dirt
  DirtBelief belief;
  belief.Reset(r.probs, k, kRows, kCols);
  const ReadingModel model{.removal = {0.0, 0.0, 0.9}, .pixels = 100.0, .removal_variance = {}, .measured = {}};
  const auto e = belief.Update(model);
  const double pixel = 0.9 / 100.0;
  for (int c : {44, 45, 46, 34}) EXPECT_LT(e.now[static_cast<size_t>(c)], 3.0 * pixel) << "cell " << c << ": the stain's noise";
  EXPECT_NEAR(e.now[54], 0.9 * 0.30, 5.0 * pixel) << "dirt on the stain";
  EXPECT_NEAR(e.now[77], 0.9 * 0.10, 2.0 * pixel) << "dirt on the table";
}

// A two-tone table: 45 of its 100 cells the second surface, ten along the border between, every
// cell showing a pixel or three of the other surface (noise). Each surface's readings have their
// median on the border, under half, and fitted as noise over their own cells and the rest their
// floors came out at a tenth of the pixels (paper-tables-864: half, flipping with the median from
// step to step), which the dirt pixels' gain (1 − Σ floors) took as misreads: a cell with thirty
// pixels of dirt read as thirty-eight (on 864 the estimate of the table's dirt jumped fourfold). A
// surface a third of the table shows has no floor.
TEST(DirtBeliefTest, ATwoToneTablesSurfacesHaveNoFloor) {
  constexpr int k = 3;
  ThreeClasses r;
  for (int c = 0; c < kN; ++c) {
    const float other = 0.01f * static_cast<float>(1 + c % 3), dirt = c % 5 == 0 ? 0.01f : 0.0f;
    if (c < 45) {
      r.Set(c, other, 1.0f - other - dirt, dirt);
    } else if (c < 55) {  // the border between the two: 45–54 % the second surface
      const float second = 0.01f * static_cast<float>(c);
      r.Set(c, 1.0f - second - dirt, second, dirt);
    } else {
      r.Set(c, 1.0f - other - dirt, other, dirt);
    }
  }
  r.Set(77, 0.68f, 0.02f, 0.30f);  // thirty pixels of dirt
  DirtBelief belief;
  belief.Reset(r.probs, k, kRows, kCols);
  const ReadingModel model{.removal = {0.0, 0.0, 0.9}, .pixels = 100.0, .removal_variance = {}, .measured = {}};
  const auto e = belief.Update(model);
  EXPECT_EQ(e.floor[0], 0.0);
  EXPECT_EQ(e.floor[1], 0.0);
  EXPECT_NEAR(e.now[77], 0.9 * 0.30, 3.0 * 0.9 / 100.0);
}

// A cell's surface mix is counted in eighths that sum to eight, whatever its shares: here
// five shares of 3/16 and one of 1/16, each exactly halfway between two eighths (rounded one by
// one they would make eleven). k = 8: seven surfaces, surface 1 noisy (ten dirt pixels a cell),
// the others quiet; the mixed cell holds half its pixels of dirt and is read so.
TEST(DirtBeliefTest, ACellsSurfaceMixIsEightEighths) {
  constexpr int k = 8, kDirt = 7;
  std::vector<float> probs(static_cast<size_t>(k * kN), 0.0f);
  for (int c = 0; c < kN; ++c) {
    const int surface = c % 7;
    const float dirt = surface == 1 ? 0.01f * static_cast<float>(8 + c % 5) : (c % 5 == 0 ? 0.01f : 0.0f);
    probs[static_cast<size_t>(k * c + surface)] = 1.0f - dirt;
    probs[static_cast<size_t>(k * c + kDirt)] = dirt;
  }
  const int mixed = 55;
  std::fill_n(&probs[static_cast<size_t>(k * mixed)], k, 0.0f);
  probs[static_cast<size_t>(k * mixed)] = 0.5f * 0.0625f;
  for (int s = 1; s <= 5; ++s) probs[static_cast<size_t>(k * mixed + s)] = 0.5f * 0.1875f;
  probs[static_cast<size_t>(k * mixed + kDirt)] = 0.5f;
  DirtBelief belief;
  belief.Reset(probs, k, kRows, kCols);
  ReadingModel model{.removal = std::vector<double>(k, 0.0), .pixels = 100.0, .removal_variance = {}, .measured = {}};
  model.removal[kDirt] = 0.9;
  const auto e = belief.Update(model);
  // its floor: an eighth of surface 1's ten pixels, a pixel and a quarter
  EXPECT_NEAR(e.now[mixed], 0.9 * (0.5 - 0.0125), 0.03);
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

// A clean takes debris beyond its cell's border: where the camera saw that happen (the cell next
// to a clean read before and after it), a neighbour the arm hides is predicted through the
// measured share that stays, not by its stale reading; a hidden cell whose neighbours were not
// cleaned keeps its reading, and a belief that never saw a neighbour's clean assumes nothing.
TEST(DirtBeliefTest, AHiddenNeighbourOfACleanIsPredictedByTheCleansReach) {
  Readings r(0.0f);
  for (int c : {11, 15, 51, 55, 81}) {
    r.Set(c, 0.4f);
    r.Set(c + 1, 0.3f);  // its neighbour to the right
  }
  r.Set(88, 0.3f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  DirtBelief unseen = belief;  // the same table, no neighbour's clean seen
  const double before = belief.Update(Removes(0.9)).now[82];
  ASSERT_GT(before, 0.25);
  for (int c : {11, 15, 51, 55}) {  // each clean seen to take 90 % of the neighbour's dirt too
    r.Set(c, 0.0f);
    r.Set(c + 1, 0.03f);
    belief.Observe(c, r.Observation());
  }
  std::vector<uint8_t> hidden(kN, 1);
  hidden[82] = hidden[88] = 0;  // under the arm's links
  r.Set(81, 0.0f);
  belief.Observe(81, r.Observation(hidden));
  const auto e = belief.Update(Removes(0.9));
  // four pairs, each keeping 10 %, shrunk to 1 by one pair's worth: (4·0.1 + 1)/(4 + 1) = 0.28
  EXPECT_NEAR(e.reach[0], 0.28, 0.01);
  EXPECT_EQ(e.reach[1], 1.0) << "no corner neighbour held dirt";
  EXPECT_GT(e.reach_sd[0], 0.0);
  EXPECT_NEAR(e.now[82], e.reach[0] * before, 0.02) << "the stale reading through the reach";
  EXPECT_NEAR(e.now[88], before, 1e-9) << "hidden, no neighbour cleaned: its reading stands";
  EXPECT_GT(e.reach_shift, 0.0);
  EXPECT_GT(e.Upper(1.645), e.total + 1.645 * std::sqrt(e.variance)) << "the reach's error is in the bound";
  // seen again: its reading, whatever the reach
  r.Set(82, 0.2f);
  belief.Observe(-1, r.Observation());
  const auto seen = belief.Update(Removes(0.9));
  EXPECT_NEAR(seen.now[82], 0.9 * 0.2 * 0.9, 0.03);
  EXPECT_EQ(seen.reach_shift, 0.0);
  // never seen a neighbour's clean: nothing assumed
  unseen.Observe(81, r.Observation(hidden));
  const auto u = unseen.Update(Removes(0.9));
  EXPECT_EQ(u.reach[0], 1.0);
  EXPECT_NEAR(u.now[82], before, 1e-9);
}

TEST(DirtBeliefTest, ReadingsOfACellNotCleanedReplaceEachOther) {
  Readings r(0.0f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  r.Set(33, 0.3f);  // debris pushed in from a neighbour's clean
  belief.Observe(34, r.Observation());
  EXPECT_GT(belief.Update(Removes(0.9)).now[33], 0.2) << "the new reading, not the first one";
}

// Frames of a table whose cells hold `truth` dirt pixels each, read with Poisson(1.5) noise
// pixels drawn anew for every frame (a camera), seeded.
struct Frames {
  std::vector<int> truth = std::vector<int>(kN, 0);
  std::mt19937_64 rng{99};
  Readings Next() {
    Readings r(0.0f);
    std::poisson_distribution<int> noise(1.5);
    for (int c = 0; c < kN; ++c) r.Set(c, 0.01f * static_cast<float>(std::min(100, truth[c] + noise(rng))));
    return r;
  }
};

// Re-readings of a cell no clean touched count as far as their noise is new: identical ones
// (a frozen noise) change nothing and the share of fresh noise is 0; independent frames give
// a share near 1, and twenty of them pin a sliver of 3 pixels far tighter than one does.
TEST(DirtBeliefTest, ReReadingsCountAsFarAsTheirNoiseIsDrawnAnew) {
  Frames frames;
  frames.truth[44] = 3;
  const Readings first = frames.Next();
  DirtBelief once, frozen, fresh;  // each updated once (the prior's fit starts from the last)
  once.Reset(first.probs, 2, kRows, kCols);
  frozen.Reset(first.probs, 2, kRows, kCols);
  fresh.Reset(first.probs, 2, kRows, kCols);
  const auto at_reset = once.Update(Removes(0.9));
  for (int step = 0; step < 20; ++step) {
    frozen.Observe(-1, first.Observation());
    fresh.Observe(-1, frames.Next().Observation());
  }
  const auto f = frozen.Update(Removes(0.9));
  EXPECT_EQ(f.fresh_share, 0.0);
  EXPECT_DOUBLE_EQ(f.now[44], at_reset.now[44]) << "the same reading twenty times is one reading";
  const auto e = fresh.Update(Removes(0.9));
  EXPECT_GT(e.fresh_share, 0.8);
  EXPECT_LE(e.fresh_share, 1.0);
  const double pixel = 0.9 / 100.0;
  EXPECT_NEAR(e.now[44], 3 * pixel, 1.0 * pixel) << "the sliver, from the frames' mean";
  EXPECT_LT(std::sqrt(e.var[44]), 0.5 * std::sqrt(at_reset.var[44])) << "twenty frames know it better than one";
  double rest = 0.0;
  for (int c = 0; c < kN; ++c) rest += c == 44 ? 0.0 : e.now[c];
  EXPECT_LT(rest, 2.0 * pixel) << "and the clean cells stay clean";
}

// A camera that shows no noise (a physics frame: no class flips) re-reads real changes only —
// debris a neighbour's clean pushed out of a cell, a cell half hidden by the arm: there is no
// noise to average, the share of fresh noise is 0, and the newest reading stands (with a share
// of 1, the cell's earlier dirty readings would have counted as evidence of the same state).
TEST(DirtBeliefTest, RealChangesInANoiselessCameraAreNotFreshNoise) {
  Readings r(0.0f);
  for (int c = 0; c < kN; c += 9) r.Set(c, 0.01f);  // a pixel of a bean's edge here and there, for good
  r.Set(44, 0.4f);
  r.Set(45, 0.3f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  for (int step = 0; step < 10; ++step) {
    r.Set(55 + step, step % 2 ? 0.05f : 0.0f);  // a few cells flicker by real changes
    belief.Observe(-1, r.Observation());
  }
  r.Set(44, 0.0f);  // its beans pushed out: no clean of it
  belief.Observe(-1, r.Observation());
  const auto e = belief.Update(Removes(0.9));
  EXPECT_GT(e.floor[1], 0.0) << "a floor, but under half a pixel: no noise to average";
  EXPECT_EQ(e.fresh_share, 0.0);
  EXPECT_LT(e.now[44], 0.01) << "the newest reading: the cell is clean";
  EXPECT_GT(e.now[45], 0.2);
}

// The rate a clean leaves, put one sd higher, moves a remnant the model predicts; one that
// frames re-read many times after its clean is known from them, and moves far less.
TEST(DirtBeliefTest, ARemnantReadManyTimesHardlyMovesWithTheRate) {
  ReadingModel model = Removes(0.8);
  model.removal_variance = {0.0, 0.05 * 0.05};
  auto shift = [&](int frames_after) {
    Frames frames;
    frames.truth[55] = 50;
    DirtBelief belief;
    belief.Reset(frames.Next().probs, 2, kRows, kCols);
    for (int step = 0; step < 10; ++step) belief.Observe(-1, frames.Next().Observation());
    frames.truth[55] = 10;  // a fifth stays
    belief.Observe(55, frames.Next().Observation());
    for (int step = 0; step < frames_after; ++step) belief.Observe(-1, frames.Next().Observation());
    return belief.Update(model);
  };
  const auto once = shift(0), many = shift(30);
  EXPECT_NEAR(once.stay_sd, 0.05, 1e-12);
  EXPECT_GT(once.rate_shift[0], 0.0);
  EXPECT_GT(once.rate_shift[1], once.rate_shift[0]) << "two sd move it more than one";
  EXPECT_LT(many.rate_shift[0], 0.5 * once.rate_shift[0]) << "thirty frames of the remnant pin it";
  EXPECT_GT(once.Upper(1.64), once.total + 1.64 * std::sqrt(once.variance));
}

// Upper: the sum's normal bound plus the remnants at the rate a clean leaves put z sd higher,
// by the parabola through what they hold more at one and two sd.
TEST(DirtBeliefTest, TheUpperBoundPutsTheRateACleanLeavesAtItsBound) {
  DirtBelief::Expectation e;
  e.total = 1.0;
  e.variance = 0.04;
  e.rate_shift[0] = 0.1;
  e.rate_shift[1] = 0.25;
  EXPECT_DOUBLE_EQ(e.Upper(1.0), 1.0 + 0.2 + 0.1);
  EXPECT_DOUBLE_EQ(e.Upper(2.0), 1.0 + 0.4 + 0.25);
  // between them: a·z + b·z² with a = 2·0.1 − 0.25/2, b = (0.25 − 0.2)/2
  EXPECT_NEAR(e.Upper(1.5), 1.0 + 0.3 + 0.075 * 1.5 + 0.025 * 2.25, 1e-12);
  e.rate_shift[0] = e.rate_shift[1] = 0.0;
  EXPECT_DOUBLE_EQ(e.Upper(2.0), 1.4) << "a rate known exactly adds nothing";
}

// What the cleaned cells hold, by their number of cleans, and the sd of the rate a clean
// leaves: for one removable class stay = 1 − ρ, so its sd is ρ's.
TEST(DirtBeliefTest, RemnantsAreSummedByTheirNumberOfCleans) {
  Readings r(0.0f);
  r.Set(22, 0.5f);
  r.Set(77, 0.5f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  r.Set(22, 0.05f);
  belief.Observe(22, r.Observation());
  r.Set(77, 0.05f);
  belief.Observe(77, r.Observation());
  r.Set(77, 0.01f);
  belief.Observe(77, r.Observation());
  ReadingModel model = Removes(0.9);
  model.removal_variance = {0.0, 0.03 * 0.03};
  const auto e = belief.Update(model);
  ASSERT_EQ(e.by_cleans.size(), 3u);
  EXPECT_DOUBLE_EQ(e.by_cleans[1], e.now[22]);
  EXPECT_DOUBLE_EQ(e.by_cleans[2], e.now[77]);
  EXPECT_GT(e.now[22], 0.0);
  EXPECT_NEAR(e.stay, 0.1, 1e-12);
  EXPECT_NEAR(e.stay_sd, 0.03, 1e-12);
  EXPECT_GT(e.Upper(1.64), e.total + 1.64 * std::sqrt(e.variance));
}

// A cell's own cleans: one whose reading never drops (a bean stuck where the nozzle's path
// never passes close, a stain taken for dirt) loses what it promises about as 1/(1 + k) after
// k cleans, and the upper bound still counts the efficacy at its bound; a cell whose cleans do
// what the model expects keeps all of it; a cell never cleaned, or cleaned with its outcome
// not seen yet, is not judged.
TEST(DirtBeliefTest, ACellWhoseCleansChangeNothingStopsPromisingChange) {
  Readings r(0.0f);
  r.Set(22, 0.3f);  // stuck: reads 0.3 after every clean
  r.Set(77, 0.3f);  // cleaned as the model expects: 0.3 -> 0.03
  r.Set(44, 0.3f);  // never cleaned
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const ReadingModel model = Removes(0.9);
  const auto fresh = belief.Update(model);
  EXPECT_EQ(fresh.efficacy[22], 1.0);
  EXPECT_EQ(fresh.efficacy_sd[22], 0.0);
  r.Set(77, 0.03f);
  belief.Observe(77, r.Observation());
  std::vector<double> efficacy;
  for (int k = 1; k <= 6; ++k) {
    belief.Observe(22, r.Observation());
    efficacy.push_back(belief.Update(model).efficacy[22]);
  }
  for (size_t k = 0; k < efficacy.size(); ++k) {
    EXPECT_NEAR(efficacy[k], 1.0 / (2.0 + static_cast<double>(k)), 0.02) << k + 1 << " cleans";  // 1 prior + k outcomes
  }
  const auto e = belief.Update(model);
  EXPECT_NEAR(e.efficacy[77], 1.0, 0.05);
  EXPECT_EQ(e.efficacy[44], 1.0);
  EXPECT_NEAR(e.now[22], e.unscaled[22] * e.efficacy[22], 1e-15);
  EXPECT_LT(e.now[22], 0.2 * e.now[44]) << "a stuck cell promises a fifth of a fresh one";
  EXPECT_GT(e.efficacy_sd[22], 0.0);
  DirtBelief::Expectation at_mean = e;
  at_mean.efficacy_sd.assign(at_mean.efficacy_sd.size(), 0.0);
  EXPECT_NEAR(e.Upper(1.64) - at_mean.Upper(1.64), e.unscaled[22] * 1.64 * e.efficacy_sd[22] + e.unscaled[77] * (std::min(1.0, e.efficacy[77] + 1.64 * e.efficacy_sd[77]) - e.efficacy[77]), 1e-12);
  // a clean whose outcome is still pending is not a clean that failed
  belief.Observe(44, r.Observation(std::vector<uint8_t>(kN, 0)));
  EXPECT_EQ(belief.Update(model).efficacy[44], 1.0);
}

// The same stuck cell under a noisy camera: its readings jitter around what it holds, so that
// every other clean seems to take something and the next gives it back. Noise moves the drops
// both ways and adds nothing to what the cell's cleans are seen to remove (summed with their
// signs: taken one by one and clipped at 0, this cell kept about a quarter of its promise after
// six cleans), while a cell whose cleans remove dirt keeps all of it through the same jitter.
TEST(DirtBeliefTest, NoiseThatJittersAStuckCellIsNotSeenAsRemoval) {
  Readings r(0.0f);
  r.Set(22, 0.3f);
  r.Set(77, 0.3f);
  DirtBelief belief;
  belief.Reset(r.probs, 2, kRows, kCols);
  const ReadingModel model = Removes(0.9);
  r.Set(77, 0.03f);
  belief.Observe(77, r.Observation());
  std::vector<double> efficacy;
  for (int k = 1; k <= 6; ++k) {
    r.Set(22, k % 2 == 1 ? 0.25f : 0.35f);  // 0.3 -> 0.25 -> 0.35 -> 0.25 ...
    belief.Observe(22, r.Observation());
    efficacy.push_back(belief.Update(model).efficacy[22]);
  }
  // after an even number of cleans the drops nearly cancel (the first took 0.05): about 1/(1 + k)
  EXPECT_LT(efficacy[3], efficacy[1]);
  EXPECT_LT(efficacy[5], efficacy[3]);
  EXPECT_NEAR(efficacy[5], 1.0 / 7.0, 0.01) << "clipped drops: 0.28";
  EXPECT_NEAR(belief.Update(model).efficacy[77], 1.0, 0.05);
}

}  // namespace
}  // namespace cleanarena::agents
