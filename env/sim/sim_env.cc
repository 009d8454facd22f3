#include "env/sim/sim_env.h"

#include "env/sim/sim_robot.h"

namespace cleanarena::sim {

std::unique_ptr<env::CleaningEnv> MakeSimCleaningEnv(const core::Scenario& scenario, env::ObservationMode mode) {
  return std::make_unique<env::CleaningEnv>(scenario, std::make_unique<SimRobot>(scenario), mode);
}

}  // namespace cleanarena::sim
