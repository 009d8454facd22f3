#pragma once

/// Episode records in robomimic's HDF5 layout (docs/recording.md): what an agent saw and did at
/// every step, written by a StepSink as the episode runs, assembled into one dataset, read back
/// for verified replay.
///
/// A file holds `data` (attributes `total`: steps in all; `env_args`: JSON naming the scenario
/// — its full text, overrides applied — fidelity, mode, seeds, versions, build and CPU), one
/// group `data/demo_<i>` per episode (attributes `num_samples`, `seed`, `scenario`, `agent`,
/// `agent_settings`, `env_args` — its own, which replay uses: a dataset may mix scenarios —
/// `wall_s`, `rows`, `cols`, `class_colors`; T steps), and `mask/train`, `mask/valid` (demo names; valid: seeds ≡ 9
/// mod 10, so paired agents share a split). Per demo, row t is the step that took action t:
///   actions [T, 1] int32 (the cell index; n = STOP) · rewards [T] f64 · dones, terminated,
///   truncated [T] u8 · states, next_states [T] u64 (the env's StateHash before and after;
///   0 where it has none) · obs/<key> and next_obs/<key> [T, ...]: class_probs [n, k] f32,
///   observed [n] u8, tool_cell i32, action_mask [n + 1] u8, and with frames rgb [H, W, 3] u8
///   and depth [H, W] f32 (the demo's `pixel_cell` [H, W] int32: the cell each pixel shows) · info/<key> [T, ...]: acted_cell i32, cell_transitions [k, k] i32,
///   changed_fraction, travel_m, action_seconds f64, and where the env has ground truth
///   dirt_fraction f64, dirt_per_cell [n] f32 (privileged: for evaluation only).
///
/// Crash safety: each episode is its own file, written to a temporary name and renamed
/// (`<dir>/episodes/`); AssembleDataset copies them into `<dir>/dataset.hdf5` the same way. A
/// crash loses at most the episode being written.

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "agents/episode.h"
#include "env/core/env.h"

namespace cleanarena::record {

/// What a recorder keeps beyond the MDP's arrays.
struct RecordOptions {
  /// The camera frames and depth of observations that carry them (CleaningEnv's: 2.1 MB a step
  /// at 640×480, held in memory until the episode ends), and the pixels' cells (Env::PixelCells).
  bool frames = false;
};

/// One episode's steps, as recorded (the arrays of the layout above; row-major).
struct Trace {
  int n = 0, k = 0;  // cells, classes
  int rows = 0, cols = 0;  // the grid (n = rows·cols, row-major)
  std::vector<float> class_colors;  // [k][3] sRGB in [0, 1] (Env::class_colors; empty: none)
  uint64_t seed = 0;
  std::string scenario, agent, agent_settings;
  // T + 1 observations: [0] after reset, [t + 1] after action t
  std::vector<float> class_probs;  // (T+1)·n·k
  std::vector<uint8_t> observed;   // (T+1)·n
  std::vector<int32_t> tool_cell;  // T+1
  std::vector<uint8_t> action_mask;  // (T+1)·(n+1)
  std::vector<uint64_t> state;     // T+1: Env::StateHash (0: none)
  bool has_state = true;
  int frame_h = 0, frame_w = 0;
  std::vector<uint8_t> rgb;        // (T+1)·H·W·3 when frames were recorded
  std::vector<float> depth;        // (T+1)·H·W
  std::vector<int32_t> pixel_cell; // H·W: Env::PixelCells at reset, with the frames (empty: none)
  // T steps
  std::vector<int32_t> actions;
  std::vector<double> rewards;
  std::vector<uint8_t> terminated, truncated;
  std::vector<int32_t> acted_cell;
  std::vector<int32_t> cell_transitions;  // T·k·k
  std::vector<double> changed_fraction, travel_m, action_seconds;
  bool has_truth = true;
  std::vector<double> dirt_fraction;   // T+1
  std::vector<float> dirt_per_cell;    // (T+1)·n, when the env gave it at every step
  std::string fault;                   // of the last step
  std::string env_args;                // how this episode's env was made (EnvArgsJson)
  double wall_s = 0.0;                 // wall-clock seconds the episode took, agent included

  size_t steps() const { return actions.size(); }
};

/// The env_args JSON of a recording: the scenario's full text and how it was run.
std::string EnvArgsJson(const std::string& scenario_name, const std::string& scenario_text, const std::string& fidelity,
                        const std::string& mode);

/// Collects an episode (a StepSink) and writes it to `path` when it ends: one demo, atomically.
class EpisodeRecorder final : public agents::StepSink {
 public:
  EpisodeRecorder(std::string path, std::string env_args, RecordOptions options = {});
  void OnReset(const core::Env& env, uint64_t seed, const core::StepResult& first) override;
  void OnStep(const core::Env& env, const core::Action& action, const core::StepResult& result) override;
  void OnEnd(const agents::EpisodeRecord& record) override;
  const Trace& trace() const { return trace_; }

 private:
  void AddObservation(const core::Env& env, const core::StepResult& r);
  std::string path_, env_args_;
  RecordOptions options_;
  Trace trace_;
  std::chrono::steady_clock::time_point start_;
  bool with_depth_ = false;  // the first observation carried depth of the frame's size
};

/// Writes traces as one file of demos demo_0, demo_1, ... (temporary name, then renamed);
/// `env_args` is the file's (data.attrs), each trace keeps its own.
void WriteRecording(const std::string& path, const std::string& env_args, const std::vector<const Trace*>& traces);

/// The episode file name for (scenario, agent, seed) under `dir`/episodes.
std::string EpisodePath(const std::string& dir, const std::string& scenario, const std::string& agent, uint64_t seed);

/// Copies every episode file of `dir`/episodes into `dir`/dataset.hdf5 (atomically), ordered
/// by (scenario, agent, seed). The file's env_args: the demos' own when they all share it,
/// else one naming every scenario (`env_kwargs.scenarios`; each demo keeps its own).
/// Returns the number of demos.
int AssembleDataset(const std::string& dir);

/// A recording read back.
struct Recording {
  std::string env_args;
  std::vector<std::string> demos;  // data/ members, in demo order
};
Recording OpenRecording(const std::string& path);
/// Reads one demo (e.g. "demo_0") whole. Throws std::runtime_error for a file or demo that is
/// not in the layout (naming the dataset).
Trace ReadDemo(const std::string& path, const std::string& demo);

}  // namespace cleanarena::record
