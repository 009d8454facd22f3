#include "env/core/scenario.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace cleanarena::core {
namespace {

using ::testing::HasSubstr;

TEST(ScenarioTest, ShippedScenariosLoadAndValidate) {
  const std::vector<std::string> names = ListScenarios();
  ASSERT_GE(names.size(), 2u);
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    const Scenario s = LoadScenario(name);
    EXPECT_EQ(s.name(), name);
    EXPECT_EQ(s.classes_size(), s.mdp().num_classes());
  }
  const Scenario paper = LoadScenario("paper-env-1");
  EXPECT_EQ(paper.grid().rows() * paper.grid().cols(), 135);
  EXPECT_DOUBLE_EQ(paper.grid().cell_size_m(), 0.03);
  EXPECT_EQ(paper.mdp().num_classes(), 3);
  EXPECT_GT(LoadScenario("paper-env-2").table().material().friction(),
            paper.table().material().friction());
  // the blanket's pile holds beans; paper-env-1's table and beans hold nothing
  EXPECT_GT(LoadScenario("paper-env-2").table().material().adhesion_n(), 0.0);
  EXPECT_EQ(paper.table().material().adhesion_n(), 0.0);
  EXPECT_EQ(paper.debris_kinds(0).material().adhesion_n(), 0.0);
}

// Dirt the grid does not cover is flagged: a cluster on the table's margin (the grid spans
// x in +-0.135 m of paper-env-1's +-0.165 m table) lands mostly where no clean reaches it.
TEST(ScenarioTest, DebrisThatCanLieOutsideTheGridIsFlagged) {
  for (const std::string& name : ListScenarios()) EXPECT_EQ(ScenarioWarnings(LoadScenario(name)), std::vector<std::string>{}) << name;
  Scenario s = LoadScenario("paper-env-1");
  auto* margin = s.add_debris();
  margin->set_kind("coffee bean");
  margin->set_count(10);
  margin->set_center_x_m(0.15);
  margin->set_spread_m(0.005);
  const std::vector<std::string> w = ScenarioWarnings(s);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_THAT(w[0], HasSubstr("debris[3]: about "));
  EXPECT_THAT(w[0], HasSubstr("of its 10 bodies land on the table outside the grid"));
  EXPECT_THAT(w[0], HasSubstr("leaves 0.05 m^2 of the table's 0.17 uncovered"));
  // the share: of the draws that land on the table, those beyond the grid's edge at 0.135 m
  const double share = std::stod(w[0].substr(w[0].find("about ") + 6));
  EXPECT_GT(share, 90.0);
  EXPECT_LT(share, 100.0);
}

TEST(ScenarioTest, UnknownScenarioListsTheKnownOnes) {
  try {
    LoadScenario("no-such-scenario");
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("scenario = \"no-such-scenario\""), std::string::npos) << m;
    EXPECT_NE(m.find("paper-env-1"), std::string::npos) << m;
  }
}

TEST(ScenarioTest, SyntaxErrorsGiveLineAndColumn) {
  try {
    ParseScenario("name: \"x\"\ngrid { rows: 3\n  colz: 4 }\n", "inline.textproto");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("inline.textproto:3:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("colz"), std::string::npos) << e.what();
  }
}

// A pile's bumps: one per whole spacing cell along each side; none for a flat top, and none
// counted from a size that is not a number (PileBumps runs in validation, before it is refused).
TEST(ScenarioTest, APilesBumpsAreOnePerSpacingCell) {
  v1::Table t = LoadScenario("paper-env-1").table();  // 0.33 x 0.51 m
  EXPECT_EQ(PileBumps(t), 0);
  t.mutable_pile()->set_height_m(0.002);
  EXPECT_EQ(PileBumps(t), 55 * 85);  // the default 6 mm spacing
  t.mutable_pile()->set_spacing_m(0.01);
  EXPECT_EQ(PileBumps(t), 33 * 51);
  t.set_size_x_m(std::nan(""));
  EXPECT_EQ(PileBumps(t), 0);
}

TEST(ScenarioTest, TrueTransitionDefaultsToCleanableDirt) {
  Scenario s = LoadScenario("paper-env-1");
  s.mutable_grid_fidelity()->clear_true_transition();
  const std::vector<double> t = TrueTransition(s);
  EXPECT_EQ(t, (std::vector<double>{1, 0, 0, 0, 1, 0, 0.9, 0, 0.1}));
}

struct BadCase {
  std::string what;
  std::function<void(Scenario&)> mutate;
  std::string message;  // must appear in the error
};

class BadScenarioTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadScenarioTest, NamesFieldValueAndRange) {
  Scenario s = LoadScenario("paper-env-1");
  GetParam().mutate(s);
  try {
    ValidateScenario(s);
    FAIL() << "accepted: " << GetParam().what;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(GetParam().message), std::string::npos)
        << "expected \"" << GetParam().message << "\" in:\n" << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Fields, BadScenarioTest,
    ::testing::Values(
        BadCase{"empty name", [](Scenario& s) { s.set_name(""); }, "name = \"\": must be non-empty"},
        BadCase{"rows", [](Scenario& s) { s.mutable_grid()->set_rows(-3); },
                "grid.rows = -3: must be in [1, 200]"},
        BadCase{"cols", [](Scenario& s) { s.mutable_grid()->set_cols(500); },
                "grid.cols = 500: must be in [1, 200]"},
        BadCase{"cell size", [](Scenario& s) { s.mutable_grid()->set_cell_size_m(-0.03); },
                "grid.cell_size_m = -0.03: must be in (0.005, 0.5]"},
        BadCase{"grid off table", [](Scenario& s) { s.mutable_grid()->set_cell_size_m(0.05); },
                "grid = 0.45 x 0.75 m (cols x cell_size_m, rows x cell_size_m): must fit on the table"},
        BadCase{"k", [](Scenario& s) { s.mutable_mdp()->set_num_classes(1); },
                "mdp.num_classes = 1: must be in [2, 8]"},
        BadCase{"alpha", [](Scenario& s) { s.mutable_mdp()->set_alpha(1.5); },
                "mdp.alpha = 1.5: must be in [0, 1]"},
        BadCase{"alpha nan", [](Scenario& s) { s.mutable_mdp()->set_alpha(std::nan("")); },
                "mdp.alpha = nan: must be in [0, 1]"},
        BadCase{"max actions", [](Scenario& s) { s.mutable_mdp()->set_max_actions(0); },
                "mdp.max_actions = 0: must be in [1, 100000]"},
        BadCase{"start cell", [](Scenario& s) { s.mutable_mdp()->set_start_cell(135); },
                "mdp.start_cell = 135: must be in [0, 134]"},
        BadCase{"class count", [](Scenario& s) { s.mutable_classes()->RemoveLast(); },
                "classes = 2 entries: must have exactly mdp.num_classes = 3 entries"},
        BadCase{"class name", [](Scenario& s) { s.mutable_classes(1)->set_name("table"); },
                "classes[1].name = \"table\": must be unique among classes"},
        BadCase{"colour", [](Scenario& s) { s.mutable_classes(0)->mutable_color()->set_g(2); },
                "classes[0].color.g = 2: must be in [0, 1]"},
        BadCase{"table size", [](Scenario& s) { s.mutable_table()->set_size_x_m(-1); },
                "table.size_x_m = -1: must be in (0, 3]"},
        BadCase{"table class", [](Scenario& s) { s.mutable_table()->set_surface_class(2); },
                "table.surface_class = 2: must not be a dirt class"},
        BadCase{"friction", [](Scenario& s) {
                  s.mutable_table()->mutable_material()->set_friction(-0.5);
                }, "table.material.friction = -0.5: must be in [0, 10]"},
        BadCase{"adhesion", [](Scenario& s) {
                  s.mutable_debris_kinds(0)->mutable_material()->set_adhesion_n(2.5);
                }, "debris_kinds[0].material.adhesion_n = 2.5: must be in [0, 1]"},
        BadCase{"stain size", [](Scenario& s) { s.mutable_stains(2)->set_size_y_m(0); },
                "stains[2].size_y_m = 0: must be in (0, 3]"},
        BadCase{"stain off table", [](Scenario& s) { s.mutable_stains(0)->set_center_x_m(0.5); },
                "stains[0].center = (0.5, 0.13): must lie on the table"},
        BadCase{"stain class", [](Scenario& s) { s.mutable_stains(1)->set_surface_class(7); },
                "stains[1].surface_class = 7: must be in [0, 2]"},
        BadCase{"dirt stain", [](Scenario& s) { s.mutable_stains(1)->set_surface_class(2); },
                "stains[1].surface_class = 2: must not be a dirt class"},
        BadCase{"debris size", [](Scenario& s) { s.mutable_debris_kinds(0)->set_size_x_m(-0.01); },
                "debris_kinds[0].size_x_m = -0.01: must be in [0.001, 0.1]"},
        BadCase{"debris mass", [](Scenario& s) { s.mutable_debris_kinds(0)->set_mass_kg(0); },
                "debris_kinds[0].mass_kg = 0: must be in (0, 1]"},
        BadCase{"debris class", [](Scenario& s) { s.mutable_debris_kinds(0)->set_surface_class(1); },
                "debris_kinds[0].surface_class = 1: must name a class with dirt: true"},
        BadCase{"cluster kind", [](Scenario& s) { s.mutable_debris(1)->set_kind("pebble"); },
                "debris[1].kind = \"pebble\": must name one of debris_kinds"},
        BadCase{"cluster off table", [](Scenario& s) { s.mutable_debris(0)->set_center_y_m(-0.3); },
                "debris[0].center = (0.075, -0.3): must lie on the table"},
        BadCase{"cluster count", [](Scenario& s) { s.mutable_debris(2)->set_count(-1); },
                "debris[2].count = -1: must be in [0, 5000]"},
        BadCase{"debris in all", [](Scenario& s) {
                  for (auto& c : *s.mutable_debris()) c.set_count(2000);
                }, "debris (all clusters) = 6000 bodies: must be at most 5000 debris bodies in all"},
        BadCase{"too many clusters", [](Scenario& s) {
                  for (int i = 0; i < 300; ++i) *s.add_debris() = s.debris(0);
                }, "debris (clusters) = 303: must be in [0, 256]"},
        BadCase{"unplaceable cluster", [](Scenario& s) {
                  // a 2 cm table and a spread of 1 m: 0.0064 % of the draws land on it
                  s.clear_stains();
                  s.mutable_grid()->set_rows(1);
                  s.mutable_grid()->set_cols(1);
                  s.mutable_grid()->set_cell_size_m(0.02);
                  s.mutable_mdp()->set_start_cell(0);
                  s.mutable_table()->set_size_x_m(0.02);
                  s.mutable_table()->set_size_y_m(0.02);
                  s.mutable_debris(0)->set_center_x_m(0.0);
                  s.mutable_debris(0)->set_center_y_m(0.0);
                  s.mutable_debris(0)->set_spread_m(1.0);
                }, "debris[0].spread_m = 1: puts 0.006366 % of the cluster's draws on the table: must be at least 0.1 %"},
        BadCase{"absolute urdf", [](Scenario& s) { s.mutable_arm()->set_urdf("/etc/passwd"); },
                "arm.urdf = \"/etc/passwd\": must be relative to the data directory"},
        BadCase{"urdf up", [](Scenario& s) { s.mutable_arm()->set_urdf("robots/../../x.urdf"); },
                "arm.urdf = \"robots/../../x.urdf\": must not contain \"..\""},
        BadCase{"empty urdf", [](Scenario& s) { s.mutable_arm()->set_urdf(""); }, "arm.urdf = \"\": must name a file"},
        BadCase{"pixels", [](Scenario& s) { s.mutable_grid_fidelity()->set_pixels_per_cell(0); },
                "grid_fidelity.pixels_per_cell = 0: must be in [1, 1000]"},
        BadCase{"noise", [](Scenario& s) { s.mutable_grid_fidelity()->set_observation_noise(0.7); },
                "grid_fidelity.observation_noise = 0.7: must be in [0, 0.5]"},
        BadCase{"transition rows", [](Scenario& s) {
                  s.mutable_grid_fidelity()->mutable_true_transition()->RemoveLast();
                }, "grid_fidelity.true_transition = 2 rows: must have mdp.num_classes = 3 rows"},
        BadCase{"transition sum", [](Scenario& s) {
                  s.mutable_grid_fidelity()->mutable_true_transition(2)->set_p(0, 0.5);
                }, "grid_fidelity.true_transition[2].p = entries summing to 0.7"},
        BadCase{"transition entry", [](Scenario& s) {
                  auto* row = s.mutable_grid_fidelity()->mutable_true_transition(0);
                  row->set_p(0, 1.5);
                  row->set_p(1, -0.5);
                }, "grid_fidelity.true_transition[0].p[1] = -0.5: must be in [0, 1]"},
        BadCase{"camera", [](Scenario& s) { s.mutable_camera()->set_width_px(8); },
                "camera.width_px = 8: must be in [16, 4096]"},
        BadCase{"blur", [](Scenario& s) { s.mutable_camera()->set_blur_sd_px(4); },
                "camera.blur_sd_px = 4: must be in [0, 3]"},
        BadCase{"sway", [](Scenario& s) { s.mutable_camera()->set_sway_deg(2.5); },
                "camera.sway_deg = 2.5: must be in [0, 2]"},
        BadCase{"gloss", [](Scenario& s) { s.mutable_table()->mutable_finish()->set_gloss(-0.1); },
                "table.finish.gloss = -0.1: must be in [0, 1]"},
        BadCase{"relief", [](Scenario& s) { s.mutable_table()->mutable_finish()->set_relief_size_m(0); },
                "table.finish.relief_size_m = 0: must be in [0.0005, 0.05]"},
        BadCase{"pile_height", [](Scenario& s) { s.mutable_table()->mutable_pile()->set_height_m(0.006); },
                "table.pile.height_m = 0.006: must be in [0, 0.005]"},
        BadCase{"pile_cap", [](Scenario& s) { s.mutable_table()->mutable_pile()->set_height_m(0.003); },
                "table.pile.radius_m = 0.002: must be at least table.pile.height_m = 0.003"},
        BadCase{"pile_under_mouth", [](Scenario& s) {
                  s.mutable_table()->mutable_pile()->set_height_m(0.004);
                  s.mutable_table()->mutable_pile()->set_radius_m(0.004);
                  s.mutable_vacuum()->set_working_height_m(0.004);
                }, "table.pile.height_m = 0.004: must be below vacuum.working_height_m = 0.004"},
        BadCase{"pile_bumps", [](Scenario& s) {
                  s.mutable_table()->mutable_pile()->set_height_m(0.001);
                  s.mutable_table()->mutable_pile()->set_spacing_m(0.002);
                }, "table.pile.spacing_m = 0.002 (42075 bumps on the 0.33 x 0.51 m table): must leave at most 20000 bumps"},
        BadCase{"light jitter", [](Scenario& s) { s.mutable_lighting()->set_direction_jitter_deg(90); },
                "lighting.direction_jitter_deg = 90: must be in [0, 45]"},
        BadCase{"light from below", [](Scenario& s) { s.mutable_lighting()->set_direction_z(-1); },
                "lighting.direction = (0.300000, 0.200000, -1.000000): must point up (z > 0)"},
        BadCase{"light nan", [](Scenario& s) { s.mutable_lighting()->set_ambient(std::nan("")); },
                "lighting.ambient = nan: must be in [0, 1]"},
        BadCase{"camera target", [](Scenario& s) {
                  auto* c = s.mutable_camera();
                  c->set_target_x_m(c->eye_x_m());
                  c->set_target_y_m(c->eye_y_m());
                  c->set_target_z_m(c->eye_z_m());
                }, "camera.target = the eye position: must be at least 1 mm from camera.eye"}),
    [](const ::testing::TestParamInfo<BadCase>& param_info) {
      std::string name = param_info.param.what;
      for (char& c : name) {
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      }
      return name;
    });

TEST(ScenarioTest, ReportsEveryErrorAtOnce) {
  Scenario s = LoadScenario("paper-env-1");
  s.mutable_grid()->set_rows(0);
  s.mutable_mdp()->set_alpha(-1);
  try {
    ValidateScenario(s);
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("invalid scenario 'paper-env-1':", 0), 0u) << m;
    EXPECT_NE(m.find("grid.rows = 0"), std::string::npos) << m;
    EXPECT_NE(m.find("mdp.alpha = -1"), std::string::npos) << m;
  }
}


// Data files a scenario names are read from the data directory only, without blocking, and the
// errors do not show where the server keeps its files.
class DataFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = std::filesystem::temp_directory_path() /
            ("cleanarena_data_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove_all(root_);
    std::filesystem::create_directories(root_ / "robots");
    std::ofstream(root_ / "robots" / "arm.urdf") << "<robot name='r'/>";
    setenv("CLEANARENA_DATA_DIR", root_.c_str(), 1);
  }
  void TearDown() override {
    unsetenv("CLEANARENA_DATA_DIR");
    std::filesystem::remove_all(root_);
  }
  std::string Error(const std::string& relative) {
    try {
      ReadDataFile(relative, "arm.urdf");
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.find(root_.string()), std::string::npos) << "reveals the data directory: " << m;
      return m;
    }
    ADD_FAILURE() << relative << " was read";
    return "";
  }
  std::filesystem::path root_;
};

TEST_F(DataFileTest, ReadsAShippedFileAndListsTheShippedRobots) {
  EXPECT_EQ(ReadDataFile("robots/arm.urdf", "arm.urdf"), "<robot name='r'/>");
  EXPECT_EQ(ShippedRobotFiles(), std::vector<std::string>{"robots/arm.urdf"});
}

TEST_F(DataFileTest, RefusesWhatIsNotARegularFileInsideTheDataDirectory) {
  EXPECT_THAT(Error("robots/none.urdf"), HasSubstr("arm.urdf = \"robots/none.urdf\": no such file in the data directory"));
  EXPECT_THAT(Error("robots"), HasSubstr("must be a regular file"));
  ASSERT_EQ(mkfifo((root_ / "robots" / "fifo.urdf").c_str(), 0600), 0);
  EXPECT_THAT(Error("robots/fifo.urdf"), HasSubstr("must be a regular file"));  // and did not block
  std::filesystem::create_symlink("/dev/zero", root_ / "robots" / "zero.urdf");
  EXPECT_THAT(Error("robots/zero.urdf"), HasSubstr("must stay inside the data directory"));
  std::filesystem::create_symlink("/etc/hostname", root_ / "robots" / "out.urdf");
  EXPECT_THAT(Error("robots/out.urdf"), HasSubstr("must stay inside the data directory"));
  std::ofstream(root_ / "robots" / "big.urdf") << std::string(kMaxDataFileBytes + 1, ' ');
  EXPECT_THAT(Error("robots/big.urdf"), HasSubstr("bytes: must be at most 1048576"));
  EXPECT_THAT(Error("/etc/hostname"), HasSubstr("must be relative to the data directory"));
  EXPECT_THAT(Error("robots/../../etc/hostname"), HasSubstr("must not contain"));
}

TEST(PlacementTest, AcceptanceIsTheNormalMassOverTheTable) {
  EXPECT_DOUBLE_EQ(PlacementAcceptance(0.0, 0.0, 0.0, 0.4, 0.6), 1.0);
  EXPECT_DOUBLE_EQ(PlacementAcceptance(0.3, 0.0, 0.0, 0.4, 0.6), 0.0);
  // centred, half-size = 1 sd per axis: (erf(1/√2))² = 0.6827²
  EXPECT_NEAR(PlacementAcceptance(0.0, 0.0, 0.1, 0.2, 0.2), std::pow(std::erf(1.0 / std::sqrt(2.0)), 2), 1e-12);
  // on the edge with a tiny spread: half of the draws per axis
  EXPECT_NEAR(PlacementAcceptance(0.2, 0.3, 1e-6, 0.4, 0.6), 0.25, 1e-9);
}

}  // namespace
}  // namespace cleanarena::core
