#pragma once

/// report.html: what a tournament found, in one self-contained page (images inline as data
/// URIs, videos beside it in videos/, no script or style from anywhere else): per scenario a
/// leaderboard (actions to <= 5 % dirt as mean, IQM and 95 % CI; final dirt; travel; the share
/// that stopped clean and within 5 actions of it; privileged agents marked), the figures the
/// plot script drew (Fig. 7 dirt curves, Fig. 6 learned matrix, Fig. 4b path), each learned
/// agent's mean matrix beside the scenario's true one where the fidelity has one (GridEnv), and
/// each agent's video (its first seed) where there is one.

#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "env/core/scenario.h"

namespace cleanarena::apps {

/// Writes OUT/report.html (atomically) from summary.json's content, the scenarios as run, and
/// what lies in OUT (fig*.png, videos/*.mp4). Returns its path.
std::string WriteHtmlReport(const std::string& out, const nlohmann::json& summary,
                            const std::map<std::string, core::Scenario>& scenarios);

}  // namespace cleanarena::apps
