#pragma once

/// "Move to cell a and clean it" as a tool path (docs/architecture.md#the-seams): above the cell at
/// the approach height, down to the working height, a covering pattern (zig-zag or spiral) with the
/// vacuum on, back up. Computed from a table pose — the detected one in CleaningEnv, so that the
/// same code serves simulation and hardware.

#include <Eigen/Geometry>

#include "env/core/cell_grid.h"
#include "env/core/scenario.h"
#include "env/robot/tool_path.h"

namespace cleanarena::robot {

struct CleaningMotion {
  double approach_height_m = 0.04;  // mouth above the surface while travelling
  double working_height_m = 0.007;  // mouth above the surface while cleaning
  double travel_speed_mps = 0.5;
  double clean_speed_mps = 0.12;
  v1::CleaningPattern pattern = v1::ZIGZAG;
  int passes = 3;                   // lines (zig-zag) or loops (spiral)
  double coverage = 2.0 / 3.0;      // the pattern spans this fraction of the cell side
};

/// The scenario's arm and vacuum settings.
CleaningMotion MakeCleaningMotion(const core::Scenario& scenario);

/// The tool path for cleaning `cell`. X_BT: the table frame T in the base frame B (origin at
/// the centre of the top surface, z up); the grid is centred on T's origin.
ToolPath CleanCellPath(const Eigen::Isometry3d& X_BT, const core::CellGrid& grid, int cell,
                       const CleaningMotion& motion);

}  // namespace cleanarena::robot
