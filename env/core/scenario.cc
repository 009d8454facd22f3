#include "env/core/scenario.h"

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "env/core/atomic_file.h"
#include "env/core/errors.h"

namespace cleanarena::core {
namespace {

namespace fs = std::filesystem;

/// Collects "path = value: allowed" errors for one scenario.
class Checker {
 public:
  template <typename T>
  void Fail(const std::string& field, const T& value, const std::string& allowed) {
    errors_.push_back(FieldError(field, value, allowed));
  }

  void Range(const std::string& field, double value, double lo, double hi, bool lo_open = false) {
    const bool ok = std::isfinite(value) && (lo_open ? value > lo : value >= lo) && value <= hi;
    if (!ok) {
      std::ostringstream allowed;
      allowed << "must be in " << (lo_open ? "(" : "[") << lo << ", " << hi << "]";
      Fail(field, value, allowed.str());
    }
  }

  void IntRange(const std::string& field, int64_t value, int64_t lo, int64_t hi) {
    if (value < lo || value > hi) {
      Fail(field, value, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
  }

  const std::vector<std::string>& errors() const { return errors_; }

 private:
  std::vector<std::string> errors_;
};

// A value as an error message shows it (as FieldError does: shortest of 6 significant digits).
std::string Shown(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

std::string Index(const std::string& field, int i) {
  return field + "[" + std::to_string(i) + "]";
}

void CheckColor(Checker& c, const std::string& field, const v1::Color& color) {
  c.Range(field + ".r", color.r(), 0.0, 1.0);
  c.Range(field + ".g", color.g(), 0.0, 1.0);
  c.Range(field + ".b", color.b(), 0.0, 1.0);
}

void CheckMaterial(Checker& c, const std::string& field, const v1::Material& m) {
  c.Range(field + ".friction", m.friction(), 0.0, 10.0);
  c.Range(field + ".rolling_friction", m.rolling_friction(), 0.0, 1.0);
  c.Range(field + ".spinning_friction", m.spinning_friction(), 0.0, 1.0);
  c.Range(field + ".restitution", m.restitution(), 0.0, 1.0);
  c.Range(field + ".adhesion_n", m.adhesion_n(), 0.0, 1.0);
}

// A point (T, metres) on the table top.
void CheckOnTable(Checker& c, const std::string& field, double x, double y,
                  const v1::Table& table) {
  if (!(std::abs(x) <= table.size_x_m() / 2 && std::abs(y) <= table.size_y_m() / 2)) {
    std::ostringstream value, allowed;
    value << "(" << x << ", " << y << ")";
    allowed << "must lie on the table: |x| <= " << table.size_x_m() / 2
            << " and |y| <= " << table.size_y_m() / 2 << " (table frame, metres)";
    c.Fail(field, value.str(), allowed.str());
  }
}

void CheckClassIndex(Checker& c, const std::string& field, int value, int k) {
  c.IntRange(field, value, 0, k - 1);
}

}  // namespace

int64_t PileBumps(const v1::Table& table) {
  const v1::Pile& pile = table.pile();
  if (!(pile.height_m() > 0.0) || !(pile.spacing_m() > 0.0)) return 0;
  const auto per = [&](double size) -> int64_t {  // NaN (an unvalidated size) counts none
    const double n = std::floor(size / pile.spacing_m());
    return n >= 0.0 && n <= 1e7 ? static_cast<int64_t>(n) : n > 1e7 ? int64_t{10'000'000} : 0;
  };
  return per(table.size_x_m()) * per(table.size_y_m());
}

double PlacementAcceptance(double center_x_m, double center_y_m, double spread_m, double size_x_m, double size_y_m) {
  auto inside = [&](double center, double half) {
    if (!(spread_m > 0.0)) return std::abs(center) <= half ? 1.0 : 0.0;
    const double s = spread_m * std::sqrt(2.0);
    return 0.5 * (std::erf((half - center) / s) - std::erf((-half - center) / s));
  };
  return inside(center_x_m, size_x_m / 2) * inside(center_y_m, size_y_m / 2);
}

namespace {

// "" when `text` is valid UTF-8 without control characters and at most max_bytes long.
std::string CheckText(const std::string& text, size_t max_bytes) {
  if (text.size() > max_bytes) return "must be at most " + std::to_string(max_bytes) + " bytes";
  for (size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    size_t len = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
    if (len == 0 || i + len > text.size()) return "must be valid UTF-8";
    for (size_t j = 1; j < len; ++j) {
      if ((static_cast<unsigned char>(text[i + j]) >> 6) != 0x2) return "must be valid UTF-8";
    }
    if (len == 1 && (c < 0x20 || c == 0x7f)) return "must not contain control characters";
    i += len;
  }
  return "";
}

void Check(Checker& c, const Scenario& s) {
  if (s.name().empty()) c.Fail("name", "\"\"", "must be non-empty");
  if (std::string why = CheckText(s.name(), 128); !why.empty()) c.Fail("name", "\"" + s.name() + "\"", why);
  if (std::string why = CheckText(s.description(), 4096); !why.empty()) c.Fail("description", "(text)", why);

  const v1::Grid& grid = s.grid();
  c.IntRange("grid.rows", grid.rows(), 1, 200);
  c.IntRange("grid.cols", grid.cols(), 1, 200);
  c.Range("grid.cell_size_m", grid.cell_size_m(), 0.005, 0.5, /*lo_open=*/true);

  const v1::Mdp& mdp = s.mdp();
  const int k = mdp.num_classes();
  c.IntRange("mdp.num_classes", k, 2, 8);
  c.Range("mdp.alpha", mdp.alpha(), 0.0, 1.0);
  c.IntRange("mdp.max_actions", mdp.max_actions(), 1, 100000);
  const int64_t n = int64_t{grid.rows()} * grid.cols();
  c.IntRange("mdp.start_cell", mdp.start_cell(), 0, std::max<int64_t>(n - 1, 0));

  // classes: exactly k, named uniquely
  if (s.classes_size() != k) {
    c.Fail("classes", std::to_string(s.classes_size()) + " entries",
           "must have exactly mdp.num_classes = " + std::to_string(k) + " entries");
  }
  std::set<std::string> class_names;
  for (int i = 0; i < s.classes_size(); ++i) {
    const auto& cls = s.classes(i);
    const std::string f = Index("classes", i);
    if (cls.name().empty()) c.Fail(f + ".name", "\"\"", "must be non-empty");
    if (std::string why = CheckText(cls.name(), 64); !why.empty()) c.Fail(f + ".name", "\"" + cls.name() + "\"", why);
    if (!class_names.insert(cls.name()).second) {
      c.Fail(f + ".name", "\"" + cls.name() + "\"", "must be unique among classes");
    }
    CheckColor(c, f + ".color", cls.color());
  }
  const bool classes_ok = s.classes_size() == k && k >= 2 && k <= 8;
  auto is_dirt = [&](int cls) {
    return classes_ok && cls >= 0 && cls < k && s.classes(cls).dirt();
  };

  const v1::Table& table = s.table();
  c.Range("table.size_x_m", table.size_x_m(), 0.0, 3.0, true);
  c.Range("table.size_y_m", table.size_y_m(), 0.0, 3.0, true);
  c.Range("table.height_m", table.height_m(), 0.0, 2.0, true);
  c.Range("table.pose.x_m", table.pose().x_m(), -5.0, 5.0);
  c.Range("table.pose.y_m", table.pose().y_m(), -5.0, 5.0);
  c.Range("table.pose.yaw_deg", table.pose().yaw_deg(), -180.0, 180.0);
  CheckClassIndex(c, "table.surface_class", table.surface_class(), k);
  if (is_dirt(table.surface_class())) {
    c.Fail("table.surface_class", table.surface_class(), "must not be a dirt class");
  }
  CheckMaterial(c, "table.material", table.material());
  const double grid_x = grid.cols() * grid.cell_size_m();
  const double grid_y = grid.rows() * grid.cell_size_m();
  if (grid_x > table.size_x_m() + 1e-9 || grid_y > table.size_y_m() + 1e-9) {
    std::ostringstream value, allowed;
    value << grid_x << " x " << grid_y << " m (cols x cell_size_m, rows x cell_size_m)";
    allowed << "must fit on the table, " << table.size_x_m() << " x " << table.size_y_m()
            << " m (table.size_x_m x table.size_y_m)";
    c.Fail("grid", value.str(), allowed.str());
  }

  c.IntRange("stains (entries)", s.stains_size(), 0, kMaxStains);
  for (int i = 0; i < s.stains_size(); ++i) {
    const auto& stain = s.stains(i);
    const std::string f = Index("stains", i);
    c.Range(f + ".size_x_m", stain.size_x_m(), 0.0, 3.0, true);
    c.Range(f + ".size_y_m", stain.size_y_m(), 0.0, 3.0, true);
    c.Range(f + ".yaw_deg", stain.yaw_deg(), -360.0, 360.0);
    CheckOnTable(c, f + ".center", stain.center_x_m(), stain.center_y_m(), table);
    CheckClassIndex(c, f + ".surface_class", stain.surface_class(), k);
    if (is_dirt(stain.surface_class())) {
      c.Fail(f + ".surface_class", stain.surface_class(),
             "must not be a dirt class (stains are immutable; dirt is debris)");
    }
  }

  std::set<std::string> kind_names;
  for (int i = 0; i < s.debris_kinds_size(); ++i) {
    const auto& kind = s.debris_kinds(i);
    const std::string f = Index("debris_kinds", i);
    if (kind.name().empty()) c.Fail(f + ".name", "\"\"", "must be non-empty");
    if (std::string why = CheckText(kind.name(), 64); !why.empty()) c.Fail(f + ".name", "\"" + kind.name() + "\"", why);
    if (!kind_names.insert(kind.name()).second) {
      c.Fail(f + ".name", "\"" + kind.name() + "\"", "must be unique among debris_kinds");
    }
    c.Range(f + ".size_x_m", kind.size_x_m(), 0.001, 0.1);
    c.Range(f + ".size_y_m", kind.size_y_m(), 0.001, 0.1);
    c.Range(f + ".size_z_m", kind.size_z_m(), 0.0005, 0.1);
    c.Range(f + ".mass_kg", kind.mass_kg(), 0.0, 1.0, true);
    CheckMaterial(c, f + ".material", kind.material());
    CheckClassIndex(c, f + ".surface_class", kind.surface_class(), k);
    if (classes_ok && kind.surface_class() >= 0 && kind.surface_class() < k &&
        !is_dirt(kind.surface_class())) {
      c.Fail(f + ".surface_class", kind.surface_class(),
             "must name a class with dirt: true (classes[" +
                 std::to_string(kind.surface_class()) + "] \"" +
                 s.classes(kind.surface_class()).name() + "\" is not dirt)");
    }
  }

  c.IntRange("debris_kinds (entries)", s.debris_kinds_size(), 0, kMaxDebrisKinds);
  c.IntRange("debris (clusters)", s.debris_size(), 0, kMaxDebrisClusters);
  int64_t bodies = 0;
  for (int i = 0; i < s.debris_size(); ++i) {
    const auto& cluster = s.debris(i);
    const std::string f = Index("debris", i);
    if (!kind_names.count(cluster.kind())) {
      c.Fail(f + ".kind", "\"" + cluster.kind() + "\"", "must name one of debris_kinds");
    }
    c.IntRange(f + ".count", cluster.count(), 0, kMaxDebris);
    bodies += std::max(0, cluster.count());
    CheckOnTable(c, f + ".center", cluster.center_x_m(), cluster.center_y_m(), table);
    c.Range(f + ".spread_m", cluster.spread_m(), 0.0, 1.0);
    // bodies are drawn around the centre until one lands on the table: refuse clusters that
    // would need more than 1000 draws a body on average (never spin on a scenario)
    const bool on_table = std::abs(cluster.center_x_m()) <= table.size_x_m() / 2 && std::abs(cluster.center_y_m()) <= table.size_y_m() / 2;
    if (cluster.count() > 0 && cluster.spread_m() > 0.0 && on_table) {
      const double on = PlacementAcceptance(cluster.center_x_m(), cluster.center_y_m(), cluster.spread_m(),
                                            table.size_x_m(), table.size_y_m());
      if (!(on >= 1e-3)) {
        c.Fail(f + ".spread_m", cluster.spread_m(),
               "puts " + std::to_string(on * 100.0) + " % of the cluster's draws on the table: must be at least 0.1 % "
               "(a smaller spread, or a centre further inside the table)");
      }
    }
  }
  if (bodies > kMaxDebris) {
    c.Fail("debris (all clusters)", std::to_string(bodies) + " bodies",
           "must be at most " + std::to_string(kMaxDebris) + " debris bodies in all");
  }

  const v1::GridFidelity& gf = s.grid_fidelity();
  c.IntRange("grid_fidelity.pixels_per_cell", gf.pixels_per_cell(), 1, 1000);
  c.Range("grid_fidelity.observation_noise", gf.observation_noise(), 0.0, 0.5);
  if (gf.true_transition_size() != 0 && gf.true_transition_size() != k) {
    c.Fail("grid_fidelity.true_transition", std::to_string(gf.true_transition_size()) + " rows",
           "must have mdp.num_classes = " + std::to_string(k) + " rows (or none for the default)");
  }
  for (int i = 0; i < gf.true_transition_size(); ++i) {
    const auto& row = gf.true_transition(i);
    const std::string f = Index("grid_fidelity.true_transition", i) + ".p";
    if (row.p_size() != k) {
      c.Fail(f, std::to_string(row.p_size()) + " entries",
             "must have mdp.num_classes = " + std::to_string(k) + " entries");
      continue;
    }
    double sum = 0.0;
    for (int j = 0; j < k; ++j) {
      c.Range(Index(f, j), row.p(j), 0.0, 1.0);
      sum += row.p(j);
    }
    if (!(std::abs(sum - 1.0) <= 1e-6)) c.Fail(f, "entries summing to " + std::to_string(sum), "must sum to 1");
  }

  const v1::Arm& arm = s.arm();
  if (std::string why = CheckDataPath(arm.urdf()); !why.empty()) c.Fail("arm.urdf", "\"" + arm.urdf() + "\"", why);
  if (arm.tool_link().empty()) c.Fail("arm.tool_link", "\"\"", "must name a link of the URDF");
  if (std::string why = CheckText(arm.tool_link(), 128); !why.empty()) c.Fail("arm.tool_link", "\"" + arm.tool_link() + "\"", why);
  c.Range("arm.base_x_m", arm.base_x_m(), -5.0, 5.0);
  c.Range("arm.base_y_m", arm.base_y_m(), -5.0, 5.0);
  c.Range("arm.base_z_m", arm.base_z_m(), -5.0, 5.0);
  c.Range("arm.base_yaw_deg", arm.base_yaw_deg(), -180.0, 180.0);
  c.Range("arm.retract_x_m", arm.retract_x_m(), -5.0, 5.0);
  c.Range("arm.retract_y_m", arm.retract_y_m(), -5.0, 5.0);
  c.Range("arm.retract_z_m", arm.retract_z_m(), -5.0, 5.0);
  c.Range("arm.travel_speed_mps", arm.travel_speed_mps(), 0.0, 2.0, true);
  c.Range("arm.clean_speed_mps", arm.clean_speed_mps(), 0.0, 1.0, true);
  c.Range("arm.approach_height_m", arm.approach_height_m(), 0.0, 0.5, true);
  c.IntRange("arm.passes", arm.passes(), 1, 10);
  c.Range("arm.motion_noise_m", arm.motion_noise_m(), 0.0, 0.02);

  const v1::Vacuum& vac = s.vacuum();
  c.Range("vacuum.mouth_radius_m", vac.mouth_radius_m(), 0.002, 0.1, true);
  c.Range("vacuum.working_height_m", vac.working_height_m(), 0.0, 0.05, true);
  c.Range("vacuum.suction_force_n", vac.suction_force_n(), 0.0, 10.0, true);
  c.Range("vacuum.suction_range_m", vac.suction_range_m(), 0.0, 0.3, true);
  c.Range("vacuum.capture_depth_m", vac.capture_depth_m(), 0.0, 0.05);
  c.Range("vacuum.surface_drag_ratio", vac.surface_drag_ratio(), 0.0, 10.0);
  if (vac.working_height_m() >= arm.approach_height_m()) {
    c.Fail("vacuum.working_height_m", vac.working_height_m(),
           "must be below arm.approach_height_m = " + std::to_string(arm.approach_height_m()));
  }

  c.Range("physics.time_step_s", s.physics().time_step_s(), 1e-4, 0.02);
  c.Range("physics.settle_max_s", s.physics().settle_max_s(), 0.0, 20.0);

  const v1::Camera& cam = s.camera();
  c.IntRange("camera.width_px", cam.width_px(), 16, 4096);
  c.IntRange("camera.height_px", cam.height_px(), 16, 4096);
  c.Range("camera.fov_y_deg", cam.fov_y_deg(), 1.0, 170.0, true);
  c.Range("camera.pixel_noise", cam.pixel_noise(), 0.0, 64.0);
  c.Range("camera.depth_noise_m", cam.depth_noise_m(), 0.0, 0.1);
  c.Range("camera.illumination_jitter", cam.illumination_jitter(), 0.0, 0.5);
  for (const auto& [field, v] : {std::pair<const char*, double>{"camera.eye_x_m", cam.eye_x_m()}, {"camera.eye_y_m", cam.eye_y_m()},
                                 {"camera.eye_z_m", cam.eye_z_m()}, {"camera.target_x_m", cam.target_x_m()},
                                 {"camera.target_y_m", cam.target_y_m()}, {"camera.target_z_m", cam.target_z_m()}}) {
    c.Range(field, v, -10.0, 10.0);  // metres, base frame: a camera in the room
  }
  c.Range("camera.blur_sd_px", cam.blur_sd_px(), 0.0, 3.0);
  c.Range("camera.sway_deg", cam.sway_deg(), 0.0, 2.0);

  const v1::Pile& pile = s.table().pile();
  c.Range("table.pile.height_m", pile.height_m(), 0.0, 0.005);
  c.Range("table.pile.spacing_m", pile.spacing_m(), 0.002, 0.05);
  c.Range("table.pile.radius_m", pile.radius_m(), 0.0, 0.02, true);
  if (std::isfinite(pile.height_m()) && std::isfinite(pile.radius_m()) && pile.radius_m() < pile.height_m()) {
    c.Fail("table.pile.radius_m", pile.radius_m(),
           "must be at least table.pile.height_m = " + Shown(pile.height_m()) + " (a cap, not a ball off the top)");
  }
  if (pile.height_m() > 0.0 && pile.height_m() >= vac.working_height_m()) {
    c.Fail("table.pile.height_m", pile.height_m(),
           "must be below vacuum.working_height_m = " + Shown(vac.working_height_m()) + " (the mouth passes over it)");
  }
  if (std::isfinite(pile.spacing_m()) && pile.spacing_m() >= 0.002 && std::isfinite(table.size_x_m()) &&
      std::isfinite(table.size_y_m()) && table.size_x_m() <= 3.0 && table.size_y_m() <= 3.0) {
    const int64_t bumps = PileBumps(table);
    if (bumps > kMaxPileBumps) {
      std::ostringstream value;
      value << pile.spacing_m() << " (" << bumps << " bumps on the " << table.size_x_m() << " x "
            << table.size_y_m() << " m table)";
      c.Fail("table.pile.spacing_m", value.str(),
             "must leave at most " + std::to_string(kMaxPileBumps) + " bumps (a wider spacing or a lower pile)");
    }
  }

  const v1::Finish& finish = s.table().finish();
  c.Range("table.finish.gloss", finish.gloss(), 0.0, 1.0);
  c.Range("table.finish.shininess", finish.shininess(), 1.0, 1000.0);
  c.Range("table.finish.roughness", finish.roughness(), 0.0, 1.0);
  c.Range("table.finish.relief_size_m", finish.relief_size_m(), 0.0005, 0.05);
  const v1::Lighting& light = s.lighting();
  c.Range("lighting.ambient", light.ambient(), 0.0, 1.0);
  c.Range("lighting.diffuse", light.diffuse(), 0.0, 2.0);
  c.Range("lighting.direction_jitter_deg", light.direction_jitter_deg(), 0.0, 45.0);
  for (const auto& [field, v] : {std::pair<const char*, double>{"lighting.direction_x", light.direction_x()},
                                 {"lighting.direction_y", light.direction_y()}, {"lighting.direction_z", light.direction_z()}}) {
    c.Range(field, v, -1e3, 1e3);
  }
  if (!(light.direction_z() > 0.0) ||
      !(std::hypot(light.direction_x(), light.direction_y(), light.direction_z()) >= 1e-3)) {
    c.Fail("lighting.direction", "(" + std::to_string(light.direction_x()) + ", " + std::to_string(light.direction_y()) +
                                     ", " + std::to_string(light.direction_z()) + ")",
           "must point up (z > 0) and be at least 1e-3 long");
  }

  const double dx = cam.target_x_m() - cam.eye_x_m();
  const double dy = cam.target_y_m() - cam.eye_y_m();
  const double dz = cam.target_z_m() - cam.eye_z_m();
  if (!(std::sqrt(dx * dx + dy * dy + dz * dz) > 1e-3)) {
    c.Fail("camera.target", "the eye position", "must be at least 1 mm from camera.eye");
  }
}

class CollectErrors : public google::protobuf::io::ErrorCollector {
 public:
  explicit CollectErrors(std::string origin) : origin_(std::move(origin)) {}
  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    errors_ << origin_ << ":" << line + 1 << ":" << column + 1 << ": " << message << "\n";
  }
  void AddWarning(int line, google::protobuf::io::ColumnNumber column,
                  const std::string& message) override {
    AddError(line, column, "warning: " + message);
  }
  std::string str() const { return errors_.str(); }

 private:
  std::string origin_;
  std::ostringstream errors_;
};


}  // namespace

void ParseTextProto(const std::string& text, const std::string& origin, const std::string& what,
                    google::protobuf::Message& out) {
  google::protobuf::TextFormat::Parser parser;
  CollectErrors errors(origin);
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &out)) {
    throw std::invalid_argument("cannot parse " + what + " " + origin + ":\n" + errors.str());
  }
}

// Parses text format; an unnamed scenario takes default_name (when non-empty); validates.
static Scenario Parse(const std::string& text, const std::string& origin,
                      const std::string& default_name) {
  Scenario scenario;
  ParseTextProto(text, origin, "scenario", scenario);
  if (!scenario.has_name() && !default_name.empty()) scenario.set_name(default_name);
  ValidateScenario(scenario);
  return scenario;
}

void ValidateScenario(const Scenario& scenario) {
  Checker checker;
  Check(checker, scenario);
  if (checker.errors().empty()) return;
  std::string message = "invalid scenario '" + Printable(scenario.name()) + "':";
  // at most 20 (a status message carries them back to a client, and must stay small)
  const size_t shown = std::min<size_t>(checker.errors().size(), 20);
  for (size_t i = 0; i < shown; ++i) message += "\n  " + checker.errors()[i];
  if (checker.errors().size() > shown) message += "\n  ... and " + std::to_string(checker.errors().size() - shown) + " more";
  throw std::invalid_argument(message);
}

std::vector<std::string> ScenarioWarnings(const Scenario& s) {
  std::vector<std::string> warnings;
  const double grid_x = s.grid().cols() * s.grid().cell_size_m(), grid_y = s.grid().rows() * s.grid().cell_size_m();
  const double table_x = s.table().size_x_m(), table_y = s.table().size_y_m();
  for (int i = 0; i < s.debris_size(); ++i) {
    const auto& d = s.debris(i);
    const double on_table = PlacementAcceptance(d.center_x_m(), d.center_y_m(), d.spread_m(), table_x, table_y);
    if (!(on_table > 0.0)) continue;
    // the bodies are redrawn until they land on the table: of those, the share off the grid
    const double off_grid = 1.0 - std::min(1.0, PlacementAcceptance(d.center_x_m(), d.center_y_m(), d.spread_m(), grid_x, grid_y) / on_table);
    if (off_grid < 0.01) continue;
    std::ostringstream w;
    w.precision(2);
    w << "debris[" << i << "]: about " << std::fixed << 100.0 * off_grid << " % of its " << d.count()
      << " bodies land on the table outside the grid, where no clean reaches them (the grid, " << grid_x << " x " << grid_y
      << " m, leaves " << (table_x * table_y - grid_x * grid_y) << " m^2 of the table's " << table_x * table_y << " uncovered)";
    warnings.push_back(w.str());
  }
  return warnings;
}

Scenario ParseScenario(const std::string& text, const std::string& origin) {
  return Parse(text, origin, "");
}

std::string ScenarioDir() {
  if (const char* dir = std::getenv("CLEANARENA_SCENARIO_DIR"); dir && *dir) return dir;
  return CLEANARENA_SOURCE_SCENARIO_DIR;
}

std::string FindTextproto(const std::string& name_or_path, const std::string& dir, const std::string& what,
                          const std::string& whats, const std::string& listed) {
  const bool is_path = name_or_path.find('/') != std::string::npos || name_or_path.ends_with(".textproto");
  const fs::path path = is_path ? fs::path(name_or_path) : fs::path(dir) / (name_or_path + ".textproto");
  if (!fs::is_regular_file(path)) {
    std::string known;
    for (const std::string& name : ListTextprotos(dir)) known += (known.empty() ? "" : ", ") + name;
    // a name's error does not show the directory: servers pass it to remote clients
    throw std::invalid_argument(what + " = \"" + Printable(name_or_path) + "\": no such " + (is_path ? "file" : what + " (" + listed + ")") +
                                "; known " + whats + ": " + known);
  }
  return path.string();
}

std::vector<std::string> ListTextprotos(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.path().extension() == ".textproto") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

Scenario LoadScenario(const std::string& name_or_path) {
  const fs::path path = FindTextproto(name_or_path, ScenarioDir(), "scenario", "scenarios",
                                      "`cleanarena scenarios` lists them and their directory");
  return Parse(ReadFile(path.string(), "scenario file"), path.string(), path.stem().string());
}

std::vector<std::string> ListScenarios() { return ListTextprotos(ScenarioDir()); }

std::string DataDir() {
  const char* dir = std::getenv("CLEANARENA_DATA_DIR");
  return dir && *dir ? dir : CLEANARENA_SOURCE_DATA_DIR;
}

std::string CheckDataPath(const std::string& relative) {
  if (relative.empty()) return "must name a file";
  if (relative.size() > 256) return "must be at most 256 characters";
  for (char ch : relative) {
    if (ch < 0x21 || ch > 0x7e || ch == '\\') return "must be printable ASCII without spaces or backslashes";
  }
  if (relative.front() == '/') return "must be relative to the data directory (no absolute paths)";
  for (const auto& part : fs::path(relative)) {
    if (part == ".." || part == "." || part.empty()) return "must not contain \"..\" or \".\" components";
  }
  if (relative.back() == '/') return "must name a file, not a directory";
  return "";
}

std::string ReadDataFile(const std::string& relative, const std::string& field) {
  auto fail = [&](const std::string& why) { return std::invalid_argument(FieldError(field, "\"" + relative + "\"", why)); };
  if (std::string why = CheckDataPath(relative); !why.empty()) throw fail(why);
  std::error_code ec;
  const fs::path root = fs::canonical(DataDir(), ec);
  if (ec) throw fail("the data directory cannot be read (ask the operator)");
  const fs::path file = fs::weakly_canonical(root / relative, ec);
  const auto [end, _] = std::mismatch(root.begin(), root.end(), file.begin(), file.end());
  if (ec || end != root.end()) throw fail("must stay inside the data directory");
  // O_NONBLOCK: a FIFO opens at once (and is refused below) instead of waiting for a writer
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) throw fail("no such file in the data directory");
  struct stat st {};
  std::string text;
  const bool regular = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode);
  if (regular && static_cast<size_t>(st.st_size) <= kMaxDataFileBytes) {
    text.resize(static_cast<size_t>(st.st_size));
    size_t got = 0;
    while (got < text.size()) {
      const ssize_t r = ::read(fd, text.data() + got, text.size() - got);
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) break;
      got += static_cast<size_t>(r);
    }
    text.resize(got);
  }
  ::close(fd);
  if (!regular) throw fail("must be a regular file (not a directory, device or FIFO)");
  if (static_cast<size_t>(st.st_size) > kMaxDataFileBytes) {
    throw fail("is " + std::to_string(st.st_size) + " bytes: must be at most " + std::to_string(kMaxDataFileBytes));
  }
  return text;
}

std::vector<std::string> ShippedRobotFiles() {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(fs::path(DataDir()) / "robots", ec)) {
    if (entry.path().extension() == ".urdf" && entry.is_regular_file(ec)) {
      files.push_back("robots/" + entry.path().filename().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

CellGrid MakeCellGrid(const Scenario& scenario) {
  DistanceMetric metric = DistanceMetric::kEuclidean;
  switch (scenario.mdp().distance_metric()) {
    case v1::EUCLIDEAN:
      metric = DistanceMetric::kEuclidean;
      break;
    case v1::MANHATTAN:
      metric = DistanceMetric::kManhattan;
      break;
    case v1::CHEBYSHEV:
      metric = DistanceMetric::kChebyshev;
      break;
  }
  return CellGrid(scenario.grid().rows(), scenario.grid().cols(), scenario.grid().cell_size_m(),
                  metric);
}

std::vector<double> TrueTransition(const Scenario& scenario) {
  const int k = scenario.mdp().num_classes();
  std::vector<double> t(static_cast<size_t>(k * k), 0.0);
  const auto& rows = scenario.grid_fidelity().true_transition();
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) {
      double& p = t[static_cast<size_t>(i * k + j)];
      if (!rows.empty()) {
        p = rows[i].p(j);
      } else if (scenario.classes(i).dirt()) {
        const int surface = scenario.table().surface_class();
        p = (j == surface ? 0.9 : 0.0) + (j == i ? 0.1 : 0.0);
      } else {
        p = i == j ? 1.0 : 0.0;
      }
    }
  }
  return t;
}

}  // namespace cleanarena::core
