#pragma once

/// Running one episode of an agent on an env, and what is recorded of it.

#include <cstdint>
#include <string>
#include <vector>

#include "agents/agent.h"
#include "env/core/env.h"

namespace cleanarena::agents {

struct EpisodeRecord {
  std::string scenario;
  std::string fidelity;
  std::string agent;
  bool privileged = false;     // Agent::privileged(): reads ground truth, a reference
  std::string agent_settings;  // Agent::settings(), e.g. "alpha=0.5 (env)"
  uint64_t seed = 0;
  /// Whether the env had ground truth (info.privileged.available) at every step: a real robot
  /// has none, and then dirt_fraction is empty and final_dirt_fraction NaN (reports: "n/a").
  bool truth_available = true;
  /// Privileged dirt fraction: [0] at reset, [t] after action t (STOP included).
  std::vector<double> dirt_fraction;
  /// Of it, what no clean could reach (GroundTruth::unreachable_fraction: fallen off the table,
  /// or on it off the grid), at the same steps; empty with dirt_fraction.
  std::vector<double> unreachable_fraction;
  /// The action index of each step (n = STOP).
  std::vector<int32_t> actions;
  double total_reward = 0.0;
  double travel_m = 0.0;     // tool travel, metres
  double seconds = 0.0;      // simulated (or real) seconds of all actions
  bool stopped = false;      // ended by STOP (terminated)
  bool truncated = false;    // ended by max_actions
  double final_dirt_fraction = 0.0;
  /// Of it, what no clean could reach at the end (GroundTruth::unreachable_fraction).
  double final_unreachable_fraction = 0.0;
  /// info.fault of the last step: "" unless the robot failed and ended the episode; "reset: ..."
  /// when it could not start one (core::RobotFault from Reset: no steps, no ground truth).
  std::string fault;
  double cell_size_m = 0.0;
  int rows = 0;
  int cols = 0;
  int max_actions = 0;
  /// The agent's learned P(j | i), row-major k x k, when it learns one (else empty).
  std::vector<double> learned_transition;
  /// The agent's learned net removal per class (Agent::LearnedRemoval; empty when it has none).
  std::vector<double> learned_removal;
  /// The simulator's true P(j | i) as counts, row-major k x k in the observation's class order:
  /// GroundTruth::true_transitions summed over the episode's steps (empty where any step had
  /// none: a real robot, a remote env). What learned_transition is judged against.
  std::vector<int64_t> true_transition_counts;
  /// The dominant observed class of each cell at the end, and the classes' colours [k][3]
  /// (sRGB, [0, 1]; empty when the env has none): the executed path over the table (Fig. 4b).
  std::vector<int> final_dominant_class;
  std::vector<float> class_colors;
};

/// The first action count after which the dirt fraction was at most `fraction` (0: already at
/// reset), or -1 if it never was.
int ActionsToDirtFraction(const EpisodeRecord& record, double fraction);

/// The seed an agent gets for episode `seed` (a stream independent of the env's).
uint64_t AgentSeed(uint64_t episode_seed);

/// Sees every step of an episode as RunEpisode runs it (a recorder). The results are the env's
/// buffers, valid only during the call: copy what is kept.
class StepSink {
 public:
  virtual ~StepSink() = default;
  /// After env.Reset(seed): the first observation.
  virtual void OnReset(const core::Env& env, uint64_t seed, const core::StepResult& first) = 0;
  /// After each env.Step(action) (STOP included).
  virtual void OnStep(const core::Env& env, const core::Action& action, const core::StepResult& result) = 0;
  /// After the last step, with what RunEpisode returns (a recorder writes its file here, on
  /// the episode's own thread).
  virtual void OnEnd(const EpisodeRecord& /*record*/) {}
};

/// Resets env and agent with `seed` and steps until the episode ends; `sink`, when given, sees
/// every step. A robot that cannot start the episode (core::RobotFault from Reset) gives a record
/// with that fault and no steps, which the sink does not see; other errors are thrown.
EpisodeRecord RunEpisode(core::Env& env, Agent& agent, uint64_t seed, StepSink* sink = nullptr);

}  // namespace cleanarena::agents
