// The `cleanarena` command line. Every subcommand has --help; every flag is validated and bad
// values are reported with the flag, the value and what is allowed.

#include <CLI/CLI.hpp>

#include <google/protobuf/text_format.h>
#include <grpcpp/grpcpp.h>
#include <pthread.h>

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "agents/tournament.h"
#include "apps/perceive.h"
#include "apps/report.h"
#include "apps/robot_commands.h"
#include "apps/video.h"
#include "apps/tournament_report.h"
#include "server/env_server.h"
#include "server/serve.h"
#include "server/session_worker.h"
#include "env/core/errors.h"
#include "env/core/atomic_file.h"
#include "env/core/log.h"
#include "env/core/scenario.h"
#include "env/core/scenario_family.h"
#include "env/robot/cleaning_motion.h"
#include "env/sim/sim_world.h"

namespace cleanarena {
namespace {

struct DemoOptions {
  std::string scenario = core::kDefaultScenario;
  std::string fidelity = "physics";
  int seeds = 3;
  uint64_t seed_base = 0;
  int max_actions = 0;
  std::string out = "cleanarena-demo";
};


struct SimCleanOptions {
  std::string scenario = core::kDefaultScenario;
  uint64_t seed = 0;
  std::vector<int> cells;  // empty: the three dirtiest
  std::string out;         // "" = no file
};

// A scripted clean in the Bullet world: each cell's ToolPath executed, debris counted.
int RunSimClean(const SimCleanOptions& opt) {
  const core::Scenario scenario = core::LoadScenario(opt.scenario);
  sim::SimWorld world(scenario);
  world.Reset(opt.seed);
  std::vector<int> cells = opt.cells;
  const sim::SimGroundTruth start = world.GroundTruth();
  if (cells.empty()) {
    std::vector<int> order(start.on_table_per_cell.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return start.on_table_per_cell[static_cast<size_t>(a)] > start.on_table_per_cell[static_cast<size_t>(b)];
    });
    cells.assign(order.begin(), order.begin() + std::min<size_t>(3, order.size()));
  }
  for (int c : cells) {
    if (c < 0 || c >= world.grid().num_cells()) {
      throw std::invalid_argument("--cells: " + std::to_string(c) + " is not in [0, " +
                                  std::to_string(world.grid().num_cells() - 1) + "]");
    }
  }
  std::printf("cleanarena sim-clean: scenario %s (Bullet physics), seed %llu, %d debris on the table\n",
              scenario.name().c_str(), static_cast<unsigned long long>(opt.seed), start.initial);
  std::printf("%6s %14s %13s %9s %7s %9s %9s\n", "cell", "debris before", "debris after", "captured",
              "fallen", "sim [s]", "wall [ms]");
  const robot::CleaningMotion motion = robot::MakeCleaningMotion(scenario);
  nlohmann::json actions = nlohmann::json::array();
  for (int cell : cells) {
    const sim::SimGroundTruth before = world.GroundTruth();
    const auto t0 = std::chrono::steady_clock::now();
    const robot::ExecStatus st = world.Execute(robot::CleanCellPath(world.X_BT(), world.grid(), cell, motion));
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!st.ok()) throw std::runtime_error("cell " + std::to_string(cell) + ": " + st.message);
    const sim::SimGroundTruth after = world.GroundTruth();
    int captured = 0, fallen = 0;
    for (size_t k = 0; k < after.captured_per_kind.size(); ++k) {
      captured += after.captured_per_kind[k] - before.captured_per_kind[k];
      fallen += after.fallen_per_kind[k] - before.fallen_per_kind[k];
    }
    const int in_before = before.on_table_per_cell[static_cast<size_t>(cell)];
    const int in_after = after.on_table_per_cell[static_cast<size_t>(cell)];
    std::printf("%6d %14d %13d %9d %7d %9.2f %9.1f\n", cell, in_before, in_after, captured, fallen,
                st.seconds, wall_ms);
    actions.push_back({{"cell", cell}, {"debris_before", in_before}, {"debris_after", in_after},
                       {"captured", captured}, {"fallen", fallen}, {"sim_seconds", st.seconds},
                       {"wall_ms", wall_ms}});
  }
  const sim::SimGroundTruth end = world.GroundTruth();
  std::printf("removed %d of %d debris; dirt fraction %.1f%%\n", start.initial - static_cast<int>(std::lround(end.dirt_fraction * end.initial)),
              end.initial, 100.0 * end.dirt_fraction);
  if (!opt.out.empty()) {
    const nlohmann::json report = {{"scenario", scenario.name()}, {"seed", opt.seed},
                                   {"actions", actions}, {"dirt_fraction", end.dirt_fraction}};
    core::WriteFileAtomically(opt.out, report.dump(2) + "\n");
    std::printf("report: %s\n", opt.out.c_str());
  }
  return 0;
}

// A short tournament on the default scenario, in about a minute.
int RunDemo(const DemoOptions& opt) {
  apps::TournamentOptions t;
  t.scenarios = {opt.scenario};
  t.fidelity = opt.fidelity;
  t.seeds = opt.seeds;
  t.seed_base = opt.seed_base;
  t.max_actions = opt.max_actions;
  t.out = opt.out;
  t.plot_script = CLEANARENA_PLOT_SCRIPT;
  std::printf("cleanarena demo: %s, fidelity %s (%s), agents %zu x seeds %d\n", opt.scenario.c_str(),
              opt.fidelity.c_str(),
              opt.fidelity == "grid" ? "no physics: the fast algorithm mode" : "Bullet + EGL camera + perception",
              t.agents.size(), opt.seeds);
  return apps::RunTournamentCommand(t);
}

struct ServeCommand {
  server::ServeOptions serve;
  server::EnvServerOptions server;
  int idle_timeout_s = 300;
  int64_t memory_budget_mb = 0;  // 0: half the machine's memory
  std::string tls_cert, tls_key, tls_client_ca;  // PEM file paths
  bool physics_in_process = false;               // no worker processes (no isolation)
  int physics_call_timeout_s = 60;               // a worker that takes longer is killed
};

// Serves EnvService until SIGINT or SIGTERM, then shuts down gracefully (in-flight calls get
// 5 s). Loopback by default: gRPC 1.51 carries unfixed HTTP/2 CVEs.
int RunServe(ServeCommand opt) {
  if (const char* token = std::getenv("CLEANARENA_TOKEN"); token && *token) opt.server.token = token;
  opt.server.idle_timeout = std::chrono::seconds(opt.idle_timeout_s);
  opt.server.max_reply_bytes = int64_t{opt.serve.max_message_mb} << 20;
  opt.server.memory_budget_bytes = opt.memory_budget_mb << 20;
  if (!opt.tls_cert.empty()) opt.serve.tls_cert = core::ReadFile(opt.tls_cert, "--tls-cert");
  if (!opt.tls_key.empty()) opt.serve.tls_key = core::ReadFile(opt.tls_key, "--tls-key");
  if (!opt.tls_client_ca.empty()) opt.serve.tls_client_ca = core::ReadFile(opt.tls_client_ca, "--tls-client-ca");
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);  // before any thread starts: only sigwait sees them
  core::SetLogSink([](core::LogLevel level, std::string_view message) {  // sessions' comings and goings too
    if (level < core::LogLevel::kInfo) return;
    const char* tag = level == core::LogLevel::kInfo ? "" : level == core::LogLevel::kWarning ? "warning: " : "error: ";
    std::fprintf(stderr, "cleanarena serve: %s%.*s\n", tag, static_cast<int>(message.size()), message.data());
  });
  // physics sessions in worker processes: this binary re-executed as `session-worker`
  opt.server.physics_workers = !opt.physics_in_process;
  opt.server.worker.executable = "/proc/self/exe";
  opt.server.worker.call_timeout = std::chrono::seconds(opt.physics_call_timeout_s);
  if (opt.server.allow_test_faults) {
    const std::string host = opt.serve.address.substr(0, opt.serve.address.rfind(':'));
    if (host != "127.0.0.1" && host != "localhost" && host != "[::1]") {
      throw std::invalid_argument(core::FieldError("--allow-test-faults", opt.serve.address,
                                                   "is for tests: the address must be loopback (127.0.0.1, localhost, [::1])"));
    }
    if (opt.physics_in_process) {
      throw std::invalid_argument("--allow-test-faults: needs physics sessions in workers (not with --physics-in-process)");
    }
  }
  server::EnvServiceImpl service(opt.server);
  int port = 0;
  const std::unique_ptr<grpc::Server> srv = server::StartServer(opt.serve, service, &port);
  std::printf("cleanarena serve: listening on %s (port %d)%s%s%s%s%s\n", opt.serve.address.c_str(), port,
              opt.serve.tls_cert.empty() ? "" : (opt.serve.tls_client_ca.empty() ? ", TLS" : ", mutual TLS"),
              opt.server.token.empty() ? "" : ", bearer token required", opt.serve.reflection ? ", reflection on" : "",
              opt.server.robot_driver.empty() ? "" : ", robot at ", opt.server.robot_driver.c_str());
  std::fflush(stdout);
  int sig = 0;
  sigwait(&signals, &sig);
  std::printf("cleanarena serve: %s, shutting down\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
  std::fflush(stdout);
  srv->GetHealthCheckService()->Shutdown();  // NOT_SERVING at once: probes and balancers stop sending
  srv->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
  return 0;
}

struct ScenariosCommand {
  std::vector<std::string> check;
  int generate = 0;  // > 0: write this many generated tables
  uint64_t seed_base = 1;
  std::string base = core::kDefaultScenario;
  std::string out = "generated-scenarios";
  std::string family;             // with --generate or --seed: draw from this family
  std::string split = "test";     // the family's split --generate draws the first N of
  std::vector<uint64_t> seeds;    // the family's seeds to write
};

// A generated scenario as DIR/<name>.textproto (its description as the first line); prints the path.
void WriteScenarioFile(const std::string& dir, const core::Scenario& s) {
  std::string text;
  google::protobuf::TextFormat::PrintToString(s, &text);
  const std::string path = dir + "/" + s.name() + ".textproto";
  core::WriteFileAtomically(path, "# " + s.description() + "\n" + text);
  std::printf("%s\n", path.c_str());
}

int RunScenarios(const ScenariosCommand& cmd) {
  const std::vector<std::string>& check = cmd.check;
  if (!cmd.family.empty()) {
    const core::Family family = core::LoadFamily(cmd.family);
    std::vector<uint64_t> seeds = cmd.seeds;
    if (cmd.generate > 0) {
      const core::SeedRange range = core::SplitSeeds(family, core::ParseSplit(cmd.split));
      for (uint64_t i = 0; i < std::min<uint64_t>(static_cast<uint64_t>(cmd.generate), range.count); ++i) seeds.push_back(range.first + i);
    }
    if (seeds.empty()) throw std::invalid_argument("--family: give --generate N (the first N seeds of --split) or --seed S");
    for (const uint64_t seed : seeds) WriteScenarioFile(cmd.out, core::GenerateFromFamily(family, seed));
    return 0;
  }
  if (cmd.generate > 0) {
    const core::Scenario base = core::LoadScenario(cmd.base);
    for (int i = 0; i < cmd.generate; ++i) WriteScenarioFile(cmd.out, core::GenerateTable(base, cmd.seed_base + static_cast<uint64_t>(i)));
    return 0;
  }
  if (check.empty()) {
    std::printf("scenarios in %s:\n", core::ScenarioDir().c_str());
    for (const std::string& name : core::ListScenarios()) {
      const core::Scenario s = core::LoadScenario(name);
      std::printf("  %-16s %s\n", name.c_str(), s.description().c_str());
    }
    std::printf("families in %s:\n", core::FamilyDir().c_str());
    for (const std::string& name : core::ListFamilies()) {
      const core::Family f = core::LoadFamily(name);
      std::printf("  %-16s %s (on %s; train seeds 0-%u, test seeds %u-%u)\n", name.c_str(), f.description().c_str(),
                  f.base().c_str(), f.train_seeds() - 1, f.train_seeds(), f.train_seeds() + f.test_seeds() - 1);
    }
    return 0;
  }
  int bad = 0;
  for (const std::string& item : check) {
    try {
      const core::Scenario s = core::LoadScenario(item);
      std::printf("%s: ok (%s, %d x %d cells, k = %d)\n", item.c_str(), s.name().c_str(),
                  s.grid().rows(), s.grid().cols(), s.mdp().num_classes());
      for (const std::string& w : core::ScenarioWarnings(s)) std::printf("%s: warning: %s\n", item.c_str(), w.c_str());
    } catch (const std::invalid_argument& e) {
      std::fprintf(stderr, "%s\n", e.what());
      ++bad;
    }
  }
  return bad == 0 ? 0 : 1;
}

}  // namespace
}  // namespace cleanarena

namespace {

// SIGINT and SIGTERM blocked before any library's initializer runs (an executable's ELF
// .preinit_array runs first, right after the dynamic loader): `serve` then answers a stop sent
// during its start-up with a clean shutdown (main's sigwait), instead of dying with status 143.
void BlockStopSignals(int, char**, char**) {
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGINT);
  sigaddset(&stop, SIGTERM);
  sigprocmask(SIG_BLOCK, &stop, nullptr);
}
__attribute__((section(".preinit_array"), used)) void (*const kBlockStopSignals)(int, char**, char**) = BlockStopSignals;

}  // namespace

int main(int argc, char** argv) {
  using namespace cleanarena;
  // a physics session's worker process (server/session_worker.h), started by `serve`: not a
  // command for people
  if (argc == 3 && std::string_view(argv[1]) == "session-worker") return server::RunSessionWorker(std::atoi(argv[2]));
  // SIGINT and SIGTERM are blocked from the start (BlockStopSignals): `serve` takes them with
  // sigwait; other commands unblock them once the command line is parsed.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  CLI::App app{"cleanarena: a reinforcement-learning arena for robots that learn to clean "
               "surfaces (Hess, Sturm, Burgard)"};
  app.require_subcommand(1);

  DemoOptions demo;
  CLI::App* demo_cmd = app.add_subcommand(
      "demo", "A short tournament of the built-in agents on the default scenario, with its report");
  demo_cmd->add_option("--scenario", demo.scenario, "Scenario name or .textproto path")
      ->capture_default_str();
  demo_cmd->add_option("--fidelity", demo.fidelity, "physics (Bullet + EGL + perception) or grid (no physics)")
      ->check(CLI::IsMember({"physics", "grid"}))
      ->capture_default_str();
  demo_cmd->add_option("--seeds", demo.seeds, "Seeds per agent")->check(CLI::Range(1, 1000))->capture_default_str();
  demo_cmd->add_option("--max-actions", demo.max_actions, "Override the action limit (0: keep)")
      ->check(CLI::Range(0, 100000))->capture_default_str();
  demo_cmd->add_option("--seed-base", demo.seed_base, "Episode seeds are B, B+1, ...")
      ->capture_default_str();
  demo_cmd->add_option("--out", demo.out, "Report directory")->capture_default_str();

  SimCleanOptions sim_clean;
  CLI::App* sim_cmd = app.add_subcommand(
      "sim-clean", "Clean cells in the Bullet world with the arm and vacuum; print what was removed");
  sim_cmd->add_option("--scenario", sim_clean.scenario, "Scenario name or .textproto path")
      ->capture_default_str();
  sim_cmd->add_option("--seed", sim_clean.seed, "Episode seed")->capture_default_str();
  sim_cmd->add_option("--cells", sim_clean.cells, "Cells to clean, in order (default: the 3 dirtiest)")
      ->delimiter(',');
  sim_cmd->add_option("--out", sim_clean.out, "Write a JSON report to this file");

  apps::PerceiveOptions perceive;
  CLI::App* perceive_cmd = app.add_subcommand(
      "perceive", "Render a frame, run the paper's perception on it, write Fig. 2/3 pictures and a JSON summary");
  perceive_cmd->add_option("--scenario", perceive.scenario, "Scenario name or .textproto path")->capture_default_str();
  perceive_cmd->add_option("--seed", perceive.seed, "Episode seed")->capture_default_str();
  perceive_cmd->add_option("--out", perceive.out, "Output directory")->capture_default_str();

  apps::TournamentOptions tour;
  tour.plot_script = CLEANARENA_PLOT_SCRIPT;
  CLI::App* tour_cmd = app.add_subcommand(
      "tournament", "Agents x scenarios x paired seeds; writes episodes.jsonl, summary.json and plots (resumable)");
  CLI::Option* tour_scenarios = tour_cmd->add_option("--scenarios", tour.scenarios, "Scenario names or files")->delimiter(',')->capture_default_str();
  tour_cmd->add_option("--agents", tour.agents, "Agents: " + [] {
    std::string s;
    for (const auto& a : agents::KnownAgents()) s += (s.empty() ? "" : ", ") + a;
    return s;
  }())->delimiter(',')->capture_default_str();
  tour_cmd->add_option("--family", tour.family,
                       "Run on a scenario family's split instead of --scenarios (name or file; `cleanarena scenarios` lists them)")
      ->excludes(tour_scenarios);
  tour_cmd->add_option("--split", tour.split, "With --family: the split whose first --family-scenarios seeds are run")
      ->check(CLI::IsMember({"train", "test"}))->capture_default_str();
  tour_cmd->add_option("--family-scenarios", tour.family_scenarios, "With --family: how many of the split's scenarios")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  tour_cmd->add_option("--seeds", tour.seeds, "Seeds per scenario and agent")->check(CLI::Range(1, 100000))->capture_default_str();
  tour_cmd->add_option("--seed-base", tour.seed_base, "Seeds are B, B+1, ...")->capture_default_str();
  tour_cmd->add_option("--fidelity", tour.fidelity, "physics (Bullet + EGL + perception) or grid (no physics)")
      ->check(CLI::IsMember({"physics", "grid"}))->capture_default_str();
  tour_cmd->add_option("--mode", tour.mode, "physics observation mode")->check(CLI::IsMember({"retract", "occluded"}))
      ->capture_default_str();
  tour_cmd->add_option("--max-actions", tour.max_actions, "Override the scenarios' action limit (0: keep)")
      ->check(CLI::Range(0, 100000))->capture_default_str();
  tour_cmd->add_option_function<double>("--agent-alpha", [&tour](double a) { tour.agent_alpha = a; },
                                        "Override the learners' alpha (eq. 5/6; default: each scenario's mdp.alpha)")
      ->check(CLI::Range(0.0, 1.0));
  tour_cmd->add_option_function<double>("--observation-noise", [&tour](double p) { tour.observation_noise = p; },
                                        "GridEnv: override the scenarios' grid_fidelity.observation_noise (a pixel's "
                                        "chance of reading as another class), for noise sweeps")
      ->check(CLI::Range(0.0, 0.5));
  tour_cmd->add_option("--threads", tour.threads, "Worker threads")->check(CLI::Range(1, 64))->capture_default_str();
  tour_cmd->add_option("--out", tour.out, "Report directory")->capture_default_str();
  tour_cmd->add_option("--remote", tour.remote,
                       "Run the envs on `cleanarena serve` servers: host:port, a gRPC target (dns:///svc:50051) or "
                       "ip:port,ip:port,... (sessions spread by round_robin)");
  tour_cmd->add_option("--probs-encoding", tour.probs_encoding,
                       "With --remote: how class_probs travels — float32 (4 bytes a value), float16 (2) or uint8 "
                       "(1: q / 255, each cell's row summing to exactly 1); decoded to float32 either way")
      ->check(CLI::IsMember({"float32", "float16", "uint8"}))
      ->capture_default_str();
  tour_cmd->add_option("--tls-ca", tour.tls_ca, "PEM CA file: talk TLS to --remote, checking its certificate");
  tour_cmd->add_option("--tls-server-name", tour.tls_server_name, "Name the servers' certificates carry (default: the host)");
  tour_cmd->add_option("--tls-client-cert", tour.tls_client_cert, "PEM certificate of this client (servers with --tls-client-ca)");
  tour_cmd->add_option("--tls-client-key", tour.tls_client_key, "PEM private key of --tls-client-cert");

  tour_cmd->add_option("--record", tour.record,
                       "Record every episode (robomimic's HDF5 layout) into DIR: DIR/episodes/*.hdf5 as each ends, "
                       "DIR/dataset.hdf5 at the end; replay with `cleanarena replay`");
  tour_cmd->add_flag("--videos", tour.videos, "With --record: OUT/videos/<scenario>__<agent>__<seed>.mp4 of each agent's first seed");
  tour_cmd->add_flag("--record-frames", tour.record_frames, "With --record: the camera frames too (physics; 0.9 MB a step at 640x480)");

  apps::ReplayOptions replay;
  CLI::App* replay_cmd = app.add_subcommand("replay", "Re-run recorded episodes and check them step by step against the record");
  replay_cmd->add_option("file", replay.file, "A recording: DIR/dataset.hdf5 or one episode's file")->required();
  replay_cmd->add_option("--episode", replay.episode, "The demo index (default: every demo)")->check(CLI::NonNegativeNumber);

  apps::VideoOptions video;
  CLI::App* video_cmd = app.add_subcommand("video", "A recorded episode as a video: camera frames (where recorded) and the cell states");
  video_cmd->add_option("file", video.file, "A recording (DIR/dataset.hdf5 or one episode's file)")->required();
  video_cmd->add_option("--episode", video.episode, "The demo index")->check(CLI::NonNegativeNumber)->capture_default_str();
  video_cmd->add_option("--out", video.out, "The video file (.mp4)")->capture_default_str();
  video_cmd->add_option("--fps", video.fps, "Frames per second")->check(CLI::Range(1, 60))->capture_default_str();

  ServeCommand serve;
  CLI::App* serve_cmd = app.add_subcommand(
      "serve", "Serve environments over gRPC (EnvService). Loopback by default: gRPC 1.51 has unfixed HTTP/2 "
               "CVEs, expose it only behind a trusted network. CLEANARENA_TOKEN=... requires a bearer token.");
  serve_cmd->add_option("--address", serve.serve.address, "host:port to listen on (port 0: any free one)")
      ->capture_default_str();
  serve_cmd->add_option("--max-sessions", serve.server.max_sessions, "Sessions at once")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  serve_cmd->add_option("--idle-timeout-s", serve.idle_timeout_s, "Close sessions idle this long")
      ->check(CLI::Range(1, 86400))->capture_default_str();
  serve_cmd->add_option("--max-message-mb", serve.serve.max_message_mb, "Largest request or reply")
      ->check(CLI::Range(1, 1024))->capture_default_str();
  serve_cmd->add_option("--worker-threads", serve.server.worker_threads,
                        "Threads stepping the envs of vector sessions (0: one per core)")
      ->check(CLI::Range(0, 1024))->capture_default_str();
  serve_cmd->add_option("--memory-budget-mb", serve.memory_budget_mb,
                        "Memory all sessions may hold together, as admission estimates it (0: half the machine's)")
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 30))->capture_default_str();
  serve_cmd->add_option("--max-step-cpu-s", serve.server.max_step_cpu_s,
                        "Refuse sessions whose vector step would take longer, CPU seconds")
      ->check(CLI::Range(0.001, 86400.0))->capture_default_str();
  serve_cmd->add_option("--max-threads", serve.serve.max_threads,
                        "gRPC's handler threads (a ResourceQuota): calls beyond them are refused, not queued")
      ->check(CLI::Range(4, 4096))->capture_default_str();
  serve_cmd->add_option("--max-concurrent-streams", serve.serve.max_concurrent_streams, "Concurrent calls per connection")
      ->check(CLI::Range(1, 10000))->capture_default_str();
  serve_cmd->add_option("--tls-cert", serve.tls_cert, "PEM certificate chain: serve TLS (with --tls-key)");
  serve_cmd->add_option("--tls-key", serve.tls_key, "PEM private key of --tls-cert");
  serve_cmd->add_option("--tls-client-ca", serve.tls_client_ca, "PEM CA: require client certificates it signed");
  serve_cmd->add_flag("--reflection", serve.serve.reflection, "Serve gRPC server reflection (grpcurl, grpc_cli)");
  serve_cmd->add_option("--robot-driver", serve.server.robot_driver,
                        "host:port of a RobotDriver: sessions of fidelity ROBOT drive it, one at a time (docs/robot-driver.md)");
  serve_cmd->add_option("--robot-max-tool-speed", serve.server.robot_options.limits.max_tool_speed_mps,
                        "Safety cap on the robot's tool speed, m/s")->check(CLI::Range(0.001, 2.0))->capture_default_str();
  serve_cmd->add_flag("--robot-dry-run", serve.server.robot_options.dry_run,
                      "Robot sessions validate and log motion but send none");
  serve_cmd->add_option("--robot-log", serve.server.robot_options.log_path, "The robot's command log (append-only)");
  serve_cmd->add_option("--record-dir", serve.server.record_dir,
                        "Record the sessions that ask (CreateSession.record) here, one directory per session (docs/recording.md)");
  serve_cmd->add_flag("--physics-in-process", serve.physics_in_process,
                      "Step physics sessions in this process, not in worker processes (no isolation: a crash in one ends all)");
  serve_cmd->add_option("--physics-call-timeout-s", serve.physics_call_timeout_s,
                        "A physics worker that takes longer over one Reset or Step is killed (its session fails with ABORTED)")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  serve_cmd->add_flag("--allow-test-faults", serve.server.allow_test_faults,
                      "Take CreateSession.test_fault (tests of isolation; loopback addresses only)");

  apps::ServeRobotSimOptions robot_sim;
  CLI::App* robot_sim_cmd = app.add_subcommand(
      "serve-robot-sim", "Serve the RobotDriver protocol from the simulator (a driver to test robots against)");
  robot_sim_cmd->add_option("--scenario", robot_sim.scenario, "Scenario name or .textproto path")->capture_default_str();
  robot_sim_cmd->add_option("--seed", robot_sim.seed, "The world's seed until a client resets it")->capture_default_str();
  robot_sim_cmd->add_option("--address", robot_sim.address, "host:port to listen on (port 0: any free one)")->capture_default_str();
  robot_sim_cmd->add_option("--lease-ms", robot_sim.lease_ms, "Watchdog lease: halt when the client is quiet this long")
      ->check(CLI::Range(10, 10000))->capture_default_str();
  robot_sim_cmd->add_option("--inject", robot_sim.inject,
                            "Faults, key=n,...: latency_ms, stall_path, nan_frame, malformed_frame, die_in_path (the n-th call, from 0)");

  apps::DriveOptions drive;
  drive.plot_script = CLEANARENA_PLOT_SCRIPT;
  CLI::App* drive_cmd = app.add_subcommand("drive", "One cleaning episode of an agent on a robot through its driver (dry run unless --execute)");
  drive_cmd->add_option("--driver", drive.driver, "host:port of the robot's RobotDriver")->required();
  drive_cmd->add_option("--scenario", drive.scenario, "Scenario: grid, MDP, classes, camera")->capture_default_str();
  drive_cmd->add_option("--agent", drive.agent, "A built-in agent")->capture_default_str();
  drive_cmd->add_option("--mode", drive.mode, "retract or occluded")->check(CLI::IsMember({"retract", "occluded"}))->capture_default_str();
  drive_cmd->add_option("--seed", drive.seed, "Seeds the agent (and a simulated driver's world)")->capture_default_str();
  drive_cmd->add_flag("--execute", drive.execute, "Send motion to the robot (without it: validate and log only)");
  drive_cmd->add_flag("--clear-stop", drive.clear_stop, "Clear a latched stop or fault first (an operator's decision)");
  drive_cmd->add_option("--record", drive.record, "Record the episode (robomimic's HDF5 layout) into DIR (see tournament --record)");
  drive_cmd->add_flag("--record-frames", drive.record_frames, "With --record: the camera frames too");
  drive_cmd->add_option("--out", drive.out, "Report directory (episodes.jsonl, summary.json, commands.log)")->capture_default_str();
  drive_cmd->add_option("--max-tool-speed", drive.max_tool_speed_mps, "Safety cap on tool speed, m/s")
      ->check(CLI::Range(0.001, 2.0))->capture_default_str();
  drive_cmd->add_option("--max-actions", drive.max_actions, "Override the action limit (0: keep)")->check(CLI::Range(0, 100000));

  ScenariosCommand scenarios;
  CLI::App* scen_cmd = app.add_subcommand("scenarios", "List the shipped scenarios, check files, or generate tables");
  scen_cmd->add_option("--check", scenarios.check, "Scenario names or files to validate");
  scen_cmd->add_option("--generate", scenarios.generate,
                       "Write N tables generated from --base (drawn colours, debris size and clusters, clean outcome "
                       "and GridEnv noise: tables no constant was tuned on) to --out")
      ->check(CLI::Range(1, 10000));
  scen_cmd->add_option("--seed-base", scenarios.seed_base, "Generated tables' seeds are B, B+1, ...")->capture_default_str();
  scen_cmd->add_option("--base", scenarios.base, "Scenario the generated tables keep the geometry of")->capture_default_str();
  scen_cmd->add_option("--out", scenarios.out, "Directory for the generated tables")->capture_default_str();
  scen_cmd->add_option("--family", scenarios.family, "Draw from this scenario family (name or file): --generate N writes the first N "
                                                     "seeds of --split, --seed S the scenarios of those seeds");
  scen_cmd->add_option("--split", scenarios.split, "The family's split --generate draws from")
      ->check(CLI::IsMember({"train", "test"}))->capture_default_str();
  scen_cmd->add_option("--seed", scenarios.seeds, "A family's scenario seeds to write")->delimiter(',');

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every bad flag or value exits 2, as the errors below do
    const int printed = app.exit(e);
    return printed == 0 ? 0 : 2;
  }
  if (!*serve_cmd) pthread_sigmask(SIG_UNBLOCK, &stop_signals, nullptr);
  try {
    if (*demo_cmd) return RunDemo(demo);
    if (*scen_cmd) return RunScenarios(scenarios);
    if (*tour_cmd) return apps::RunTournamentCommand(tour);
    if (*serve_cmd) return RunServe(serve);
    if (*sim_cmd) return RunSimClean(sim_clean);
    if (*perceive_cmd) return apps::RunPerceive(perceive);
    if (*robot_sim_cmd) return apps::RunServeRobotSim(robot_sim);
    if (*drive_cmd) return apps::RunDrive(drive);
    if (*replay_cmd) return apps::RunReplayCommand(replay);
    if (*video_cmd) return apps::RunVideoCommand(video);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cleanarena: %s\n", e.what());
    return 2;
  }
  return 0;
}
