#pragma once

/// Episode records as JSON, and the summary statistics every report prints.

#include <nlohmann/json.hpp>
#include <string>

#include "agents/episode.h"

namespace cleanarena::report {

/// One line of episodes.jsonl.
nlohmann::json EpisodeJson(const agents::EpisodeRecord& record);

}  // namespace cleanarena::report
