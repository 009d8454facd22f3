// The Env base class's contract (env/core/env.h), exercised through GridEnv.
#include "env/core/env.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "env/core/errors.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace cleanarena::core {
namespace {

using env::GridEnv;

TEST(EnvTest, StepBeforeResetFails) {
  GridEnv env(LoadScenario("paper-env-1"));
  try {
    env.Step({0});
    FAIL();
  } catch (const FailedPrecondition& e) {
    EXPECT_STREQ(e.what(), "Step() before Reset(): call Reset() first");
  }
}

TEST(EnvTest, ActionOutOfRangeNamesTheField) {
  GridEnv env(LoadScenario("paper-env-1"));
  env.Reset(0);
  try {
    env.Step({136});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "action.index = 136: must be in [0, 135] (135 = STOP)");
  }
  EXPECT_THROW(env.Step({-1}), std::invalid_argument);
  EXPECT_TRUE(env.episode_running()) << "a rejected action must not end the episode";
  EXPECT_EQ(env.last().info.actions_taken, 0);
}

TEST(EnvTest, StopTerminatesAndStepAfterTheEndFails) {
  GridEnv env(LoadScenario("paper-env-1"));
  env.Reset(0);
  env.Step({4});
  const std::vector<float> before = env.last().observation.class_probs;
  const StepResult& r = env.Step({env.spec().stop_action()});
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.reward, 0.0);
  EXPECT_EQ(r.info.acted_cell, -1);
  EXPECT_EQ(r.info.travel_m, 0.0);
  EXPECT_EQ(r.info.actions_taken, 2);
  EXPECT_EQ(r.observation.class_probs, before);
  EXPECT_EQ(r.observation.tool_cell, 4);
  EXPECT_FALSE(env.episode_running());
  try {
    env.Step({0});
    FAIL();
  } catch (const FailedPrecondition& e) {
    EXPECT_NE(std::string(e.what()).find("after the episode ended"), std::string::npos);
  }
  // a new episode starts cleanly
  const StepResult& again = env.Reset(1);
  EXPECT_FALSE(again.done());
  EXPECT_EQ(again.info.actions_taken, 0);
  EXPECT_TRUE(env.episode_running());
}

TEST(EnvTest, TruncatesAtMaxActions) {
  Scenario s = LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(3);
  GridEnv env(s);
  env.Reset(0);
  EXPECT_FALSE(env.Step({1}).done());
  EXPECT_FALSE(env.Step({2}).done());
  const StepResult& r = env.Step({3});
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_THROW(env.Step({4}), FailedPrecondition);
}

TEST(EnvTest, StopOnTheLastAllowedActionIsTerminationNotTruncation) {
  Scenario s = LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(2);
  GridEnv env(s);
  env.Reset(0);
  env.Step({1});
  const StepResult& r = env.Step({env.spec().stop_action()});
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
}

}  // namespace
}  // namespace cleanarena::core
