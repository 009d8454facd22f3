// Writes frame_fuzzer's seed corpus: frames the simulator renders at FrameScenario's camera,
// serialized as the RobotDriver's Frame (what a driver's Capture reply carries).
//   ninja -C build make_frame_corpus && build/bin/make_frame_corpus fuzz/corpus/frame
#include <cstdio>
#include <string>

#include "driver/proto_convert.h"
#include "env/core/atomic_file.h"
#include "env/robot/cleaning_motion.h"
#include "env/sim/sim_robot.h"
#include "fuzz/frame_scenario.h"

int main(int argc, char** argv) {
  using namespace cleanarena;
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  const core::Scenario s = fuzz::FrameScenario();
  sim::SimRobot robot(s);
  int written = 0;
  // epoch: frame_fuzzer's mode (odd: occluded)
  auto write = [&](const std::string& name, uint64_t epoch) {
    robot::RgbdFrame frame;
    if (!robot.Capture(frame).ok()) return false;
    v1::Frame m;
    driver::ToProto(frame, &m);
    m.set_epoch(epoch);
    core::WriteFileAtomically(dir + "/" + name, m.SerializeAsString());
    ++written;
    return true;
  };
  for (uint64_t seed : {0, 1}) {
    if (!robot.Reset(seed).ok() || !robot.Retract().ok()) return 1;
    write("retracted-seed" + std::to_string(seed), 0);
  }
  // the arm in view, over the table's middle (occluded mode's frames)
  robot::ToolPath path;
  robot::Waypoint w;
  w.p_BTool = robot.world().X_BT() * Eigen::Vector3d(0.0, 0.0, s.arm().approach_height_m());
  w.speed_mps = s.arm().travel_speed_mps();
  path.waypoints = {w};
  if (robot.Execute(path).ok()) write("arm-in-view", 1);
  std::printf("wrote %d frames to %s\n", written, dir.c_str());
  return written == 3 ? 0 : 1;
}
