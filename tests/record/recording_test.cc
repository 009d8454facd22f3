// Recording and verified replay (docs/recording.md): what is written is what happened, it reads
// back exactly, a replay of it is bit-equal on GridEnv and on the physics env, and the first
// divergence is named.

#include "record/recording.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/random_agent.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "env/sim/sim_env.h"
#include "record/replay.h"

namespace cleanarena::record {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("recording_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir / "episodes");
  return dir.string();
}

core::Scenario Grid(int max_actions = 40) {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(max_actions);
  return s;
}

// Runs one episode of `agent` on `env`, recorded into `path`.
agents::EpisodeRecord RecordOne(core::Env& env, agents::Agent& agent, uint64_t seed, const std::string& path,
                                RecordOptions options = {}) {
  EpisodeRecorder recorder(path, EnvArgsJson(env.spec().scenario, "", env.spec().fidelity, "retract"), options);
  return agents::RunEpisode(env, agent, seed, &recorder);
}

TEST(RecordingTest, WhatIsReadBackIsWhatTheEpisodeDid) {
  const std::string dir = TempDir("read_back");
  env::GridEnv env(Grid());
  agents::TransitionLearner learner;
  const std::string path = EpisodePath(dir, "paper-env-1", "transition-learner", 4);
  EpisodeRecorder recorder(path, EnvArgsJson("paper-env-1", "", "grid", "retract"));
  const agents::EpisodeRecord record = agents::RunEpisode(env, learner, 4, &recorder);
  const Trace& written = recorder.trace();
  ASSERT_TRUE(fs::exists(path));
  const Recording rec = OpenRecording(path);
  ASSERT_EQ(rec.demos, std::vector<std::string>{"demo_0"});
  const Trace t = ReadDemo(path, "demo_0");
  EXPECT_EQ(t.actions, record.actions);
  EXPECT_EQ(t.dirt_fraction, record.dirt_fraction);
  EXPECT_EQ(t.seed, 4u);
  EXPECT_EQ(t.agent, "transition-learner");
  EXPECT_EQ(t.n, 135);
  EXPECT_EQ(t.k, 3);
  EXPECT_EQ(t.class_probs, written.class_probs);
  EXPECT_EQ(t.observed, written.observed);
  EXPECT_EQ(t.tool_cell, written.tool_cell);
  EXPECT_EQ(t.action_mask, written.action_mask);
  EXPECT_EQ(t.state, written.state);
  EXPECT_EQ(t.rewards, written.rewards);
  EXPECT_EQ(t.cell_transitions, written.cell_transitions);
  EXPECT_EQ(t.terminated.back(), record.stopped);
  EXPECT_EQ(t.truncated.back(), record.truncated);
  EXPECT_TRUE(t.has_state);
  double reward = 0.0;
  for (double r : t.rewards) reward += r;
  EXPECT_DOUBLE_EQ(reward, record.total_reward);
  // the observations are the env's: the last is what the episode ended on
  const size_t n = 135 * 3;
  EXPECT_TRUE(std::equal(env.last().observation.class_probs.begin(), env.last().observation.class_probs.end(),
                         t.class_probs.end() - static_cast<ptrdiff_t>(n)));
}

TEST(RecordingTest, AGridEpisodeReplaysBitEqualAndAChangedActionDivergesThere) {
  const std::string dir = TempDir("grid_replay");
  env::GridEnv env(Grid());
  agents::RandomAgent random;
  const std::string path = EpisodePath(dir, "paper-env-1", "random", 2);
  RecordOne(env, random, 2, path);
  Trace t = ReadDemo(path, "demo_0");
  env::GridEnv fresh(Grid());
  const ReplayResult same = Replay(fresh, t);
  EXPECT_TRUE(same.equal) << same.field << ": " << same.detail;
  EXPECT_TRUE(same.states_compared);
  EXPECT_EQ(same.steps, t.steps());
  // another allowed cell at step 5: the observation after it differs
  ASSERT_GT(t.steps(), 6u);
  const size_t mask_row = 5 * 136;
  for (int c = 0; c < 135; ++c) {
    if (c != t.actions[5] && t.action_mask[mask_row + static_cast<size_t>(c)]) {
      t.actions[5] = c;
      break;
    }
  }
  const ReplayResult changed = Replay(fresh, t);
  EXPECT_FALSE(changed.equal);
  EXPECT_EQ(changed.step, 6) << "the observation after action 5";
  // another seed: the first observation already differs
  t = ReadDemo(path, "demo_0");
  t.seed = 3;
  const ReplayResult other = Replay(fresh, t);
  EXPECT_FALSE(other.equal);
  EXPECT_EQ(other.step, 0);
  // a record whose state fingerprint was changed: the states field is named
  t = ReadDemo(path, "demo_0");
  t.state[4] ^= 1;
  const ReplayResult state = Replay(fresh, t);
  EXPECT_EQ(state.step, 4);
  EXPECT_EQ(state.field, "states");
}

TEST(RecordingTest, ThePhysicsEnvReplaysBitEqualWithItsFrames) {
  const std::string dir = TempDir("physics_replay");
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(3);
  for (auto mode : {env::ObservationMode::kRetract, env::ObservationMode::kOccluded}) {
    auto env = sim::MakeSimCleaningEnv(s, mode);
    agents::TransitionLearner learner;
    const std::string path = dir + "/physics_" + std::to_string(static_cast<int>(mode)) + ".hdf5";
    RecordOptions frames;
    frames.frames = true;
    RecordOne(*env, learner, 1, path, frames);
    const Trace t = ReadDemo(path, "demo_0");
    EXPECT_EQ(t.steps(), 3u);
    EXPECT_TRUE(t.has_state);
    EXPECT_EQ(t.frame_w, s.camera().width_px());
    EXPECT_EQ(t.frame_h, s.camera().height_px());
    EXPECT_EQ(t.rgb.size(), 4u * static_cast<size_t>(t.frame_w * t.frame_h) * 3) << "the frames of all 4 observations";
    auto fresh = sim::MakeSimCleaningEnv(s, mode);
    const ReplayResult r = Replay(*fresh, t);
    EXPECT_TRUE(r.equal) << "mode " << static_cast<int>(mode) << ": step " << r.step << " " << r.field << ": " << r.detail;
    EXPECT_TRUE(r.states_compared);
  }
}

TEST(RecordingTest, TheDatasetHoldsEveryEpisodeFileInOrderAndIgnoresTornOnes) {
  const std::string dir = TempDir("assemble");
  env::GridEnv env(Grid(10));
  for (uint64_t seed : {9u, 3u}) {
    agents::Boustrophedon b;
    RecordOne(env, b, seed, EpisodePath(dir, "paper-env-1", "boustrophedon", seed));
  }
  // what a crash mid-write leaves: a temporary file, never renamed
  std::ofstream(dir + "/episodes/paper-env-1__boustrophedon__5.hdf5.tmp.123.0") << "torn";
  EXPECT_EQ(AssembleDataset(dir), 2);
  const Recording rec = OpenRecording(dir + "/dataset.hdf5");
  ASSERT_EQ(rec.demos.size(), 2u);
  EXPECT_EQ(ReadDemo(dir + "/dataset.hdf5", "demo_0").seed, 3u) << "ordered by seed";
  EXPECT_EQ(ReadDemo(dir + "/dataset.hdf5", "demo_1").seed, 9u);
}

TEST(RecordingTest, AFileThatIsNotARecordingIsRefusedByName) {
  const std::string dir = TempDir("bad");
  const std::string text = dir + "/not.hdf5";
  std::ofstream(text) << "not hdf5";
  try {
    OpenRecording(text);
    FAIL() << "opened a text file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not.hdf5 is not an HDF5 file"), std::string::npos) << e.what();
  }
  // an HDF5 file cut short
  env::GridEnv env(Grid(10));
  agents::Boustrophedon b;
  const std::string good = dir + "/good.hdf5";
  RecordOne(env, b, 0, good);
  const auto size = fs::file_size(good);
  fs::copy_file(good, dir + "/cut.hdf5");
  fs::resize_file(dir + "/cut.hdf5", size / 2);
  EXPECT_THROW(ReadDemo(dir + "/cut.hdf5", "demo_0"), std::runtime_error);
  EXPECT_THROW(ReadDemo(good, "demo_7"), std::runtime_error) << "no such demo";
}

}  // namespace
}  // namespace cleanarena::record
