#pragma once

/// The scenario frame_fuzzer runs its frames through: paper-env-1 with an 80 × 60 camera, so
/// that a frame is 34 kB and a fuzzer mutates a whole one quickly (the perception sees the
/// whole table at that size).

#include "env/core/scenario.h"

namespace cleanarena::fuzz {

inline core::Scenario FrameScenario() {
  core::Scenario s = core::LoadScenario("paper-env-1");
  s.set_name("fuzz-frame");
  s.mutable_camera()->set_width_px(80);
  s.mutable_camera()->set_height_px(60);
  return s;
}

}  // namespace cleanarena::fuzz
