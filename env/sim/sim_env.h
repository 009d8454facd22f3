#pragma once

/// The simulated CleaningEnv: CleaningEnv on a SimRobot (Bullet and the EGL camera) — the
/// fidelity "physics" of every command. Kept apart so that CleaningEnv's own library does not
/// link the simulator.

#include <memory>

#include "env/cleaning_env.h"
#include "env/core/scenario.h"

namespace cleanarena::sim {

/// Throws std::invalid_argument for a bad scenario, std::runtime_error without EGL.
std::unique_ptr<env::CleaningEnv> MakeSimCleaningEnv(const core::Scenario& scenario,
                                                     env::ObservationMode mode = env::ObservationMode::kRetract);

}  // namespace cleanarena::sim
