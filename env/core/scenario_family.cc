#include "env/core/scenario_family.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

#include "env/core/atomic_file.h"
#include "env/core/errors.h"
#include "env/core/rng.h"

namespace cleanarena::core {

Scenario GenerateTable(const Scenario& base, uint64_t seed) {
  if (base.debris_kinds_size() == 0) {
    throw std::invalid_argument("scenario " + base.name() + ": has no debris kind to generate tables from");
  }
  Rng rng(seed);
  Scenario s = base;
  s.set_name(base.name() + "-gen-" + std::to_string(seed));
  s.set_description("Generated from " + base.name() + " with seed " + std::to_string(seed) +
                    ": drawn colours, debris size and clusters, clean outcome and noise");
  for (auto& c : *s.mutable_classes()) {
    c.mutable_color()->set_r(rng.Uniform(0, 1));
    c.mutable_color()->set_g(rng.Uniform(0, 1));
    c.mutable_color()->set_b(rng.Uniform(0, 1));
  }
  // debris from about a fifth (0.45², by area) to twice (1.5²) the base's, in two to four clusters
  auto* kind = s.mutable_debris_kinds(0);
  const double scale = rng.Uniform(0.45, 1.5);
  kind->set_size_x_m(kind->size_x_m() * scale);
  kind->set_size_y_m(kind->size_y_m() * scale);
  s.clear_debris();
  const int clusters = 2 + static_cast<int>(rng.UniformInt(3));
  for (int i = 0; i < clusters; ++i) {
    auto* d = s.add_debris();
    d->set_kind(kind->name());
    d->set_count(static_cast<int>(rng.Uniform(6, 26) / scale));
    d->set_center_x_m(rng.Uniform(-0.12, 0.12));
    d->set_center_y_m(rng.Uniform(-0.2, 0.2));
    d->set_spread_m(rng.Uniform(0.006, 0.015));
  }
  // GridEnv: a clean leaves 5-25 % of the dirt, reveals 0-10 % as another class; noise 0-3 %
  const int k = s.mdp().num_classes();
  const int table = s.table().surface_class(), dirt = kind->surface_class();
  int revealed = -1;
  for (int j = 0; j < k && revealed < 0; ++j) {
    if (j != table && j != dirt) revealed = j;
  }
  const double stay = rng.Uniform(0.05, 0.25), reveal = revealed >= 0 ? rng.Uniform(0.0, 0.1) : 0.0;
  auto* fidelity = s.mutable_grid_fidelity();
  if (dirt < fidelity->true_transition_size()) {
    auto* row = fidelity->mutable_true_transition(dirt);
    row->clear_p();
    for (int j = 0; j < k; ++j) {
      row->add_p(j == dirt ? stay : j == table ? 1.0 - stay - reveal : j == revealed ? reveal : 0.0);
    }
  }
  fidelity->set_observation_noise(rng.Uniform(0.0, 0.03));
  ValidateScenario(s);
  return s;
}

namespace {

namespace fs = std::filesystem;

std::string FormatValue(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

bool IsSet(const v1::Interval& i) { return i.has_min() || i.has_max(); }

// "" or what is wrong with an interval that must lie in [lo, hi]
std::string CheckInterval(const v1::Interval& i, double lo, double hi) {
  if (!IsSet(i)) return "";
  const std::string allowed = "[" + FormatValue(lo) + ", " + FormatValue(hi) + "]";
  if (!i.has_min() || !i.has_max()) return "must give both min and max";
  if (!std::isfinite(i.min()) || !std::isfinite(i.max()) || i.min() < lo || i.max() > hi) {
    return "= [" + FormatValue(i.min()) + ", " + FormatValue(i.max()) + "]: must lie in " + allowed;
  }
  if (i.min() > i.max()) return "= [" + FormatValue(i.min()) + ", " + FormatValue(i.max()) + "]: min must be <= max";
  return "";
}

double Draw(Rng& rng, const v1::Interval& i, double keep) {
  if (!IsSet(i)) return keep;
  return i.min() == i.max() ? i.min() : rng.Uniform(i.min(), i.max());
}

int DrawCount(Rng& rng, const v1::Interval& i, int keep) {
  if (!IsSet(i)) return keep;
  // whole numbers min..max, each alike
  const auto lo = static_cast<int64_t>(std::ceil(i.min())), hi = static_cast<int64_t>(std::floor(i.max()));
  if (hi <= lo) return static_cast<int>(lo);
  return static_cast<int>(lo + static_cast<int64_t>(rng.UniformInt(static_cast<uint64_t>(hi - lo + 1))));
}

// CIE L*a*b* (D65) to sRGB in [0, 1]; false when outside the gamut
bool LabToSrgb(double L, double a, double b, std::array<double, 3>& rgb) {
  const double fy = (L + 16.0) / 116.0, fx = fy + a / 500.0, fz = fy - b / 200.0;
  const auto inv = [](double t) { return t > 6.0 / 29.0 ? t * t * t : 3.0 * (6.0 / 29.0) * (6.0 / 29.0) * (t - 4.0 / 29.0); };
  const double X = 0.95047 * inv(fx), Y = inv(fy), Z = 1.08883 * inv(fz);
  const double lin[3] = {3.2406 * X - 1.5372 * Y - 0.4986 * Z, -0.9689 * X + 1.8758 * Y + 0.0415 * Z,
                         0.0557 * X - 0.2040 * Y + 1.0570 * Z};
  for (int c = 0; c < 3; ++c) {
    if (lin[c] < -1e-9 || lin[c] > 1.0 + 1e-9) return false;
    const double v = std::clamp(lin[c], 0.0, 1.0);
    rgb[static_cast<size_t>(c)] = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
  }
  return true;
}

// sRGB in [0, 1] to CIE L*a*b* (D65)
std::array<double, 3> SrgbToLab(double r, double g, double b) {
  const auto lin = [](double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); };
  const double R = lin(r), G = lin(g), B = lin(b);
  const double X = (0.4124 * R + 0.3576 * G + 0.1805 * B) / 0.95047, Y = 0.2126 * R + 0.7152 * G + 0.0722 * B,
               Z = (0.0193 * R + 0.1192 * G + 0.9505 * B) / 1.08883;
  const auto f = [](double t) { return t > 216.0 / 24389.0 ? std::cbrt(t) : t * 24389.0 / 27.0 / 116.0 + 16.0 / 116.0; };
  return {116.0 * f(Y) - 16.0, 500.0 * (f(X) - f(Y)), 200.0 * (f(Y) - f(Z))};
}

uint64_t NameHash(const std::string& name) {  // FNV-1a: the family's own stream of draws
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : name) h = (h ^ c) * 1099511628211ULL;
  return h;
}

void CheckFamilyFields(const Family& f, std::vector<std::string>& errors) {
  const auto fail = [&](const std::string& field, const std::string& why) { errors.push_back(field + " " + why); };
  if (f.name().empty() || f.name().size() > 64 ||
      !std::all_of(f.name().begin(), f.name().end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_'; })) {
    fail("name", "= \"" + Printable(f.name()) + "\": must be 1-64 characters of [A-Za-z0-9_-]");
  }
  if (f.base().empty()) {
    fail("base", "= \"\": must name a shipped scenario");
  } else if (f.base().find('/') != std::string::npos || f.base().ends_with(".textproto")) {
    fail("base", "= \"" + Printable(f.base()) + "\": must name a shipped scenario, not a file");
  } else {
    const std::vector<std::string> known = ListScenarios();
    if (std::find(known.begin(), known.end(), f.base()) == known.end()) {
      std::string list;
      for (const auto& n : known) list += (list.empty() ? "" : ", ") + n;
      fail("base", "= \"" + Printable(f.base()) + "\": no such scenario; known: " + list);
    }
  }
  const struct {
    const char* field;
    const v1::Interval& interval;
    double lo, hi;
  } intervals[] = {
      {"table_size_x_m", f.table_size_x_m(), 0.05, 3.0},
      {"table_size_y_m", f.table_size_y_m(), 0.05, 3.0},
      {"table_x_m", f.table_x_m(), -3.0, 3.0},
      {"table_y_m", f.table_y_m(), -3.0, 3.0},
      {"table_yaw_deg", f.table_yaw_deg(), -180.0, 180.0},
      {"table_lightness", f.table_lightness(), 0.0, 100.0},
      {"stain_lightness", f.stain_lightness(), 0.0, 100.0},
      {"dirt_lightness", f.dirt_lightness(), 0.0, 100.0},
      {"chroma", f.chroma(), 0.0, 130.0},
      {"stains", f.stains(), 0.0, kMaxStains},
      {"stain_size_m", f.stain_size_m(), 0.005, 3.0},
      {"debris_scale", f.debris_scale(), 0.1, 10.0},
      {"debris_adhesion_n", f.debris_adhesion_n(), 0.0, 1.0},
      {"clusters", f.clusters(), 0.0, kMaxDebrisClusters},
      {"cluster_bodies", f.cluster_bodies(), 0.0, 10000.0},
      {"cluster_spread_m", f.cluster_spread_m(), 0.0, 1.0},
      {"table_friction", f.table_friction(), 0.0, 10.0},
      {"table_adhesion_n", f.table_adhesion_n(), 0.0, 1.0},
      {"table_pile_height_m", f.table_pile_height_m(), 0.0, 0.005},
      {"camera_pixel_noise", f.camera_pixel_noise(), 0.0, 64.0},
      {"camera_sway_deg", f.camera_sway_deg(), 0.0, 2.0},
      {"illumination_jitter", f.illumination_jitter(), 0.0, 0.5},
      {"observation_noise", f.observation_noise(), 0.0, 0.5},
      {"grid_stay", f.grid_stay(), 0.0, 1.0},
  };
  for (const auto& i : intervals) {
    if (std::string why = CheckInterval(i.interval, i.lo, i.hi); !why.empty()) fail(i.field, why);
  }
  if (!(f.min_color_distance() >= 0.0 && f.min_color_distance() <= 100.0)) {
    fail("min_color_distance", "= " + FormatValue(f.min_color_distance()) + ": must be in [0, 100]");
  }
  if (f.train_seeds() < 1 || f.train_seeds() > 1000000) fail("train_seeds", "= " + std::to_string(f.train_seeds()) + ": must be in [1, 1000000]");
  if (f.test_seeds() < 1 || f.test_seeds() > 1000000) fail("test_seeds", "= " + std::to_string(f.test_seeds()) + ": must be in [1, 1000000]");
}

[[noreturn]] void ThrowFamilyErrors(const Family& f, const std::vector<std::string>& errors) {
  std::string message = "invalid scenario family '" + Printable(f.name()) + "':";
  for (size_t i = 0; i < std::min<size_t>(errors.size(), 20); ++i) message += "\n  " + errors[i];
  if (errors.size() > 20) message += "\n  ... and " + std::to_string(errors.size() - 20) + " more";
  throw std::invalid_argument(message);
}

}  // namespace

std::string_view SplitName(Split split) { return split == Split::kTrain ? "train" : "test"; }

Split ParseSplit(std::string_view name) {
  if (name == "train") return Split::kTrain;
  if (name == "test") return Split::kTest;
  throw std::invalid_argument(FieldError("split", "\"" + Printable(std::string(name)) + "\"", "must be train or test"));
}

SeedRange SplitSeeds(const Family& family, Split split) {
  return split == Split::kTrain ? SeedRange{0, family.train_seeds()} : SeedRange{family.train_seeds(), family.test_seeds()};
}

Scenario GenerateFromFamily(const Family& f, uint64_t seed) {
  if (seed >= uint64_t{f.train_seeds()} + f.test_seeds()) {
    throw std::invalid_argument(FieldError("seed", std::to_string(seed),
                                           "must be in [0, " + std::to_string(uint64_t{f.train_seeds()} + f.test_seeds()) +
                                               ") (family " + f.name() + ": train [0, " + std::to_string(f.train_seeds()) +
                                               "), test [" + std::to_string(f.train_seeds()) + ", " +
                                               std::to_string(uint64_t{f.train_seeds()} + f.test_seeds()) + "))"));
  }
  const Scenario base = LoadScenario(f.base());
  Rng rng(DeriveSeed(seed, NameHash(f.name())));
  Scenario s = base;
  s.set_name(f.name() + "-" + std::to_string(seed));
  s.set_description("Scenario " + std::to_string(seed) + " of family " + f.name() + " (" +
                    std::string(SplitName(seed < f.train_seeds() ? Split::kTrain : Split::kTest)) + " split), on " + f.base());
  const int k = s.mdp().num_classes();

  // the table, and the grid of whole cells on it; the camera keeps looking at its centre
  auto* table = s.mutable_table();
  table->set_size_x_m(Draw(rng, f.table_size_x_m(), table->size_x_m()));
  table->set_size_y_m(Draw(rng, f.table_size_y_m(), table->size_y_m()));
  const bool camera_on_table = std::abs(s.camera().target_x_m() - table->pose().x_m()) < 1e-9 &&
                               std::abs(s.camera().target_y_m() - table->pose().y_m()) < 1e-9;
  table->mutable_pose()->set_x_m(Draw(rng, f.table_x_m(), table->pose().x_m()));
  table->mutable_pose()->set_y_m(Draw(rng, f.table_y_m(), table->pose().y_m()));
  table->mutable_pose()->set_yaw_deg(Draw(rng, f.table_yaw_deg(), table->pose().yaw_deg()));
  if (camera_on_table) {
    s.mutable_camera()->set_target_x_m(table->pose().x_m());
    s.mutable_camera()->set_target_y_m(table->pose().y_m());
  }
  const double cell = s.grid().cell_size_m();
  s.mutable_grid()->set_cols(std::clamp(static_cast<int>(std::floor(table->size_x_m() / cell + 1e-9)), 1, 200));
  s.mutable_grid()->set_rows(std::clamp(static_cast<int>(std::floor(table->size_y_m() / cell + 1e-9)), 1, 200));
  s.mutable_mdp()->set_start_cell(0);
  table->mutable_material()->set_friction(Draw(rng, f.table_friction(), table->material().friction()));
  table->mutable_material()->set_adhesion_n(Draw(rng, f.table_adhesion_n(), table->material().adhesion_n()));
  s.mutable_camera()->set_illumination_jitter(Draw(rng, f.illumination_jitter(), s.camera().illumination_jitter()));

  // the classes' roles: the table's, the stains' (what the base's stains use, else every
  // other class that is not dirt), the dirt
  const int table_class = table->surface_class();
  std::vector<int> stain_classes;
  for (const auto& stain : base.stains()) {
    const int c = stain.surface_class();
    if (c != table_class && !base.classes(c).dirt() && std::find(stain_classes.begin(), stain_classes.end(), c) == stain_classes.end()) {
      stain_classes.push_back(c);
    }
  }
  if (stain_classes.empty()) {
    for (int c = 0; c < k; ++c) {
      if (c != table_class && !base.classes(c).dirt()) stain_classes.push_back(c);
    }
  }
  // colours: L* by role, C* and a uniform hue, pulled into the sRGB gamut by lowering the
  // chroma, every two at least min_color_distance apart (redrawn)
  std::vector<std::array<double, 3>> lab(static_cast<size_t>(k));
  for (int c = 0; c < k; ++c) {
    const auto& col = base.classes(c).color();
    lab[static_cast<size_t>(c)] = SrgbToLab(col.r(), col.g(), col.b());
  }
  const bool recolour = IsSet(f.table_lightness()) || IsSet(f.stain_lightness()) || IsSet(f.dirt_lightness()) || IsSet(f.chroma());
  if (recolour) {
    bool apart = false;
    for (int attempt = 0; attempt < 500 && !apart; ++attempt) {
      for (int c = 0; c < k; ++c) {
        const v1::Interval& lightness = c == table_class ? f.table_lightness() : base.classes(c).dirt() ? f.dirt_lightness() : f.stain_lightness();
        std::array<double, 3>& x = lab[static_cast<size_t>(c)];
        const double base_chroma = std::hypot(x[1], x[2]);
        const double L = Draw(rng, lightness, x[0]);
        double C = Draw(rng, f.chroma(), base_chroma);
        const double hue = rng.Uniform(0.0, 2.0 * std::numbers::pi);
        std::array<double, 3> rgb{};
        for (int shrink = 0; shrink < 60 && !LabToSrgb(L, C * std::cos(hue), C * std::sin(hue), rgb); ++shrink) C *= 0.9;
        if (!LabToSrgb(L, C * std::cos(hue), C * std::sin(hue), rgb)) C = 0.0;
        x = {L, C * std::cos(hue), C * std::sin(hue)};
      }
      apart = true;
      for (int a = 0; a < k && apart; ++a) {
        for (int b = a + 1; b < k && apart; ++b) {
          const auto& p = lab[static_cast<size_t>(a)];
          const auto& q = lab[static_cast<size_t>(b)];
          apart = std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]) >= f.min_color_distance();
        }
      }
    }
    if (!apart) {
      throw std::invalid_argument("family " + f.name() + " seed " + std::to_string(seed) + ": cannot draw " + std::to_string(k) +
                                  " colours min_color_distance = " + FormatValue(f.min_color_distance()) +
                                  " apart within its lightness and chroma intervals (widen them or lower the distance)");
    }
    for (int c = 0; c < k; ++c) {
      const auto& x = lab[static_cast<size_t>(c)];
      std::array<double, 3> rgb{};
      LabToSrgb(x[0], x[1], x[2], rgb);
      auto* col = s.mutable_classes(c)->mutable_color();
      col->set_r(rgb[0]);
      col->set_g(rgb[1]);
      col->set_b(rgb[2]);
    }
  }

  // stains anywhere on the table
  if (IsSet(f.stains())) {
    s.clear_stains();
    const int stains = stain_classes.empty() ? 0 : DrawCount(rng, f.stains(), 0);
    for (int i = 0; i < stains; ++i) {
      auto* st = s.add_stains();
      st->set_shape(rng.UniformInt(2) == 0 ? v1::RECTANGLE : v1::ELLIPSE);
      st->set_size_x_m(std::min(Draw(rng, f.stain_size_m(), 0.05), table->size_x_m()));
      st->set_size_y_m(std::min(Draw(rng, f.stain_size_m(), 0.05), table->size_y_m()));
      st->set_center_x_m(rng.Uniform(-0.5, 0.5) * (table->size_x_m() - st->size_x_m()));
      st->set_center_y_m(rng.Uniform(-0.5, 0.5) * (table->size_y_m() - st->size_y_m()));
      st->set_yaw_deg(rng.Uniform(-90.0, 90.0));
      st->set_surface_class(stain_classes[static_cast<size_t>(i) % stain_classes.size()]);
    }
  }

  // debris: the kinds scaled, their adhesion drawn; clusters over the grid
  const double scale = Draw(rng, f.debris_scale(), 1.0);
  for (auto& kind : *s.mutable_debris_kinds()) {
    kind.set_size_x_m(std::clamp(kind.size_x_m() * scale, 0.0011, 0.1));
    kind.set_size_y_m(std::clamp(kind.size_y_m() * scale, 0.0011, 0.1));
    kind.set_mass_kg(std::min(kind.mass_kg() * scale * scale, 1.0));  // as its footprint
    kind.mutable_material()->set_adhesion_n(Draw(rng, f.debris_adhesion_n(), kind.material().adhesion_n()));
  }
  if ((IsSet(f.clusters()) || IsSet(f.cluster_bodies()) || IsSet(f.cluster_spread_m())) && s.debris_kinds_size() > 0) {
    s.clear_debris();
    const int clusters = DrawCount(rng, f.clusters(), base.debris_size());
    const double half_x = 0.5 * s.grid().cols() * cell, half_y = 0.5 * s.grid().rows() * cell;
    for (int i = 0; i < clusters; ++i) {
      auto* d = s.add_debris();
      const auto& kind = s.debris_kinds(static_cast<int>(rng.UniformInt(static_cast<uint64_t>(s.debris_kinds_size()))));
      d->set_kind(kind.name());
      const double bodies = Draw(rng, f.cluster_bodies(), 15.0) / (scale * scale);
      d->set_count(std::clamp(static_cast<int>(std::lround(bodies)), 1, 10000));
      d->set_spread_m(Draw(rng, f.cluster_spread_m(), 0.01));
      // the centre three spreads inside the grid: the dirt lies where a clean can reach it
      const double mx = std::max(0.0, half_x - 3.0 * d->spread_m()), my = std::max(0.0, half_y - 3.0 * d->spread_m());
      d->set_center_x_m(rng.Uniform(-mx, mx));
      d->set_center_y_m(rng.Uniform(-my, my));
    }
  }

  // GridEnv: noise, and what a clean leaves of each dirt class (the rest as the base's row has it)
  auto* fidelity = s.mutable_grid_fidelity();
  fidelity->set_observation_noise(Draw(rng, f.observation_noise(), fidelity->observation_noise()));
  if (IsSet(f.grid_stay())) {
    const std::vector<double> matrix = TrueTransition(base);
    fidelity->clear_true_transition();
    for (int i = 0; i < k; ++i) {
      auto* row = fidelity->add_true_transition();
      const double stay = base.classes(i).dirt() ? Draw(rng, f.grid_stay(), 0.0) : 1.0;
      const double old_stay = matrix[static_cast<size_t>(i * k + i)];
      for (int j = 0; j < k; ++j) {
        const double p = matrix[static_cast<size_t>(i * k + j)];
        if (!base.classes(i).dirt()) {
          row->add_p(p);
        } else if (j == i) {
          row->add_p(stay);
        } else {
          row->add_p(old_stay < 1.0 ? p / (1.0 - old_stay) * (1.0 - stay) : (j == table_class ? 1.0 - stay : 0.0));
        }
      }
    }
  }
  // last, so that a family without it draws everything else as before
  if (IsSet(f.table_pile_height_m())) {
    v1::Pile* pile = table->mutable_pile();
    pile->set_height_m(Draw(rng, f.table_pile_height_m(), 0.0));
    pile->set_radius_m(std::max(pile->radius_m(), pile->height_m()));
  }
  if (IsSet(f.camera_pixel_noise())) {  // after the pile, likewise
    s.mutable_camera()->set_pixel_noise(Draw(rng, f.camera_pixel_noise(), s.camera().pixel_noise()));
  }
  if (IsSet(f.camera_sway_deg())) {  // after the sensor noise, likewise
    s.mutable_camera()->set_sway_deg(Draw(rng, f.camera_sway_deg(), s.camera().sway_deg()));
  }
  ValidateScenario(s);
  return s;
}

void ValidateFamily(const Family& family) {
  std::vector<std::string> errors;
  CheckFamilyFields(family, errors);
  if (!errors.empty()) ThrowFamilyErrors(family, errors);
  for (const Split split : {Split::kTrain, Split::kTest}) {
    const SeedRange seeds = SplitSeeds(family, split);
    for (uint64_t i = 0; i < std::min<uint64_t>(8, seeds.count); ++i) {
      try {
        GenerateFromFamily(family, seeds.first + i);
      } catch (const std::invalid_argument& e) {
        errors.push_back("draws an invalid scenario at seed " + std::to_string(seeds.first + i) + ": " + e.what());
        ThrowFamilyErrors(family, errors);
      }
    }
  }
}

Family ParseFamily(const std::string& text, const std::string& origin) {
  Family family;
  ParseTextProto(text, origin, "scenario family", family);
  ValidateFamily(family);
  return family;
}

std::string FamilyDir() { return (fs::path(ScenarioDir()) / "families").string(); }

Family LoadFamily(const std::string& name_or_path) {
  const fs::path path = FindTextproto(name_or_path, FamilyDir(), "family", "families", "`cleanarena scenarios` lists them");
  Family family;
  ParseTextProto(ReadFile(path.string(), "family file"), path.string(), "scenario family", family);
  if (!family.has_name()) family.set_name(path.stem().string());
  ValidateFamily(family);
  return family;
}

std::vector<std::string> ListFamilies() { return ListTextprotos(FamilyDir()); }

}  // namespace cleanarena::core
