#pragma once

/// Scenarios: loading text-format protobuf files (schema: proto/cleanarena/v1/scenario.proto)
/// and validating them, in one place. Every error names the field path, its value and the
/// allowed range; all errors of a scenario are reported together.

#include <cstddef>
#include <string>
#include <vector>

#include "cleanarena/v1/scenario.pb.h"
#include "env/core/cell_grid.h"

namespace cleanarena::core {

using Scenario = cleanarena::v1::Scenario;

/// The scenario every command uses when none is named.
inline constexpr const char* kDefaultScenario = "paper-env-1";

/// Limits that keep every valid scenario simulable (docs/protocol.md#admission): debris bodies
/// in all clusters together, clusters, debris kinds, stains. The physics world's broadphase is sized
/// from the scenario within them.
inline constexpr int kMaxDebris = 5000;
inline constexpr int kMaxDebrisClusters = 256;
inline constexpr int kMaxDebrisKinds = 32;
inline constexpr int kMaxStains = 256;
/// Most bumps a table's pile may have (table.pile; each is a static sphere in the physics world).
inline constexpr int kMaxPileBumps = 20000;

/// The bumps of a table's pile: one per cell of a spacing_m grid over the top (floor(size_x /
/// spacing) x floor(size_y / spacing)); 0 for a flat top (height_m = 0).
int64_t PileBumps(const v1::Table& table);

/// The probability that one draw of a debris cluster (centre ± spread, normal per axis, m,
/// table frame) lands on the table (size_x_m × size_y_m around its centre).
double PlacementAcceptance(double center_x_m, double center_y_m, double spread_m, double size_x_m, double size_y_m);

/// What a valid scenario may still get wrong, one line each: debris clusters whose bodies can
/// land on the table outside the grid (no clean reaches them; each with its expected share of
/// its bodies, and the table's area the grid leaves uncovered). Empty when there is none.
std::vector<std::string> ScenarioWarnings(const Scenario& scenario);

/// Throws std::invalid_argument listing every invalid field ("grid.rows = -3: must be in
/// [1, 200]", one per line), prefixed with the scenario's name.
void ValidateScenario(const Scenario& scenario);

/// Parses text-format protobuf and validates it. `origin` names the text in messages (a file
/// path). Syntax errors are reported as origin:line:column.
Scenario ParseScenario(const std::string& text, const std::string& origin);

/// Parses text-format protobuf into `out`; throws std::invalid_argument "cannot parse WHAT
/// ORIGIN:" with every syntax error as origin:line:column (no validation).
void ParseTextProto(const std::string& text, const std::string& origin, const std::string& what,
                    google::protobuf::Message& out);

/// Loads a scenario by name (looked up in ScenarioDir()) or by path (anything with a '/' or
/// ending in ".textproto"). An unnamed scenario takes the file's stem as its name.
Scenario LoadScenario(const std::string& name_or_path);

/// The file a name or path means: a path (anything with a '/' or ending in ".textproto") as
/// given, a name as DIR/NAME.textproto. Throws std::invalid_argument "WHAT = \"x\": no such
/// WHAT (LISTED); known WHATS: ..." (a name's error never shows the directory) when it is not
/// a regular file.
std::string FindTextproto(const std::string& name_or_path, const std::string& dir, const std::string& what,
                          const std::string& whats, const std::string& listed);
/// The stems of DIR's *.textproto files, sorted (none for a directory that cannot be read).
std::vector<std::string> ListTextprotos(const std::string& dir);

/// Where named scenarios live: $CLEANARENA_SCENARIO_DIR, else the source tree's scenarios/.
std::string ScenarioDir();

/// Names of the scenarios in ScenarioDir(), sorted.
std::vector<std::string> ListScenarios();

/// Where data files named in scenarios live (robots/*.urdf): $CLEANARENA_DATA_DIR, else the
/// source tree's root.
std::string DataDir();

/// The largest data file a scenario may name, bytes.
inline constexpr size_t kMaxDataFileBytes = size_t{1} << 20;

/// "" when `relative` may name a data file (a relative path, no "..", no empty or "."
/// components, printable ASCII); else what is wrong with it.
std::string CheckDataPath(const std::string& relative);

/// The contents of a data file a scenario names: `relative` (CheckDataPath) resolved in
/// DataDir() and staying inside it (symlinks included), a regular file (no device, FIFO or
/// directory: it is opened without blocking and checked before it is read) of at most
/// kMaxDataFileBytes. Throws std::invalid_argument naming `field` and the value as given —
/// never the directories it looked in.
std::string ReadDataFile(const std::string& relative, const std::string& field);

/// The robot files shipped in the data directory (robots/*.urdf), relative to it, sorted: the
/// only arm.urdf values a server accepts in a client's inline scenario.
std::vector<std::string> ShippedRobotFiles();

/// The scenario's grid with its distance metric.
CellGrid MakeCellGrid(const Scenario& scenario);

/// The GridFidelity true transition matrix, row-major k x k, with the documented default.
std::vector<double> TrueTransition(const Scenario& scenario);

}  // namespace cleanarena::core
