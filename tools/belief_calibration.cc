// belief_calibration: how well the transition learner knows the dirt it has left, measured
// against GridEnv's ground truth, and how well any agent could know it (docs/mdp.md#how-well-
// the-dirt-left-can-be-known).
//
//   belief_calibration SCENARIO [--seeds N] [--noise P]
//
// For each seed it runs the learner (the default TransitionLearner) on GridEnv and, at the
// first step the true dirt left is at most 5 % (the moment a correct stop may come), records
// per cell: its cleans so far, whether it is next to a cleaned cell, its dirt-class reading
// (pixels) and its true dirt (pixels). It prints, over the seeds:
//   - the learner's estimate of the dirt left (E[Σu], in dirt pixels) against the truth: bias and
//     realised sd of the error, and the sd it claims (its stop rule's);
//   - a reference that knows more than any agent on one table can: the mean true dirt of the
//     cells of the same kind (cleans, next to a cleaned cell, reading) on the *other* seeds'
//     tables (a prior pooled over many tables, leave-one-out), and its error likewise;
//   - the window of a correct stop: what the learner's next 5 actions remove (dirt fraction);
//   - for each error sd σ, the largest share of stops that can land in that window,
//     2Φ(W / 2σ) − 1 (an unbiased estimate, the stop placed in the window's middle).
// Privileged: a study tool, never an agent.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"

namespace {

using namespace cleanarena;

struct CellRow {
  int episode;
  std::tuple<int, int, int> key;  // (cleans capped at 2, next to a cleaned cell, reading px)
  double truth_px;
};

struct Episode {
  double initial_px = 0.0;  // true dirt pixels at reset
  double truth_px = 0.0;    // true dirt pixels left at the 5 % moment
  double belief_px = 0.0;   // the learner's E[Σ u], in dirt pixels
  double claimed_sd_px = 0.0;
  double window = 0.0;      // dirt fraction the next 5 actions removed
};

double Mean(const std::vector<double>& x) {
  double s = 0.0;
  for (double v : x) s += v;
  return x.empty() ? 0.0 : s / static_cast<double>(x.size());
}
double Sd(const std::vector<double>& x) {
  const double m = Mean(x);
  double s = 0.0;
  for (double v : x) s += (v - m) * (v - m);
  return x.size() > 1 ? std::sqrt(s / static_cast<double>(x.size() - 1)) : 0.0;
}
double Rms(const std::vector<double>& x) {
  double s = 0.0;
  for (double v : x) s += v * v;
  return x.empty() ? 0.0 : std::sqrt(s / static_cast<double>(x.size()));
}
double WindowShare(double window, double sd) { return sd > 0.0 ? std::erf(window / (2.0 * sd) / std::sqrt(2.0)) : 1.0; }

int Usage(const char* why) {
  std::fprintf(stderr, "belief_calibration: %s\nusage: belief_calibration SCENARIO [--seeds N (1..10000)] [--noise P (0..0.5)]\n", why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Usage("a scenario (name or file) is required");
  int seeds = 40;
  double noise = -1.0;
  for (int i = 2; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) return Usage(("flag " + flag + " needs a value").c_str());
    char* end = nullptr;
    if (flag == "--seeds") {
      const long v = std::strtol(argv[++i], &end, 10);
      if (*end != '\0' || v < 1 || v > 10000) return Usage("--seeds must be an integer in 1..10000");
      seeds = static_cast<int>(v);
    } else if (flag == "--noise") {
      noise = std::strtod(argv[++i], &end);
      if (*end != '\0' || !(noise >= 0.0 && noise <= 0.5)) return Usage("--noise must be a number in [0, 0.5]");
    } else {
      return Usage(("unknown flag " + flag).c_str());
    }
  }
  core::Scenario scenario;
  try {
    scenario = core::LoadScenario(argv[1]);
    if (noise >= 0.0) scenario.mutable_grid_fidelity()->set_observation_noise(noise);
  } catch (const std::exception& e) {
    return Usage(e.what());
  }
  env::GridEnv env(scenario);
  const core::Spec& spec = env.spec();
  const int n = spec.num_cells(), k = spec.num_classes, cols = spec.grid.cols(), rows = spec.grid.rows();
  const double px = scenario.grid_fidelity().pixels_per_cell();

  std::vector<CellRow> cells;
  std::vector<Episode> episodes;
  int never = 0;
  for (int seed = 0; seed < seeds; ++seed) {
    agents::TransitionLearner agent;
    agent.Reset(spec, env.Reset(static_cast<uint64_t>(seed)), static_cast<uint64_t>(seed));
    Episode ep;
    for (float d : env.last().info.privileged.dirt_per_cell) ep.initial_px += d * px;
    std::vector<int> cleaned(static_cast<size_t>(n), 0);
    int t5 = -1, t = 0;
    double at5 = 0.0;
    while (env.episode_running()) {
      const core::Action a = agent.Act(env.last());
      if (a.index < n) ++cleaned[static_cast<size_t>(a.index)];
      const core::StepResult& r = env.Step(a);
      agent.Observe(r);
      ++t;
      const double left = r.info.privileged.dirt_fraction;
      if (t5 >= 0 && t == t5 + 5) ep.window = at5 - left;
      if (t5 >= 0 || left > 0.05 || a.index >= n) continue;
      t5 = t;
      at5 = left;
      ep.window = left;  // if the episode ends sooner: all of what is left
      const agents::DirtBelief::Expectation& d = agent.dirt();
      const double pixel_u = agent.Reading().MaxRemovable() / px;  // u of one dirt pixel
      ep.belief_px = pixel_u > 0.0 ? d.total / pixel_u : 0.0;
      ep.claimed_sd_px = pixel_u > 0.0 ? std::sqrt(d.variance) / pixel_u : 0.0;
      const std::vector<uint8_t>& dirt = r.info.privileged.dirt_classes;
      for (int c = 0; c < n; ++c) {
        const int row = c / cols, col = c % cols;
        int next_to = 0;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int r2 = row + dr, c2 = col + dc;
            if ((dr || dc) && r2 >= 0 && c2 >= 0 && r2 < rows && c2 < cols && cleaned[static_cast<size_t>(r2 * cols + c2)]) next_to = 1;
          }
        }
        double reading = 0.0;
        for (int j = 0; j < k; ++j) {
          if (dirt[static_cast<size_t>(j)]) reading += r.observation.class_probs[static_cast<size_t>(c * k + j)];
        }
        const double truth = r.info.privileged.dirt_per_cell[static_cast<size_t>(c)] * px;
        ep.truth_px += truth;
        cells.push_back({static_cast<int>(episodes.size()), {std::min(cleaned[static_cast<size_t>(c)], 2), next_to, static_cast<int>(std::lround(reading * px))}, truth});
      }
    }
    if (t5 < 0) {
      ++never;  // stopped (or truncated) before reaching 5 %: no moment to measure
      continue;
    }
    episodes.push_back(ep);
  }
  if (episodes.size() < 2) {
    std::fprintf(stderr, "belief_calibration: fewer than 2 of %d episodes reached 5 %% dirt; nothing to compare\n", seeds);
    return 1;
  }
  // the pooled reference, leave-one-episode-out
  std::map<std::tuple<int, int, int>, std::pair<double, int>> pooled;
  std::map<std::pair<int, std::tuple<int, int, int>>, std::pair<double, int>> own;
  for (const CellRow& c : cells) {
    auto& p = pooled[c.key];
    p.first += c.truth_px;
    ++p.second;
    auto& o = own[{c.episode, c.key}];
    o.first += c.truth_px;
    ++o.second;
  }
  std::vector<double> reference(episodes.size(), 0.0);
  for (const CellRow& c : cells) {
    const auto& p = pooled[c.key];
    const auto& o = own[{c.episode, c.key}];
    const int others = p.second - o.second;
    reference[static_cast<size_t>(c.episode)] += others > 0 ? (p.first - o.first) / others : 0.0;
  }
  std::vector<double> belief_err, reference_err, claimed, window;
  for (size_t e = 0; e < episodes.size(); ++e) {
    const Episode& ep = episodes[e];
    belief_err.push_back((ep.belief_px - ep.truth_px) / ep.initial_px);
    reference_err.push_back((reference[e] - ep.truth_px) / ep.initial_px);
    claimed.push_back(ep.claimed_sd_px / ep.initial_px);
    window.push_back(ep.window);
  }
  const double w = Mean(window);
  std::printf("scenario %s, noise %.3g, %zu episodes reached 5 %% (%d stopped before)\n", argv[1],
              scenario.grid_fidelity().observation_noise(), episodes.size(), never);
  std::printf("at the 5 %% moment, as fractions of the table's initial dirt:\n");
  std::printf("  window of a correct stop (the next 5 actions remove): %.4f\n", w);
  std::printf("  %-34s %8s %8s %8s %14s\n", "", "bias", "sd", "rms", "window share");
  std::printf("  %-34s %+8.4f %8.4f %8.4f %14.2f\n", "learner's belief (realised)", Mean(belief_err), Sd(belief_err), Rms(belief_err), WindowShare(w, Rms(belief_err)));
  std::printf("  %-34s %8s %8.4f %8s %14.2f\n", "learner's belief (claimed sd)", "", Mean(claimed), "", WindowShare(w, Mean(claimed)));
  std::printf("  %-34s %+8.4f %8.4f %8.4f %14.2f\n", "pooled over other tables (ref.)", Mean(reference_err), Sd(reference_err), Rms(reference_err), WindowShare(w, Rms(reference_err)));
  return 0;
}
