#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/lookahead_planner.h"
#include "agents/tournament.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/core/scenario_family.h"
#include "env/grid_env.h"

namespace cleanarena::agents {
namespace {

// A hand-made table state for the spec of paper-env-1: every cell bare (class 0) but the ones given.
struct Table {
  core::Spec spec;
  core::StepResult state;
  Table() {
    spec = core::MakeSpec("hand", "grid", core::CellGrid(15, 9, 0.03), 3, 200, 0.5);
    state.observation.class_probs.assign(135 * 3, 0.0f);
    for (int c = 0; c < 135; ++c) state.observation.class_probs[c * 3] = 1.0f;
    state.observation.observed.assign(135, 1);
    state.observation.tool_cell = 0;
    state.info.action_mask.assign(136, 1);
    state.info.cell_transitions.assign(9, 0);
    state.info.privileged.dirt_per_cell.assign(135, 0.0f);
  }
  void Set(int cell, std::vector<float> p) {
    for (int j = 0; j < 3; ++j) state.observation.class_probs[cell * 3 + j] = p[j];
  }
};

// Teaches a learner: class 2 pixels turn into class 0, classes 0 and 1 stay.
void Teach(TransitionLearner& learner, Table& t, int times) {
  core::StepResult r = t.state;
  r.info.cell_transitions = {100, 0, 0, 0, 100, 0, 80, 0, 20};
  for (int i = 0; i < times; ++i) learner.Observe(r);
}

TEST(TransitionLearnerTest, PrefersTheCellWhoseClassItHasSeenChange) {
  Table t;
  t.state.observation.tool_cell = 42;  // row 4, col 6: both cells two away
  t.Set(40, {0.5f, 0.5f, 0.0f});       // half class 1: never seen to change
  t.Set(44, {0.7f, 0.0f, 0.3f});       // 30 % class 2: seen to change
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  Teach(learner, t, 3);
  EXPECT_EQ(learner.Act(t.state).index, 44);
  EXPECT_GT(learner.model().ChangeProbability(2), 0.7);
  EXPECT_LT(learner.model().ChangeProbability(1), 0.05);
}

// Before any outcome is seen, eq. 10's uniform prior makes every class as changeable as any
// other, and eq. 6 would clean the tool's own cell whatever it holds: the agent goes for the
// class the table shows least of instead (the dirt, or a stain; the clean tells which). Here
// class 2 (0.8 % of the table) lies 8 rows away, the bare start cell has none of it.
TEST(TransitionLearnerTest, TheFirstCleanGoesForTheClassTheTableShowsLeastOf) {
  for (const int rare : {1, 2}) {
    Table t;
    std::vector<float> p = {0.0f, 0.0f, 0.0f};
    p[static_cast<size_t>(rare)] = 1.0f;
    t.Set(80, p);                                          // one cell of the rare class
    t.Set(3, {0.5f, 0.25f, 0.25f});                        // nearer, but less of it
    for (int c : {100, 101, 102}) t.Set(c, {0.0f, 1.0f - p[1], 1.0f - p[2]});  // more of the other
    TransitionLearner learner;
    learner.Reset(t.spec, t.state, 0);
    EXPECT_EQ(learner.Act(t.state).index, 80) << "class " << rare;
  }
  Table bare;  // nothing but the surface: the nearest cell, as eq. 6 has it
  TransitionLearner learner;
  learner.Reset(bare.spec, bare.state, 0);
  EXPECT_EQ(learner.Act(bare.state).index, 0);
}

// Before the belief is informed (fewer than min_actions outcomes seen), eq. 6 alone re-cleaned
// the start cell while a few of its pixels read as a class nothing had shown to change and the
// dirt lay a trip away — and each repeat taught the counts that the class stays. A clean whose
// outcome was seen is not repeated while another cell promises more.
TEST(TransitionLearnerTest, BeforeItIsInformedItDoesNotRepeatACleanItHasSeen) {
  Table t;
  t.Set(0, {0.97f, 0.0f, 0.03f});  // the start cell: 3 % of class 2 (a shadow, a misread border)
  t.Set(80, {0.0f, 0.0f, 1.0f});   // all class 2, 8 rows away
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  EXPECT_EQ(learner.Act(t.state).index, 80) << "no outcome seen yet: the class the table shows least of";
  core::StepResult r = t.state;
  r.info.acted_cell = 0;
  r.info.cell_transitions = {97, 0, 0, 0, 0, 0, 0, 0, 3};  // nothing changed
  learner.Observe(r);
  EXPECT_EQ(learner.Act(r).index, 80);
}

// The removal rate's variance, by the delta method over the seen outcomes: class 2 went
// 100 -> 20 and 50 -> 10 pixels (no noise floor on a bare table): ρ = (150 − 30 + 2)/(150 + 3)
// with the prior's pseudo-observation, and each outcome's residual (removed − ρ·before).
TEST(TransitionLearnerTest, TheRemovalRatesVarianceIsHowTheOutcomesScatterAboutIt) {
  Table t;
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  core::StepResult r = t.state;
  r.info.cell_transitions = {100, 0, 0, 0, 100, 0, 80, 0, 20};
  learner.Observe(r);
  r.info.cell_transitions = {100, 0, 0, 0, 100, 0, 40, 0, 10};
  learner.Observe(r);
  const ReadingModel m = learner.Reading();
  const double rho = 122.0 / 153.0;
  EXPECT_NEAR(m.removal[2], rho, 1e-12);
  const double a = 80.0 - rho * 100.0, b = 40.0 - rho * 50.0;
  EXPECT_NEAR(m.removal_variance[2], (a * a + b * b) / (153.0 * 153.0), 1e-15);
  EXPECT_EQ(m.removal[1], learner.Reading().removal[1]);
}

// ... and it is what the rate's error is: over episodes on a table no constant was tuned on,
// the error of the learned ρ over its claimed sd has a root mean square near 1.
TEST(TransitionLearnerTest, TheRemovalRatesClaimedSdIsItsError) {
  for (auto reobserve : {v1::GridFidelity::ACTED_CELL, v1::GridFidelity::EVERY_CELL}) {
  core::Scenario scenario = core::GenerateTable(core::LoadScenario("paper-env-1"), 31);
  scenario.mutable_grid_fidelity()->set_reobserve(reobserve);
  env::GridEnv env(scenario);
  const core::Spec& spec = env.spec();
  int dirt = -1;
  for (int j = 0; j < spec.num_classes; ++j) {
    if (scenario.grid_fidelity().true_transition(j).p(j) < 1.0) dirt = j;
  }
  ASSERT_GE(dirt, 0);
  const double truth = 1.0 - scenario.grid_fidelity().true_transition(dirt).p(dirt);
  double z2 = 0.0;
  constexpr int kSeeds = 24;
  for (int seed = 0; seed < kSeeds; ++seed) {
    TransitionLearner learner;
    learner.Reset(spec, env.Reset(static_cast<uint64_t>(seed)), static_cast<uint64_t>(seed));
    for (int step = 0; step < 15 && env.episode_running(); ++step) {
      const core::Action a = learner.Act(env.last());
      if (a.index >= spec.num_cells()) break;
      learner.Observe(env.Step(a));
    }
    const ReadingModel m = learner.Reading();
    const double z = (m.removal[static_cast<size_t>(dirt)] - truth) / std::sqrt(m.removal_variance[static_cast<size_t>(dirt)]);
    z2 += z * z;
  }
  const double rms = std::sqrt(z2 / kSeeds);
  EXPECT_GT(rms, 0.5) << "the claimed sd is too wide";
  EXPECT_LT(rms, 1.6) << "the claimed sd is too narrow";
  std::printf("rms of the learned removal rate's error over its claimed sd, %s, %d episodes: %.2f\n",
              v1::GridFidelity::Reobserve_Name(reobserve).c_str(), kSeeds, rms);
  }
}

// A surface's net removal is noise around nothing, and clamped at 0 it nets a small positive
// rate half the time; over a surface's many pixels that rate reads as dirt no clean takes (a
// family table's learner re-cleaned its stain's cells for 20 actions past the 5 % mark). A rate
// that, z sd higher, is at most stop_fraction of the most removable class's removes nothing; one
// the cleans show stays, and so does one seen too little to tell (the beans after a few cleans
// of cells with hardly any: "within z sd of none" zeroed them, and the learner stopped dirty).
TEST(TransitionLearnerTest, ASurfaceRateWithinItsNoiseRemovesNothing) {
  Table t;
  for (int c = 0; c < 60; ++c) t.Set(c, {0.0f, 1.0f, 0.0f});  // a patch over 60 cells
  core::StepResult noisy = t.state, removed = t.state;
  // [from · 3 + to] pixels: the beans' 80 of 100 leave each time; of the patch's 100 pixels 3
  // read as the table after every other clean, and 2 of the table's as the patch after the rest
  const std::vector<int32_t> out = {100, 0, 0, 3, 97, 0, 80, 0, 20}, in = {98, 2, 0, 0, 100, 0, 80, 0, 20};
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  for (int i = 0; i < 8; ++i) {
    noisy.info.cell_transitions = i % 2 == 1 ? in : out;
    learner.Observe(noisy);
  }
  const ReadingModel m = learner.Reading();
  EXPECT_EQ(m.removal[1], 0.0) << "the patch's rate is noise";
  EXPECT_GT(m.removal[2], 0.7);
  EXPECT_EQ(learner.Act(t.state).index, t.spec.stop_action()) << "no bean on the table";
  // the same patch losing 10 of its 100 pixels every clean: a rate the cleans show
  TransitionLearner shown;
  shown.Reset(t.spec, t.state, 0);
  removed.info.cell_transitions = {100, 0, 0, 10, 90, 0, 80, 0, 20};
  for (int i = 0; i < 8; ++i) shown.Observe(removed);
  EXPECT_NEAR(shown.Reading().removal[1], 0.1, 0.01);
  EXPECT_NE(shown.Act(t.state).index, t.spec.stop_action()) << "the patch is what a clean removes";
  // three cleans of cells with 6 bean pixels each, all of which left in one and none in the
  // others: a rate of about a third, uncertain by as much — the beans still count as removable
  Table beans;
  beans.Set(50, {0.0f, 0.0f, 1.0f});
  TransitionLearner unsure;
  unsure.Reset(beans.spec, beans.state, 0);
  core::StepResult few = beans.state;
  for (const std::vector<int32_t>& left : {std::vector<int32_t>{94, 0, 0, 0, 0, 0, 6, 0, 0},
                                           std::vector<int32_t>{94, 0, 0, 0, 0, 0, 0, 0, 6},
                                           std::vector<int32_t>{94, 0, 0, 0, 0, 0, 0, 0, 6}}) {
    few.info.cell_transitions = left;
    unsure.Observe(few);
  }
  const ReadingModel u = unsure.Reading();
  EXPECT_GT(u.removal[2], 0.2) << "sd " << std::sqrt(u.removal_variance[2]);
  EXPECT_LE(u.removal[2] - 1.645 * std::sqrt(u.removal_variance[2]), 0.0) << "within z sd of none: the rule it replaced zeroed it";
  EXPECT_EQ(unsure.Act(beans.state).index, 50) << "the dirty cell is worth a trip";
}

// A swaying camera moves a stain's border across a cell by tens of pixels: six cleans of the
// stain's border cells, whose outcomes lose 34, 10, 20 and none of its 73 pixels to the table or
// gain 10 and 15, put its rate at 0.09 ± 0.09 — far from "at most stop_fraction of the
// beans' rate" at its bound, so that rule keeps it, and a table of stain and no beans would hold
// dirt. The density of that measurement at 0 (a surface) is more than three times its mass over
// [0, 1] (dirt): the stain removes nothing, the beans still do, and the learner stops. Half the
// outcomes tell nothing that decisive, and the stain stays removable.
TEST(TransitionLearnerTest, AStainWhoseRateIsASurfacesByTheEvidenceRemovesNothing) {
  Table t;
  for (int c = 0; c < 60; ++c) t.Set(c, {0.3f, 0.7f, 0.0f});  // stain borders over 60 cells
  core::StepResult r = t.state;
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  const std::vector<std::vector<int32_t>> outcomes = {
      {100, 0, 0, 34, 39, 0, 80, 0, 20}, {100, 0, 0, 10, 63, 0, 80, 0, 20}, {90, 10, 0, 0, 73, 0, 80, 0, 20},
      {100, 0, 0, 20, 53, 0, 80, 0, 20}, {85, 15, 0, 0, 73, 0, 80, 0, 20},  {100, 0, 0, 0, 73, 0, 80, 0, 20}};
  TransitionLearner half;
  half.Reset(t.spec, t.state, 0);
  for (size_t i = 0; i < outcomes.size(); ++i) {
    r.info.cell_transitions = outcomes[i];
    learner.Observe(r);
    if (i < 3) half.Observe(r);
  }
  EXPECT_GT(half.Reading().removal[1], 0.1) << "three outcomes: not decisive";
  const ReadingModel m = learner.Reading();
  const double sd = std::sqrt(m.removal_variance[1]);
  EXPECT_GT(m.measured[1], 0.05);
  EXPECT_GT(m.measured[1] + 1.645 * sd, 0.05 * m.removal[2]) << "the bound of the first rule keeps it";
  EXPECT_EQ(m.removal[1], 0.0) << "measured " << m.measured[1] << " ± " << sd;
  EXPECT_GT(m.removal[2], 0.7);
  EXPECT_EQ(learner.Act(t.state).index, t.spec.stop_action()) << "no bean on the table";
}

// A class that cleans take only together with the dirt is no dirt of its own: beans whose
// shadows read as a dark stain's class take a few of its pixels with every bean clean, and the
// stain's rate over all cleans (0.125 here, kept by both rules above) would make every stain
// cell promise what no clean of the stain removes — a family table's learner cleaned forty
// stain cells before its beans. Two cleans of stain cells without beans that change nothing
// show the class a surface's where it lies alone; one is not decisive (what a clean takes moves
// in debris, not in pixels), and a second kind of dirt that cleans take where it lies alone
// (paper bits) stays removable.
TEST(TransitionLearnerTest, AClassTakenOnlyWithTheDirtIsNoDirtOfItsOwn) {
  Table t;
  for (int c = 0; c < 40; ++c) t.Set(c, {0.3f, 0.7f, 0.0f});    // the stain
  for (int c = 60; c < 64; ++c) t.Set(c, {0.8f, 0.05f, 0.15f});  // beans and their shadows
  const std::vector<int32_t> bean = {80, 0, 0, 5, 0, 0, 15, 0, 0};       // shadow and bean both go
  const std::vector<int32_t> stain = {30, 0, 0, 0, 70, 0, 0, 0, 0};      // nothing goes
  const std::vector<int32_t> paper = {30, 0, 0, 50, 20, 0, 0, 0, 0};     // class 1 alone, mostly taken
  auto learn = [&](const std::vector<std::vector<int32_t>>& outcomes) {
    TransitionLearner learner;
    learner.Reset(t.spec, t.state, 0);
    core::StepResult r = t.state;
    for (const auto& o : outcomes) {
      r.info.cell_transitions = o;
      learner.Observe(r);
    }
    return learner.Reading();
  };
  const ReadingModel two = learn({bean, bean, bean, bean, stain, stain});
  EXPECT_GT(two.measured[1], 0.1);
  EXPECT_FALSE(two.removal_variance.empty());
  EXPECT_EQ(two.removal[1], 0.0) << "measured " << two.measured[1] << " ± " << std::sqrt(two.removal_variance[1]);
  EXPECT_GT(two.removal[2], 0.7);
  EXPECT_GT(learn({bean, bean, bean, bean, stain}).removal[1], 0.0) << "one clean of the stain alone: not decisive";
  EXPECT_GT(learn({bean, bean, bean, bean, paper, paper}).removal[1], 0.5) << "taken where it lies alone: dirt";
}

// A stain whose pixels read as the beans' class a few percent of the time (its border, its dark
// shade) keeps them through every clean: that is the stain's noise floor, which the belief reads
// those cells with, not beans the cleans failed to take. The removal rate measures each outcome
// against its own cells' floors: cleaning six stain cells leaves the beans' rate where four bean
// cleans put it (measured over the table's floor instead: 0.69, and a learner on paper-tables-885
// that learned beans stay, 0.27 → 0.61, and cleaned a clean table for 48 actions).
TEST(TransitionLearnerTest, AStainsOwnNoiseFloorIsNotDirtItsCleansLeft) {
  Table t;
  for (int c = 0; c < 30; ++c) t.Set(c, {0.34f, 0.62f, 0.04f});   // the stain
  for (int c = 100; c < 104; ++c) t.Set(c, {0.8f, 0.0f, 0.2f});   // beans on the table
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  core::StepResult r = t.state;
  auto clean = [&](int cell, std::vector<int32_t> outcome, std::vector<float> after) {
    r.info.acted_cell = cell;
    r.info.cell_transitions = std::move(outcome);
    t.Set(cell, after);
    r.observation = t.state.observation;
    learner.Observe(r);
  };
  for (int c = 100; c < 104; ++c) clean(c, {80, 0, 0, 0, 0, 0, 18, 0, 2}, {0.98f, 0.0f, 0.02f});
  const double beans = learner.Reading().removal[2];
  EXPECT_GT(beans, 0.8);
  for (int c = 0; c < 6; ++c) clean(c, {34, 0, 0, 0, 62, 0, 0, 0, 4}, {0.34f, 0.62f, 0.04f});
  const ReadingModel m = learner.Reading();
  EXPECT_GT(m.removal[2], beans - 0.05) << "the stain's cleans took none of its floor, and the rate stays";
  EXPECT_EQ(m.removal[1], 0.0);
}

// A camera that sways moves a surface's border across a cell from frame to frame, and the cell
// is chosen on a frame that shows more of the surface than it holds: measured against that
// frame, every clean would remove some of it (a rate of 0.07 on paper-env-2's red checks, and
// a learner that never stopped). The removal rates measure a clean against the cell's mean over
// the frames before that one and after the clean: the surface shows half the cell on every frame
// but the chosen one (0.8), and removes nothing; the same counts where the frames before showed
// 0.8 too and the ones after stay at 0.5 are a removal (30 of 80 pixels), and the rate keeps it.
// (Without the windows the surface's rate is that removal's in both.)
TEST(TransitionLearnerTest, ACleanIsMeasuredAgainstTheFramesNotTheOneItWasChosenOn) {
  for (const bool noise : {true, false}) {
    Table t;
    const std::vector<int> cells = {10, 14, 37, 41, 64, 68, 91, 95, 118, 122};  // none next to another
    for (int c : cells) t.Set(c, {0.5f, 0.5f, 0.0f});
    TransitionLearner learner;
    learner.Reset(t.spec, t.state, 0);
    core::StepResult frame = t.state;
    for (int c : cells) {
      frame.info.acted_cell = -1;
      frame.info.cell_transitions.assign(9, 0);
      for (int i = 0; i < 3; ++i) {
        if (!noise) t.Set(c, {0.2f, 0.8f, 0.0f});
        frame.observation = t.state.observation;
        learner.Observe(frame);
      }
      t.Set(c, {0.2f, 0.8f, 0.0f});  // the frame the choice was made on
      frame.observation = t.state.observation;
      learner.Observe(frame);
      t.Set(c, {0.5f, 0.5f, 0.0f});  // after the clean: 30 of its 80 surface pixels read as the table
      frame.observation = t.state.observation;
      frame.info.acted_cell = c;
      frame.info.cell_transitions = {20, 0, 0, 30, 50, 0, 0, 0, 0};
      learner.Observe(frame);
      frame.info.acted_cell = -1;
      frame.info.cell_transitions.assign(9, 0);
      learner.Observe(frame);  // and so on the next frame
    }
    const ReadingModel m = learner.Reading();
    if (noise) {
      EXPECT_EQ(m.removal[1], 0.0) << "the surface shows half the cell but on the chosen frames";
      EXPECT_NEAR(learner.model().ChangeProbability(1), 30.0 / 80.0, 0.01) << "the counts (eq. 9-10) are the frames' own";
    } else {
      // (less than 30/80: what the table's first reading shows of the surface is its noise floor)
      EXPECT_GT(m.removal[1], 0.05) << "a removal the frames before and after show";
    }
  }
}

TEST(TransitionLearnerTest, TravelBreaksTies) {
  Table t;
  t.state.observation.tool_cell = 67;  // row 7, col 4
  t.Set(69, {0.6f, 0.0f, 0.4f});       // two cells away
  t.Set(66, {0.6f, 0.0f, 0.4f});       // next door
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  Teach(learner, t, 3);
  EXPECT_EQ(learner.Act(t.state).index, 66);
}

TEST(TransitionLearnerTest, StopsWhenTheCriterionSaysSo) {
  Table t;
  TransitionLearner excess;  // the working rule
  excess.Reset(t.spec, t.state, 0);
  EXPECT_NE(excess.Act(t.state).index, t.spec.stop_action()) << "no stop before min_actions";
  Teach(excess, t, 5);
  EXPECT_EQ(excess.Act(t.state).index, t.spec.stop_action()) << "a bare table: nothing left to clean";
  t.Set(50, {0.0f, 0.0f, 1.0f});
  TransitionLearner dirty;  // the same learning on a table with one dirty cell
  dirty.Reset(t.spec, t.state, 0);
  Teach(dirty, t, 5);
  EXPECT_EQ(dirty.Act(t.state).index, 50) << "one dirty cell is worth a trip";
  // the printed eq. 11 ignores the table: with 135 cells it stays above 1 after this learning
  TransitionLearner printed(LearnerConfig{.stop = StopRule::kLambdaPrinted});
  printed.Reset(t.spec, t.state, 0);
  Teach(printed, t, 5);
  EXPECT_GT(printed.StopStatistic(t.state.observation), 1.0);
  EXPECT_NE(printed.Act(t.state).index, t.spec.stop_action());
  EXPECT_THROW(ParseStopRule("never"), std::invalid_argument);
  EXPECT_EQ(ParseStopRule("weighted"), StopRule::kLambdaWeighted);
}

// Occluded mode: the cell cleaned under the arm stays hidden. Its outcome is pending: the agent
// values it by the learned matrix's prediction, not its stale (dirty) reading, and moves on
// instead of cleaning it again; once the camera sees it, the reading tells again.
TEST(TransitionLearnerTest, APendingOutcomeIsPredictedNotReadAndNotCleanedAgain) {
  Table t;
  t.state.observation.tool_cell = 40;
  t.Set(40, {0.2f, 0.0f, 0.8f});  // dirty, under the tool
  t.Set(44, {0.7f, 0.0f, 0.3f});  // less dirty, four cells away
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  Teach(learner, t, 3);
  ASSERT_EQ(learner.Act(t.state).index, 40) << "the dirtiest cell first";
  core::StepResult hidden = t.state;  // the clean of 40, with the arm hiding 40 and its neighbours
  hidden.info.acted_cell = 40;
  hidden.info.cell_transitions.assign(9, 0);
  for (int c : {39, 40, 41, 31, 49}) hidden.observation.observed[c] = 0;
  learner.Observe(hidden);
  EXPECT_EQ(learner.pending()[40], 1);
  EXPECT_EQ(learner.pending()[44], 0);
  // the belief of 40 is its reading through the learned matrix: the dirt mostly gone
  const std::vector<float> belief = learner.CellBelief(hidden.observation, 40);
  const auto& m = learner.model();
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(belief[j], 0.2 * m.Probability(0, j) + 0.8 * m.Probability(2, j), 1e-6) << j;
  EXPECT_LT(belief[2], 0.2f);
  EXPECT_EQ(learner.Act(hidden).index, 44) << "not the pending cell again: the next dirt";
  const std::vector<double> gain(135, 0.1);
  EXPECT_FALSE(learner.Choosable(hidden, gain)[39]) << "hidden now: its reading is stale";
  EXPECT_TRUE(learner.Choosable(hidden, gain)[44]);
  // seen again (the arm moved on): the reading tells, and 40 is no longer pending
  core::StepResult seen = hidden;
  seen.info.acted_cell = 44;
  seen.observation.observed.assign(135, 1);
  seen.observation.tool_cell = 44;
  learner.Observe(seen);
  EXPECT_EQ(learner.pending()[40], 0);
  EXPECT_EQ(learner.CellBelief(seen.observation, 40), std::vector<float>({0.2f, 0.0f, 0.8f}));
  // only pending cells allowed: a pending cell may be cleaned again
  core::StepResult only = hidden;
  only.info.action_mask.assign(136, 0);
  only.info.action_mask[40] = only.info.action_mask[135] = 1;
  TransitionLearner again;
  again.Reset(t.spec, t.state, 0);
  Teach(again, t, 3);
  again.Observe(hidden);
  EXPECT_TRUE(again.Choosable(only, gain)[40]);
  EXPECT_FALSE(again.Choosable(hidden, gain)[40]);
}

// A cell the arm hides (not pending: never cleaned) has a stale reading, so the agent prefers the
// cells in view — unless none of them promises useful_share of what the hidden one does: then
// waiting for the arm to uncover it costs actions that clean nothing.
TEST(TransitionLearnerTest, AHiddenCellIsChosenWhenNoCellInViewIsWorthAsMuch) {
  for (float in_view : {0.1f, 0.6f}) {
    Table t;
    t.state.observation.tool_cell = 60;
    t.Set(40, {0.3f, 0.0f, 0.7f});                      // hidden, dirty
    t.Set(100, {1.0f - in_view, 0.0f, in_view});        // in view
    TransitionLearner learner;
    learner.Reset(t.spec, t.state, 0);
    Teach(learner, t, 3);  // informed: min_actions outcomes seen
    core::StepResult hidden = t.state;
    hidden.observation.observed[40] = 0;
    learner.Observe(hidden);
    const std::vector<uint8_t> choosable = learner.Choosable(hidden, learner.dirt().now);
    EXPECT_TRUE(choosable[100]);
    if (in_view < 0.35f) {
      EXPECT_TRUE(choosable[40]) << "nothing in view is worth half of it";
      EXPECT_EQ(learner.Act(hidden).index, 40);
    } else {
      EXPECT_FALSE(choosable[40]) << "a cell in view promises more than half of it";
      EXPECT_EQ(learner.Act(hidden).index, 100);
    }
  }
}

// When the stop waits only on what the arm hides (a pending clean), the clean that moves the arm
// goes where the camera has seen that cell from: near a tool position whose view showed it (eq. 6
// alone would take the next cell, beside the hidden one, where nothing is left to clean either).
TEST(TransitionLearnerTest, WhenOnlyHiddenCellsHoldItUpTheArmMovesWhereTheyWillBeSeen) {
  Table t;
  t.state.observation.tool_cell = 130;  // the taught cleans' tool cell too
  t.Set(40, {0.3f, 0.0f, 0.7f});
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  Teach(learner, t, 3);
  core::StepResult far = t.state;  // a clean of 130 (bare), seen; with the tool there 40 is in view
  far.info.acted_cell = 130;
  far.observation.tool_cell = 130;
  learner.Observe(far);
  core::StepResult hidden = t.state;  // 40 cleaned, the arm over it and its row's neighbours
  hidden.info.acted_cell = 40;
  hidden.observation.tool_cell = 40;
  for (int c : {39, 40, 41, 49, 31}) hidden.observation.observed[c] = 0;
  learner.Observe(hidden);
  ASSERT_EQ(learner.pending()[40], 1);
  ASSERT_GT(learner.dirt().var[40], 0.0);
  const int a = learner.Act(hidden).index;
  ASSERT_NE(a, t.spec.stop_action()) << "the pending clean is not known well enough to stop";
  EXPECT_LT(t.spec.grid.Distance(a, 130), t.spec.grid.Distance(a, 40)) << a << ": where 40 was seen from";
  EXPECT_EQ(learner.Uncover(hidden, learner.dirt().now), a);
  // retracted (every cell in view): nothing to uncover
  core::StepResult all = hidden;
  all.observation.observed.assign(135, 1);
  EXPECT_EQ(learner.Uncover(all, learner.dirt().now), -1);
}

// Without any clean outcome seen (every clean hidden), nothing is known of what cleaning does:
// the agent does not stop, whatever the count of actions.
TEST(TransitionLearnerTest, DoesNotStopBeforeSeeingTheOutcomesOfCleans) {
  Table t;
  t.Set(50, {0.0f, 0.0f, 1.0f});
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  core::StepResult r = t.state;
  r.info.cell_transitions.assign(9, 0);
  r.observation.observed.assign(135, 0);  // nothing seen
  for (int i = 0; i < 20; ++i) {
    r.info.acted_cell = i;
    learner.Observe(r);
  }
  EXPECT_EQ(learner.seen_cleans(), 0);
  EXPECT_NE(learner.Act(t.state).index, t.spec.stop_action());
}

// A noisy table: every cell shows a few pixels of each other class (2 % each, varied), as
// GridEnv's noise does.
void Noise(Table& t) {
  for (int c = 0; c < 135; ++c) {
    const float g = 0.01f * static_cast<float>(c % 4), d = 0.01f * static_cast<float>((c / 4) % 4);
    t.Set(c, {1.0f - g - d, g, d});
  }
}

// One clean step as the env reports it: `cell` cleaned, its reading `after` (the rest as
// before), with pixel transitions of 100 pixels per cell that turn the reading before into
// `after` (what one class lost, the classes that gained shared in proportion).
core::StepResult Clean(Table& t, int cell, std::vector<float> after) {
  core::StepResult r = t.state;
  r.info.acted_cell = cell;
  r.observation.tool_cell = cell;
  std::vector<double> before(3), gained(3);
  double lost = 0.0;
  for (int j = 0; j < 3; ++j) {
    before[j] = 100.0 * t.state.observation.class_probs[cell * 3 + j];
    gained[j] = std::max(0.0, 100.0 * after[j] - before[j]);
    lost += gained[j];
  }
  for (int i = 0; i < 3; ++i) {
    const double keep = std::min(before[i], 100.0 * after[i]);
    for (int j = 0; j < 3; ++j) {
      const double moved = lost > 0 ? (before[i] - keep) * gained[j] / lost : 0.0;
      r.info.cell_transitions[i * 3 + j] = static_cast<int32_t>(std::lround(i == j ? keep : moved));
    }
  }
  t.Set(cell, after);
  r.observation.class_probs = t.state.observation.class_probs;
  return r;
}

// Observation noise: a clean cell reading a few pixels of dirt, like every cell of the table,
// promises nothing beyond noise; the learner leaves it for the dirt far away instead of
// re-cleaning its own cell for the noise (eq. 6 on the reading would keep it: no travel).
TEST(TransitionLearnerTest, NoiseAloneIsNoReasonToCleanACellAgain) {
  Table t;
  Noise(t);
  for (int c : {10, 12, 14, 16, 18}) t.Set(c, {0.6f, 0.0f, 0.4f});
  t.Set(134, {0.6f, 0.0f, 0.4f});  // the far corner: 40 % dirt
  t.Set(70, {0.6f, 0.0f, 0.4f});   // and the middle
  TransitionLearner learner;
  learner.Reset(t.spec, t.state, 0);
  for (int c : {10, 12, 14, 16, 18}) learner.Observe(Clean(t, c, {0.96f, 0.02f, 0.02f}));  // dirt goes
  t.Set(0, {0.97f, 0.0f, 0.03f});  // the tool's own cell: 3 %, the table's noise at most
  learner.Observe(Clean(t, 0, {0.97f, 0.0f, 0.03f}));
  const auto& dirt = learner.dirt();
  EXPECT_NEAR(dirt.floor[2], 0.015, 0.01) << "half the cells show at most 1 %, the other half up to 3 %";
  EXPECT_GT(learner.Reading().removal[2], 0.8);
  EXPECT_LT(learner.Reading().removal[0], 0.01) << "the table is not what cleaning removes";
  EXPECT_LT(dirt.now[0], 0.01);
  EXPECT_GT(dirt.now[134], 0.25);
  EXPECT_EQ(learner.Act(t.state).index, 70) << "the nearer of the dirty cells, not the noise under the tool";
}

// The stop rule is in the table's own units: what is left against what the first observation
// showed. Debris 2.5 times smaller (16 pixels per cell) is cleaned to the same fraction.
TEST(TransitionLearnerTest, StopsAtTheSameFractionOfWhatTheTableShowedWhateverTheDebrisSize) {
  for (const float size : {0.4f, 0.16f}) {
    Table t;
    const std::vector<int> dirty = {20, 22, 40, 42, 60, 62, 80, 82, 100, 102};
    for (int c : dirty) t.Set(c, {1.0f - size, 0.0f, size});
    TransitionLearner learner;
    learner.Reset(t.spec, t.state, 0);
    int actions = 0;
    core::StepResult r = t.state;
    while (actions < 40) {
      const int a = learner.Act(r).index;
      if (a == t.spec.stop_action()) break;
      ++actions;
      // a clean removes 90 % of the cell's dirt (no noise)
      const float left = r.observation.class_probs[a * 3 + 2] * 0.1f;
      r = Clean(t, a, {1.0f - left, 0.0f, left});
      learner.Observe(r);
    }
    double left = 0.0;
    for (int c : dirty) left += r.observation.class_probs[c * 3 + 2];
    EXPECT_LE(left / (size * dirty.size()), 0.05) << "size " << size;
    EXPECT_LT(actions, 40) << "size " << size << ": it stops";
    // each dirty cell once leaves 10 %, twice 1 %: no more than that, after the cleans that
    // teach what cleaning does
    EXPECT_LE(actions, 2 * static_cast<int>(dirty.size()) + learner.config().min_actions) << "size " << size;
  }
}

TEST(TransitionLearnerTest, DecisionsDoNotDependOnPrivilegedTruth) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  auto run = [&](bool scramble) {
    TransitionLearner learner;
    core::StepResult r = env.Reset(5);
    auto blind = [&](core::StepResult x) {
      if (scramble) {
        x.info.privileged.dirt_fraction = 0.123;
        std::fill(x.info.privileged.dirt_per_cell.begin(), x.info.privileged.dirt_per_cell.end(), 0.5f);
        x.info.privileged.table_clean = true;
      }
      return x;
    };
    learner.Reset(env.spec(), blind(r), 1);
    std::vector<int> actions;
    while (env.episode_running()) {
      const core::Action a = learner.Act(blind(env.last()));
      actions.push_back(a.index);
      learner.Observe(blind(env.Step(a)));
    }
    return actions;
  };
  EXPECT_EQ(run(false), run(true));
}

TEST(BoustrophedonTest, CoversEveryCellInASerpentineThenStops) {
  env::GridEnv env(core::LoadScenario("paper-env-1"));
  Boustrophedon agent;
  const EpisodeRecord r = RunEpisode(env, agent, 0);
  ASSERT_EQ(r.actions.size(), 136u);
  EXPECT_TRUE(r.stopped);
  EXPECT_EQ(std::set<int>(r.actions.begin(), r.actions.end() - 1).size(), 135u);
  EXPECT_EQ(std::vector<int>(r.actions.begin(), r.actions.begin() + 11),
            (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 17, 16}));
  EXPECT_NEAR(r.travel_m, 134 * 0.03, 1e-9);  // one cell per step
}

TEST(OracleTest, CleansTheCellWithTheMostDirtFirstNearestOnTiesAndStopsAtFivePercent) {
  Table t;
  t.state.observation.tool_cell = 0;
  t.state.info.privileged.dirt_fraction = 0.6;
  t.state.info.privileged.dirt_per_cell[10] = 0.01f;  // a sliver next door
  t.state.info.privileged.dirt_per_cell[80] = 0.3f;
  t.state.info.privileged.dirt_per_cell[120] = 0.3f;  // as much, farther
  t.state.info.privileged.dirt_per_cell[70] = 0.2f;
  Oracle oracle;
  EXPECT_TRUE(oracle.privileged());
  oracle.Reset(t.spec, t.state, 0);
  EXPECT_EQ(oracle.Act(t.state).index, 80);
  t.state.info.action_mask[80] = 0;  // masked cells are not chosen
  EXPECT_EQ(oracle.Act(t.state).index, 120);
  t.state.info.privileged.dirt_fraction = 0.051;
  EXPECT_NE(oracle.Act(t.state).index, t.spec.stop_action());
  t.state.info.privileged.dirt_fraction = 0.05;  // the measure the tables report is reached
  EXPECT_EQ(oracle.Act(t.state).index, t.spec.stop_action());
  EXPECT_THROW(Oracle(1.5), std::invalid_argument);
}

TEST(OracleTest, RefusesAnEnvWithoutGroundTruth) {
  Table t;
  t.state.info.privileged.dirt_per_cell.clear();  // what RemoteEnv (and a real robot) gives
  Oracle oracle;
  EXPECT_THAT([&] { oracle.Reset(t.spec, t.state, 0); },
              testing::ThrowsMessage<std::invalid_argument>(testing::HasSubstr("needs the env's ground truth")));
  NearestDirtOracle nearest;
  EXPECT_THROW(nearest.Reset(t.spec, t.state, 0), std::invalid_argument);
}

TEST(NearestDirtOracleTest, CleansTheNearestDirtyCellAndStopsWhenClean) {
  Table t;
  t.state.observation.tool_cell = 0;
  t.state.info.privileged.dirt_per_cell[80] = 0.3f;
  t.state.info.privileged.dirt_per_cell[10] = 0.01f;
  NearestDirtOracle oracle;
  EXPECT_TRUE(oracle.privileged());
  oracle.Reset(t.spec, t.state, 0);
  EXPECT_EQ(oracle.Act(t.state).index, 10);
  t.state.info.privileged.table_clean = true;
  EXPECT_EQ(oracle.Act(t.state).index, t.spec.stop_action());
}

// The privileged reference bounds the measure the tables report: on every shipped scenario no
// built-in agent reaches <= 5 % dirt in fewer actions than the oracle, beyond chance, over 10
// seeds (GridEnv): the oracle is greedy on the truth, not optimal, so a learner may come out
// ahead on a few seeds — the mean of the paired per-seed differences must stay above -2 of its
// standard errors.
TEST(OracleTest, NoBuiltInAgentReachesFivePercentInFewerActions) {
  constexpr int kSeeds = 10;
  for (const std::string& name : core::ListScenarios()) {
    env::GridEnv env(core::LoadScenario(name));
    std::map<std::string, std::vector<double>> to5_per_seed;
    for (const std::string& agent_name : KnownAgents()) {
      for (uint64_t seed = 0; seed < kSeeds; ++seed) {
        auto agent = MakeAgent(agent_name);
        const EpisodeRecord r = RunEpisode(env, *agent, seed);
        const int to5 = ActionsToDirtFraction(r, 0.05);
        to5_per_seed[agent_name].push_back(to5 < 0 ? r.max_actions + 1 : to5);
      }
    }
    const std::vector<double>& oracle = to5_per_seed["oracle"];
    for (const auto& [agent_name, to5] : to5_per_seed) {
      double sum = 0.0, sq = 0.0;
      for (int i = 0; i < kSeeds; ++i) {
        const double d = to5[static_cast<size_t>(i)] - oracle[static_cast<size_t>(i)];
        sum += d;
        sq += d * d;
      }
      const double mean = sum / kSeeds;
      const double se = std::sqrt(std::max(0.0, sq / kSeeds - mean * mean) / (kSeeds - 1));
      RecordProperty(name + "/" + agent_name + " - oracle", std::to_string(mean));
      EXPECT_GE(mean, -2.0 * se) << name << ": " << agent_name << " beats the oracle by " << -mean
                                 << " actions (standard error " << se << ")";
    }
  }
}

// By default the learners plan with the env's α (the scenario's mdp.alpha); an override wins
// and says so. The far corner holds a lot of dirt: a large α goes there, a small one stays (the
// dirty cell next door is not worth a cell of travel either).
TEST(TransitionLearnerTest, PlansWithTheEnvsAlphaUnlessOverridden) {
  Table t;
  t.state.observation.tool_cell = 0;
  t.Set(1, {0.9f, 0.0f, 0.1f});     // next door, 10 % dirt
  t.Set(134, {0.0f, 0.0f, 1.0f});   // the far corner, all dirt
  for (double env_alpha : {0.05, 0.95}) {
    t.spec.reward_alpha = env_alpha;
    for (auto make : {+[](LearnerConfig c) -> std::unique_ptr<TransitionLearner> { return std::make_unique<TransitionLearner>(c); },
                      +[](LearnerConfig c) -> std::unique_ptr<TransitionLearner> { return std::make_unique<LookaheadPlanner>(c); }}) {
      // three outcomes taught, before the belief is informed (min_actions 5): eq. 6 on the counts
      auto own = make({.min_actions = 5});
      own->Reset(t.spec, t.state, 0);
      Teach(*own, t, 3);
      EXPECT_EQ(own->Act(t.state).index, env_alpha > 0.5 ? 134 : 0) << own->name() << " env alpha " << env_alpha;
      EXPECT_EQ(own->settings(), env_alpha > 0.5 ? "alpha=0.95 (env)" : "alpha=0.05 (env)");
      auto overridden = make({.alpha = 1.0 - env_alpha, .min_actions = 5});
      overridden->Reset(t.spec, t.state, 0);
      Teach(*overridden, t, 3);
      EXPECT_EQ(overridden->Act(t.state).index, env_alpha > 0.5 ? 0 : 134) << overridden->name();
      EXPECT_EQ(overridden->settings(), env_alpha > 0.5 ? "alpha=0.05 (override)" : "alpha=0.95 (override)");
    }
  }
  EXPECT_EQ(MakeAgent("transition-learner", {.alpha = 0.3})->name(), "transition-learner");
  EXPECT_THROW(MakeAgent("lookahead", {.alpha = 1.5}), std::invalid_argument);
}

// Where travel matters (α = 0.2) the plan visits a cluster's cells in an order greedy misses.
TEST(LookaheadPlannerTest, PlansAShorterTourThanGreedyWhenTravelMatters) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_alpha(0.2);
  env::GridEnv env(s);
  // travel until the dirt first falls to 5 % (the cleaning both do), metres
  auto travel_to_5pct = [&](const EpisodeRecord& r) {
    double travel = 0.0;
    int at = s.mdp().start_cell();
    for (size_t t = 0; t < r.actions.size() && r.dirt_fraction[t] > 0.05; ++t) {
      if (r.actions[t] == env.spec().stop_action()) break;
      travel += env.spec().grid.Distance(at, r.actions[t]);
      at = r.actions[t];
    }
    return travel;
  };
  double greedy_travel = 0, plan_travel = 0, greedy_dirt = 0, plan_dirt = 0;
  for (uint64_t seed = 0; seed < 6; ++seed) {
    TransitionLearner greedy;  // both plan with the env's α = 0.2
    LookaheadPlanner plan;
    const EpisodeRecord g = RunEpisode(env, greedy, seed), p = RunEpisode(env, plan, seed);
    greedy_travel += travel_to_5pct(g);
    plan_travel += travel_to_5pct(p);
    greedy_dirt += g.final_dirt_fraction;
    plan_dirt += p.final_dirt_fraction;
  }
  RecordProperty("greedy_travel_to_5pct_m", std::to_string(greedy_travel));
  RecordProperty("lookahead_travel_to_5pct_m", std::to_string(plan_travel));
  RecordProperty("greedy_final_dirt", std::to_string(greedy_dirt / 6));
  RecordProperty("lookahead_final_dirt", std::to_string(plan_dirt / 6));
  // the plan travels less for about the same cleaning
  EXPECT_LT(plan_travel, 0.9 * greedy_travel);
  EXPECT_LE(plan_dirt / 6, greedy_dirt / 6 + 0.03);
}

}  // namespace
}  // namespace cleanarena::agents
