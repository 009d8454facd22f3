#pragma once

/// Episode records as JSON, and the summary statistics every report prints.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "agents/episode.h"

namespace cleanarena::report {

/// One line of episodes.jsonl.
nlohmann::json EpisodeJson(const agents::EpisodeRecord& record);

/// Mean, standard deviation, min and max of a sample (all 0 for an empty one).
struct Moments {
  double mean = 0.0;
  double stddev = 0.0;
  double min = 0.0;
  double max = 0.0;
};
Moments ComputeMoments(const std::vector<double>& values);
nlohmann::json MomentsJson(const Moments& m);

/// Per-agent summary of a set of episodes of one scenario and fidelity.
nlohmann::json SummaryJson(const std::vector<agents::EpisodeRecord>& records);

}  // namespace cleanarena::report
