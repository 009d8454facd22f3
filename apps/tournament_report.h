#pragma once

#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "env/core/env.h"
#include "env/core/scenario.h"

namespace cleanarena::apps {

struct TournamentOptions {
  std::vector<std::string> scenarios = {core::kDefaultScenario};
  std::string family;                // "" or a scenario family: its split's scenarios replace `scenarios`
  std::string split = "test";        // with family: train or test
  int family_scenarios = 10;         // with family: the first this many seeds of the split
  std::vector<std::string> agents = {"transition-learner", "boustrophedon", "random", "lookahead", "oracle"};
  int seeds = 10;
  uint64_t seed_base = 0;
  std::string fidelity = "physics";  // physics (CleaningEnv) or grid (GridEnv)
  std::string mode = "retract";      // physics observation mode: retract or occluded
  int max_actions = 0;               // > 0 overrides the scenarios' mdp.max_actions
  std::optional<double> agent_alpha; // overrides the learners' α; unset: each scenario's mdp.alpha
  std::optional<double> observation_noise;  // grid fidelity: overrides grid_fidelity.observation_noise
  int threads = 2;
  std::string out = "cleanarena-tournament";
  std::string plot_script;           // python/plot_report.py, run when it exists
  std::string remote;                // servers the envs run on (server::Remote's targets); "" = here
  std::string probs_encoding = "float32";  // with remote: how class_probs travels (float32, float16, uint8)
  std::string tls_ca;                // PEM file: talk TLS to the servers, checked against it
  std::string tls_server_name;       // the name the servers' certificates carry ("" = the host)
  std::string tls_client_cert;       // PEM files of this client's certificate and key (mutual TLS)
  std::string tls_client_key;
  std::string record;                // "" or a directory: every episode recorded there (docs/recording.md)
  bool record_frames = false;        // with the camera frames (physics)
  bool videos = false;               // OUT/videos/<scenario>__<agent>.mp4 of each agent's first seed (needs record)
};

/// The env of a fidelity: "physics" → CleaningEnv (mode retract|occluded), "grid" → GridEnv.
/// Throws std::invalid_argument naming the flag for anything else.
std::unique_ptr<core::Env> MakeEnv(const core::Scenario& scenario, const std::string& fidelity,
                                   const std::string& mode = "retract");

struct ReplayOptions {
  std::string file;     // a dataset.hdf5 or one episode's file
  int episode = -1;     // the demo index; -1: every demo
};

/// `cleanarena replay`: re-runs recorded episodes on envs rebuilt from their env_args and
/// prints, per demo, "bit-equal" or the first step and field that differ. 0 when all are
/// equal, 1 when one differs, 2 for a file or episode that cannot be read.
int RunReplayCommand(const ReplayOptions& opt);

/// summary.json's per-agent statistics over a family's episodes (all of `episodes`): actions to
/// <= 5 %, their ratio to the oracle's on the same scenario and seed, the correct-stop share and
/// the failures — stopped with more than 5 % left, never stopped (truncated), stuck re-cleaning
/// (the same cell 5 or more times in a row that removed nothing, where the truth is known; any
/// such run where it is not).
nlohmann::json SummarizeFamily(const std::vector<nlohmann::json>& episodes);
/// summary.json's per-scenario, per-agent statistics from episodes.jsonl lines.
nlohmann::json Summarize(const std::vector<nlohmann::json>& episodes);

/// Runs (or resumes) the tournament, writes DIR/episodes.jsonl and DIR/summary.json atomically,
/// prints the table and draws the plots.
int RunTournamentCommand(const TournamentOptions& opt);

}  // namespace cleanarena::apps
