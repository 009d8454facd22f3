#pragma once

/// The agent seam (docs/architecture.md#the-seams): the same agent drives GridEnv, CleaningEnv, a
/// remote env and a real robot. An episode runs as
///
///   agent.Reset(env.spec(), env.Reset(seed), agent_seed);
///   while (env.episode_running()) agent.Observe(env.Step(agent.Act(env.last())));
///
/// (RunEpisode in episode.h does exactly this). Agents learn only from what they observe:
/// StepResult::info.privileged is ground truth for evaluation, read only by agents whose
/// privileged() is true (the Oracle), and labelled so in every table.

#include <cstdint>
#include <string>
#include <vector>

#include "env/core/spec.h"
#include "env/core/step.h"

namespace cleanarena::agents {

class Agent {
 public:
  virtual ~Agent() = default;

  /// Short, stable name used on the command line and in reports ("random").
  virtual std::string name() const = 0;

  /// True for agents that read ground truth (an upper bound, not a competitor).
  virtual bool privileged() const { return false; }

  /// The settings that shape the agent's choices, as reports show them (e.g. "alpha=0.5 (env)"
  /// or "alpha=0.7 (override)"); empty for agents without any. Valid after Reset.
  virtual std::string settings() const { return ""; }

  /// The transition matrix P(j | i) the agent has learned (row-major k x k), if it learns one.
  virtual std::vector<double> LearnedTransition() const { return {}; }
  /// What the agent has learned a clean removes of each class, net of noise (k entries in
  /// [0, 1], docs/mdp.md "noise-aware value and stopping"), if it learns that; else empty.
  virtual std::vector<double> LearnedRemoval() const { return {}; }

  /// Starts an episode: `first` is what Env::Reset returned; `seed` seeds the agent's own
  /// generator (independent of the env's).
  void Reset(const core::Spec& spec, const core::StepResult& first, uint64_t seed);

  /// Chooses the next action given the latest result (of Reset or of the last Step); the
  /// action is inside [0, n] and allowed by latest.info.action_mask (checked).
  core::Action Act(const core::StepResult& latest);

  /// The outcome of the last action; learning agents update here.
  void Observe(const core::StepResult& result);

 protected:
  Agent() = default;
  const core::Spec& spec() const { return spec_; }

 private:
  virtual void DoReset(const core::StepResult& first, uint64_t seed) = 0;
  virtual core::Action DoAct(const core::StepResult& latest) = 0;
  virtual void DoObserve(const core::StepResult& /*result*/) {}

  core::Spec spec_;
};

}  // namespace cleanarena::agents
