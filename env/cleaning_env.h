#pragma once

/// CleaningEnv (fidelity "physics"): Robot + perception + model → Env, on any robot::Robot —
/// the simulator (env/sim/sim_env.h builds that one) or a real arm through a driver. It knows
/// nothing of the simulator, and its library does not link it.
///
/// Reset(seed) resets the robot (docs/robot-driver.md: the simulator rebuilds its world from the
/// seed, a real robot homes its arm and takes the table as it is), captures on a clear view,
/// detects the table and fits the colour classes. A step turns "clean cell a" into a ToolPath
/// from the *detected* table pose, executes it, captures, and updates the cell distributions;
/// the reward is eq. 5 of the acted cell's observed pixel class change. observation.rgb and
/// observation.depth are the camera frame (sRGB and metres, the scenario's camera size) the
/// observation was perceived from.
///
/// Robot failures are values on the control path. A failed Execute, Retract or Capture, or a
/// frame perception cannot use, ends the episode: truncated, info.fault naming it, the tool
/// cell and travel as far as the path was really executed, the robot stopped (latched), and no
/// exception. Reset on a robot that cannot start (a latched stop, a driver gone) throws
/// RobotFault. Ground truth (info.privileged) comes from the robot's optional
/// GroundTruthSource; without one, info.privileged.available is false.
///
/// Observation modes:
///   retract  — the arm leaves the camera's view before each capture (the paper's statistics
///              runs); every cell is observed at every step.
///   occluded — capture with the arm where it is; cells it hides are reported unobserved
///              (their rows keep the last observation) and their transitions are caught up
///              the first time they are seen again (added to that step's cell_transitions).

#include <memory>
#include <stdexcept>
#include <vector>

#include "env/core/env.h"
#include "env/core/errors.h"
#include "env/core/scenario.h"
#include "env/robot/robot.h"

namespace cleanarena::env {

enum class ObservationMode { kRetract, kOccluded };

/// Reset could not start an episode on the robot (the message names the call and the reason).
using RobotFault = core::RobotFault;

class CleaningEnv final : public core::Env {
 public:
  /// Throws std::invalid_argument for a bad scenario or a null robot.
  CleaningEnv(const core::Scenario& scenario, std::unique_ptr<robot::Robot> robot,
              ObservationMode mode = ObservationMode::kRetract);
  ~CleaningEnv() override;

  ObservationMode mode() const;
  /// The robot the env drives (for its operator: Stop, ClearStop, Status).
  robot::Robot& robot();

  /// Class mean colours (sRGB, [0, 1]) of this episode's perceived classes, [k][3].
  std::vector<float> class_colors() const override;
  /// The robot's (a simulator's world) combined with what perception keeps between steps (each
  /// pixel's last label, the owed transitions); nullopt on a robot without one (hardware).
  std::optional<uint64_t> StateHash() const override;
  /// The cell each camera pixel shows, as this episode's detected table maps them.
  std::span<const int32_t> PixelCells() const override;

 private:
  void DoReset(uint64_t seed, core::StepResult& result) override;
  void DoStep(int cell, core::StepResult& result) override;

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::env
