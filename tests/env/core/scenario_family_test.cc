#include "env/core/scenario_family.h"

#include <gtest/gtest.h>

#include <google/protobuf/util/message_differencer.h>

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

}  // namespace
}  // namespace cleanarena::core
