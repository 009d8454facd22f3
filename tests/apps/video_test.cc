// Videos of recorded episodes: the file decodes (OpenCV's videoio over Debian's FFmpeg) to one
// frame per observation, of the camera's size where frames were recorded, and is not blank.

#include "apps/video.h"

#include <gtest/gtest.h>

#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "agents/coverage_agents.h"
#include "agents/episode.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "env/sim/sim_env.h"

namespace cleanarena::apps {
namespace {

namespace fs = std::filesystem;

struct Decoded {
  int frames = 0, width = 0, height = 0;
  double mean_of_last = 0.0;
};

Decoded Decode(const std::string& path) {
  cv::VideoCapture in(path, cv::CAP_FFMPEG);
  Decoded d;
  if (!in.isOpened()) return d;
  cv::Mat frame, last;
  while (in.read(frame)) {
    ++d.frames;
    last = frame.clone();
  }
  if (!last.empty()) {
    d.width = last.cols;
    d.height = last.rows;
    d.mean_of_last = cv::mean(last)[0] + cv::mean(last)[1] + cv::mean(last)[2];
    cv::imwrite(path + ".last.png", last);  // for whoever wants to look
  }
  return d;
}

TEST(VideoTest, AGridEpisodeIsItsCellStatesOneFramePerObservation) {
  const std::string dir = (fs::path(::testing::TempDir()) / "video_grid").string();
  fs::create_directories(dir);
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(12);
  env::GridEnv env(s);
  agents::Boustrophedon agent;
  record::EpisodeRecorder recorder(dir + "/ep.hdf5", record::EnvArgsJson("paper-env-1", "", "grid", "retract"));
  agents::RunEpisode(env, agent, 0, &recorder);
  const record::Trace t = record::ReadDemo(dir + "/ep.hdf5", "demo_0");
  const VideoResult v = WriteEpisodeVideo(t, dir + "/ep.mp4", 10);
  EXPECT_EQ(v.frames, static_cast<int>(t.steps()) + 1);
  const Decoded d = Decode(dir + "/ep.mp4");
  EXPECT_EQ(d.frames, v.frames);
  EXPECT_EQ(d.width, v.width);
  EXPECT_EQ(d.height, v.height);
  EXPECT_EQ(d.width % 2, 0);
  EXPECT_GT(d.mean_of_last, 60.0) << "not blank";
  EXPECT_FALSE(fs::exists(dir + "/ep.mp4.tmp")) << "written under a temporary name, then renamed";
}

TEST(VideoTest, APhysicsEpisodeShowsTheCameraFramesAtTheirSize) {
  const std::string dir = (fs::path(::testing::TempDir()) / "video_physics").string();
  fs::create_directories(dir);
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.mutable_mdp()->set_max_actions(2);
  auto env = sim::MakeSimCleaningEnv(s);
  agents::TransitionLearner agent;
  record::RecordOptions frames;
  frames.frames = true;
  record::EpisodeRecorder recorder(dir + "/ep.hdf5", record::EnvArgsJson("paper-env-1", "", "physics", "retract"), frames);
  agents::RunEpisode(*env, agent, 0, &recorder);
  const record::Trace t = record::ReadDemo(dir + "/ep.hdf5", "demo_0");
  ASSERT_FALSE(t.rgb.empty());
  const VideoResult v = WriteEpisodeVideo(t, dir + "/ep.mp4", 10);
  const Decoded d = Decode(dir + "/ep.mp4");
  EXPECT_EQ(d.frames, 3);
  EXPECT_EQ(d.width, s.camera().width_px());
  EXPECT_EQ(d.height, s.camera().height_px());
  EXPECT_GT(d.mean_of_last, 60.0) << "not blank";
  EXPECT_THROW(WriteEpisodeVideo(t, dir + "/bad.mp4", 0), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::apps
