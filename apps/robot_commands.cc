#include "apps/robot_commands.h"

#include "apps/process.h"

#include <google/protobuf/text_format.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "agents/episode.h"
#include "agents/tournament.h"
#include "apps/report.h"
#include "apps/tournament_report.h"
#include "driver/sim_driver.h"
#include "env/cleaning_env.h"
#include "env/core/atomic_file.h"
#include "env/core/errors.h"
#include "record/recording.h"

namespace cleanarena::apps {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

}  // namespace

int RunServeRobotSim(const ServeRobotSimOptions& opt) {
  const core::Scenario scenario = core::LoadScenario(opt.scenario);
  driver::SimDriverOptions options;
  options.lease_ms = opt.lease_ms;
  options.faults = driver::ParseFaults(opt.inject);
  driver::SimDriver sim(scenario, opt.seed, options);
  int port = 0;
  auto server = driver::StartDriverServer(opt.address, sim, &port);
  std::printf("serve-robot-sim: %s on port %d (scenario %s, lease %d ms%s%s)\n", opt.address.c_str(), port,
              scenario.name().c_str(), opt.lease_ms, opt.inject.empty() ? "" : ", injecting ", opt.inject.c_str());
  std::fflush(stdout);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  return 0;
}

int RunDrive(const DriveOptions& opt) {
  if (opt.driver.empty()) throw std::invalid_argument("--driver: required (host:port of the robot's driver)");
  if (opt.mode != "retract" && opt.mode != "occluded") {
    throw std::invalid_argument(core::FieldError("--mode", opt.mode, "must be retract or occluded"));
  }
  core::Scenario scenario = core::LoadScenario(opt.scenario);
  if (opt.max_actions > 0) scenario.mutable_mdp()->set_max_actions(opt.max_actions);
  std::filesystem::create_directories(opt.out);
  driver::RemoteRobotOptions options;
  options.dry_run = !opt.execute;
  options.limits.max_tool_speed_mps = opt.max_tool_speed_mps;
  options.log_path = opt.out + "/commands.log";
  auto robot = driver::RemoteRobot::Connect(opt.driver, options);
  driver::RemoteRobot& remote = *robot;
  std::fprintf(stderr, "drive: %s, driver %s (%s)%s\n", opt.driver.c_str(), remote.info().driver_version().c_str(),
               remote.info().base_frame().c_str(), opt.execute ? "" : " — DRY RUN: no motion is sent (--execute moves the robot)");
  if (opt.clear_stop) {
    const robot::ExecStatus cleared = remote.ClearStop();
    if (!cleared.ok()) {
      std::fprintf(stderr, "drive: --clear-stop: %s\n", cleared.message.c_str());
      return 1;
    }
    std::fprintf(stderr, "drive: cleared the latched stop (--clear-stop)\n");
  }
  env::CleaningEnv env(scenario, std::move(robot),
                       opt.mode == "occluded" ? env::ObservationMode::kOccluded : env::ObservationMode::kRetract);
  auto agent = agents::MakeAgent(opt.agent);
  agents::EpisodeRecord record;
  std::unique_ptr<record::EpisodeRecorder> recorder;
  if (!opt.record.empty()) {
    std::filesystem::create_directories(opt.record + "/episodes");
    std::string text;
    google::protobuf::TextFormat::PrintToString(scenario, &text);
    record::RecordOptions ro;
    ro.frames = opt.record_frames;
    // fidelity "robot": what the camera saw of a real table; replay has no world to re-run it in
    recorder = std::make_unique<record::EpisodeRecorder>(record::EpisodePath(opt.record, scenario.name(), opt.agent, opt.seed),
                                                         record::EnvArgsJson(scenario.name(), text, "robot", opt.mode), ro);
  }
  try {
    record = agents::RunEpisode(env, *agent, opt.seed, recorder.get());
  } catch (const env::RobotFault& e) {
    std::fprintf(stderr, "drive: the robot cannot start: %s\n", e.what());
    return 1;
  }
  nlohmann::json e = report::EpisodeJson(record);
  core::WriteFileAtomically(opt.out + "/episodes.jsonl", e.dump() + "\n");
  const nlohmann::json summary = {{"fidelity", "physics"}, {"mode", opt.mode}, {"driver", opt.driver},
                                  {"dry_run", !opt.execute}, {"scenarios", Summarize({e})}};
  core::WriteFileAtomically(opt.out + "/summary.json", summary.dump(2) + "\n");
  if (!opt.plot_script.empty() && std::filesystem::exists(opt.plot_script)) {
    if (RunProgram({"/usr/bin/python3", opt.plot_script, opt.out}, true) != 0) {
      std::fprintf(stderr, "plots: /usr/bin/python3 %s failed\n", opt.plot_script.c_str());
    }
  }
  if (recorder) {
    record::AssembleDataset(opt.record);
    std::printf("record: %s/dataset.hdf5\n", opt.record.c_str());
  }
  char dirt[32] = "n/a (no ground truth)";
  if (record.truth_available) std::snprintf(dirt, sizeof dirt, "%.1f %%", 100 * record.final_dirt_fraction);
  std::printf("drive: %zu actions, %s, dirt left %s, travel %.2f m, %.1f s%s\n", record.actions.size(),
              record.stopped ? "stopped by the agent" : "truncated", dirt, record.travel_m, record.seconds,
              opt.execute ? "" : " (dry run)");
  std::printf("report: %s/summary.json, %s/episodes.jsonl, %s/commands.log\n", opt.out.c_str(), opt.out.c_str(), opt.out.c_str());
  if (!record.fault.empty()) {
    std::fprintf(stderr, "drive: the episode ended on a robot failure: %s\n", record.fault.c_str());
    return 1;
  }
  return 0;
}

}  // namespace cleanarena::apps
