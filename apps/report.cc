#include "apps/report.h"


namespace cleanarena::report {

nlohmann::json EpisodeJson(const agents::EpisodeRecord& r) {
  return {{"scenario", r.scenario},
          {"fidelity", r.fidelity},
          {"agent", r.agent},
          {"privileged", r.privileged},
          {"agent_settings", r.agent_settings},
          {"seed", r.seed},
          {"actions", r.actions},
          {"dirt_fraction", r.dirt_fraction},
          {"total_reward", r.total_reward},
          {"travel_m", r.travel_m},
          {"seconds", r.seconds},
          {"stopped", r.stopped},
          {"truncated", r.truncated},
          {"truth_available", r.truth_available},
          {"final_dirt_fraction", r.truth_available ? nlohmann::json(r.final_dirt_fraction) : nlohmann::json(nullptr)},
          {"fault", r.fault},
          {"cell_size_m", r.cell_size_m},
          {"rows", r.rows},
          {"cols", r.cols},
          {"max_actions", r.max_actions},
          {"learned_transition", r.learned_transition},
          {"final_dominant_class", r.final_dominant_class},
          {"class_colors", r.class_colors}};
}

}  // namespace cleanarena::report
