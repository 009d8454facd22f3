// RemoteRobot against the simulated driver (SimDriver, served in this process on a free port):
// parity with the in-process simulator, the safety layer, the watchdogs, injected faults, dry
// runs and the command log.

#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <thread>

#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "driver/command_log.h"
#include "driver/proto_convert.h"
#include "driver/remote_robot.h"
#include "driver/safety_limits.h"
#include "driver/shared_frames.h"
#include "driver/sim_driver.h"
#include "env/cleaning_env.h"
#include "env/core/scenario.h"
#include "env/sim/sim_env.h"

namespace cleanarena::driver {
namespace {

namespace fs = std::filesystem;

core::Scenario Scenario(int max_actions) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(max_actions);
  return s;
}

struct Served {
  std::unique_ptr<SimDriver> driver;
  std::unique_ptr<grpc::Server> server;
  std::string target;
  Served(const core::Scenario& s, SimDriverOptions options = {}) {
    driver = std::make_unique<SimDriver>(s, 0, options);
    int port = 0;
    server = StartDriverServer("127.0.0.1:0", *driver, &port);
    target = "127.0.0.1:" + std::to_string(port);
  }
  ~Served() { server->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(500)); }
};

RemoteRobotOptions Options() {
  RemoteRobotOptions o;
  o.limits.max_tool_speed_mps = 0.5;  // the scenario's travel speed
  return o;
}

// Same agent, scenario and seed: in-process SimRobot and RemoteRobot over the driver take the
// same actions and leave the same debris.
TEST(RemoteRobotTest, AnEpisodeOverTheDriverIsTheInProcessEpisode) {
  const core::Scenario s = Scenario(10);
  auto local = sim::MakeSimCleaningEnv(s);
  agents::TransitionLearner a, b;
  const agents::EpisodeRecord here = agents::RunEpisode(*local, a, 3);
  Served served(s);
  auto robot = RemoteRobot::Connect(served.target, Options());
  const RemoteRobot* link = robot.get();
  env::CleaningEnv remote(s, std::move(robot));
  const agents::EpisodeRecord there = agents::RunEpisode(remote, b, 3);
  EXPECT_GT(link->shared_frames_received(), 0) << "a driver on this host: frames through shared memory";
  EXPECT_EQ(there.actions, here.actions);
  EXPECT_EQ(there.dirt_fraction, here.dirt_fraction) << "the same debris removed, step by step";
  EXPECT_EQ(there.total_reward, here.total_reward);
  EXPECT_EQ(there.seconds, here.seconds);
  EXPECT_TRUE(there.truth_available);
  EXPECT_EQ(remote.last().info.privileged.dirt_per_cell, local->last().info.privileged.dirt_per_cell);
  EXPECT_TRUE(there.fault.empty()) << there.fault;
  EXPECT_EQ(served.driver->eval_truth_calls(), 1) << "Connect's probe only: each step's truth came with its frame";
  EXPECT_EQ(served.driver->retract_calls(), 1) << "Reset's only: each step's retract came with its path";
}

// A driver that offers neither shared frames nor retracts with the path (frames in their
// messages, a Retract call a step) makes the same episode.
TEST(RemoteRobotTest, ADriverWithoutTheShortcutsMakesTheSameEpisode) {
  const core::Scenario s = Scenario(4);
  auto local = sim::MakeSimCleaningEnv(s);
  agents::TransitionLearner a, b;
  const agents::EpisodeRecord here = agents::RunEpisode(*local, a, 5);
  SimDriverOptions plain;
  plain.shared_frames = false;
  plain.retract_after_path = false;
  Served served(s, plain);
  auto robot = RemoteRobot::Connect(served.target, Options());
  const RemoteRobot* link = robot.get();
  env::CleaningEnv remote(s, std::move(robot));
  const agents::EpisodeRecord there = agents::RunEpisode(remote, b, 5);
  EXPECT_EQ(link->shared_frames_received(), 0);
  EXPECT_EQ(served.driver->retract_calls(), static_cast<int>(there.actions.size()) + 1) << "Reset's and one a step";
  EXPECT_EQ(there.actions, here.actions);
  EXPECT_EQ(there.dirt_fraction, here.dirt_fraction);
  EXPECT_EQ(there.seconds, here.seconds);
}

robot::RgbdFrame TestFrame(int w, int h, uint8_t v) {
  robot::RgbdFrame f;
  f.rgb.width = f.depth.width = w;
  f.rgb.height = f.depth.height = h;
  f.rgb.channels = 3;
  f.depth.channels = 1;
  f.rgb.data.assign(static_cast<size_t>(w * h * 3), v);
  f.depth.data.assign(static_cast<size_t>(w * h), 0.5f + v);
  return f;
}

TEST(SharedFramesTest, AFrameWrittenIsReadBackAndAnOverwrittenOneIsRefused) {
  std::string why;
  auto writer = SharedFrameWriter::Create(8, 6, &why);
  ASSERT_TRUE(writer) << why;
  auto reader = SharedFrameReader::Open(writer->path(), writer->size_bytes(), writer->token(), &why);
  ASSERT_TRUE(reader) << why;
  const uint64_t first = writer->Write(TestFrame(8, 6, 7));
  ASSERT_EQ(first, 1u);
  robot::RgbdFrame f;
  ASSERT_EQ(reader->Read(first, 8, 6, f), "");
  EXPECT_EQ(f.rgb.data, TestFrame(8, 6, 7).rgb.data);
  EXPECT_EQ(f.depth.data, TestFrame(8, 6, 7).depth.data);
  EXPECT_EQ(writer->Write(TestFrame(4, 6, 1)), 0u) << "a frame of another size is not written";
  EXPECT_EQ(writer->Write(TestFrame(8, 6, 9)), 2u);
  EXPECT_NE(reader->Read(first, 8, 6, f).find("is not in the file"), std::string::npos);
  EXPECT_NE(reader->Read(2, 9, 6, f).find("the reply says 9x6"), std::string::npos);
}

// The client maps only a sealed frame file of the stated size and token: never any file a
// driver names.
TEST(SharedFramesTest, OnlyTheDriversSealedFileIsMapped) {
  std::string why;
  auto writer = SharedFrameWriter::Create(8, 6, &why);
  ASSERT_TRUE(writer) << why;
  EXPECT_FALSE(SharedFrameReader::Open("/etc/passwd", writer->size_bytes(), writer->token(), &why));
  EXPECT_NE(why.find("must be /proc/<pid>/fd/<fd>"), std::string::npos) << why;
  EXPECT_FALSE(SharedFrameReader::Open(writer->path() + "/..", writer->size_bytes(), writer->token(), &why));
  EXPECT_FALSE(SharedFrameReader::Open(writer->path(), writer->size_bytes() + 1, writer->token(), &why));
  EXPECT_NE(why.find("not a sealed frame file"), std::string::npos) << why;
  EXPECT_FALSE(SharedFrameReader::Open(writer->path(), writer->size_bytes(), writer->token() ^ 1, &why));
  EXPECT_NE(why.find("magic or token"), std::string::npos) << why;
  EXPECT_FALSE(SharedFrameReader::Open(writer->path(), int64_t{1} << 40, writer->token(), &why));
  // a regular file of the right size, named through /proc: it has no seals
  const std::string path = (fs::temp_directory_path() / "cleanarena_shared_frames_test.bin").string();
  {
    std::ofstream out(path, std::ios::binary);
    out << std::string(static_cast<size_t>(writer->size_bytes()), '\0');
  }
  const int fd = ::open(path.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  const std::string proc = "/proc/" + std::to_string(::getpid()) + "/fd/" + std::to_string(fd);
  EXPECT_FALSE(SharedFrameReader::Open(proc, writer->size_bytes(), writer->token(), &why));
  EXPECT_NE(why.find("not a sealed frame file"), std::string::npos) << why;
  ::close(fd);
  fs::remove(path);
}

TEST(SharedFramesTest, OnlyTargetsOnThisHostAreLocal) {
  for (const char* t : {"127.0.0.1:50061", "127.1.2.3:1", "localhost:50061", "[::1]:50061", "ipv4:127.0.0.1:5",
                        "dns:///localhost:50061", "unix:/tmp/driver.sock"}) {
    EXPECT_TRUE(IsLocalTarget(t)) << t;
  }
  for (const char* t : {"10.0.0.7:50061", "robot.lab:50061", "128.0.0.1:1", "127.0.0.1.example.com:1", "[::2]:1",
                        "dns:///robot:50061", "127.0.0.256:1", ""}) {
    EXPECT_FALSE(IsLocalTarget(t)) << t;
  }
}

// Evaluation truth from outside the process is checked like any reply.
TEST(ProtoConvertTest, EvalTruthWithANonFiniteOrOutOfRangeNumberIsRefusedNamingIt) {
  v1::EvalTruthReply m;
  m.set_dirt_fraction(0.25);
  auto* b = m.add_on_table();
  b->mutable_p_b()->set_x(0.1);
  b->set_area_m2(1e-4);
  robot::EvalTruth t;
  ASSERT_EQ(FromProto(m, t), "");
  EXPECT_EQ(t.dirt_fraction, 0.25);
  ASSERT_EQ(t.on_table.size(), 1u);
  EXPECT_EQ(t.on_table[0].p_B.x(), 0.1);
  b->set_area_m2(std::numeric_limits<double>::quiet_NaN());
  EXPECT_NE(FromProto(m, t).find("on_table[0]"), std::string::npos);
  b->set_area_m2(1e-4);
  b->mutable_p_b()->set_y(std::numeric_limits<double>::infinity());
  EXPECT_NE(FromProto(m, t).find("p_B must be finite"), std::string::npos);
  b->mutable_p_b()->set_y(0.0);
  m.set_dirt_fraction(1.5);
  EXPECT_NE(FromProto(m, t).find("dirt_fraction = 1.5"), std::string::npos);
  m.set_dirt_fraction(0.25);
  m.set_fallen_fraction(0.1);
  ASSERT_EQ(FromProto(m, t), "");
  EXPECT_EQ(t.fallen_fraction, 0.1);
  m.set_fallen_fraction(0.3);  // more fallen than is left
  EXPECT_NE(FromProto(m, t).find("fallen_fraction = 0.3"), std::string::npos) << FromProto(m, t);
}

// 10^4 random and adversarial paths: none passes the safety layer, each with a reason; and
// through RemoteRobot none reaches the driver.
TEST(SafetyLimitsTest, NoAdversarialPathGetsThrough) {
  SafetyLimits limits;
  const Box driver_box{Eigen::Vector3d(-0.3, -0.9, 0.7), Eigen::Vector3d(1.3, 0.9, 1.6)};
  TableBox table;
  table.X_BT.translation() = Eigen::Vector3d(0.55, 0.0, 0.75);
  table.size_x_m = 0.33;
  table.size_y_m = 0.51;
  const Eigen::Vector3d start(0.55, 0.0, 0.9);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  auto good = [&] {
    robot::Waypoint w;
    w.p_BTool = table.X_BT * Eigen::Vector3d(0.1 * u(rng), 0.2 * u(rng), 0.05 + 0.02 * u(rng));
    w.speed_mps = 0.1;
    return w;
  };
  robot::ToolPath ok;
  for (int i = 0; i < 5; ++i) ok.waypoints.push_back(good());
  ASSERT_EQ(CheckPath(ok, start, limits, 1.0, driver_box, table), "") << "a sane path passes";
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  int rejected = 0;
  for (int trial = 0; trial < 10000; ++trial) {
    robot::ToolPath p;
    const int n = 1 + static_cast<int>(rng() % 8);
    for (int i = 0; i < n; ++i) p.waypoints.push_back(good());
    robot::Waypoint& w = p.waypoints[rng() % p.waypoints.size()];
    switch (trial % 9) {
      case 0: w.p_BTool.x() += 2.0 + std::abs(u(rng)); break;                       // outside the driver's box
      case 1: w.p_BTool = table.X_BT * Eigen::Vector3d(0.3 + 0.2 * std::abs(u(rng)), 0, 0.05); break;  // off the table
      case 2: w.speed_mps = 0.25 + 0.01 + std::abs(u(rng)); break;                    // too fast
      case 3: w.p_BTool[static_cast<int>(rng() % 3)] = trial % 2 ? nan : inf; break;  // NaN, Inf
      case 4: w.speed_mps = trial % 2 ? nan : -0.1; break;
      case 5: p.waypoints.assign(300, good()); break;                                 // too many points
      case 6:  // too long: back and forth across the table
        p.waypoints.clear();
        for (int i = 0; i < 40; ++i) {
          robot::Waypoint x = good();
          x.p_BTool = table.X_BT * Eigen::Vector3d(0, i % 2 ? 0.2 : -0.2, 0.05);
          p.waypoints.push_back(x);
        }
        break;
      case 7: w.p_BTool = table.X_BT * Eigen::Vector3d(0, 0, 0.005); w.vacuum_on = false; break;  // low, vacuum off
      case 8: w.p_BTool = table.X_BT * Eigen::Vector3d(0, 0, -0.05); w.vacuum_on = true; break;   // into the table
    }
    const std::string why = CheckPath(p, start, limits, 1.0, driver_box, table);
    rejected += !why.empty();
    if (why.empty()) ADD_FAILURE() << "trial " << trial << " (kind " << trial % 9 << ") passed";
  }
  EXPECT_EQ(rejected, 10000);
  // through the adapter: rejected with the reason, nothing sent
  Served served(Scenario(10));
  auto robot = RemoteRobot::Connect(served.target, Options());
  robot->SetTable(table.X_BT, table.size_x_m, table.size_y_m);
  for (int trial = 0; trial < 9; ++trial) {
    robot::ToolPath p = ok;
    if (trial % 3 == 0) p.waypoints[0].p_BTool.z() = nan;
    if (trial % 3 == 1) p.waypoints[0].speed_mps = 3.0;
    if (trial % 3 == 2) p.waypoints[0].p_BTool.x() += 5.0;
    const robot::ExecStatus st = robot->Execute(p);
    EXPECT_EQ(st.code, robot::ExecStatus::Code::kInvalidPath);
    EXPECT_NE(st.message.find("safety"), std::string::npos) << st.message;
  }
  EXPECT_EQ(served.driver->motions_received(), 0);
}

// The driver goes quiet mid-path (a wedged stream): the adapter latches within its 200 ms
// watchdog (plus the 1 ms it polls), stops the robot, and the episode ends with the reason.
TEST(RemoteRobotTest, ADriverThatGoesQuietMidPathIsLatchedWithinTheWatchdog) {
  SimDriverOptions options;
  options.faults.stall_path = 1;  // the second path
  const core::Scenario s = Scenario(10);
  Served served(s, options);
  auto owned = RemoteRobot::Connect(served.target, Options());
  RemoteRobot* robot = owned.get();
  env::CleaningEnv env(s, std::move(owned));
  env.Reset(0);
  const auto t0 = std::chrono::steady_clock::now();
  const core::StepResult& r = env.Step({60});
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(r.truncated);
  EXPECT_NE(r.info.fault.find("watchdog"), std::string::npos) << r.info.fault;
  EXPECT_GT(robot->last_watchdog_latch_ms(), 200.0);
  EXPECT_LT(robot->last_watchdog_latch_ms(), 240.0);
  RecordProperty("watchdog_latch_ms", std::to_string(robot->last_watchdog_latch_ms()));
  EXPECT_LT(ms, 5000.0);
  EXPECT_TRUE(robot->Status().estopped);
}

// A client that goes quiet while its path runs (no heartbeat, no call): the driver halts the
// tool within its lease and reports the watchdog.
TEST(SimDriverTest, TheDriverHaltsWithinItsLeaseWhenTheClientGoesQuiet) {
  SimDriverOptions options;
  options.lease_ms = 100;
  const core::Scenario s = Scenario(10);
  Served served(s, options);
  auto stub = v1::RobotDriver::NewStub(grpc::CreateChannel(served.target, grpc::InsecureChannelCredentials()));
  grpc::ClientContext info_ctx;
  v1::DriverInfo info;
  ASSERT_TRUE(stub->GetInfo(&info_ctx, v1::GetInfoRequest(), &info).ok());
  // a long slow path across the table, sent raw: nothing renews the lease (2.5 cm above the
  // table, under the approach height: stepped by the physics, not moved through as free space,
  // which runs far faster than the robot's clock)
  v1::ExecutePathRequest req;
  req.set_path_id(1);
  req.set_epoch(info.epoch());
  for (int i = 0; i < 6; ++i) {
    robot::Waypoint w;
    w.p_BTool = Eigen::Vector3d(0.5 + 0.02 * (i % 2), -0.1 + 0.04 * i, 0.775);
    w.speed_mps = 0.01;
    ToProto(w, req.add_waypoints());
  }
  grpc::ClientContext ctx;
  auto reader = stub->ExecutePath(&ctx, req);
  v1::PathProgress p, last;
  while (reader->Read(&p)) {
    if (p.done()) last = p;
  }
  reader->Finish();
  EXPECT_EQ(last.code(), v1::PATH_FAULT);
  EXPECT_NE(last.message().find("watchdog"), std::string::npos) << last.message();
  EXPECT_EQ(served.driver->watchdog_halts(), 1);
  // the stale path is never resumed: a new epoch, and the old one is refused
  grpc::ClientContext again_ctx;
  auto again = stub->ExecutePath(&again_ctx, req);
  while (again->Read(&p)) last = p;
  again->Finish();
  EXPECT_TRUE(last.code() == v1::PATH_STALE_EPOCH || last.code() == v1::PATH_FAULT) << last.code();
}

TEST(RemoteRobotTest, InjectedFramesEndTheEpisodeNamingTheField) {
  for (const bool nan : {true, false}) {
    SimDriverOptions options;
    (nan ? options.faults.nan_frame : options.faults.malformed_frame) = 2;  // after reset's capture(s)
    const core::Scenario s = Scenario(10);
    Served served(s, options);
    env::CleaningEnv env(s, RemoteRobot::Connect(served.target, Options()));
    env.Reset(0);
    core::StepResult r;
    for (int i = 0; i < 3 && env.episode_running(); ++i) r = env.Step({60 + i});
    EXPECT_TRUE(r.truncated);
    EXPECT_NE(r.info.fault.find(nan ? "depth" : "rgb"), std::string::npos) << r.info.fault;
  }
}

TEST(RemoteRobotTest, ADryRunSendsNoMotion) {
  const core::Scenario s = Scenario(6);
  Served served(s);
  RemoteRobotOptions o = Options();
  o.dry_run = true;
  auto owned = RemoteRobot::Connect(served.target, o);
  RemoteRobot* robot = owned.get();
  env::CleaningEnv env(s, std::move(owned));
  agents::TransitionLearner learner;
  const agents::EpisodeRecord r = agents::RunEpisode(env, learner, 0);
  EXPECT_EQ(r.actions.size(), 6u) << "validated and logged, every step";
  EXPECT_EQ(served.driver->motions_received(), 0);
  EXPECT_EQ(robot->motions_sent(), 0);
}

TEST(CommandLogTest, ACutRecordIsDroppedAndEveryWholeOneReadBack) {
  const std::string path = (fs::temp_directory_path() / "cleanarena_command_log_test.log").string();
  fs::remove(path);
  {
    CommandLog log(path);
    for (int i = 0; i < 5; ++i) log.Append("path", {{"i", i}});
  }
  {
    std::ofstream cut(path, std::ios::app);
    cut << R"({"body":{"i":5},"kind":"path","seq":5)";  // a record the kill cut short
  }
  size_t dropped = 0;
  const auto records = ReadCommandLog(path, &dropped);
  ASSERT_EQ(records.size(), 5u);
  EXPECT_EQ(records.back()["body"]["i"], 4);
  EXPECT_GT(dropped, 0u);
  // a flipped byte fails its checksum: reading stops before it
  std::string all;
  {
    std::ifstream in(path);
    all.assign(std::istreambuf_iterator<char>(in), {});
  }
  all[all.find("\"i\":2")+4] = '7';
  {
    std::ofstream out(path, std::ios::trunc);
    out << all;
  }
  EXPECT_EQ(ReadCommandLog(path).size(), 2u);
  fs::remove(path);
}

}  // namespace
}  // namespace cleanarena::driver
