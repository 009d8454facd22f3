#pragma once

/// Scene geometry shared by every fidelity: where the debris of an episode lies, drawn from
/// the scenario's clusters with the episode's generator (GridEnv paints it into pixels, the
/// Bullet world drops bodies there).

#include <vector>

#include "env/core/cell_grid.h"
#include "env/core/rng.h"
#include "env/core/scenario.h"

namespace cleanarena::core {

struct DebrisPlacement {
  int kind = 0;        // index into scenario.debris_kinds
  Vec2 p_T;            // centre in the table plane, frame T, metres; on the table
  double yaw_rad = 0;  // rotation about T's z
};

/// Positions for every debris body of every cluster: isotropic Gaussian around the cluster
/// centre, redrawn when off the table; uniform yaw. Deterministic in rng.
std::vector<DebrisPlacement> PlaceDebris(const Scenario& scenario, Rng& rng);

}  // namespace cleanarena::core
