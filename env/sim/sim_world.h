#pragma once

/// The Bullet world of docs/architecture.md#simulation: a static table, debris as dynamic rigid
/// bodies, the arm as a btMultiBody driven by joint motors along inverse-kinematics solutions of a
/// ToolPath, and a vacuum whose suction force and capture decide what gets removed. No Bullet type
/// appears in this header (pimpl).
///
/// World frame = the robot base frame B (z up). Table frame T: origin at the centre of the
/// table's top surface. Times in seconds of simulated time, lengths in metres.

#include <Eigen/Geometry>
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "env/core/cell_grid.h"
#include "env/core/scenario.h"
#include "env/robot/tool_path.h"
#include "env/sim/arm_model.h"

namespace cleanarena::sim {

enum class DebrisStatus { kOnTable, kCaptured, kFallen };

/// One debris body as it is now.
struct DebrisState {
  int kind = 0;                                    // index into scenario.debris_kinds
  DebrisStatus status = DebrisStatus::kOnTable;
  Eigen::Isometry3d X_BD = Eigen::Isometry3d::Identity();  // pose in B (last pose if removed)
  int cell = -1;                                   // grid cell under its centre; -1 off the grid
};

/// Privileged ground truth of the world (issue: evaluation only).
struct SimGroundTruth {
  std::vector<int> on_table_per_kind;   // [kinds]
  std::vector<int> captured_per_kind;   // [kinds]: removed by the vacuum
  std::vector<int> fallen_per_kind;     // [kinds]: off the table; never counted as cleaned
  std::vector<int> on_table_per_cell;   // [n]: debris whose centre lies over each cell
  int initial = 0;                      // debris bodies at reset
  /// (on the table + fallen) / initial: the dirt not removed by the vacuum (0 without debris).
  double dirt_fraction = 0.0;
};

class SimWorld {
 public:
  /// Validates the scenario and loads the arm's URDF; throws std::invalid_argument naming the
  /// field (a URDF that fails to parse, a table out of the arm's reach, ...).
  explicit SimWorld(const core::Scenario& scenario);
  ~SimWorld();
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  /// Rebuilds the episode: debris placed by the seed and settled, arm at its home pose above
  /// the start cell. Same scenario + seed ⇒ the same world, bit for bit.
  void Reset(uint64_t seed);

  /// Moves the tool along the path (from wherever it is to the first waypoint, then on),
  /// vacuum as the waypoints say. Every waypoint is checked for reach before the arm moves.
  /// `abort`, when given, is read at every physics tick: once it is set the arm holds where it
  /// is, the vacuum goes off, and the execution ends kStopped (another thread may set it).
  robot::ExecStatus Execute(const robot::ToolPath& path, const std::atomic<bool>* abort = nullptr);

  /// Advances the world with the arm holding still and the vacuum off.
  void StepIdle(double seconds);

  const core::Scenario& scenario() const;
  const core::CellGrid& grid() const;
  const ArmModel& arm() const;
  /// The true table pose in B.
  const Eigen::Isometry3d& X_BT() const;
  /// The arm's root link frame in B.
  const Eigen::Isometry3d& X_BR() const;

  /// Joint positions as Bullet has them now, radians.
  Eigen::VectorXd JointPositions() const;
  /// The tool (nozzle mouth) pose in B as Bullet has it now.
  Eigen::Isometry3d ToolPose() const;
  /// Poses in B of the arm's movable links (Bullet's link frames, not COM frames).
  std::vector<Eigen::Isometry3d> LinkPoses() const;

  std::vector<DebrisState> Debris() const;
  SimGroundTruth GroundTruth() const;

  /// Simulated time since Reset, seconds; physics steps since Reset.
  /// Every body's pose, velocities and status, the arm's joints and commands, the motion
  /// noise's generator and the clock (core::StateHasher).
  uint64_t StateHash() const;
  double time_s() const;
  int64_t steps() const;
  /// Contact points seen between any arm link and the table since Reset.
  int64_t arm_table_contacts() const;
  /// Largest joint-limit violation seen since Reset, radians (0 when always inside).
  double max_limit_violation_rad() const;
  /// Wall-clock seconds spent inside Bullet's stepSimulation since Reset: the bare cost of
  /// stepping these bodies, against which the benchmarks measure the world's own overhead.
  double bullet_wall_s() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::sim
