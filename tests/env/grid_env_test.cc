#include "env/grid_env.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "agents/episode.h"
#include "agents/random_agent.h"
#include "env/core/scenario.h"
#include "env/model/reward.h"
#include "env/model/transition_counts.h"

namespace cleanarena::env {
namespace {

using core::Scenario;
using core::StepResult;

struct Trajectory {
  std::vector<std::vector<float>> class_probs;
  std::vector<int32_t> tool;
  std::vector<double> reward;
  std::vector<std::vector<int32_t>> transitions;
  std::vector<double> dirt;
};

// Steps a fixed pseudo-random action sequence (independent of the env's seed).
Trajectory RunActions(GridEnv& env, uint64_t seed, int steps) {
  Trajectory t;
  const StepResult& first = env.Reset(seed);
  t.class_probs.push_back(first.observation.class_probs);
  core::Rng actions(12345);
  for (int i = 0; i < steps && env.episode_running(); ++i) {
    const int a = static_cast<int>(actions.UniformInt(env.spec().num_cells()));
    const StepResult& r = env.Step({a});
    t.class_probs.push_back(r.observation.class_probs);
    t.tool.push_back(r.observation.tool_cell);
    t.reward.push_back(r.reward);
    t.transitions.push_back(r.info.cell_transitions);
    t.dirt.push_back(r.info.privileged.dirt_fraction);
  }
  return t;
}

TEST(GridEnvTest, SameSeedSameTrajectoryOtherSeedDiffers) {
  const Scenario s = core::LoadScenario("paper-env-1");
  GridEnv a(s), b(s);
  const Trajectory ta = RunActions(a, 7, 150);
  const Trajectory tb = RunActions(b, 7, 150);
  EXPECT_EQ(ta.class_probs, tb.class_probs);  // bit-equal floats
  EXPECT_EQ(ta.tool, tb.tool);
  EXPECT_EQ(ta.reward, tb.reward);
  EXPECT_EQ(ta.transitions, tb.transitions);
  EXPECT_EQ(ta.dirt, tb.dirt);
  // the same env object reset with the same seed repeats itself too
  const Trajectory again = RunActions(a, 7, 150);
  EXPECT_EQ(ta.class_probs, again.class_probs);
  const Trajectory other = RunActions(b, 8, 150);
  EXPECT_NE(ta.class_probs, other.class_probs);
  EXPECT_NE(ta.class_probs.front(), other.class_probs.front()) << "layout should differ";
}

TEST(GridEnvTest, EveryObservationInsideItsDeclaredBounds) {
  for (const char* name : {"paper-env-1", "paper-env-2"}) {
    SCOPED_TRACE(name);
    GridEnv env(core::LoadScenario(name));
    const core::Spec& spec = env.spec();
    EXPECT_EQ(spec.fidelity, "grid");
    for (uint64_t seed = 0; seed < 3; ++seed) {
      const StepResult& first = env.Reset(seed);
      ASSERT_EQ(core::CheckObservation(spec, first.observation), "");
      core::Rng actions(seed);
      while (env.episode_running()) {
        const StepResult& r = env.Step({static_cast<int32_t>(actions.UniformInt(spec.num_cells()))});
        ASSERT_EQ(core::CheckObservation(spec, r.observation), "");
        ASSERT_GE(r.reward, spec.reward_low);
        ASSERT_LE(r.reward, spec.reward_high);
        ASSERT_GE(r.info.privileged.dirt_fraction, 0.0);
        ASSERT_LE(r.info.privileged.dirt_fraction, 1.0);
        ASSERT_EQ(r.info.action_mask.size(), static_cast<size_t>(spec.action.n));
      }
      EXPECT_EQ(env.last().info.actions_taken, spec.max_actions);
    }
  }
}

TEST(GridEnvTest, PaperEnv1HasDirtOnAboutTenCells) {
  GridEnv env(core::LoadScenario("paper-env-1"));
  for (uint64_t seed = 0; seed < 5; ++seed) {
    const StepResult& r = env.Reset(seed);
    int mostly_dirty = 0, any_dirt = 0;
    for (float d : r.info.privileged.dirt_per_cell) {
      mostly_dirty += d >= 0.1f;
      any_dirt += d > 0.0f;
    }
    EXPECT_GE(mostly_dirty, 5) << "seed " << seed;
    EXPECT_LE(mostly_dirty, 16) << "seed " << seed;
    EXPECT_LE(any_dirt, 40) << "seed " << seed;
    EXPECT_EQ(r.info.privileged.dirt_fraction, 1.0);
    EXPECT_FALSE(r.info.privileged.table_clean);
    EXPECT_EQ(r.info.privileged.dirt_classes, (std::vector<uint8_t>{0, 0, 1}));
  }
}

// The step's bookkeeping is exact: the transition counts pair the previous observation of the
// cell (rows) with the new one (columns), and the reward is eq. 5 of their change.
TEST(GridEnvTest, TransitionsPairObservationsAndRewardIsEq5) {
  const Scenario s = core::LoadScenario("paper-env-1");
  GridEnv env(s);
  const int k = 3, m = s.grid_fidelity().pixels_per_cell();
  env.Reset(3);
  core::Rng actions(99);
  for (int i = 0; i < 100; ++i) {
    const int a = static_cast<int>(actions.UniformInt(env.spec().num_cells()));
    const std::vector<float> before(env.last().observation.class_probs.begin() + a * k,
                                    env.last().observation.class_probs.begin() + a * k + k);
    const int from = env.last().observation.tool_cell;
    const StepResult& r = env.Step({a});
    const auto& t = r.info.cell_transitions;
    int trace = 0;
    for (int x = 0; x < k; ++x) {
      int row = 0, col = 0;
      for (int y = 0; y < k; ++y) {
        row += t[x * k + y];
        col += t[y * k + x];
      }
      trace += t[x * k + x];
      EXPECT_EQ(row, std::lround(before[x] * m)) << "row " << x;
      EXPECT_EQ(col, std::lround(r.observation.class_probs[a * k + x] * m)) << "col " << x;
    }
    EXPECT_DOUBLE_EQ(r.info.changed_fraction, static_cast<double>(m - trace) / m);
    EXPECT_DOUBLE_EQ(r.info.travel_m, env.spec().grid.Distance(from, a));
    EXPECT_DOUBLE_EQ(r.reward, model::Reward(r.info.changed_fraction, r.info.travel_m, 0.5));
    EXPECT_EQ(r.info.acted_cell, a);
    EXPECT_EQ(r.observation.tool_cell, a);
  }
}

TEST(GridEnvTest, CleaningMovesDirtByTheTrueTransition) {
  const Scenario s = core::LoadScenario("paper-env-1");  // dirt stays with 0.12
  GridEnv env(s);
  int64_t dirt_before = 0, dirt_after = 0, immutable_changed = 0;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    const StepResult& r = env.Reset(seed);
    // the dirtiest cell
    const auto& d = r.info.privileged.dirt_per_cell;
    const int cell = static_cast<int>(std::max_element(d.begin(), d.end()) - d.begin());
    const int table = env.TruePixels(cell, 0), green = env.TruePixels(cell, 1);
    dirt_before += env.TruePixels(cell, 2);
    env.Step({cell});
    dirt_after += env.TruePixels(cell, 2);
    // immutable pixels only grow (dirt turns into them), never shrink
    immutable_changed += env.TruePixels(cell, 0) < table || env.TruePixels(cell, 1) < green;
  }
  ASSERT_GT(dirt_before, 500);
  const double stay = static_cast<double>(dirt_after) / static_cast<double>(dirt_before);
  const double sigma = std::sqrt(0.12 * 0.88 / static_cast<double>(dirt_before));
  EXPECT_NEAR(stay, 0.12, 5 * sigma);
  EXPECT_EQ(immutable_changed, 0);
}

// The privileged true transitions: every pixel of the cleaned cell, by true class before and
// after (the immutable classes on the diagonal, the rest as GridEnv drew them), zero on STOP;
// pooled, their rows are the configured matrix within binomial error.
TEST(GridEnvTest, TrueTransitionsCountEveryPixelOfTheCleanedCell) {
  const Scenario s = core::LoadScenario("paper-env-1");
  const int k = s.mdp().num_classes(), m = s.grid_fidelity().pixels_per_cell();
  GridEnv env(s);
  std::vector<int64_t> pooled(static_cast<size_t>(k * k), 0);
  for (uint64_t seed = 0; seed < 10; ++seed) {
    const StepResult& first = env.Reset(seed);
    ASSERT_EQ(first.info.privileged.true_transitions, std::vector<int32_t>(static_cast<size_t>(k * k), 0));
    const auto& d = first.info.privileged.dirt_per_cell;
    std::vector<int> cells(d.size());
    for (size_t c = 0; c < d.size(); ++c) cells[c] = static_cast<int>(c);
    std::sort(cells.begin(), cells.end(), [&](int a, int b) { return d[static_cast<size_t>(a)] > d[static_cast<size_t>(b)]; });
    for (int i = 0; i < 8; ++i) {  // the dirtiest cells, twice each
      const int cell = cells[static_cast<size_t>(i / 2)];
      std::vector<int> before(static_cast<size_t>(k)), after(static_cast<size_t>(k));
      for (int j = 0; j < k; ++j) before[static_cast<size_t>(j)] = env.TruePixels(cell, j);
      const std::vector<int32_t> t = env.Step({cell}).info.privileged.true_transitions;
      for (int j = 0; j < k; ++j) after[static_cast<size_t>(j)] = env.TruePixels(cell, j);
      ASSERT_EQ(t.size(), static_cast<size_t>(k * k));
      for (int a = 0; a < k; ++a) {
        int row = 0, col = 0;
        for (int b = 0; b < k; ++b) row += t[static_cast<size_t>(a * k + b)], col += t[static_cast<size_t>(b * k + a)];
        EXPECT_EQ(row, before[static_cast<size_t>(a)]) << "class " << a;  // every pixel, by its class before
        EXPECT_EQ(col, after[static_cast<size_t>(a)]) << "class " << a;   // and after
      }
      for (int b = 0; b < k; ++b) {  // table and green are immutable
        if (b != 0) {
          EXPECT_EQ(t[static_cast<size_t>(b)], 0);
        }
        if (b != 1) {
          EXPECT_EQ(t[static_cast<size_t>(k + b)], 0);
        }
      }
      for (size_t x = 0; x < t.size(); ++x) pooled[x] += t[x];
    }
    EXPECT_EQ(env.Step({env.spec().stop_action()}).info.privileged.true_transitions,
              std::vector<int32_t>(static_cast<size_t>(k * k), 0));
  }
  const int64_t dirt = pooled[6] + pooled[7] + pooled[8];
  ASSERT_GT(dirt, 20 * m / 10);
  for (int b = 0; b < k; ++b) {
    const double p = s.grid_fidelity().true_transition(2).p(b);
    EXPECT_NEAR(static_cast<double>(pooled[static_cast<size_t>(6 + b)]) / static_cast<double>(dirt), p,
                5 * std::sqrt(p * (1 - p) / static_cast<double>(dirt)) + 1e-9);
  }
}

// The true image: a stain covers exactly the pixels of the cells' pixel lattices that lie in
// its (rotated) shape — counted here over every pixel of every cell, against the env's, which
// tests only the pixels near each shape (GridEnv::Paint) — also where a cell's last row of
// pixels is short (m not a square).
TEST(GridEnvTest, AStainCoversExactlyThePixelsInItsShape) {
  for (int m : {100, 95}) {
    SCOPED_TRACE(m);
    Scenario s = core::LoadScenario("paper-env-1");
    s.mutable_grid_fidelity()->set_observation_noise(0.0);
    s.mutable_grid_fidelity()->set_pixels_per_cell(m);
    s.clear_debris();
    auto* corner = s.add_stains();  // small, rotated, across a cell's corner
    corner->set_shape(v1::RECTANGLE), corner->set_center_x_m(0.0), corner->set_center_y_m(0.0);
    corner->set_size_x_m(0.011), corner->set_size_y_m(0.007), corner->set_yaw_deg(37);
    corner->set_surface_class(1);
    GridEnv env(s);
    const StepResult& r = env.Reset(0);
    const core::CellGrid& grid = env.spec().grid;
    const int side = static_cast<int>(std::ceil(std::sqrt(m))), rows = (m + side - 1) / side;
    const double size = grid.cell_size_m();
    int painted = 0;
    for (int cell = 0; cell < grid.num_cells(); ++cell) {
      int expected = 0;
      for (int p = 0; p < m; ++p) {
        const double x = grid.Centre(cell).x + ((p % side) + 0.5) / side * size - size / 2;
        const double y = grid.Centre(cell).y + ((p / side) + 0.5) / rows * size - size / 2;
        bool in = false;
        for (const auto& stain : s.stains()) {
          const double yaw = stain.yaw_deg() * M_PI / 180, dx = x - stain.center_x_m(), dy = y - stain.center_y_m();
          const double u = std::cos(yaw) * dx + std::sin(yaw) * dy, v = -std::sin(yaw) * dx + std::cos(yaw) * dy;
          in = in || (stain.shape() == v1::ELLIPSE
                          ? std::pow(2 * u / stain.size_x_m(), 2) + std::pow(2 * v / stain.size_y_m(), 2) <= 1.0
                          : std::abs(u) <= stain.size_x_m() / 2 && std::abs(v) <= stain.size_y_m() / 2);
        }
        expected += in;
      }
      painted += expected;
      EXPECT_EQ(std::lround(r.observation.class_probs[static_cast<size_t>(cell * 3 + 1)] * m), expected) << "cell " << cell;
    }
    EXPECT_GT(painted, 5 * m);  // the shipped stains cover several cells
  }
}

TEST(GridEnvTest, NoNoiseAndNothingCleanableMeansOnlyTravelCosts) {
  Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_grid_fidelity()->set_observation_noise(0.0);
  auto* dirt_row = s.mutable_grid_fidelity()->mutable_true_transition(2);
  dirt_row->set_p(0, 0.0);
  dirt_row->set_p(1, 0.0);
  dirt_row->set_p(2, 1.0);
  GridEnv env(s);
  const std::vector<float> first = env.Reset(0).observation.class_probs;
  for (int a : {0, 10, 134, 67}) {
    const int from = env.last().observation.tool_cell;
    const StepResult& r = env.Step({a});
    EXPECT_EQ(r.info.changed_fraction, 0.0);
    EXPECT_DOUBLE_EQ(r.reward, -0.5 * env.spec().grid.Distance(from, a));
  }
  EXPECT_EQ(env.last().observation.class_probs, first);
  EXPECT_EQ(env.last().info.privileged.dirt_fraction, 1.0);
}

TEST(GridEnvTest, TerminateWhenCleanEndsTheEpisodeOnAClearTable) {
  Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_terminate_when_clean(true);
  s.mutable_mdp()->set_max_actions(1000);
  auto* dirt_row = s.mutable_grid_fidelity()->mutable_true_transition(2);
  dirt_row->set_p(0, 1.0);
  dirt_row->set_p(1, 0.0);
  dirt_row->set_p(2, 0.0);
  // dirt always goes, so the table is clean right after the last dirty cell (in index order)
  // is cleaned: the episode must end on exactly that action, and not a step before
  GridEnv env(s);
  const std::vector<float> dirt = env.Reset(4).info.privileged.dirt_per_cell;
  int last_dirty = -1;
  for (int c = 0; c < env.spec().num_cells(); ++c) {
    if (dirt[static_cast<size_t>(c)] > 0.0f) last_dirty = c;
  }
  ASSERT_GT(last_dirty, 0);
  ASSERT_LT(last_dirty, env.spec().num_cells() - 1) << "the scenario must leave clean cells after the last dirty one";
  for (int a = 0; a <= last_dirty; ++a) {
    ASSERT_TRUE(env.episode_running()) << "ended early, before cell " << a;
    const StepResult& r = env.Step({a});
    EXPECT_EQ(r.terminated, a == last_dirty) << a;
    EXPECT_EQ(r.info.privileged.table_clean, a == last_dirty) << a;
  }
  EXPECT_FALSE(env.episode_running());
  EXPECT_FALSE(env.last().truncated);
  EXPECT_EQ(env.last().info.privileged.dirt_fraction, 0.0);
  EXPECT_EQ(env.last().info.actions_taken, last_dirty + 1);
  // without the flag the same clean table does not end the episode
  s.mutable_mdp()->set_terminate_when_clean(false);
  GridEnv open_ended(s);
  open_ended.Reset(4);
  for (int a = 0; a <= last_dirty; ++a) open_ended.Step({a});
  EXPECT_TRUE(open_ended.last().info.privileged.table_clean);
  EXPECT_TRUE(open_ended.episode_running());
}

// Learning from the env's observed transitions alone (eq. 9–10) after one full-coverage pass
// gives the shape of the paper's Fig. 6a: immutable classes mostly stay, dirt mostly goes.
TEST(GridEnvTest, ObservedTransitionsReproduceFig6aShape) {
  GridEnv env(core::LoadScenario("paper-env-1"));
  double stay_table = 0, stay_green = 0, dirt_to_table = 0;
  const int seeds = 5;
  for (uint64_t seed = 0; seed < seeds; ++seed) {
    env.Reset(seed);
    model::TransitionCounts counts(3, 1.0);
    for (int a = 0; a < env.spec().num_cells(); ++a) counts.AddCounts(env.Step({a}).info.cell_transitions);
    stay_table += counts.Probability(0, 0) / seeds;
    stay_green += counts.Probability(1, 1) / seeds;
    dirt_to_table += counts.Probability(2, 0) / seeds;
  }
  EXPECT_GE(stay_table, 0.89);
  EXPECT_GE(stay_green, 0.77);
  EXPECT_GE(dirt_to_table, 0.6);
}

// Observation noise alone makes the immutable table class "change" (the paper's Fig. 6a
// diagonal below 1): counted without any prior, a full pass changes about ε of the pixels
// seen as table, and none at all without noise.
TEST(GridEnvTest, ObservationNoiseIsWhatMovesTheTableDiagonal) {
  auto table_change = [](double noise) {
    Scenario s = core::LoadScenario("paper-env-1");
    s.mutable_grid_fidelity()->set_observation_noise(noise);
    GridEnv env(s);
    const int k = env.spec().num_classes;
    std::vector<int64_t> raw(static_cast<size_t>(k * k), 0);
    for (uint64_t seed = 0; seed < 5; ++seed) {
      env.Reset(seed);
      for (int a = 0; a < env.spec().num_cells(); ++a) {
        const auto& t = env.Step({a}).info.cell_transitions;
        for (size_t i = 0; i < raw.size(); ++i) raw[i] += t[i];
      }
    }
    int64_t row = 0;
    for (int j = 0; j < k; ++j) row += raw[static_cast<size_t>(j)];
    return static_cast<double>(row - raw[0]) / static_cast<double>(row);
  };
  EXPECT_EQ(table_change(0.0), 0.0);
  for (double noise : {0.01, 0.03, 0.1}) {
    const double change = table_change(noise);
    EXPECT_GT(change, 0.7 * noise) << noise;
    EXPECT_LT(change, 1.5 * noise) << noise;
  }
}

// grid_fidelity.reobserve: with ACTED_CELL a cell nobody cleans keeps its reading; with
// EVERY_CELL each step draws its noise anew (its truth stays), the acted cell's step is the
// same either way, and the same seed gives the same trajectory.
TEST(GridEnvTest, EveryCellReobservedDrawsTheUntouchedCellsNoiseAnew) {
  auto run = [](v1::GridFidelity::Reobserve mode) {
    Scenario s = core::LoadScenario("paper-env-1");
    s.mutable_grid_fidelity()->set_observation_noise(0.05);
    s.mutable_grid_fidelity()->set_reobserve(mode);
    GridEnv env(s);
    Trajectory t;
    const StepResult& first = env.Reset(7);
    t.class_probs.push_back(first.observation.class_probs);
    std::vector<int> truth;
    for (int step = 0; step < 6; ++step) {
      const StepResult& r = env.Step({0});  // always cell 0
      t.class_probs.push_back(r.observation.class_probs);
      t.transitions.push_back(r.info.cell_transitions);
    }
    for (int c = 0; c < env.spec().num_cells(); ++c) truth.push_back(env.TruePixels(c, 2));
    return std::make_pair(t, truth);
  };
  const auto [frozen, frozen_truth] = run(v1::GridFidelity::ACTED_CELL);
  const auto [fresh, fresh_truth] = run(v1::GridFidelity::EVERY_CELL);
  const size_t k = 3;
  const size_t cells = frozen.class_probs[0].size() / k;
  int changed_frozen = 0, changed_fresh = 0;
  for (size_t step = 1; step < frozen.class_probs.size(); ++step) {
    for (size_t c = 1; c < cells; ++c) {  // every cell but the acted one
      for (size_t j = 0; j < k; ++j) {
        changed_frozen += frozen.class_probs[step][c * k + j] != frozen.class_probs[step - 1][c * k + j];
        changed_fresh += fresh.class_probs[step][c * k + j] != fresh.class_probs[step - 1][c * k + j];
      }
    }
  }
  EXPECT_EQ(changed_frozen, 0) << "a static scene: the untouched cells keep their reading";
  // at 5 % noise over 100 pixels a cell's reading stays the same two steps running in few cells
  EXPECT_GT(changed_fresh, static_cast<int>(5 * (cells - 1))) << "each frame draws the noise anew";
  EXPECT_EQ(frozen.class_probs[0], fresh.class_probs[0]) << "the first observation is the same";
  EXPECT_EQ(frozen.transitions[0], fresh.transitions[0]) << "the acted cell's first step too";
  EXPECT_EQ(frozen_truth, fresh_truth) << "observing moves no dirt";
  const auto [again, again_truth] = run(v1::GridFidelity::EVERY_CELL);
  EXPECT_EQ(again.class_probs, fresh.class_probs) << "same seed, same trajectory";
}

// paper-env-1 at observation noise kNoise, re-read as `reobserve` says, for `max_actions`.
constexpr double kNoise = 0.05;
Scenario NoisyPaperEnv1(v1::GridFidelity::Reobserve reobserve, int max_actions) {
  Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_grid_fidelity()->set_observation_noise(kNoise);
  s.mutable_grid_fidelity()->set_reobserve(reobserve);
  s.mutable_mdp()->set_max_actions(max_actions);
  return s;
}

// The cells all `m` of whose pixels are the table's (class 0) now.
std::vector<int> TableOnlyCells(const GridEnv& env, int m) {
  std::vector<int> cells;
  for (int c = 0; c < env.spec().num_cells(); ++c) {
    if (env.TruePixels(c, 0) == m) cells.push_back(c);
  }
  return cells;
}

// What a clean cell reads: each of its m pixels on its own as one of the k - 1 other classes
// with probability noise / (k - 1) each — per other class Binomial(m, noise / 2) at k = 3, the
// two negatively correlated (a multinomial's -m (noise/2)^2). Over 150 fresh frames of
// paper-env-1's table-only cells (the alias table draws a whole cell's flips, the ones of a
// random word split them) the sample mean, variance and covariance are the multinomial's.
TEST(GridEnvTest, ACleanCellReadsMultinomialNoise) {
  const Scenario s = NoisyPaperEnv1(v1::GridFidelity::EVERY_CELL, 1000);
  GridEnv env(s);
  const int m = s.grid_fidelity().pixels_per_cell();
  env.Reset(3);
  const std::vector<int> clean = TableOnlyCells(env, m);
  ASSERT_GT(clean.size(), 60u);
  double n = 0, sum[2] = {0, 0}, sq[2] = {0, 0}, cross = 0;
  for (int step = 0; step < 150; ++step) {
    const StepResult& r = env.Step({clean[0]});  // a clean cell: nothing moves, every cell re-read
    for (size_t i = 1; i < clean.size(); ++i) {
      const size_t c = static_cast<size_t>(clean[i]);
      const double a = std::round(r.observation.class_probs[c * 3 + 1] * m), b = std::round(r.observation.class_probs[c * 3 + 2] * m);
      n += 1, sum[0] += a, sum[1] += b, sq[0] += a * a, sq[1] += b * b, cross += a * b;
    }
  }
  const double p = kNoise / 2, mean = m * p, var = m * p * (1 - p), cov = -m * p * p;
  for (int j = 0; j < 2; ++j) {
    const double mu = sum[j] / n;
    EXPECT_NEAR(mu, mean, 5 * std::sqrt(var / n)) << "class " << j + 1;
    EXPECT_NEAR(sq[j] / n - mu * mu, var, 5 * var * std::sqrt(2 / n)) << "class " << j + 1;
  }
  EXPECT_NEAR(cross / n - (sum[0] / n) * (sum[1] / n), cov, 5 * var / std::sqrt(n));
}

// The acted cell's re-read pairs each pixel's old label with its new one: a pixel of true class
// t reads t again with probability 1 - noise whatever it read before, so among the pixels that
// read o before, the number that flip is Binomial(pixels, noise), per old label on its own.
// Over 3000 cleans of paper-env-1's table-only cells (nothing moves, k = 3), per old label, the
// flips' standardised residuals have mean 0 and variance 1, and a flipped pixel reads either
// other class alike.
TEST(GridEnvTest, ARereadPixelsNewLabelDoesNotDependOnItsOld) {
  const Scenario s = NoisyPaperEnv1(v1::GridFidelity::ACTED_CELL, 4000);
  GridEnv env(s);
  const int m = s.grid_fidelity().pixels_per_cell(), k = 3;
  env.Reset(5);
  const std::vector<int> clean = TableOnlyCells(env, m);
  ASSERT_GT(clean.size(), 60u);
  double n[3] = {}, z_sum[3] = {}, z_sq[3] = {};
  int64_t to_first[3] = {}, to_second[3] = {};
  for (int step = 0; step < 3000; ++step) {
    const auto& t = env.Step({clean[static_cast<size_t>(step) % clean.size()]}).info.cell_transitions;
    for (int o = 0; o < k; ++o) {
      const int before = t[o * k + 0] + t[o * k + 1] + t[o * k + 2];
      if (before == 0) continue;
      const int flips = before - t[o * k + 0];  // true class 0: a flip reads 1 or 2
      const double z = (flips - before * kNoise) / std::sqrt(before * kNoise * (1 - kNoise));
      n[o] += 1, z_sum[o] += z, z_sq[o] += z * z;
      to_first[o] += t[o * k + 1], to_second[o] += t[o * k + 2];
    }
  }
  for (int o = 0; o < k; ++o) {
    ASSERT_GT(n[o], 1000) << "old label " << o;
    const double mean = z_sum[o] / n[o];
    EXPECT_NEAR(mean, 0.0, 5 / std::sqrt(n[o])) << "old label " << o;
    EXPECT_NEAR(z_sq[o] / n[o] - mean * mean, 1.0, 0.15) << "old label " << o;
    const double flipped = static_cast<double>(to_first[o] + to_second[o]);
    EXPECT_NEAR(static_cast<double>(to_first[o]) / flipped, 0.5, 5 * 0.5 / std::sqrt(flipped)) << "old label " << o;
  }
}

TEST(GridEnvTest, RejectsAnInvalidScenario) {
  Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_grid_fidelity()->set_pixels_per_cell(0);
  EXPECT_THROW(GridEnv env(s), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::env
