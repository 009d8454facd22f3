// The `cleanarena` command line. Every subcommand has --help; every flag is validated and bad
// values are reported with the flag, the value and what is allowed.

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "agents/episode.h"
#include "agents/random_agent.h"
#include "apps/report.h"
#include "env/core/atomic_file.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena {
namespace {

struct DemoOptions {
  std::string scenario = core::kDefaultScenario;
  std::string fidelity = "grid";
  int episodes = 5;
  uint64_t seed_base = 0;
  std::string out = "cleanarena-demo";
};

std::unique_ptr<core::Env> MakeEnv(const core::Scenario& scenario, const std::string& fidelity) {
  if (fidelity == "grid") return std::make_unique<env::GridEnv>(scenario);
  throw std::invalid_argument("--fidelity = " + fidelity + ": must be grid");
}

int RunDemo(const DemoOptions& opt) {
  const core::Scenario scenario = core::LoadScenario(opt.scenario);
  std::unique_ptr<core::Env> env = MakeEnv(scenario, opt.fidelity);
  agents::RandomAgent agent;
  std::printf("cleanarena demo: scenario %s, fidelity %s (%s), %d cells x %d classes\n",
              scenario.name().c_str(), opt.fidelity.c_str(),
              opt.fidelity == "grid" ? "no physics: the fast algorithm mode" : "Bullet physics",
              env->spec().num_cells(), env->spec().num_classes);
  std::printf("%-8s %6s %8s %11s %11s %10s\n", "agent", "seed", "actions", "dirt start",
              "dirt final", "return");
  std::vector<agents::EpisodeRecord> records;
  std::string jsonl;
  for (int e = 0; e < opt.episodes; ++e) {
    const uint64_t seed = opt.seed_base + static_cast<uint64_t>(e);
    agents::EpisodeRecord r = agents::RunEpisode(*env, agent, seed);
    std::printf("%-8s %6llu %8zu %10.1f%% %10.1f%% %10.3f\n", r.agent.c_str(),
                static_cast<unsigned long long>(seed), r.actions.size(),
                100.0 * r.dirt_fraction.front(), 100.0 * r.final_dirt_fraction, r.total_reward);
    jsonl += report::EpisodeJson(r).dump() + "\n";
    records.push_back(std::move(r));
  }
  const nlohmann::json summary = {{"scenario", scenario.name()},
                                  {"fidelity", opt.fidelity},
                                  {"agents", report::SummaryJson(records)}};
  core::WriteFileAtomically(opt.out + "/episodes.jsonl", jsonl);
  core::WriteFileAtomically(opt.out + "/summary.json", summary.dump(2) + "\n");
  for (const auto& [name, s] : summary["agents"].items()) {
    std::printf("summary %s: %d episodes, final dirt %.1f%% +- %.1f%%, %.0f actions, travel %.2f m\n",
                name.c_str(), s["episodes"].get<int>(),
                100.0 * s["final_dirt_fraction"]["mean"].get<double>(),
                100.0 * s["final_dirt_fraction"]["stddev"].get<double>(),
                s["actions"]["mean"].get<double>(), s["travel_m"]["mean"].get<double>());
  }
  std::printf("report: %s/summary.json, %s/episodes.jsonl\n", opt.out.c_str(), opt.out.c_str());
  return 0;
}

int RunScenarios(const std::vector<std::string>& check) {
  if (check.empty()) {
    std::printf("scenarios in %s:\n", core::ScenarioDir().c_str());
    for (const std::string& name : core::ListScenarios()) {
      const core::Scenario s = core::LoadScenario(name);
      std::printf("  %-16s %s\n", name.c_str(), s.description().c_str());
    }
    return 0;
  }
  int bad = 0;
  for (const std::string& item : check) {
    try {
      const core::Scenario s = core::LoadScenario(item);
      std::printf("%s: ok (%s, %d x %d cells, k = %d)\n", item.c_str(), s.name().c_str(),
                  s.grid().rows(), s.grid().cols(), s.mdp().num_classes());
    } catch (const std::invalid_argument& e) {
      std::fprintf(stderr, "%s\n", e.what());
      ++bad;
    }
  }
  return bad == 0 ? 0 : 1;
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  CLI::App app{"cleanarena: a reinforcement-learning arena for robots that learn to clean "
               "surfaces (Hess, Sturm, Burgard)"};
  app.require_subcommand(1);

  DemoOptions demo;
  CLI::App* demo_cmd = app.add_subcommand(
      "demo", "Run a short set of episodes on the default scenario and write a report");
  demo_cmd->add_option("--scenario", demo.scenario, "Scenario name or .textproto path")
      ->capture_default_str();
  demo_cmd->add_option("--fidelity", demo.fidelity,
                       "grid: the MDP without physics (the Bullet fidelity comes with CleaningEnv)")
      ->check(CLI::IsMember({"grid"}))
      ->capture_default_str();
  demo_cmd->add_option("--episodes", demo.episodes, "Episodes to run")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  demo_cmd->add_option("--seed-base", demo.seed_base, "Episode seeds are B, B+1, ...")
      ->capture_default_str();
  demo_cmd->add_option("--out", demo.out, "Report directory")->capture_default_str();

  std::vector<std::string> check;
  CLI::App* scen_cmd = app.add_subcommand("scenarios", "List the shipped scenarios, or check files");
  scen_cmd->add_option("--check", check, "Scenario names or files to validate");

  CLI11_PARSE(app, argc, argv);
  try {
    if (*demo_cmd) return RunDemo(demo);
    if (*scen_cmd) return RunScenarios(check);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cleanarena: %s\n", e.what());
    return 2;
  }
  return 0;
}
