#include "env/core/spec.h"

#include <gtest/gtest.h>

#include <cmath>

#include "env/core/step.h"

namespace cleanarena::core {
namespace {

TEST(SpecTest, MakeSpecShapesAndBounds) {
  const Spec spec = MakeSpec("s", "grid", CellGrid(15, 9, 0.03), 3, 200, 0.5);
  EXPECT_EQ(spec.action.n, 136);
  EXPECT_EQ(spec.stop_action(), 135);
  EXPECT_EQ(spec.class_probs.shape, (std::vector<int64_t>{135, 3}));
  EXPECT_EQ(spec.class_probs.dtype, DType::kFloat32);
  EXPECT_EQ(spec.tool_cell.high, 134.0);
  EXPECT_EQ(spec.observed.num_elements(), 135);
  EXPECT_DOUBLE_EQ(spec.reward_high, 0.5);
  EXPECT_NEAR(spec.reward_low, -0.5 * std::hypot(0.24, 0.42), 1e-12);
  EXPECT_EQ(DTypeName(DType::kUInt8), "uint8");
  EXPECT_EQ(DTypeSize(DType::kFloat64), 8);
}

TEST(SpecTest, CheckObservationFindsEachViolation) {
  const Spec spec = MakeSpec("s", "grid", CellGrid(2, 2, 0.03), 2, 10, 0.5);
  Observation obs;
  obs.class_probs = {1, 0, 0.5f, 0.5f, 0, 1, 0.25f, 0.75f};
  obs.observed = {1, 1, 0, 1};
  obs.tool_cell = 3;
  EXPECT_EQ(CheckObservation(spec, obs), "");

  Observation bad = obs;
  bad.class_probs[2] = 0.6f;
  EXPECT_EQ(CheckObservation(spec, bad), "class_probs[1] sums to 1.1, not 1");
  bad = obs;
  bad.class_probs[0] = 1.5f;
  EXPECT_NE(CheckObservation(spec, bad).find("class_probs[0][0] = 1.5 outside"), std::string::npos);
  bad = obs;
  bad.tool_cell = 4;
  EXPECT_EQ(CheckObservation(spec, bad), "tool_cell = 4 outside [0, 3]");
  bad = obs;
  bad.observed[1] = 2;
  EXPECT_EQ(CheckObservation(spec, bad), "observed[1] = 2 outside [0, 1]");
  bad = obs;
  bad.class_probs.pop_back();
  EXPECT_EQ(CheckObservation(spec, bad), "class_probs has 7 elements, spec says 8");
}

}  // namespace
}  // namespace cleanarena::core
