#include "record/replay.h"

#include <chrono>
#include <cstring>
#include <exception>
#include <sstream>
#include <vector>

namespace cleanarena::record {
namespace {

// The row of `all` (rows of `width`) that step `t` recorded, against the env's values.
template <typename T>
bool RowDiffers(const std::vector<T>& all, size_t t, const std::vector<T>& now, std::string& detail) {
  const size_t width = now.size();
  if (all.size() < (t + 1) * width) {
    detail = "the record has fewer values";
    return true;
  }
  const T* rec = &all[t * width];
  if (width == 0 || std::memcmp(rec, now.data(), width * sizeof(T)) == 0) return false;
  for (size_t i = 0; i < width; ++i) {
    if (std::memcmp(&rec[i], &now[i], sizeof(T)) != 0) {
      std::ostringstream s;
      s.precision(17);
      s << "element " << i << ": recorded " << +rec[i] << ", replayed " << +now[i];
      detail = s.str();
      break;
    }
  }
  return true;
}

template <typename T>
bool ValueDiffers(T recorded, T replayed, std::string& detail) {
  if (std::memcmp(&recorded, &replayed, sizeof(T)) == 0) return false;
  std::ostringstream s;
  s.precision(17);
  s << "recorded " << +recorded << ", replayed " << +replayed;
  detail = s.str();
  return true;
}

}  // namespace

ReplayResult Replay(core::Env& env, const Trace& trace) {
  ReplayResult out;
  out.states_compared = trace.has_state && env.StateHash().has_value();
  const int n = env.spec().num_cells(), k = env.spec().num_classes;
  if (n != trace.n || k != trace.k) {
    out.step = 0;
    out.field = "spec";
    out.detail = "recorded " + std::to_string(trace.n) + " cells x " + std::to_string(trace.k) + " classes, the env has " +
                 std::to_string(n) + " x " + std::to_string(k);
    return out;
  }
  auto differs = [&](size_t t, const core::StepResult& r) {
    std::string d;
    auto at = [&](const char* field) {
      out.step = static_cast<int>(t);
      out.field = field;
      out.detail = d;
      return true;
    };
    if (RowDiffers(trace.class_probs, t, r.observation.class_probs, d)) return at("obs/class_probs");
    if (RowDiffers(trace.observed, t, r.observation.observed, d)) return at("obs/observed");
    if (ValueDiffers(trace.tool_cell[t], r.observation.tool_cell, d)) return at("obs/tool_cell");
    if (RowDiffers(trace.action_mask, t, r.info.action_mask, d)) return at("obs/action_mask");
    if (!trace.rgb.empty()) {
      if (RowDiffers(trace.rgb, t, r.observation.rgb.data, d)) return at("obs/rgb");
      if (!trace.depth.empty() && RowDiffers(trace.depth, t, r.observation.depth.data, d)) return at("obs/depth");
    }
    if (out.states_compared && ValueDiffers(trace.state[t], *env.StateHash(), d)) return at("states");
    if (trace.has_truth && r.info.privileged.available && ValueDiffers(trace.dirt_fraction[t], r.info.privileged.dirt_fraction, d)) {
      return at("info/dirt_fraction");
    }
    if (t == 0) return false;
    const size_t s = t - 1;  // the step that led here
    if (ValueDiffers(trace.rewards[s], r.reward, d)) return at("rewards");
    if (ValueDiffers<uint8_t>(trace.terminated[s], r.terminated, d)) return at("terminated");
    if (ValueDiffers<uint8_t>(trace.truncated[s], r.truncated, d)) return at("truncated");
    if (ValueDiffers(trace.acted_cell[s], r.info.acted_cell, d)) return at("info/acted_cell");
    if (RowDiffers(trace.cell_transitions, s, r.info.cell_transitions, d)) return at("info/cell_transitions");
    if (ValueDiffers(trace.changed_fraction[s], r.info.changed_fraction, d)) return at("info/changed_fraction");
    if (ValueDiffers(trace.travel_m[s], r.info.travel_m, d)) return at("info/travel_m");
    if (ValueDiffers(trace.action_seconds[s], r.info.action_seconds, d)) return at("info/action_seconds");
    return false;
  };
  if (differs(0, env.Reset(trace.seed))) return out;
  const auto start = std::chrono::steady_clock::now();
  struct Clock {  // the steps' time, however the loop ends
    ReplayResult& out;
    std::chrono::steady_clock::time_point start;
    ~Clock() { out.step_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  } clock{out, start};
  for (size_t t = 0; t < trace.steps(); ++t) {
    if (!env.episode_running()) {
      out.step = static_cast<int>(t);
      out.field = "dones";
      out.detail = "the replayed episode ended before the recorded one";
      return out;
    }
    const core::StepResult* r = nullptr;
    try {
      r = &env.Step({trace.actions[t]});
    } catch (const std::exception& e) {
      out.step = static_cast<int>(t + 1);
      out.field = "actions";
      out.detail = std::string("the replayed env refused action ") + std::to_string(trace.actions[t]) + ": " + e.what();
      return out;
    }
    ++out.steps;
    if (differs(t + 1, *r)) return out;
  }
  if (env.episode_running()) {
    out.step = static_cast<int>(trace.steps());
    out.field = "dones";
    out.detail = "the recorded episode ended, the replayed one did not";
    return out;
  }
  out.equal = true;
  return out;
}

}  // namespace cleanarena::record
