// Real-robot execution over the RobotDriver protocol, against its in-process floor in the same
// run: a CleaningEnv step on RemoteRobot (through serve-robot-sim's SimDriver on loopback) vs on
// the in-process SimRobot (goal <= 1.1x; robot_step_retract/paired interleaves the two and
// reports their ratio, the figure to quote); a frame over the wire vs the same capture in
// process; and the watchdog's latch time (the adapter's, on a driver that goes quiet mid-path:
// median and worst of 100, reported as counters).

#include <benchmark/benchmark.h>

#include "benchmarks/env_steps.h"

#include <algorithm>
#include <chrono>
#include <vector>

#include "driver/remote_robot.h"
#include "driver/sim_driver.h"
#include "env/cleaning_env.h"
#include "env/core/scenario.h"
#include "env/sim/sim_env.h"

namespace cleanarena {
namespace {

driver::RemoteRobotOptions Options() {
  driver::RemoteRobotOptions o;
  o.limits.max_tool_speed_mps = 0.5;
  if (const char* log = getenv("CLEANARENA_BENCH_LOG")) o.log_path = log;
  return o;
}

struct Served {
  std::unique_ptr<driver::SimDriver> sim;
  std::unique_ptr<grpc::Server> server;
  std::string target;
  explicit Served(const core::Scenario& s, driver::SimDriverOptions o = {}) {
    sim = std::make_unique<driver::SimDriver>(s, 0, o);
    int port = 0;
    server = driver::StartDriverServer("127.0.0.1:0", *sim, &port);
    target = "127.0.0.1:" + std::to_string(port);
  }
};

void StepRemote(benchmark::State& state) {
  const core::Scenario s = bench::StepScenario();
  Served served(s);
  env::CleaningEnv env(s, driver::RemoteRobot::Connect(served.target, Options()));
  bench::StepEpisodes(state, env);
}

void StepInProcess(benchmark::State& state) {
  auto env = sim::MakeSimCleaningEnv(bench::StepScenario());
  bench::StepEpisodes(state, *env);
}

// The two in one loop, a step of each in turn (order alternating): this machine's speed drifts by
// a quarter between benchmarks run one after the other, and the ratio is what the goal is about.
// Counters: each one's mean step and their ratio.
void StepPaired(benchmark::State& state) {
  const core::Scenario s = bench::StepScenario();
  Served served(s);
  auto robot = driver::RemoteRobot::Connect(served.target, Options());
  const driver::RemoteRobot* link = robot.get();
  env::CleaningEnv remote(s, std::move(robot));
  auto local = sim::MakeSimCleaningEnv(s);
  env::CleaningEnv* envs[2] = {&remote, local.get()};
  double ms[2] = {0.0, 0.0};
  uint64_t episode[2] = {0, 0};
  int i = 0;
  for (auto* e : envs) e->Reset(0);
  for (auto _ : state) {
    const int cell = bench::NextCell(i);
    for (int k = 0; k < 2; ++k) {
      const int which = (i + k) % 2;
      env::CleaningEnv& e = *envs[which];
      if (!e.episode_running()) e.Reset(++episode[which]);
      const auto t0 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(e.Step({cell}).reward);
      ms[which] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    ++i;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["remote_ms"] = ms[0] / n;
  state.counters["floor_ms"] = ms[1] / n;
  state.counters["ratio"] = ms[0] / ms[1];
  state.counters["shared_frames"] = link->shared_frames_received();  // frames that came through shared memory
}

void FrameRemote(benchmark::State& state) {
  Served served(bench::StepScenario());
  auto robot = driver::RemoteRobot::Connect(served.target, Options());
  robot::RgbdFrame frame;
  for (auto _ : state) benchmark::DoNotOptimize(robot->Capture(frame).ok());
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(frame.rgb.data.size() + 4 * frame.depth.data.size()));
}

void FrameInProcess(benchmark::State& state) {
  sim::SimRobot robot(bench::StepScenario());
  robot::RgbdFrame frame;
  for (auto _ : state) benchmark::DoNotOptimize(robot.Capture(frame).ok());
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(frame.rgb.data.size() + 4 * frame.depth.data.size()));
}

// 100 drivers that go quiet on their first path: how long after the driver's last word the
// adapter latches (its limit: 200 ms).
void WatchdogLatch(benchmark::State& state) {
  const core::Scenario s = bench::StepScenario();
  driver::SimDriverOptions o;
  o.faults.stall_path = 0;
  std::vector<double> latch;
  for (auto _ : state) {
    for (int trial = 0; trial < 100; ++trial) {
      state.PauseTiming();
      Served served(s, o);
      auto robot = driver::RemoteRobot::Connect(served.target, Options());
      robot::ToolPath path;
      robot::Waypoint w;
      w.p_BTool = robot->Status().X_BTool.translation() + Eigen::Vector3d(0, 0, -0.05);
      path.waypoints = {w};
      state.ResumeTiming();
      robot->Execute(path);
      latch.push_back(robot->last_watchdog_latch_ms());
      served.server->Shutdown(std::chrono::system_clock::now());
    }
  }
  std::sort(latch.begin(), latch.end());
  state.counters["latch_median_ms"] = latch[latch.size() / 2];
  state.counters["latch_worst_ms"] = latch.back();
  state.counters["limit_ms"] = 200;
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  // real time: the remote work happens on the driver's threads, not this one
  benchmark::RegisterBenchmark("robot_step_retract/ours", StepRemote)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
  benchmark::RegisterBenchmark("robot_step_retract/floor", StepInProcess)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
  benchmark::RegisterBenchmark("robot_step_retract/paired", StepPaired)->Unit(benchmark::kMillisecond)->MinTime(6.0)->UseRealTime();
  benchmark::RegisterBenchmark("robot_frame_640x480/ours", FrameRemote)->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();
  benchmark::RegisterBenchmark("robot_frame_640x480/floor", FrameInProcess)->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();
  benchmark::RegisterBenchmark("robot_watchdog_latch", WatchdogLatch)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
