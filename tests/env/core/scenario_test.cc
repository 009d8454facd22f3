#include "env/core/scenario.h"

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

namespace cleanarena::core {
namespace {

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
                "debris[2].count = -1: must be in [0, 10000]"},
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

}  // namespace
}  // namespace cleanarena::core
