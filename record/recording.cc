#include "record/recording.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <tuple>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "env/core/check.h"
#include "record/hdf5.h"

namespace cleanarena::record {
namespace fs = std::filesystem;
namespace {

constexpr const char* kVersion = "0.1.0";  // the project's (CMakeLists.txt)

// The CPU this ran on: its model and its feature flags (replay is bit-equal only for the same
// binary on the same features).
nlohmann::json CpuJson() {
  nlohmann::json cpu = {{"model", ""}, {"flags", ""}};
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string key = line.substr(0, colon);
    key.erase(key.find_last_not_of(" \t") + 1);
    const std::string value = colon + 2 <= line.size() ? line.substr(colon + 2) : "";
    if (key == "model name" && cpu["model"] == "") cpu["model"] = value;
    if (key == "flags" && cpu["flags"] == "") cpu["flags"] = value;
  }
  return cpu;
}

// A temporary name beside `path`, unique to this process and thread.
std::string TempPath(const std::string& path) {
  static std::atomic<uint64_t> counter{0};
  return path + ".tmp." + std::to_string(getpid()) + "." + std::to_string(counter++);
}

// Durably replaces `path` by the finished file `temp`.
void Publish(const std::string& temp, const std::string& path) {
  const int fd = ::open(temp.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  std::error_code ec;
  fs::rename(temp, path, ec);
  if (ec) {
    fs::remove(temp);
    throw std::runtime_error("recording: cannot rename " + temp + " to " + path + ": " + ec.message());
  }
}

void WriteDemo(hid_t data, const std::string& name, const Trace& t) {
  const hsize_t T = t.steps(), n = static_cast<hsize_t>(t.n), k = static_cast<hsize_t>(t.k);
  CLEANARENA_CHECK(t.class_probs.size() == (T + 1) * n * k && t.tool_cell.size() == T + 1);
  Handle g = CreateGroup(data, name);
  WriteAttribute(g.get(), "num_samples", static_cast<int64_t>(T));
  WriteAttribute(g.get(), "seed", static_cast<int64_t>(t.seed));
  WriteAttribute(g.get(), "scenario", t.scenario);
  WriteAttribute(g.get(), "agent", t.agent);
  WriteAttribute(g.get(), "agent_settings", t.agent_settings);
  WriteAttribute(g.get(), "fault", t.fault);
  WriteAttribute(g.get(), "env_args", t.env_args);
  WriteAttribute(g.get(), "wall_s", t.wall_s);
  WriteAttribute(g.get(), "rows", static_cast<int64_t>(t.rows));
  WriteAttribute(g.get(), "cols", static_cast<int64_t>(t.cols));
  WriteDataset(g.get(), "class_colors", {t.class_colors.size() / 3, 3}, t.class_colors);
  WriteDataset(g.get(), "actions", {T, 1}, t.actions);
  WriteDataset(g.get(), "rewards", {T}, t.rewards);
  std::vector<uint8_t> dones(T);
  for (size_t i = 0; i < T; ++i) dones[i] = t.terminated[i] || t.truncated[i];
  WriteDataset(g.get(), "dones", {T}, dones);
  WriteDataset(g.get(), "terminated", {T}, t.terminated);
  WriteDataset(g.get(), "truncated", {T}, t.truncated);
  // rows [0, T) and [1, T + 1) of the T + 1 observations
  auto split = [&](const auto& all, size_t row, const std::vector<hsize_t>& shape, const std::string& key, bool compress = true) {
    using V = typename std::decay_t<decltype(all)>::value_type;
    std::vector<hsize_t> dims = {T};
    dims.insert(dims.end(), shape.begin(), shape.end());
    WriteDataset(g.get(), "obs/" + key, dims, std::vector<V>(all.begin(), all.begin() + static_cast<ptrdiff_t>(T * row)), compress);
    WriteDataset(g.get(), "next_obs/" + key, dims, std::vector<V>(all.begin() + static_cast<ptrdiff_t>(row), all.end()), compress);
  };
  Handle obs = CreateGroup(g.get(), "obs"), next = CreateGroup(g.get(), "next_obs");
  split(t.class_probs, n * k, {n, k}, "class_probs");
  split(t.observed, n, {n}, "observed");
  split(t.tool_cell, 1, {}, "tool_cell");
  split(t.action_mask, n + 1, {n + 1}, "action_mask");
  if (!t.rgb.empty()) {
    const hsize_t h = static_cast<hsize_t>(t.frame_h), w = static_cast<hsize_t>(t.frame_w);
    split(t.rgb, h * w * 3, {h, w, 3}, "rgb", false);
    if (!t.depth.empty()) split(t.depth, h * w, {h, w}, "depth", false);
    if (!t.pixel_cell.empty()) WriteDataset(g.get(), "pixel_cell", {h, w}, t.pixel_cell);
  }
  WriteDataset(g.get(), "states", {T}, std::vector<uint64_t>(t.state.begin(), t.state.end() - 1));
  WriteDataset(g.get(), "next_states", {T}, std::vector<uint64_t>(t.state.begin() + 1, t.state.end()));
  WriteAttribute(g.get(), "has_states", static_cast<int64_t>(t.has_state));
  Handle info = CreateGroup(g.get(), "info");
  WriteDataset(info.get(), "acted_cell", {T}, t.acted_cell);
  WriteDataset(info.get(), "cell_transitions", {T, k, k}, t.cell_transitions);
  WriteDataset(info.get(), "changed_fraction", {T}, t.changed_fraction);
  WriteDataset(info.get(), "travel_m", {T}, t.travel_m);
  WriteDataset(info.get(), "action_seconds", {T}, t.action_seconds);
  if (t.has_truth) {
    WriteDataset(info.get(), "dirt_fraction", {T + 1}, t.dirt_fraction);
    if (t.dirt_per_cell.size() == (T + 1) * n) WriteDataset(info.get(), "dirt_per_cell", {T + 1, n}, t.dirt_per_cell);
  }
}

// Writes a recording file of `count` demos, demo_0 ... (add(data group, name, i) writes demo i
// and returns its steps and seed), the file's env_args and its filter keys (valid: seeds ≡ 9
// mod 10), under a temporary name, then renamed over `path`.
void WriteFile(const std::string& path, const std::string& env_args, size_t count,
               const std::function<std::pair<int64_t, uint64_t>(hid_t, const std::string&, size_t)>& add) {
  const std::string temp = TempPath(path);
  try {
    {
      Handle file = CreateFile(temp);
      Handle data = CreateGroup(file.get(), "data");
      int64_t total = 0;
      std::vector<std::string> train, valid;
      for (size_t i = 0; i < count; ++i) {
        const std::string name = "demo_" + std::to_string(i);
        const auto [steps, seed] = add(data.get(), name, i);
        total += steps;
        (seed % 10 == 9 ? valid : train).push_back(name);
      }
      WriteAttribute(data.get(), "total", total);
      WriteAttribute(data.get(), "env_args", env_args);
      Handle mask = CreateGroup(file.get(), "mask");
      WriteStrings(mask.get(), "train", train);
      WriteStrings(mask.get(), "valid", valid);
    }
    Publish(temp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(temp, ec);
    throw;
  }
}

std::string SafeName(const std::string& s) {
  std::string out;
  for (char c : s) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '.') ? c : '_';
  return out;
}

}  // namespace

std::string EnvArgsJson(const std::string& scenario_name, const std::string& scenario_text, const std::string& fidelity,
                        const std::string& mode) {
  nlohmann::json args = {
      {"env_name", scenario_name},
      {"type", "cleanarena"},
      {"env_kwargs", {{"scenario", scenario_name}, {"scenario_textproto", scenario_text}, {"fidelity", fidelity}, {"mode", mode}}},
      {"versions", {{"cleanarena", kVersion}, {"hdf5", std::to_string(H5_VERS_MAJOR) + "." + std::to_string(H5_VERS_MINOR) + "." + std::to_string(H5_VERS_RELEASE)}}},
      {"build", {{"compiler", __VERSION__},
#ifdef NDEBUG
                 {"assertions", false},
#else
                 {"assertions", true},
#endif
                 {"date", __DATE__}}},
      {"cpu", CpuJson()},
  };
  return args.dump();
}

EpisodeRecorder::EpisodeRecorder(std::string path, std::string env_args, RecordOptions options)
    : path_(std::move(path)), env_args_(std::move(env_args)), options_(options) {}

void EpisodeRecorder::AddObservation(const core::Env& env, const core::StepResult& r) {
  const core::Observation& o = r.observation;
  trace_.class_probs.insert(trace_.class_probs.end(), o.class_probs.begin(), o.class_probs.end());
  trace_.observed.insert(trace_.observed.end(), o.observed.begin(), o.observed.end());
  trace_.tool_cell.push_back(o.tool_cell);
  trace_.action_mask.insert(trace_.action_mask.end(), r.info.action_mask.begin(), r.info.action_mask.end());
  const std::optional<uint64_t> hash = env.StateHash();
  trace_.has_state = trace_.has_state && hash.has_value();
  trace_.state.push_back(hash.value_or(0));
  trace_.has_truth = trace_.has_truth && r.info.privileged.available;
  trace_.dirt_fraction.push_back(r.info.privileged.dirt_fraction);
  trace_.dirt_per_cell.insert(trace_.dirt_per_cell.end(), r.info.privileged.dirt_per_cell.begin(), r.info.privileged.dirt_per_cell.end());
  if (options_.frames && !o.rgb.empty() && o.rgb.channels == 3) {
    const bool first = trace_.tool_cell.size() == 1;
    if (first) {
      trace_.frame_h = o.rgb.height, trace_.frame_w = o.rgb.width;
      with_depth_ = o.depth.height == o.rgb.height && o.depth.width == o.rgb.width && o.depth.channels == 1;
      const std::span<const int32_t> cells = env.PixelCells();
      if (cells.size() == static_cast<size_t>(o.rgb.height) * static_cast<size_t>(o.rgb.width)) {
        trace_.pixel_cell.assign(cells.begin(), cells.end());
      }
    }
    // frames of one size at every step (and depth at every step, or never), or none at all
    const bool fits = o.rgb.height == trace_.frame_h && o.rgb.width == trace_.frame_w &&
                      (!with_depth_ || (o.depth.height == o.rgb.height && o.depth.width == o.rgb.width && o.depth.channels == 1));
    if (fits && (first || !trace_.rgb.empty())) {
      trace_.rgb.insert(trace_.rgb.end(), o.rgb.data.begin(), o.rgb.data.end());
      if (with_depth_) trace_.depth.insert(trace_.depth.end(), o.depth.data.begin(), o.depth.data.end());
    } else {
      trace_.rgb.clear(), trace_.depth.clear(), trace_.pixel_cell.clear(), options_.frames = false;
    }
  }
}

void EpisodeRecorder::OnReset(const core::Env& env, uint64_t seed, const core::StepResult& first) {
  trace_ = {};
  trace_.n = env.spec().num_cells();
  trace_.k = env.spec().num_classes;
  trace_.rows = env.spec().grid.rows();
  trace_.cols = env.spec().grid.cols();
  trace_.seed = seed;
  trace_.scenario = env.spec().scenario;
  trace_.env_args = env_args_;
  start_ = std::chrono::steady_clock::now();
  AddObservation(env, first);
}

void EpisodeRecorder::OnStep(const core::Env& env, const core::Action& action, const core::StepResult& r) {
  trace_.actions.push_back(action.index);
  trace_.rewards.push_back(r.reward);
  trace_.terminated.push_back(r.terminated);
  trace_.truncated.push_back(r.truncated);
  trace_.acted_cell.push_back(r.info.acted_cell);
  trace_.cell_transitions.insert(trace_.cell_transitions.end(), r.info.cell_transitions.begin(), r.info.cell_transitions.end());
  trace_.changed_fraction.push_back(r.info.changed_fraction);
  trace_.travel_m.push_back(r.info.travel_m);
  trace_.action_seconds.push_back(r.info.action_seconds);
  trace_.fault = r.info.fault;
  AddObservation(env, r);
}

void EpisodeRecorder::OnEnd(const agents::EpisodeRecord& record) {
  trace_.agent = record.agent;
  trace_.agent_settings = record.agent_settings;
  trace_.class_colors = record.class_colors;
  if (trace_.class_colors.size() != 3 * static_cast<size_t>(trace_.k)) trace_.class_colors.clear();
  trace_.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const size_t rows = trace_.steps() + 1;
  if (trace_.dirt_per_cell.size() != rows * static_cast<size_t>(trace_.n)) trace_.dirt_per_cell.clear();
  WriteRecording(path_, env_args_, {&trace_});
}

void WriteRecording(const std::string& path, const std::string& env_args, const std::vector<const Trace*>& traces) {
  WriteFile(path, env_args, traces.size(), [&](hid_t data, const std::string& name, size_t i) {
    WriteDemo(data, name, *traces[i]);
    return std::pair<int64_t, uint64_t>(static_cast<int64_t>(traces[i]->steps()), traces[i]->seed);
  });
}

std::string EpisodePath(const std::string& dir, const std::string& scenario, const std::string& agent, uint64_t seed) {
  return dir + "/episodes/" + SafeName(scenario) + "__" + SafeName(agent) + "__" + std::to_string(seed) + ".hdf5";
}

Recording OpenRecording(const std::string& path) {
  Handle file = OpenFileReadOnly(path);
  Handle data = OpenGroup(file.get(), "data");
  Recording r;
  r.env_args = ReadStringAttribute(data.get(), "env_args");
  std::vector<std::pair<long, std::string>> demos;
  for (const std::string& m : Members(data.get())) {
    if (m.rfind("demo_", 0) != 0) continue;
    char* end = nullptr;
    const long i = std::strtol(m.c_str() + 5, &end, 10);
    if (*end == '\0' && end != m.c_str() + 5) demos.emplace_back(i, m);
  }
  std::sort(demos.begin(), demos.end());
  for (auto& [i, m] : demos) r.demos.push_back(m);
  return r;
}

Trace ReadDemo(const std::string& path, const std::string& demo) {
  Handle file = OpenFileReadOnly(path);
  Handle data = OpenGroup(file.get(), "data");
  Handle g = OpenGroup(data.get(), demo);
  Trace t;
  t.seed = static_cast<uint64_t>(ReadIntAttribute(g.get(), "seed"));
  t.scenario = ReadStringAttribute(g.get(), "scenario");
  t.agent = ReadStringAttribute(g.get(), "agent");
  t.agent_settings = ReadStringAttribute(g.get(), "agent_settings");
  t.fault = ReadStringAttribute(g.get(), "fault");
  t.env_args = ReadStringAttribute(g.get(), "env_args");
  t.wall_s = ReadDoubleAttribute(g.get(), "wall_s");
  t.rows = static_cast<int>(ReadIntAttribute(g.get(), "rows"));
  t.cols = static_cast<int>(ReadIntAttribute(g.get(), "cols"));
  t.class_colors = ReadDataset<float>(g.get(), "class_colors");
  std::vector<hsize_t> dims;
  t.actions = ReadDataset<int32_t>(g.get(), "actions", &dims);
  const size_t T = t.actions.size();
  if (dims.size() != 2 || dims[1] != 1) throw std::runtime_error(demo + "/actions: shape is not [T, 1]");
  {
    const std::vector<hsize_t> shape = Shape(g.get(), "obs/class_probs");
    if (shape.size() != 3 || shape[0] != T || shape[1] == 0 || shape[2] == 0 || shape[1] > 40000 || shape[2] > 64) {
      throw std::runtime_error(demo + "/obs/class_probs: shape is not [T, n, k]");
    }
    t.n = static_cast<int>(shape[1]);
    t.k = static_cast<int>(shape[2]);
  }
  // T + 1 observations: obs' first row, then next_obs' T rows
  auto rows = [&](const std::string& name, auto tag, size_t row) {
    using V = decltype(tag);
    std::vector<V> obs = ReadDataset<V>(g.get(), "obs/" + name);
    std::vector<V> next = ReadDataset<V>(g.get(), "next_obs/" + name);
    if (T == 0 || obs.size() != T * row || next.size() != T * row) {
      throw std::runtime_error(demo + "/obs/" + name + ": not T rows of " + std::to_string(row));
    }
    std::vector<V> all(obs.begin(), obs.begin() + static_cast<ptrdiff_t>(row));
    all.insert(all.end(), next.begin(), next.end());
    return all;
  };
  if (t.rows <= 0 || t.cols <= 0 || t.rows * t.cols != t.n) throw std::runtime_error(demo + ": rows x cols is not the cells' count");
  if (!t.class_colors.empty() && t.class_colors.size() != 3 * static_cast<size_t>(t.k)) {
    throw std::runtime_error(demo + "/class_colors: not [k, 3]");
  }
  const size_t n = static_cast<size_t>(t.n), k = static_cast<size_t>(t.k);
  t.class_probs = rows("class_probs", float{}, n * k);
  t.observed = rows("observed", uint8_t{}, n);
  t.tool_cell = rows("tool_cell", int32_t{}, 1);
  t.action_mask = rows("action_mask", uint8_t{}, n + 1);
  if (Exists(g.get(), "obs/rgb")) {
    const std::vector<hsize_t> shape = Shape(g.get(), "obs/rgb");
    if (shape.size() != 4 || shape[0] != T || shape[3] != 3 || shape[1] == 0 || shape[2] == 0 || shape[1] > 8192 || shape[2] > 8192) {
      throw std::runtime_error(demo + "/obs/rgb: shape is not [T, H, W, 3]");
    }
    t.frame_h = static_cast<int>(shape[1]);
    t.frame_w = static_cast<int>(shape[2]);
    const size_t pixels = static_cast<size_t>(t.frame_h) * static_cast<size_t>(t.frame_w);
    t.rgb = rows("rgb", uint8_t{}, pixels * 3);
    if (Exists(g.get(), "obs/depth")) t.depth = rows("depth", float{}, pixels);
    if (Exists(g.get(), "pixel_cell")) {
      t.pixel_cell = ReadDataset<int32_t>(g.get(), "pixel_cell");
      if (t.pixel_cell.size() != pixels) throw std::runtime_error(demo + "/pixel_cell: not [H, W]");
      for (int32_t c : t.pixel_cell) {
        if (c < -1 || c >= t.n) throw std::runtime_error(demo + "/pixel_cell: a cell " + std::to_string(c) + " outside [-1, n)");
      }
    }
  }
  std::vector<uint64_t> states = ReadDataset<uint64_t>(g.get(), "states");
  std::vector<uint64_t> next_states = ReadDataset<uint64_t>(g.get(), "next_states");
  if (states.size() != T || next_states.size() != T) throw std::runtime_error(demo + "/states: not T values");
  if (T > 0) {
    t.state = {states[0]};
    t.state.insert(t.state.end(), next_states.begin(), next_states.end());
  }
  t.has_state = ReadIntAttribute(g.get(), "has_states") != 0;
  auto steps = [&](const std::string& name, auto tag, size_t row) {
    using V = decltype(tag);
    std::vector<V> v = ReadDataset<V>(g.get(), name);
    if (v.size() != T * row) throw std::runtime_error(demo + "/" + name + ": not T rows");
    return v;
  };
  t.rewards = steps("rewards", double{}, 1);
  t.terminated = steps("terminated", uint8_t{}, 1);
  t.truncated = steps("truncated", uint8_t{}, 1);
  t.acted_cell = steps("info/acted_cell", int32_t{}, 1);
  t.cell_transitions = steps("info/cell_transitions", int32_t{}, k * k);
  t.changed_fraction = steps("info/changed_fraction", double{}, 1);
  t.travel_m = steps("info/travel_m", double{}, 1);
  t.action_seconds = steps("info/action_seconds", double{}, 1);
  t.has_truth = Exists(g.get(), "info/dirt_fraction");
  if (t.has_truth) {
    t.dirt_fraction = ReadDataset<double>(g.get(), "info/dirt_fraction");
    if (t.dirt_fraction.size() != T + 1) throw std::runtime_error(demo + "/info/dirt_fraction: not T + 1 values");
  }
  return t;
}

int AssembleDataset(const std::string& dir) {
  std::vector<std::string> files;
  if (fs::is_directory(dir + "/episodes")) {
    for (const auto& e : fs::directory_iterator(dir + "/episodes")) {
      const std::string p = e.path().string();
      if (e.is_regular_file() && e.path().extension() == ".hdf5") files.push_back(p);
    }
  }
  struct Key {
    std::string scenario, agent;
    uint64_t seed;
    std::string file, env_args;
  };
  std::vector<Key> keys;
  for (const std::string& f : files) {
    Handle file = OpenFileReadOnly(f);
    Handle g = OpenGroup(file.get(), "data/demo_0");
    keys.push_back({ReadStringAttribute(g.get(), "scenario"), ReadStringAttribute(g.get(), "agent"),
                    static_cast<uint64_t>(ReadIntAttribute(g.get(), "seed")), f, ReadStringAttribute(g.get(), "env_args")});
  }
  std::string env_args = keys.empty() ? EnvArgsJson("", "", "", "") : keys.front().env_args;
  std::vector<std::string> scenarios;
  bool shared = true;
  for (const Key& key : keys) {
    shared = shared && key.env_args == env_args;
    if (std::find(scenarios.begin(), scenarios.end(), key.scenario) == scenarios.end()) scenarios.push_back(key.scenario);
  }
  if (!shared) {
    nlohmann::json mixed = nlohmann::json::parse(env_args, nullptr, false);
    if (mixed.is_discarded() || !mixed.is_object()) mixed = nlohmann::json::object();
    mixed["env_name"] = "cleanarena-mixed";
    mixed["env_kwargs"] = {{"scenarios", scenarios}, {"per_demo", "each demo's env_args attribute"}};
    env_args = mixed.dump();
  }
  std::sort(keys.begin(), keys.end(), [](const Key& a, const Key& b) {
    return std::tie(a.scenario, a.agent, a.seed) < std::tie(b.scenario, b.agent, b.seed);
  });
  WriteFile(dir + "/dataset.hdf5", env_args, keys.size(), [&](hid_t data, const std::string& name, size_t i) {
    Handle src = OpenFileReadOnly(keys[i].file);
    if (H5Ocopy(src.get(), "data/demo_0", data, name.c_str(), H5P_DEFAULT, H5P_DEFAULT) < 0) {
      throw std::runtime_error("hdf5: cannot copy data/demo_0 of " + keys[i].file);
    }
    Handle g = OpenGroup(data, name);
    return std::pair<int64_t, uint64_t>(ReadIntAttribute(g.get(), "num_samples"), keys[i].seed);
  });
  return static_cast<int>(keys.size());
}

}  // namespace cleanarena::record
