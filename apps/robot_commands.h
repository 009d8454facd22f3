#pragma once

/// `cleanarena serve-robot-sim` (the simulated RobotDriver) and `cleanarena drive` (one
/// cleaning episode of a built-in agent on a robot through its driver), docs/robot-driver.md.

#include <cstdint>
#include <string>

#include "driver/remote_robot.h"

namespace cleanarena::apps {

struct ServeRobotSimOptions {
  std::string scenario = "paper-env-1";
  uint64_t seed = 0;
  std::string address = "127.0.0.1:50061";
  int lease_ms = 200;
  std::string inject;  // SimDriverFaults, "key=value,..."
};

/// Serves until SIGINT/SIGTERM; returns the exit status.
int RunServeRobotSim(const ServeRobotSimOptions& opt);

struct DriveOptions {
  std::string driver;  // host:port of the robot's driver
  std::string scenario = "paper-env-1";
  std::string agent = "transition-learner";
  std::string mode = "retract";
  uint64_t seed = 0;
  bool execute = false;  // false: a dry run, no motion command reaches the driver
  bool clear_stop = false;  // clear a latched stop or fault before the episode (an operator's call)
  std::string out = "cleanarena-drive";
  double max_tool_speed_mps = 0.25;
  int max_actions = 0;   // > 0 overrides the scenario's
  std::string plot_script;
  std::string record;          // "" or a directory: the episode recorded there (docs/recording.md)
  bool record_frames = false;  // with the camera frames
};

/// One episode; 0 when it ended by the agent's STOP or the action limit, 1 when the robot
/// faulted or its driver went away (the reason printed), 2 for bad flags.
int RunDrive(const DriveOptions& opt);

}  // namespace cleanarena::apps
