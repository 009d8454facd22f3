#pragma once

/// Scenarios: loading text-format protobuf files (schema: proto/cleanarena/v1/scenario.proto)
/// and validating them, in one place. Every error names the field path, its value and the
/// allowed range; all errors of a scenario are reported together.

#include <string>
#include <vector>

#include "cleanarena/v1/scenario.pb.h"
#include "env/core/cell_grid.h"

namespace cleanarena::core {

using Scenario = cleanarena::v1::Scenario;

/// The scenario every command uses when none is named.
inline constexpr const char* kDefaultScenario = "paper-env-1";

/// Throws std::invalid_argument listing every invalid field ("grid.rows = -3: must be in
/// [1, 200]", one per line), prefixed with the scenario's name.
void ValidateScenario(const Scenario& scenario);

/// Parses text-format protobuf and validates it. `origin` names the text in messages (a file
/// path). Syntax errors are reported as origin:line:column.
Scenario ParseScenario(const std::string& text, const std::string& origin);

/// Loads a scenario by name (looked up in ScenarioDir()) or by path (anything with a '/' or
/// ending in ".textproto"). An unnamed scenario takes the file's stem as its name.
Scenario LoadScenario(const std::string& name_or_path);

/// Where named scenarios live: $CLEANARENA_SCENARIO_DIR, else the source tree's scenarios/.
std::string ScenarioDir();

/// Names of the scenarios in ScenarioDir(), sorted.
std::vector<std::string> ListScenarios();

/// Resolves a data file named in a scenario (a URDF, say): absolute paths as they are,
/// relative ones against $CLEANARENA_DATA_DIR, else the source tree's root.
std::string ResolveDataPath(const std::string& path);

/// The scenario's grid with its distance metric.
CellGrid MakeCellGrid(const Scenario& scenario);

/// The GridFidelity true transition matrix, row-major k x k, with the documented default.
std::vector<double> TrueTransition(const Scenario& scenario);

}  // namespace cleanarena::core
