// CleaningEnv through the Robot seam: failures are values that end the episode, a latched stop
// survives Reset, and a robot without ground truth says so. The robot is the simulator with
// faults injected into its answers (FaultyRobot), not a stand-in.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>

#include "agents/coverage_agents.h"
#include "agents/tournament.h"
#include "agents/transition_learner.h"
#include "env/cleaning_env.h"
#include "env/core/errors.h"
#include "env/core/scenario.h"
#include "env/sim/sim_robot.h"

namespace cleanarena {
namespace {

// A SimRobot whose answers can be made to fail: the n-th Execute (0-based) faults after a
// number of waypoints, a capture returns a NaN depth, and the ground truth can be withheld.
class FaultyRobot final : public robot::Robot {
 public:
  explicit FaultyRobot(const core::Scenario& s) : sim_(s) {}

  int fail_execute_at = -1;      // which Execute faults (-1: none)
  int fail_after_waypoints = 2;  // how far that path gets
  int nan_depth_at_capture = -1; // which Capture returns a NaN depth (-1: none)
  bool hide_truth = false;
  bool unreachable_start = false; // every Execute faults as the IK's "out of reach" does
  int executes = 0, captures = 0;

  robot::ExecStatus Reset(uint64_t seed) override { return sim_.Reset(seed); }
  robot::ExecStatus Capture(robot::RgbdFrame& frame) override {
    const robot::ExecStatus st = sim_.Capture(frame);
    if (captures++ == nan_depth_at_capture) frame.depth.data[1234] = std::numeric_limits<float>::quiet_NaN();
    return st;
  }
  robot::ExecStatus Execute(const robot::ToolPath& path) override {
    if (unreachable_start) return {.code = robot::ExecStatus::Code::kUnreachable, .message = "waypoints[0] is out of reach"};
    if (executes++ != fail_execute_at) return sim_.Execute(path);
    robot::ToolPath part = path;
    part.waypoints.resize(static_cast<size_t>(fail_after_waypoints));
    robot::ExecStatus st = sim_.Execute(part);
    st.code = robot::ExecStatus::Code::kFault;
    st.message = "joint 3 over its torque limit";
    sim_.Stop();  // a faulted robot latches
    return st;
  }
  robot::ExecStatus Retract() override { return sim_.Retract(); }
  void Stop() override { sim_.Stop(); }
  robot::ExecStatus ClearStop() override { return sim_.ClearStop(); }
  robot::RobotStatus Status() const override { return sim_.Status(); }
  const robot::GroundTruthSource* ground_truth() const override { return hide_truth ? nullptr : sim_.ground_truth(); }

 private:
  sim::SimRobot sim_;
};

struct Rig {
  core::Scenario scenario = core::LoadScenario("paper-env-1");
  FaultyRobot* robot = nullptr;
  std::unique_ptr<env::CleaningEnv> env;
  Rig() {
    auto r = std::make_unique<FaultyRobot>(scenario);
    robot = r.get();
    env = std::make_unique<env::CleaningEnv>(scenario, std::move(r));
  }
};

// A tournament of boustrophedon on paper-env-1 (max_actions cleans an episode) over `seeds`, each
// env made by `make` from the robot it is given and how many envs were made before; `built`
// counts them.
std::vector<agents::EpisodeRecord> FaultyTournament(int max_actions, std::vector<uint64_t> seeds,
                                                    const std::function<std::unique_ptr<core::Env>(std::unique_ptr<FaultyRobot>, const core::Scenario&, int)>& make,
                                                    int& built) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(max_actions);
  agents::TournamentPlan plan;
  plan.scenarios = {"paper-env-1"};
  plan.agents = {"boustrophedon"};
  plan.seeds = std::move(seeds);
  std::vector<agents::EpisodeRecord> records;
  EXPECT_NO_THROW(agents::RunTournament(
      plan, [&](const std::string&) { return make(std::make_unique<FaultyRobot>(s), s, built++); },
      [](const std::string& name) { return agents::MakeAgent(name); },
      [&](const agents::EpisodeRecord& r, int, int) { records.push_back(r); }));
  return records;
}

// A tournament whose robot faults in one episode: that episode ends truncated with the fault, the
// robot stays stopped (latched), and the scenario's next episode runs on a new env — it used to
// reuse the stopped one, whose Reset failed, and the whole tournament ended there.
TEST(RobotSeamTest, ATournamentGoesOnAfterARobotFault) {
  int built = 0;
  const auto records = FaultyTournament(3, {0, 1, 2}, [](std::unique_ptr<FaultyRobot> robot, const core::Scenario& s, int before) {
    if (before == 0) robot->fail_execute_at = 1;  // the first env's second clean
    return std::make_unique<env::CleaningEnv>(s, std::move(robot));
  }, built);
  ASSERT_EQ(records.size(), 3u);
  EXPECT_NE(records[0].fault.find("torque limit"), std::string::npos) << records[0].fault;
  EXPECT_TRUE(records[0].truncated);
  for (size_t i : {1u, 2u}) {
    EXPECT_EQ(records[i].fault, "") << "episode " << i;
    EXPECT_EQ(records[i].actions.size(), 3u);
  }
  EXPECT_EQ(built, 2) << "a new env after the fault, and only then";
}

// A Reset the robot cannot carry out (the start cell out of reach, as a tilted table estimate
// made it at a large sway) is that episode's fault: it used to end the whole tournament.
TEST(RobotSeamTest, ATournamentGoesOnAfterAResetTheRobotCouldNotCarryOut) {
  int built = 0;
  const auto records = FaultyTournament(2, {0, 1}, [](std::unique_ptr<FaultyRobot> robot, const core::Scenario& s, int before) {
    robot->unreachable_start = before == 0;
    return std::make_unique<env::CleaningEnv>(s, std::move(robot), env::ObservationMode::kOccluded);
  }, built);
  ASSERT_EQ(records.size(), 2u);
  EXPECT_EQ(records[0].fault.rfind("reset: moving to the start cell failed: unreachable", 0), 0u) << records[0].fault;
  EXPECT_TRUE(records[0].actions.empty());
  EXPECT_FALSE(records[0].truth_available);
  EXPECT_TRUE(records[0].truncated);
  EXPECT_EQ(records[1].fault, "");
  EXPECT_EQ(records[1].actions.size(), 2u);
  EXPECT_EQ(built, 2);
}

TEST(RobotSeamTest, AFaultMidPathEndsTheEpisodeTruncatedWithTheToolWhereItGot) {
  Rig rig;
  rig.env->Reset(0);
  rig.robot->fail_execute_at = rig.robot->executes + 1;  // the second clean
  rig.env->Step({60});
  const double travel_before = rig.env->last().info.travel_m;
  EXPECT_GT(travel_before, 0.0);
  core::StepResult r;
  ASSERT_NO_THROW(r = rig.env->Step({70}));
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_NE(r.info.fault.find("fault"), std::string::npos) << r.info.fault;
  EXPECT_NE(r.info.fault.find("torque"), std::string::npos) << r.info.fault;
  EXPECT_EQ(r.observation.tool_cell, 70) << "the tool got there before the fault";
  EXPECT_DOUBLE_EQ(r.info.travel_m, rig.env->spec().grid.Distance(60, 70));
  EXPECT_TRUE(rig.robot->Status().estopped) << "nothing moves after a fault";
  EXPECT_FALSE(rig.env->episode_running());
  EXPECT_THROW(rig.env->Step({71}), core::FailedPrecondition);
  // a latched stop survives Reset; only the explicit call clears it
  EXPECT_THROW(rig.env->Reset(1), env::RobotFault);
  ASSERT_TRUE(rig.env->robot().ClearStop().ok());
  EXPECT_NO_THROW(rig.env->Reset(1));
  EXPECT_TRUE(rig.env->last().info.fault.empty());
}

TEST(RobotSeamTest, APathThatNeverStartedLeavesTheToolWhereItWas) {
  Rig rig;
  rig.env->Reset(0);
  rig.robot->fail_execute_at = rig.robot->executes;
  rig.robot->fail_after_waypoints = 0;
  const core::StepResult& r = rig.env->Step({100});
  EXPECT_TRUE(r.truncated);
  EXPECT_EQ(r.observation.tool_cell, rig.scenario.mdp().start_cell());
  EXPECT_EQ(r.info.travel_m, 0.0);
  EXPECT_DOUBLE_EQ(r.reward, 0.0);
}

TEST(RobotSeamTest, AFramePerceptionCannotUseIsAFaultNamingTheField) {
  Rig rig;
  rig.env->Reset(0);
  rig.robot->nan_depth_at_capture = rig.robot->captures;
  const core::StepResult& r = rig.env->Step({60});
  EXPECT_TRUE(r.truncated);
  EXPECT_NE(r.info.fault.find("depth"), std::string::npos) << r.info.fault;
  EXPECT_NE(r.info.fault.find("finite"), std::string::npos) << r.info.fault;
  // at reset the same frame makes Reset fail, with the same words
  ASSERT_TRUE(rig.env->robot().ClearStop().ok());
  rig.robot->nan_depth_at_capture = rig.robot->captures;
  try {
    rig.env->Reset(2);
    ADD_FAILURE() << "Reset perceived a NaN depth frame";
  } catch (const env::RobotFault& e) {
    EXPECT_NE(std::string(e.what()).find("depth"), std::string::npos) << e.what();
  }
}

TEST(RobotSeamTest, WithoutGroundTruthPrivilegedSaysUnavailableAndTheOracleRefuses) {
  Rig rig;
  rig.robot->hide_truth = true;
  const core::StepResult& first = rig.env->Reset(0);
  EXPECT_FALSE(first.info.privileged.available);
  EXPECT_TRUE(first.info.privileged.dirt_per_cell.empty()) << "not zeros that read as clean";
  EXPECT_TRUE(first.info.privileged.true_transitions.empty());
  agents::Oracle oracle;
  try {
    oracle.Reset(rig.env->spec(), first, 0);
    ADD_FAILURE() << "the oracle started without ground truth";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ground truth"), std::string::npos) << e.what();
  }
  agents::TransitionLearner learner;  // agents that need none run
  learner.Reset(rig.env->spec(), first, 0);
  const core::StepResult& r = rig.env->Step(learner.Act(first));
  EXPECT_FALSE(r.info.privileged.available);
  rig.robot->hide_truth = false;
  EXPECT_TRUE(rig.env->Step({5}).info.privileged.available);
}

// Dirt no clean can reach (privileged): a cluster on the table's margin, outside the grid, is
// unreachable from the start — most of its share of the debris, never more than what is left.
TEST(RobotSeamTest, DirtOffTheGridIsUnreachable) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  auto* margin = s.add_debris();  // the grid spans x in +-0.135 m, the table +-0.165 m
  margin->set_kind("coffee bean");
  margin->set_count(10);
  margin->set_center_x_m(0.15);
  margin->set_center_y_m(0.0);
  margin->set_spread_m(0.002);
  env::CleaningEnv env(s, std::make_unique<FaultyRobot>(s));
  const core::GroundTruth& truth = env.Reset(1).info.privileged;
  int bodies = 0;
  for (const auto& d : s.debris()) bodies += d.count();
  // most of the cluster (settling pushes a few beans of a heap that tight inward)
  EXPECT_GE(truth.unreachable_fraction, 5.0 / bodies);
  EXPECT_LE(truth.unreachable_fraction, 10.0 / bodies + 1e-12);
  EXPECT_LE(truth.unreachable_fraction, truth.dirt_fraction);
  Rig plain;
  EXPECT_EQ(plain.env->Reset(1).info.privileged.unreachable_fraction, 0.0) << "paper-env-1's dirt all lies on the grid";
}

// The true transitions (privileged) count the pixels the camera's transitions counted, by the
// simulator's labels before and after: as many in all, each step; cleaning beans moves the
// dirt row's pixels mostly off dirt (paper-env-1's beans are all lifted); the other rows stay
// on their diagonal; and the true matrix is in the observation's class order.
TEST(RobotSeamTest, TrueTransitionsCountThePixelsTheCameraCounted) {
  Rig rig;
  const core::StepResult& first = rig.env->Reset(2);
  const int k = rig.env->spec().num_classes;
  ASSERT_EQ(first.info.privileged.true_transitions, std::vector<int32_t>(static_cast<size_t>(k * k), 0));
  const std::vector<float> dirt = first.info.privileged.dirt_per_cell;
  const std::vector<uint8_t> dirt_classes = first.info.privileged.dirt_classes;
  std::vector<int> cells(dirt.size());
  for (size_t c = 0; c < cells.size(); ++c) cells[c] = static_cast<int>(c);
  std::sort(cells.begin(), cells.end(), [&](int a, int b) { return dirt[static_cast<size_t>(a)] > dirt[static_cast<size_t>(b)]; });
  std::vector<int64_t> pooled(static_cast<size_t>(k * k), 0);
  for (int i = 0; i < 4; ++i) {
    const core::StepResult& r = rig.env->Step({cells[static_cast<size_t>(i)]});
    const auto& t = r.info.privileged.true_transitions;
    ASSERT_EQ(t.size(), static_cast<size_t>(k * k));
    int64_t seen = 0, truly = 0;
    for (size_t x = 0; x < t.size(); ++x) seen += r.info.cell_transitions[x], truly += t[x], pooled[x] += t[x];
    EXPECT_GT(seen, 100);
    EXPECT_EQ(truly, seen) << "step " << i;
  }
  int64_t dirt_row = 0, dirt_stays = 0, table_row = 0, table_stays = 0;  // table: the rows not dirt
  for (int a = 0; a < k; ++a) {
    for (int b = 0; b < k; ++b) {
      const int64_t x = pooled[static_cast<size_t>(a * k + b)];
      if (dirt_classes[static_cast<size_t>(a)]) dirt_row += x, dirt_stays += a == b ? x : 0;
      if (!dirt_classes[static_cast<size_t>(a)]) table_row += x, table_stays += a == b ? x : 0;
    }
  }
  EXPECT_GT(dirt_row, 50);
  EXPECT_LT(dirt_stays, dirt_row / 10);
  EXPECT_GT(table_stays, table_row * 95 / 100);
  EXPECT_EQ(rig.env->Step({rig.env->spec().stop_action()}).info.privileged.true_transitions,
            std::vector<int32_t>(static_cast<size_t>(k * k), 0));
}

}  // namespace
}  // namespace cleanarena
