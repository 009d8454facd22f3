#include "env/sim/sim_world.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

#include "env/core/scenario.h"
#include "env/robot/cleaning_motion.h"

namespace cleanarena::sim {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

using robot::ExecStatus;

int DirtiestCell(const SimGroundTruth& g) {
  return static_cast<int>(std::max_element(g.on_table_per_cell.begin(), g.on_table_per_cell.end()) -
                          g.on_table_per_cell.begin());
}

robot::ToolPath Clean(const SimWorld& w, int cell) {
  return robot::CleanCellPath(w.X_BT(), w.grid(), cell, robot::MakeCleaningMotion(w.scenario()));
}

TEST(SimWorldTest, DebrisSettlesOnTheTableAndStays) {
  SimWorld w(core::LoadScenario("paper-env-1"));
  for (uint64_t seed : {0, 1}) {
    w.Reset(seed);
    const std::vector<DebrisState> before = w.Debris();
    ASSERT_EQ(before.size(), 52u);
    w.StepIdle(2.0);
    const std::vector<DebrisState> after = w.Debris();
    const Eigen::Isometry3d X_TB = w.X_BT().inverse();
    for (size_t i = 0; i < after.size(); ++i) {
      ASSERT_EQ(after[i].status, DebrisStatus::kOnTable) << i;
      const Eigen::Vector3d p_T = X_TB * after[i].X_BD.translation();
      EXPECT_GT(p_T.z(), 0.0) << "below the table top: tunnelled";
      EXPECT_LT(p_T.z(), 0.006) << "not resting on the table";
      EXPECT_LT((after[i].X_BD.translation() - before[i].X_BD.translation()).norm(), 1e-3);
    }
    EXPECT_EQ(w.GroundTruth().dirt_fraction, 1.0);
  }
}

// The broadphase is sized from the scenario: the most debris a scenario may hold is simulated
// (a fixed 4096-handle broadphase once ended the process on more).
TEST(SimWorldTest, TheMostDebrisAScenarioMayHoldIsSimulated) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_physics()->set_settle_max_s(0.0);
  const int per = core::kMaxDebris / s.debris_size();
  for (auto& cluster : *s.mutable_debris()) cluster.set_count(per);
  s.mutable_debris(0)->set_count(core::kMaxDebris - per * (s.debris_size() - 1));
  core::ValidateScenario(s);
  SimWorld w(s);
  w.Reset(0);
  ASSERT_EQ(w.Debris().size(), static_cast<size_t>(core::kMaxDebris));
  w.StepIdle(0.01);
  EXPECT_EQ(w.Debris().size(), static_cast<size_t>(core::kMaxDebris));
}

TEST(SimWorldTest, ToolReachesEveryCellCentreInsideLimitsWithoutTouchingTheTable) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_arm()->set_motion_noise_m(0.0);
  s.clear_debris();
  SimWorld w(s);
  w.Reset(0);
  const double h = s.vacuum().working_height_m();
  double worst = 0.0;
  for (int cell = 0; cell < w.grid().num_cells(); ++cell) {
    const core::Vec2 c = w.grid().Centre(cell);
    robot::ToolPath path;
    robot::Waypoint above, at;
    above.p_BTool = w.X_BT() * Eigen::Vector3d(c.x, c.y, s.arm().approach_height_m());
    above.speed_mps = 0.5;
    at.p_BTool = w.X_BT() * Eigen::Vector3d(c.x, c.y, h);
    at.speed_mps = 0.1;
    path.waypoints = {above, at};
    const ExecStatus st = w.Execute(path);
    ASSERT_TRUE(st.ok()) << st.message;
    w.StepIdle(0.05);
    const double err = (w.ToolPose().translation() - at.p_BTool).norm();
    worst = std::max(worst, err);
    EXPECT_LT(err, 0.002) << "cell " << cell;
    EXPECT_GT(w.ToolPose().linear().col(2).dot(Eigen::Vector3d(0, 0, -1)), 0.999) << "cell " << cell;
  }
  EXPECT_LT(w.max_limit_violation_rad(), 1e-3);
  EXPECT_EQ(w.arm_table_contacts(), 0);
  RecordProperty("worst_reach_error_mm", std::to_string(worst * 1000));
}

// Free space — the vacuum off, the tool above the approach height, every body at rest — is
// moved through kinematically: the clock runs a tick per step of the path as before, the world
// is not stepped (Bullet's time does not grow), and the tool ends where it was sent; a segment
// that goes lower, or a world with a body in motion, is stepped.
TEST(SimWorldTest, FreeSpaceIsMovedThroughWithoutSteppingTheWorld) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_arm()->set_motion_noise_m(0.0);
  SimWorld w(s);
  w.Reset(3);
  const core::Vec2 c = w.grid().Centre(40);
  auto above = [&](double z) {
    robot::Waypoint p;
    p.p_BTool = w.X_BT() * Eigen::Vector3d(c.x, c.y, z);
    p.speed_mps = s.arm().travel_speed_mps();
    return p;
  };
  robot::ToolPath travel;
  travel.waypoints = {above(0.30), above(s.arm().approach_height_m())};
  const double clock = w.time_s(), bullet = w.bullet_wall_s();
  const ExecStatus st = w.Execute(travel);
  ASSERT_TRUE(st.ok()) << st.message;
  EXPECT_NEAR(w.time_s() - clock, st.seconds, 1e-9);
  EXPECT_GT(st.seconds, 0.3) << "the arm's own time, as when stepped";
  EXPECT_EQ(w.bullet_wall_s(), bullet) << "nothing but the arm moves: the world is not stepped";
  EXPECT_LT((w.ToolPose().translation() - travel.waypoints.back().p_BTool).norm(), 1e-4);
  robot::ToolPath down;
  down.waypoints = {above(s.vacuum().working_height_m())};
  ASSERT_TRUE(w.Execute(down).ok());
  EXPECT_GT(w.bullet_wall_s(), bullet) << "below the approach height the world is stepped";
  EXPECT_EQ(w.arm_table_contacts(), 0);
  EXPECT_LT(w.max_limit_violation_rad(), 1e-3);
}

TEST(SimWorldTest, CleaningACellRemovesItsBeansAndLeavesFarCellsAlone) {
  SimWorld w(core::LoadScenario("paper-env-1"));
  int before = 0, after = 0;
  for (uint64_t seed = 0; seed < 10; ++seed) {
    w.Reset(seed);
    const SimGroundTruth g0 = w.GroundTruth();
    const int cell = DirtiestCell(g0);
    const std::vector<DebrisState> d0 = w.Debris();
    const ExecStatus st = w.Execute(Clean(w, cell));
    ASSERT_TRUE(st.ok()) << st.message;
    EXPECT_GT(st.seconds, 0.5);
    EXPECT_NEAR(st.seconds, static_cast<double>(w.steps()) * w.scenario().physics().time_step_s(), 1e-9);
    const SimGroundTruth g1 = w.GroundTruth();
    before += g0.on_table_per_cell[static_cast<size_t>(cell)];
    after += g1.on_table_per_cell[static_cast<size_t>(cell)];
    EXPECT_EQ(g1.captured_per_kind[0] + g1.on_table_per_kind[0] + g1.fallen_per_kind[0], g1.initial);
    // debris two or more cells away: untouched
    const std::vector<DebrisState> d1 = w.Debris();
    for (size_t i = 0; i < d0.size(); ++i) {
      if (d0[i].cell < 0) continue;
      const int dr = std::abs(w.grid().Row(d0[i].cell) - w.grid().Row(cell));
      const int dc = std::abs(w.grid().Col(d0[i].cell) - w.grid().Col(cell));
      if (std::max(dr, dc) < 2) continue;
      EXPECT_EQ(d1[i].status, DebrisStatus::kOnTable) << "seed " << seed << " body " << i;
      EXPECT_LT((d1[i].X_BD.translation() - d0[i].X_BD.translation()).norm(), 1e-3);
    }
  }
  ASSERT_GT(before, 50);
  const double removed = 1.0 - static_cast<double>(after) / before;
  EXPECT_GE(removed, 0.8);
  RecordProperty("removed_from_cleaned_cell", std::to_string(removed));
}

// Beans left on the table after cleaning the dirtiest cell of each seed, in two worlds that
// share their layout (the same seeds), summed over seeds: {left in a, left in b}.
std::pair<int, int> LeftAfterTheSamePath(const core::Scenario& sa, const core::Scenario& sb, int seeds) {
  SimWorld a(sa), b(sb);
  int left_a = 0, left_b = 0;
  for (uint64_t seed = 0; seed < static_cast<uint64_t>(seeds); ++seed) {
    a.Reset(seed);
    b.Reset(seed);
    const int cell = DirtiestCell(a.GroundTruth());
    EXPECT_TRUE(a.Execute(Clean(a, cell)).ok());
    EXPECT_TRUE(b.Execute(Clean(b, cell)).ok());
    left_a += a.GroundTruth().on_table_per_kind[0];
    left_b += b.GroundTruth().on_table_per_kind[0];
  }
  return {left_a, left_b};
}

// The blanket's grip: the same layout and path on paper-env-2's surface leaves more beans on
// the table than on paper-env-1's (the vacuum's surface drag has to beat friction).
TEST(SimWorldTest, TheBlanketLeavesMoreBehindForTheSamePath) {
  const core::Scenario table = core::LoadScenario("paper-env-1");
  core::Scenario blanket = table;
  *blanket.mutable_table()->mutable_material() = core::LoadScenario("paper-env-2").table().material();
  const auto [left_table, left_blanket] = LeftAfterTheSamePath(table, blanket, 10);
  EXPECT_GT(left_blanket, left_table);
  RecordProperty("left_on_table", std::to_string(left_table));
  RecordProperty("left_on_blanket", std::to_string(left_blanket));
}

// Heavier debris of the same shape: the lift has to beat more weight, so more stays behind.
TEST(SimWorldTest, HeavierDebrisLeavesMoreBehind) {
  const core::Scenario light = core::LoadScenario("paper-env-1");
  core::Scenario heavy = light;
  heavy.mutable_debris_kinds(0)->set_mass_kg(light.debris_kinds(0).mass_kg() * 6);
  const auto [left_light, left_heavy] = LeftAfterTheSamePath(light, heavy, 6);
  EXPECT_GT(left_heavy, left_light);
  RecordProperty("left_light", std::to_string(left_light));
  RecordProperty("left_heavy", std::to_string(left_heavy));
}

// Adhesion (material.adhesion_n): the airflow has to overcome it before a bean moves, so the
// same layout and path leave more beans behind the stronger it is.
TEST(SimWorldTest, AdhesionLeavesMoreBehindTheStrongerItIs) {
  const core::Scenario none = core::LoadScenario("paper-env-1");
  auto with = [&](double adhesion_n) {
    core::Scenario s = none;
    s.mutable_debris_kinds(0)->mutable_material()->set_adhesion_n(adhesion_n);
    return s;
  };
  const auto [left_none, left_some] = LeftAfterTheSamePath(none, with(0.005), 6);
  const auto [left_some_again, left_strong] = LeftAfterTheSamePath(with(0.005), with(0.0075), 6);
  EXPECT_EQ(left_some, left_some_again);  // the same world, the same path: the same outcome
  EXPECT_LE(left_none, left_some);
  EXPECT_GT(left_strong, left_some);
  EXPECT_GE(left_strong, left_none + 10);
  RecordProperty("left_0_mN", std::to_string(left_none));
  RecordProperty("left_5_mN", std::to_string(left_some));
  RecordProperty("left_7.5_mN", std::to_string(left_strong));
}

// A pile (table.pile): fixed bumps standing up from the top. Beans lying between them have to be
// lifted over them or pushed past them, so the same layout and path leave more beans behind the
// higher the bumps stand — with no adhesion at all: what holds them is contact geometry.
TEST(SimWorldTest, APileTrapsMoreBeansTheHigherItsBumpsStand) {
  const core::Scenario flat = core::LoadScenario("paper-env-1");
  ASSERT_EQ(flat.debris_kinds(0).material().adhesion_n(), 0.0);
  ASSERT_EQ(flat.table().material().adhesion_n(), 0.0);
  auto with = [&](double height_m) {
    core::Scenario s = flat;
    s.mutable_table()->mutable_pile()->set_height_m(height_m);
    s.mutable_table()->mutable_pile()->set_radius_m(std::max(0.002, height_m));
    core::ValidateScenario(s);
    return s;
  };
  // each cleans the cell the flat table's layout has dirtiest (the pile settles beans a little
  // differently, the path stays the same)
  const auto [left_flat, left_low] = LeftAfterTheSamePath(flat, with(0.001), 10);
  const auto [left_flat_again, left_high] = LeftAfterTheSamePath(flat, with(0.002), 10);
  EXPECT_EQ(left_flat, left_flat_again);
  const auto [left_a, left_b] = LeftAfterTheSamePath(with(0.001), with(0.001), 3);
  EXPECT_EQ(left_a, left_b);  // two worlds of one pile: the same bumps, the same outcome
  // over ten seeds' one clean each (520 beans): 335 / 356 / 364 left here; a higher pile holds
  // more, though less so past the first millimetre (3 mm: 363)
  EXPECT_GE(left_low, left_flat + 10);
  EXPECT_GE(left_high, left_low);
  EXPECT_GE(left_high, left_flat + 20);
  RecordProperty("left_flat", std::to_string(left_flat));
  RecordProperty("left_1mm", std::to_string(left_low));
  RecordProperty("left_2mm", std::to_string(left_high));
}

// Debris settles onto the pile, not into the table: every centre above the top, none higher
// than lying on the tallest bumps, and at rest.
TEST(SimWorldTest, DebrisSettlesOnThePileNotThroughIt) {
  core::Scenario s = core::LoadScenario("mixed-debris");
  s.mutable_table()->mutable_pile()->set_height_m(0.003);
  s.mutable_table()->mutable_pile()->set_radius_m(0.003);
  core::ValidateScenario(s);
  SimWorld w(s);
  w.Reset(0);
  const Eigen::Isometry3d X_TB = w.X_BT().inverse();
  for (const DebrisState& d : w.Debris()) {
    ASSERT_EQ(d.status, DebrisStatus::kOnTable);
    const Eigen::Vector3d p_T = X_TB * d.X_BD.translation();
    const auto& kind = s.debris_kinds(d.kind);
    const double largest = std::max({kind.size_x_m(), kind.size_y_m(), kind.size_z_m()});
    EXPECT_GT(p_T.z(), 0.0) << "below the table top: through the pile";
    EXPECT_LT(p_T.z(), 0.003 + largest / 2 + 0.001) << "not resting on the pile";
  }
}

// A pair's adhesion is the body's plus the table's: the table's pile holding with 6 mN is the
// same world as beans holding with 6 mN, bit for bit.
TEST(SimWorldTest, TheTablesAdhesionAddsToTheBodys) {
  core::Scenario sticky_beans = core::LoadScenario("paper-env-1"), sticky_table = sticky_beans;
  sticky_beans.mutable_debris_kinds(0)->mutable_material()->set_adhesion_n(0.006);
  sticky_table.mutable_table()->mutable_material()->set_adhesion_n(0.006);
  SimWorld a(sticky_beans), b(sticky_table);
  for (uint64_t seed : {0u, 1u}) {
    a.Reset(seed);
    b.Reset(seed);
    const int cell = DirtiestCell(a.GroundTruth());
    ASSERT_TRUE(a.Execute(Clean(a, cell)).ok());
    ASSERT_TRUE(b.Execute(Clean(b, cell)).ok());
    EXPECT_EQ(a.StateHash(), b.StateHash()) << "seed " << seed;
  }
}

// Adhesion is a reaction to the airflow, never a push into the table: light, flat paper bits
// held with the largest adhesion allowed (1 N, 25 000 times their weight) settle and rest on
// the table like the others, none through it (a body below the table top counts as fallen),
// and the vacuum takes only what does not touch the table (a bit lying on another).
TEST(SimWorldTest, AdhesionNeverPushesABodyThroughTheTable) {
  const core::Scenario loose = core::LoadScenario("mixed-debris");
  core::Scenario stuck = loose;
  for (auto& kind : *stuck.mutable_debris_kinds()) kind.mutable_material()->set_adhesion_n(1.0);
  SimWorld a(loose), b(stuck);
  a.Reset(0);
  b.Reset(0);
  ASSERT_EQ(b.GroundTruth().on_table_per_kind, (std::vector<int>{20, 25}));
  b.StepIdle(1.0);
  EXPECT_EQ(b.GroundTruth().on_table_per_kind, (std::vector<int>{20, 25}));
  const int cell = DirtiestCell(a.GroundTruth());
  for (SimWorld* w : {&a, &b}) ASSERT_TRUE(w->Execute(Clean(*w, cell)).ok());
  const SimGroundTruth ga = a.GroundTruth(), gb = b.GroundTruth();
  EXPECT_EQ(gb.fallen_per_kind, (std::vector<int>{0, 0}));
  const int taken_loose = ga.captured_per_kind[0] + ga.captured_per_kind[1];
  const int taken_stuck = gb.captured_per_kind[0] + gb.captured_per_kind[1];
  EXPECT_GT(taken_loose, 3);
  EXPECT_LT(taken_stuck, taken_loose);
  RecordProperty("taken_loose", std::to_string(taken_loose));
  RecordProperty("taken_stuck", std::to_string(taken_stuck));
}

// mixed-debris: flat paper bits, held by their adhesion, are harder to lift than beans — after
// the dirtiest cells are cleaned once each, a larger share of the paper bits than of the beans
// is still on the table (pushed aside or left where the nozzle passed too far to lift it).
TEST(SimWorldTest, PaperBitsAreHarderToLiftThanBeans) {
  SimWorld w(core::LoadScenario("mixed-debris"));
  const robot::CleaningMotion motion = robot::MakeCleaningMotion(w.scenario());
  int left[2] = {0, 0}, there[2] = {0, 0};
  for (uint64_t seed = 0; seed < 6; ++seed) {
    w.Reset(seed);
    const SimGroundTruth g0 = w.GroundTruth();
    std::vector<int> cells(g0.on_table_per_cell.size());
    for (size_t c = 0; c < cells.size(); ++c) cells[c] = static_cast<int>(c);
    std::sort(cells.begin(), cells.end(), [&](int a, int b) { return g0.on_table_per_cell[a] > g0.on_table_per_cell[b]; });
    for (int i = 0; i < 16; ++i) ASSERT_TRUE(w.Execute(robot::CleanCellPath(w.X_BT(), w.grid(), cells[i], motion)).ok());
    const SimGroundTruth g1 = w.GroundTruth();
    for (int k = 0; k < 2; ++k) left[k] += g1.on_table_per_kind[k], there[k] += g0.on_table_per_kind[k];
  }
  const double beans = static_cast<double>(left[0]) / there[0], paper = static_cast<double>(left[1]) / there[1];
  EXPECT_GT(paper, beans + 0.01) << "left: beans " << beans << ", paper bits " << paper;
  RecordProperty("beans_left", std::to_string(beans));
  RecordProperty("paper_left", std::to_string(paper));
}

TEST(SimWorldTest, SeveralDebrisKindsAreCountedApart) {
  SimWorld w(core::LoadScenario("mixed-debris"));
  w.Reset(0);
  const SimGroundTruth g0 = w.GroundTruth();
  ASSERT_EQ(g0.on_table_per_kind, (std::vector<int>{20, 25}));
  w.StepIdle(1.0);
  EXPECT_EQ(w.GroundTruth().on_table_per_kind, (std::vector<int>{20, 25})) << "paper bits must rest too";
  for (int cell : {DirtiestCell(g0)}) ASSERT_TRUE(w.Execute(Clean(w, cell)).ok());
  const SimGroundTruth g1 = w.GroundTruth();
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(g1.on_table_per_kind[k] + g1.captured_per_kind[k] + g1.fallen_per_kind[k],
              g0.on_table_per_kind[k]);
  }
  EXPECT_GT(g1.captured_per_kind[0] + g1.captured_per_kind[1], 0);
}

TEST(SimWorldTest, SameSeedAndPathsGiveTheSameWorldBitForBit) {
  SimWorld a(core::LoadScenario("paper-env-1")), b(core::LoadScenario("paper-env-1"));
  auto run = [](SimWorld& w, uint64_t seed) {
    w.Reset(seed);
    for (int cell : {60, 61, 12}) w.Execute(Clean(w, cell));
    std::vector<double> state;
    for (const DebrisState& d : w.Debris()) {
      for (int i = 0; i < 3; ++i) state.push_back(d.X_BD.translation()[i]);
      state.push_back(static_cast<double>(d.status));
    }
    const Eigen::VectorXd q = w.JointPositions();
    state.insert(state.end(), q.data(), q.data() + q.size());
    return state;
  };
  const std::vector<double> first = run(a, 4);
  EXPECT_EQ(first, run(b, 4));
  EXPECT_EQ(first, run(a, 4)) << "a reset world must replay like a new one";
  EXPECT_NE(first, run(b, 5));
}

TEST(SimWorldTest, BadPathsAreRejectedBeforeTheArmMoves) {
  SimWorld w(core::LoadScenario("paper-env-1"));
  const Eigen::VectorXd q0 = w.JointPositions();
  robot::ToolPath far;
  far.waypoints.resize(1);
  far.waypoints[0].p_BTool = Eigen::Vector3d(2.0, 0.0, 0.8);
  ExecStatus st = w.Execute(far);
  EXPECT_EQ(st.code, ExecStatus::Code::kUnreachable);
  EXPECT_NE(st.message.find("waypoints[0]"), std::string::npos) << st.message;
  robot::ToolPath bad = far;
  bad.waypoints[0].speed_mps = -1;
  EXPECT_EQ(w.Execute(bad).code, ExecStatus::Code::kInvalidPath);
  EXPECT_EQ(w.Execute(robot::ToolPath{}).code, ExecStatus::Code::kInvalidPath);
  EXPECT_EQ(w.JointPositions(), q0);
  EXPECT_EQ(w.steps(), 0);
}

TEST(SimWorldTest, BadScenariosFailAtLoad) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_table()->mutable_pose()->set_x_m(1.6);
  EXPECT_THAT([&] { SimWorld{s}; },
              ThrowsMessage<std::invalid_argument>(HasSubstr("out of the arm's reach")));
  s = core::LoadScenario("paper-env-1");
  s.mutable_arm()->set_urdf("scenarios/paper-env-1.textproto");  // not a URDF
  EXPECT_THAT([&] { SimWorld{s}; },
              ThrowsMessage<std::invalid_argument>(HasSubstr("not a valid URDF")));
  s = core::LoadScenario("paper-env-1");
  s.mutable_debris_kinds(0)->set_size_x_m(-0.01);
  EXPECT_THROW(SimWorld w(s), std::invalid_argument);
  s = core::LoadScenario("paper-env-1");
  s.mutable_debris(0)->set_center_x_m(0.4);
  EXPECT_THROW(SimWorld w(s), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::sim
