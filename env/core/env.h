#pragma once

/// The environment seam (docs/architecture.md#the-seams), Gymnasium semantics: Reset(seed) gives
/// the first observation and info; Step(action) gives observation, reward, terminated (STOP),
/// truncated (max_actions) and info. Stepping a finished episode, or before the first Reset, throws
/// FailedPrecondition; it never resets silently.
///
/// The base class validates every call once (action in range and allowed by the mask,
/// episode state), handles STOP and truncation, and owns the result buffer; an env
/// implements only the Do… hooks. Results are returned by reference into that buffer, which
/// is updated in place (only what changed) and stays valid until the next Reset or Step on
/// this env: copy it to keep it.

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "env/core/spec.h"
#include "env/core/step.h"

namespace cleanarena::core {

class Env {
 public:
  virtual ~Env() = default;
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const Spec& spec() const { return spec_; }

  /// Starts an episode. The same seed gives the same episode (same build, same scenario).
  const StepResult& Reset(uint64_t seed);

  /// Takes one action. Throws std::invalid_argument when the action index is outside
  /// [0, n] or masked out, FailedPrecondition when no episode is running.
  const StepResult& Step(const Action& action);

  /// The latest result (of Reset or Step).
  const StepResult& last() const { return result_; }

  /// True between a Reset and the step that terminates or truncates the episode.
  bool episode_running() const { return running_; }

  /// The colours of the observation's classes, [k][3] sRGB in [0, 1], for pictures (the
  /// perceived class means in CleaningEnv); empty when the env has none.
  virtual std::vector<float> class_colors() const { return {}; }
  /// A fingerprint of everything the env's next steps depend on (StateHasher), after the
  /// latest Reset or Step, where the env can see all of it: a simulator. nullopt where it
  /// cannot (a real robot). Same build, same CPU features, same seed and actions ⇒ the same
  /// fingerprints: what verified replay checks.
  virtual std::optional<uint64_t> StateHash() const { return std::nullopt; }
  /// [H·W] row-major over observation.rgb's pixels: the cell each shows (-1: none), as the env's
  /// perception maps them this episode (valid after Reset); empty without a camera. For pictures
  /// (videos draw the grid where perception put it).
  virtual std::span<const int32_t> PixelCells() const { return {}; }

 protected:
  explicit Env(Spec spec);

 private:
  /// Fills the result for a new episode. The base has sized every buffer by the spec and
  /// cleared it (class_probs 0, observed 1, action_mask 1, transitions 0, privileged 0);
  /// the env writes the observation, tool cell, its action mask and the privileged truth.
  virtual void DoReset(uint64_t seed, StepResult& result) = 0;

  /// Moves the tool to `cell` (in [0, n), allowed by the mask), cleans it and observes.
  /// Updates result in place: observation, reward, info (acted_cell, cell_transitions,
  /// changed_fraction, travel_m, action_seconds, privileged, action_mask). May set
  /// terminated (e.g. terminate_when_clean), or truncated with info.fault for a failure that
  /// ends the episode (a robot fault); the base adds truncation at max_actions and
  /// actions_taken.
  virtual void DoStep(int cell, StepResult& result) = 0;

  Spec spec_;
  StepResult result_;
  bool running_ = false;
};

}  // namespace cleanarena::core
