#pragma once

/// Episode records as JSON, and the summary statistics every report prints.

#include <nlohmann/json.hpp>
#include <string>

#include "agents/episode.h"

namespace cleanarena::report {

/// One line of episodes.jsonl.
nlohmann::json EpisodeJson(const agents::EpisodeRecord& record);

/// "" when `line` (one line of an episodes.jsonl, parsed) has every field EpisodeJson writes
/// with its type — what a resumed tournament may count and summarise; else the first field that
/// is missing or of another type. A file is input from outside: a line edited, truncated or
/// from another program is run again, never trusted.
std::string CheckEpisodeJson(const nlohmann::json& line);

}  // namespace cleanarena::report
