#include "env/core/scenario_family.h"

#include <gtest/gtest.h>

#include <google/protobuf/text_format.h>
#include <google/protobuf/util/message_differencer.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <string>

namespace cleanarena::core {
namespace {

TEST(ScenarioFamilyTest, AGeneratedTableIsValidDeterministicAndItsOwn) {
  const Scenario base = LoadScenario("paper-env-1");
  const Scenario a = GenerateTable(base, 7), again = GenerateTable(base, 7), other = GenerateTable(base, 8);
  EXPECT_EQ(a.name(), "paper-env-1-gen-7");
  EXPECT_NO_THROW(ValidateScenario(a));
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(a, again)) << "the same seed, the same table";
  EXPECT_FALSE(google::protobuf::util::MessageDifferencer::Equivalent(a, other));
  // the base's geometry, drawn debris and grid outcome
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(a.grid(), base.grid()));
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(a.table(), base.table()));
  EXPECT_EQ(a.stains_size(), base.stains_size());
  EXPECT_GE(a.debris_size(), 2);
  EXPECT_LE(a.debris_size(), 4);
  const double scale = a.debris_kinds(0).size_x_m() / base.debris_kinds(0).size_x_m();
  EXPECT_GE(scale, 0.45);
  EXPECT_LE(scale, 1.5);
  const auto& row = a.grid_fidelity().true_transition(2);
  double sum = 0.0;
  for (double p : row.p()) sum += p;
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_GE(row.p(2), 0.05);
  EXPECT_LE(row.p(2), 0.25);
  EXPECT_LE(a.grid_fidelity().observation_noise(), 0.03);
}

TEST(ScenarioFamilyTest, ABaseWithoutDebrisKindsIsRefused) {
  Scenario bare = LoadScenario("paper-env-1");
  bare.clear_debris();
  bare.clear_debris_kinds();
  EXPECT_THROW(GenerateTable(bare, 1), std::invalid_argument);
}

// CIE L*a*b* of an sRGB colour (the family draws in L*a*b*; this checks what it wrote)
std::array<double, 3> Lab(const v1::Color& c) {
  const auto lin = [](double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); };
  const double R = lin(c.r()), G = lin(c.g()), B = lin(c.b());
  const double X = (0.4124 * R + 0.3576 * G + 0.1805 * B) / 0.95047, Y = 0.2126 * R + 0.7152 * G + 0.0722 * B,
               Z = (0.0193 * R + 0.1192 * G + 0.9505 * B) / 1.08883;
  const auto f = [](double t) { return t > 216.0 / 24389.0 ? std::cbrt(t) : t * 24389.0 / 27.0 / 116.0 + 16.0 / 116.0; };
  return {116.0 * f(Y) - 16.0, 500.0 * (f(X) - f(Y)), 200.0 * (f(Y) - f(Z))};
}

void ExpectWithin(double value, const v1::Interval& i, const std::string& what) {
  EXPECT_GE(value, i.min() - 1e-9) << what;
  EXPECT_LE(value, i.max() + 1e-9) << what;
}

TEST(ScenarioFamilyTest, ShippedFamiliesLoadAndEverySplitDrawsValidScenarios) {
  const std::vector<std::string> names = ListFamilies();
  ASSERT_FALSE(names.empty());
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    const Family f = LoadFamily(name);
    EXPECT_EQ(f.name(), name);
    for (const Split split : {Split::kTrain, Split::kTest}) {
      const SeedRange seeds = SplitSeeds(f, split);
      for (uint64_t i = 0; i < 30; ++i) {
        const Scenario s = GenerateFromFamily(f, seeds.first + i);
        EXPECT_EQ(s.name(), name + "-" + std::to_string(seeds.first + i));
        EXPECT_NO_THROW(ValidateScenario(s));
      }
    }
  }
}

TEST(ScenarioFamilyTest, TheSplitsAreFixedDisjointAndNamed) {
  const Family f = LoadFamily("paper-tables");
  const SeedRange train = SplitSeeds(f, Split::kTrain), test = SplitSeeds(f, Split::kTest);
  EXPECT_EQ(train.first, 0u);
  EXPECT_EQ(train.count, 800u);
  EXPECT_EQ(test.first, 800u);
  EXPECT_EQ(test.count, 200u);
  EXPECT_EQ(ParseSplit("train"), Split::kTrain);
  EXPECT_EQ(ParseSplit("test"), Split::kTest);
  try {
    ParseSplit("validation");
    ADD_FAILURE() << "an unknown split was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "split = \"validation\": must be train or test");
  }
  try {
    GenerateFromFamily(f, 1000);
    ADD_FAILURE() << "a seed outside both splits was drawn";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("seed = 1000: must be in [0, 1000)"), std::string::npos) << e.what();
  }
}

TEST(ScenarioFamilyTest, TheSameSeedDrawsTheSameScenarioAndOthersDiffer) {
  const Family f = LoadFamily("paper-tables");
  const Scenario a = GenerateFromFamily(f, 801), again = GenerateFromFamily(f, 801), other = GenerateFromFamily(f, 802);
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(a, again));
  EXPECT_FALSE(google::protobuf::util::MessageDifferencer::Equivalent(a.table(), other.table()));
  // another family with the same ranges draws other scenarios from the same seed
  Family renamed = f;
  renamed.set_name("paper-tables-2");
  EXPECT_FALSE(google::protobuf::util::MessageDifferencer::Equivalent(GenerateFromFamily(renamed, 801).table(), a.table()));
}

// What a family varies stays in its intervals, and covers them: the table and its grid of
// whole cells, colours at least min_color_distance apart with inversions of the usual order
// (stains darker than the dirt, dirt lighter than the table), stains, debris and the surface.
TEST(ScenarioFamilyTest, DrawsStayInTheirIntervalsAndCoverThem) {
  const Family f = LoadFamily("paper-tables");
  const Scenario base = LoadScenario(f.base());
  int stain_darker_than_dirt = 0, dirt_lighter_than_table = 0;
  std::set<int> stain_counts;
  double smallest_scale = 10, largest_scale = 0, smallest_noise = 64, largest_noise = 0;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    const Scenario s = GenerateFromFamily(f, seed);
    const std::string at = "seed " + std::to_string(seed);
    ExpectWithin(s.table().size_x_m(), f.table_size_x_m(), at + " size x");
    ExpectWithin(s.table().size_y_m(), f.table_size_y_m(), at + " size y");
    ExpectWithin(s.table().pose().yaw_deg(), f.table_yaw_deg(), at + " yaw");
    EXPECT_LE(s.grid().cols() * s.grid().cell_size_m(), s.table().size_x_m() + 1e-9) << at;
    EXPECT_GT((s.grid().cols() + 1) * s.grid().cell_size_m(), s.table().size_x_m()) << at << ": as many whole cells as fit";
    EXPECT_DOUBLE_EQ(s.camera().target_x_m(), s.table().pose().x_m()) << at << ": the camera looks at the table";
    const int k = s.mdp().num_classes();
    std::vector<std::array<double, 3>> lab;
    for (int c = 0; c < k; ++c) lab.push_back(Lab(s.classes(c).color()));
    for (int a = 0; a < k; ++a) {
      for (int b = a + 1; b < k; ++b) {
        EXPECT_GE(std::hypot(lab[a][0] - lab[b][0], lab[a][1] - lab[b][1], lab[a][2] - lab[b][2]), f.min_color_distance() - 0.5)
            << at << " classes " << a << ", " << b;
      }
    }
    EXPECT_NEAR(lab[0][0], std::clamp(lab[0][0], f.table_lightness().min() - 0.5, f.table_lightness().max() + 0.5), 1e-9) << at;
    stain_darker_than_dirt += lab[1][0] < lab[2][0];
    dirt_lighter_than_table += lab[2][0] > lab[0][0];
    stain_counts.insert(s.stains_size());
    ExpectWithin(s.stains_size(), f.stains(), at + " stains");
    for (const auto& stain : s.stains()) EXPECT_EQ(stain.surface_class(), 1) << at;
    const double scale = s.debris_kinds(0).size_x_m() / base.debris_kinds(0).size_x_m();
    smallest_scale = std::min(smallest_scale, scale), largest_scale = std::max(largest_scale, scale);
    ExpectWithin(scale, f.debris_scale(), at + " debris scale");
    EXPECT_NEAR(s.debris_kinds(0).mass_kg(), base.debris_kinds(0).mass_kg() * scale * scale, 1e-12) << at;
    ExpectWithin(s.debris_kinds(0).material().adhesion_n(), f.debris_adhesion_n(), at + " adhesion");
    ExpectWithin(s.debris_size(), f.clusters(), at + " clusters");
    for (const auto& d : s.debris()) {
      ExpectWithin(d.spread_m(), f.cluster_spread_m(), at + " spread");
      EXPECT_LE(std::abs(d.center_x_m()), 0.5 * s.grid().cols() * s.grid().cell_size_m()) << at << ": a cluster on the grid";
    }
    ExpectWithin(s.table().material().friction(), f.table_friction(), at + " friction");
    ExpectWithin(s.grid_fidelity().observation_noise(), f.observation_noise(), at + " noise");
    ExpectWithin(s.camera().pixel_noise(), f.camera_pixel_noise(), at + " camera noise");
    smallest_noise = std::min(smallest_noise, s.camera().pixel_noise()), largest_noise = std::max(largest_noise, s.camera().pixel_noise());
    ExpectWithin(s.grid_fidelity().true_transition(2).p(2), f.grid_stay(), at + " grid stay");
    double row = 0.0;
    for (double p : s.grid_fidelity().true_transition(2).p()) row += p;
    EXPECT_NEAR(row, 1.0, 1e-12) << at;
  }
  EXPECT_GT(stain_darker_than_dirt, 10);
  EXPECT_GT(dirt_lighter_than_table, 2);
  EXPECT_GE(stain_counts.size(), 5u) << "every count of stains drawn";
  EXPECT_LT(smallest_scale, 0.7);
  EXPECT_GT(largest_scale, 1.3);
  EXPECT_LT(smallest_noise, 2.0);
  EXPECT_GT(largest_noise, 15.0);
}

TEST(ScenarioFamilyTest, ABadFamilyIsRefusedNamingEachField) {
  const Family good = LoadFamily("paper-tables");
  auto refused = [](const Family& f) {
    try {
      ValidateFamily(f);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  Family f = good;
  f.mutable_table_size_x_m()->set_min(0.5);  // above its max
  f.mutable_debris_adhesion_n()->set_max(3.0);
  f.mutable_camera_pixel_noise()->set_max(80.0);
  f.clear_test_seeds();
  f.set_test_seeds(0);
  f.set_base("no-such-table");
  const std::string why = refused(f);
  EXPECT_NE(why.find("table_size_x_m = [0.5, 0.36]: min must be <= max"), std::string::npos) << why;
  EXPECT_NE(why.find("debris_adhesion_n = [0, 3]: must lie in [0, 1]"), std::string::npos) << why;
  EXPECT_NE(why.find("camera_pixel_noise = [1, 80]: must lie in [0, 64]"), std::string::npos) << why;
  EXPECT_NE(why.find("test_seeds = 0: must be in [1, 1000000]"), std::string::npos) << why;
  EXPECT_NE(why.find("base = \"no-such-table\": no such scenario"), std::string::npos) << why;
  f = good;
  f.set_name("../etc");
  EXPECT_NE(refused(f).find("name = \"../etc\": must be 1-64 characters"), std::string::npos);
  f = good;
  f.mutable_chroma()->clear_max();
  EXPECT_NE(refused(f).find("chroma must give both min and max"), std::string::npos);
  // ranges that make tables no one can tell apart are refused when the family is loaded
  f = good;
  f.mutable_table_lightness()->set_min(50), f.mutable_table_lightness()->set_max(50);
  f.mutable_stain_lightness()->set_min(50), f.mutable_stain_lightness()->set_max(50);
  f.mutable_dirt_lightness()->set_min(50), f.mutable_dirt_lightness()->set_max(50);
  f.mutable_chroma()->set_min(0), f.mutable_chroma()->set_max(0);
  EXPECT_NE(refused(f).find("cannot draw 3 colours min_color_distance = 40 apart"), std::string::npos) << refused(f);
  std::string text;
  google::protobuf::TextFormat::PrintToString(good, &text);
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(ParseFamily(text, "test"), good));
  EXPECT_THROW(ParseFamily("name: \"x\" table_size_x_m { min: oops }", "test"), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::core
