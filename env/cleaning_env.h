#pragma once

/// CleaningEnv (fidelity "physics"): Robot + perception + model → Env. Reset builds the world
/// from the scenario and seed, captures, detects the table and fits the colour classes. A step
/// turns "clean cell a" into a ToolPath from the *detected* table pose, executes it, captures,
/// and updates the cell distributions; the reward is eq. 5 of the acted cell's observed pixel
/// class change. The default environment of every command. observation.rgb is the camera
/// frame (sRGB, the scenario's camera size) the observation was perceived from.
///
/// Observation modes:
///   retract  — the arm leaves the camera's view before each capture (the paper's statistics
///              runs); every cell is observed at every step.
///   occluded — capture with the arm where it is; cells it hides are reported unobserved
///              (their rows keep the last observation) and their transitions are caught up
///              the first time they are seen again (added to that step's cell_transitions).

#include <memory>
#include <vector>

#include "env/core/env.h"
#include "env/core/scenario.h"

namespace cleanarena::env {

enum class ObservationMode { kRetract, kOccluded };

class CleaningEnv final : public core::Env {
 public:
  /// Throws std::invalid_argument for a bad scenario, std::runtime_error without EGL.
  CleaningEnv(const core::Scenario& scenario, ObservationMode mode = ObservationMode::kRetract);
  ~CleaningEnv() override;

  ObservationMode mode() const;

  /// Class mean colours (sRGB, [0, 1]) of this episode's perceived classes, [k][3].
  std::vector<float> class_colors() const override;

 private:
  void DoReset(uint64_t seed, core::StepResult& result) override;
  void DoStep(int cell, core::StepResult& result) override;

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::env
