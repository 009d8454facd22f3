// Fuzz target: camera frames from outside (a RobotDriver's Capture reply, bytes off the wire)
// through the driver's frame check (driver::FromProto) and, when it passes, everything
// CleaningEnv does with a frame: its own frame check, table detection, the colour classes, the
// grid's perception and the steps' transitions, in either observation mode. Any input must end
// in a documented failure (a fault status, RobotFault, FailedPrecondition,
// std::invalid_argument) or in steps; a crash, a sanitizer report, a hang or a leak is a
// finding (docs/robot-driver.md).
//   scripts/dev fuzz [seconds]   libFuzzer, clang 14, ASan + UBSan
//   ctest -R fuzz.               replays fuzz/corpus/frame (any compiler)
// The input is a serialized cleanarena.v1.Frame; the seeds are frames the simulator renders
// at the fuzz scenario's small camera (fuzz/make_frame_corpus.cc), the arm-in-view one with an
// odd epoch.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "driver/proto_convert.h"
#include "env/cleaning_env.h"
#include "env/core/errors.h"
#include "fuzz/frame_scenario.h"

namespace {

using cleanarena::robot::ExecStatus;

// A robot whose camera shows the fuzzed frame; its motions succeed.
class FrameRobot final : public cleanarena::robot::Robot {
 public:
  explicit FrameRobot(const cleanarena::v1::Frame& frame) : frame_(frame) {}
  ExecStatus Reset(uint64_t) override { return {}; }
  ExecStatus Capture(cleanarena::robot::RgbdFrame& frame) override {
    ExecStatus st;
    if (std::string why = cleanarena::driver::FromProto(frame_, frame); !why.empty()) {
      st.code = ExecStatus::Code::kFault;
      st.message = "capture: " + why;
    }
    return st;
  }
  ExecStatus Execute(const cleanarena::robot::ToolPath& path) override {
    ExecStatus st;
    st.waypoints_done = static_cast<int>(path.waypoints.size());
    return st;
  }
  ExecStatus Retract() override { return {}; }
  void Stop() override {}
  ExecStatus ClearStop() override { return {}; }
  cleanarena::robot::RobotStatus Status() const override { return {}; }

 private:
  const cleanarena::v1::Frame& frame_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cleanarena::v1::Frame frame;
  if (!frame.ParseFromArray(data, static_cast<int>(size))) return 0;
  // bounded work per input: FromProto refuses frames over 8192 a side, the env any other size
  // than its camera's; a huge declared size with small buffers is refused before any pixel
  static const cleanarena::core::Scenario scenario = cleanarena::fuzz::FrameScenario();
  // one observation mode per input (an episode's perception is most of an input's cost): the
  // frame's epoch picks it (odd: occluded), a field mutations reach like any other
  const auto mode = frame.epoch() % 2 ? cleanarena::env::ObservationMode::kOccluded : cleanarena::env::ObservationMode::kRetract;
  try {
    cleanarena::env::CleaningEnv env(scenario, std::make_unique<FrameRobot>(frame), mode);
    env.Reset(1);
    for (int i = 0; i < 3 && env.episode_running(); ++i) env.Step({(i * 31 + 4) % env.spec().num_cells()});
  } catch (const cleanarena::env::RobotFault&) {
  } catch (const cleanarena::core::FailedPrecondition&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
