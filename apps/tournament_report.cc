// `cleanarena tournament`: runs agents × scenarios × seeds, writes episodes.jsonl (atomic,
// resumable) and summary.json, and draws the paper's figures with python/plot_report.py.

#include "apps/tournament_report.h"

#include "apps/process.h"

#include <unistd.h>

#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>

#include "agents/stats.h"
#include "agents/tournament.h"
#include "apps/html_report.h"
#include "apps/report.h"
#include "apps/video.h"
#include "env/cleaning_env.h"
#include "env/sim/sim_env.h"
#include "env/core/atomic_file.h"
#include "env/core/scenario_family.h"
#include "env/grid_env.h"
#include "record/recording.h"
#include "record/replay.h"
#include "server/remote_env.h"

namespace cleanarena::apps {
namespace {

// An episode's dirt left that no clean could reach (fallen off the table, off the grid): not the
// agent's to remove. 0 for records without it.
double UnreachableLeft(const nlohmann::json& e) {
  return e.contains("final_unreachable_fraction") ? e["final_unreachable_fraction"].get<double>() : 0.0;
}

// null ("n/a") when there is nothing to estimate from (no episode had ground truth)
nlohmann::json EstimateJson(const std::vector<double>& v, uint64_t seed) {
  if (v.empty()) return nullptr;
  const agents::Estimate e = agents::Summarize(v, seed);
  return {{"mean", e.mean}, {"iqm", e.iqm}, {"ci95", {e.ci95_lo, e.ci95_hi}}};
}

// Whether a robot fault ended the episode, or did not let it start (EpisodeRecord::fault).
bool RobotFaulted(const nlohmann::json& ep) { return !ep["fault"].get<std::string>().empty(); }

// First action index after which the dirt fraction is at most 5 %, or the action limit.
// `of_reachable`: of the dirt a clean could reach — the dirt fraction less that step's
// unreachable_fraction (fallen off the table, off the grid); records written before it was
// recorded per step count all their dirt.
int ActionsTo5Pct(const nlohmann::json& ep, bool* reached, bool of_reachable = false) {
  const auto& dirt = ep["dirt_fraction"];
  const bool per_step = ep.contains("unreachable_fraction") && ep["unreachable_fraction"].size() == dirt.size();
  const nlohmann::json* out_of_reach = of_reachable && per_step ? &ep["unreachable_fraction"] : nullptr;
  for (size_t t = 0; t < dirt.size(); ++t) {
    const double left = dirt[t].get<double>() - (out_of_reach != nullptr ? (*out_of_reach)[t].get<double>() : 0.0);
    if (left <= 0.05) {
      *reached = true;
      return static_cast<int>(t);
    }
  }
  *reached = false;
  return ep["max_actions"].get<int>();
}

}  // namespace

std::unique_ptr<core::Env> MakeEnv(const core::Scenario& scenario, const std::string& fidelity,
                                   const std::string& mode) {
  if (fidelity == "grid") return std::make_unique<env::GridEnv>(scenario);
  if (fidelity == "physics") {
    if (mode != "retract" && mode != "occluded") {
      throw std::invalid_argument("--mode = " + mode + ": must be retract or occluded");
    }
    return sim::MakeSimCleaningEnv(scenario, mode == "occluded" ? env::ObservationMode::kOccluded : env::ObservationMode::kRetract);
  }
  throw std::invalid_argument("--fidelity = " + fidelity + ": must be physics or grid");
}

namespace {
// A string from a file, printable: bytes outside printable ASCII as \xHH (a corrupted record's
// names and values, a JSON error quoting them).
std::string Printable(const std::string& s) {
  std::string out;
  for (unsigned char c : s) {
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}
}  // namespace

int RunReplayCommand(const ReplayOptions& opt) {
  // the file is read whole first in a child with limits: a crafted file can break libhdf5
  // itself (docs/recording.md#untrusted-files), and then it ends the child, not this command
  if (const std::string why = ReadRecordingIsolated(opt.file); !why.empty()) {
    std::fprintf(stderr, "replay: %s: reading it %s\n", opt.file.c_str(), Printable(why).c_str());
    return 2;
  }
  record::Recording rec;
  try {
    rec = record::OpenRecording(opt.file);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "replay: %s\n", Printable(e.what()).c_str());
    return 2;
  }
  std::vector<std::string> demos = rec.demos;
  if (opt.episode >= 0) {
    if (static_cast<size_t>(opt.episode) >= demos.size()) {
      std::fprintf(stderr, "replay: --episode = %d: %s holds %zu episodes (0..%zu)\n", opt.episode, opt.file.c_str(), demos.size(),
                   demos.empty() ? 0 : demos.size() - 1);
      return 2;
    }
    demos = {demos[static_cast<size_t>(opt.episode)]};
  }
  int differ = 0;
  for (const std::string& demo : demos) {
    record::Trace trace;
    std::unique_ptr<core::Env> env;
    try {
      trace = record::ReadDemo(opt.file, demo);
      const nlohmann::json args = nlohmann::json::parse(trace.env_args);
      const auto& kw = args.at("env_kwargs");
      if (kw.at("fidelity") == "robot") {
        throw std::runtime_error("recorded on a robot (cleanarena drive): there is no simulated world to re-run it in");
      }
      core::Scenario scenario = core::ParseScenario(kw.at("scenario_textproto").get<std::string>(), opt.file + ":" + demo);
      env = MakeEnv(scenario, kw.at("fidelity").get<std::string>(), kw.at("mode").get<std::string>());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "replay: %s: %s\n", demo.c_str(), Printable(e.what()).c_str());
      return 2;
    }
    const record::ReplayResult r = record::Replay(*env, trace);
    std::printf("%s (%s, %s, seed %llu): ", demo.c_str(), Printable(trace.scenario).c_str(), Printable(trace.agent).c_str(),
                static_cast<unsigned long long>(trace.seed));
    if (r.equal) {
      std::printf("bit-equal, %zu steps%s; steps replayed in %.1f ms, recorded in %.1f ms (agent included)\n", r.steps,
                  r.states_compared ? ", states compared" : " (no state fingerprints)", 1e3 * r.step_seconds, 1e3 * trace.wall_s);
    } else {
      ++differ;
      std::printf("differs at step %d in %s: %s\n", r.step, r.field.c_str(), Printable(r.detail).c_str());
    }
  }
  std::fflush(stdout);
  return differ ? 1 : 0;
}

nlohmann::json Summarize(const std::vector<nlohmann::json>& episodes) {
  std::map<std::pair<std::string, std::string>, std::vector<const nlohmann::json*>> groups;
  for (const auto& e : episodes) groups[{e["scenario"].get<std::string>(), e["agent"].get<std::string>()}].push_back(&e);
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [key, eps] : groups) {
    const auto& [scenario, agent] = key;
    std::vector<double> to5, final_dirt, travel, seconds, stop_dirt, stop_delay, unreachable;
    int reached = 0, stopped = 0, stopped_clean = 0, stopped_clean_of_reachable = 0, stopped_promptly = 0, with_truth = 0,
        faults = 0;
    bool privileged = false;
    std::set<std::string> settings;
    size_t longest = 0;
    for (const auto* e : eps) longest = std::max(longest, (*e)["dirt_fraction"].size());
    std::vector<double> sum(longest, 0.0), sq(longest, 0.0);
    for (const auto* e : eps) {
      privileged = privileged || (*e)["privileged"].get<bool>();
      if (const std::string s = (*e)["agent_settings"].get<std::string>(); !s.empty()) settings.insert(s);
      travel.push_back((*e)["travel_m"].get<double>() / (*e)["cell_size_m"].get<double>());
      seconds.push_back((*e)["seconds"].get<double>());
      const bool stopped_here = (*e)["stopped"].get<bool>();
      stopped += stopped_here;
      faults += RobotFaulted(*e);
      // what follows needs ground truth, which an episode on a real robot does not have
      if (e->contains("truth_available") && !(*e)["truth_available"].get<bool>()) continue;
      ++with_truth;
      bool hit = false;
      const int t5 = ActionsTo5Pct(*e, &hit);
      to5.push_back(t5);
      reached += hit;
      final_dirt.push_back((*e)["final_dirt_fraction"].get<double>());
      if (e->contains("final_unreachable_fraction")) unreachable.push_back((*e)["final_unreachable_fraction"].get<double>());
      if (stopped_here) {
        const double d = (*e)["final_dirt_fraction"].get<double>();
        stop_dirt.push_back(d);
        stopped_clean += d <= 0.05;
        stopped_clean_of_reachable += d - UnreachableLeft(*e) <= 0.05;
        const int stop_step = static_cast<int>((*e)["actions"].size());
        if (hit) {
          stop_delay.push_back(stop_step - t5);
          stopped_promptly += d <= 0.05 && stop_step - t5 <= 5;
        }
      }
      const auto& dirt = (*e)["dirt_fraction"];
      for (size_t t = 0; t < longest; ++t) {  // a finished episode stays at its last value
        const double d = dirt[std::min(t, dirt.size() - 1)].get<double>();
        sum[t] += d;
        sq[t] += d * d;
      }
    }
    const double n = static_cast<double>(eps.size());
    // shares of what needs ground truth: over the episodes that had it; null when none did
    auto share = [&](int count) { return with_truth > 0 ? nlohmann::json(count / static_cast<double>(with_truth)) : nlohmann::json(nullptr); };
    nlohmann::json curve_mean = nlohmann::json::array(), curve_2sd = nlohmann::json::array();
    for (size_t t = 0; t < longest; ++t) {
      const double m = sum[t] / with_truth;
      curve_mean.push_back(m);
      curve_2sd.push_back(2.0 * std::sqrt(std::max(0.0, sq[t] / with_truth - m * m)));
    }
    nlohmann::json s = {{"episodes", eps.size()},
                        {"privileged", privileged},
                        {"agent_settings", settings},
                        {"actions_to_5pct", EstimateJson(to5, 1)},
                        {"truth_available_share", with_truth / n},
                        {"reached_5pct_share", share(reached)},
                        {"final_dirt_fraction", EstimateJson(final_dirt, 2)},
                        {"travel_cells", EstimateJson(travel, 3)},
                        {"sim_seconds", EstimateJson(seconds, 4)},
                        {"stop_dirt_fraction", EstimateJson(stop_dirt, 5)},
                        {"unreachable_fraction", EstimateJson(unreachable, 8)},
                        {"stopped_share", stopped / n},
                        {"stopped_clean_share", share(stopped_clean)},
                        {"stopped_clean_of_reachable_share", share(stopped_clean_of_reachable)},
                        {"stopped_within_5_of_clean_share", share(stopped_promptly)},
                        {"stop_delay_actions", EstimateJson(stop_delay, 6)},
                        {"robot_faults", faults},  // episodes a robot fault ended (or did not let start)
                        {"dirt_curve", {{"mean", curve_mean}, {"two_sigma", curve_2sd}}}};
    // the learner's mean learned matrix
    std::vector<double> matrix;
    int learned = 0;
    for (const auto* e : eps) {
      const auto& m = (*e)["learned_transition"];
      if (m.empty()) continue;
      if (matrix.empty()) matrix.assign(m.size(), 0.0);
      for (size_t i = 0; i < m.size(); ++i) matrix[i] += m[i].get<double>();
      ++learned;
    }
    if (learned > 0) {
      for (double& x : matrix) x /= learned;
      s["mean_learned_transition"] = matrix;
    }
    // the simulator's true matrix, pooled over the episodes that measured it, and each learned
    // matrix's error against its own episode's (mean |learned - true| over the rows cleaning met)
    std::vector<double> pooled;
    std::vector<double> error, removal_error;
    // a class's true net removal from true counts c (k x k): what left it less what came in,
    // over what was truly it, clamped to [0, 1] as the learners' ρ (a class a clean reveals: 0);
    // -1 where cleaning met none of it
    auto net_removal = [](const std::vector<double>& c, size_t k, size_t j) {
      double row = 0.0, col = 0.0;
      for (size_t i = 0; i < k; ++i) row += c[j * k + i], col += c[i * k + j];
      return row > 0.0 ? std::clamp((row - col) / row, 0.0, 1.0) : -1.0;
    };
    std::vector<double> removal_sum;
    int removals = 0;
    for (const auto* e : eps) {
      if (!e->contains("true_transition_counts")) continue;
      const auto& counts = (*e)["true_transition_counts"];
      const size_t kk = counts.size();
      const size_t k = static_cast<size_t>(std::lround(std::sqrt(static_cast<double>(kk))));
      if (kk == 0 || k * k != kk) continue;
      if (pooled.empty()) pooled.assign(kk, 0.0);
      if (pooled.size() != kk) continue;
      std::vector<double> c(kk);
      for (size_t i = 0; i < kk; ++i) pooled[i] += c[i] = counts[i].get<double>();
      if (e->contains("learned_removal") && (*e)["learned_removal"].size() == k) {
        const auto& rho = (*e)["learned_removal"];
        double deviation = 0.0;
        int classes = 0;
        for (size_t j = 0; j < k; ++j) {
          const double truth = net_removal(c, k, j);
          if (truth < 0.0) continue;
          deviation += std::abs(rho[j].get<double>() - truth);
          ++classes;
        }
        if (classes > 0) removal_error.push_back(deviation / classes);
        if (removal_sum.empty()) removal_sum.assign(k, 0.0);
        for (size_t j = 0; j < k; ++j) removal_sum[j] += rho[j].get<double>();
        ++removals;
      }
      const auto& m = (*e)["learned_transition"];
      if (m.size() != kk) continue;
      double deviation = 0.0;
      int entries = 0;
      for (size_t i = 0; i < k; ++i) {
        double row = 0.0;
        for (size_t j = 0; j < k; ++j) row += c[i * k + j];
        if (!(row > 0.0)) continue;
        for (size_t j = 0; j < k; ++j) deviation += std::abs(m[i * k + j].get<double>() - c[i * k + j] / row), ++entries;
      }
      if (entries > 0) error.push_back(deviation / entries);
    }
    if (!pooled.empty()) {
      const size_t k = static_cast<size_t>(std::lround(std::sqrt(static_cast<double>(pooled.size()))));
      nlohmann::json rows = nlohmann::json::array();
      for (size_t i = 0; i < k; ++i) {
        double row = 0.0;
        for (size_t j = 0; j < k; ++j) row += pooled[i * k + j];
        for (size_t j = 0; j < k; ++j) rows.push_back(row > 0.0 ? nlohmann::json(pooled[i * k + j] / row) : nlohmann::json(nullptr));
      }
      s["true_transition"] = rows;  // null: a row no clean met
      nlohmann::json removal = nlohmann::json::array();
      for (size_t j = 0; j < k; ++j) {
        const double truth = net_removal(pooled, k, j);
        removal.push_back(truth >= 0.0 ? nlohmann::json(truth) : nlohmann::json(nullptr));
      }
      s["true_removal"] = removal;  // null: a class no clean met
    }
    if (!error.empty()) s["transition_error"] = EstimateJson(error, 7);
    // the learners' net removal (ρ) against the simulator's: what eq. 10's matrix cannot be
    // under observation noise (its diagonals count every flip), the noise-aware rates should
    if (removals > 0) {
      for (double& x : removal_sum) x /= removals;
      s["mean_learned_removal"] = removal_sum;
    }
    if (!removal_error.empty()) s["removal_error"] = EstimateJson(removal_error, 9);
    out[scenario][agent] = s;
  }
  return out;
}

namespace {

// Whether the episode re-cleaned one cell 5 or more times in a row for nothing: where the truth
// is known, a run after which the dirt was what it was before it (a run that took the last
// sticky bean in its fifth clean is work, not a failure); without it, any such run.
bool StuckRecleaning(const nlohmann::json& e) {
  const auto& actions = e["actions"];
  const bool truth = !e.contains("truth_available") || e["truth_available"].get<bool>();
  const nlohmann::json* dirt = e.contains("dirt_fraction") ? &e["dirt_fraction"] : nullptr;
  const bool curve = truth && dirt != nullptr && dirt->size() == actions.size() + 1;
  size_t start = 0;
  for (size_t i = 1; i <= actions.size(); ++i) {
    if (i < actions.size() && actions[i] == actions[start]) continue;
    // the run [start, i) of one cell
    if (i - start >= 5 && (!curve || (*dirt)[i].get<double>() >= (*dirt)[start].get<double>())) return true;
    start = i;
  }
  return false;
}

}  // namespace

nlohmann::json SummarizeFamily(const std::vector<nlohmann::json>& episodes) {
  // the oracle's actions to <= 5 % per (scenario, seed): the reference each episode is paired
  // with, where the oracle reached it (an oracle that never did is no reference: such pairs
  // are counted apart); [1] the same of the reachable dirt
  std::map<std::pair<std::string, uint64_t>, double> oracle[2];
  for (const auto& e : episodes) {
    if (e["agent"] != "oracle" || (e.contains("truth_available") && !e["truth_available"].get<bool>())) continue;
    for (int reach = 0; reach < 2; ++reach) {
      bool hit = false;
      const int t5 = ActionsTo5Pct(e, &hit, reach == 1);
      if (hit) oracle[reach][{e["scenario"].get<std::string>(), e["seed"].get<uint64_t>()}] = t5;
    }
  }
  std::map<std::string, std::vector<const nlohmann::json*>> by_agent;
  for (const auto& e : episodes) by_agent[e["agent"].get<std::string>()].push_back(&e);
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [agent, eps] : by_agent) {
    std::vector<double> to5, ratio, ratio_of_reachable;
    std::set<std::string> scenarios;
    int correct = 0, correct_of_reachable = 0, early = 0, early_unreachable = 0, late = 0, never = 0, stuck = 0,
        faulted = 0, with_truth = 0, unpaired = 0;
    bool privileged = false;
    for (const auto* e : eps) {
      scenarios.insert((*e)["scenario"].get<std::string>());
      privileged = privileged || (*e)["privileged"].get<bool>();
      stuck += StuckRecleaning(*e);
      // a robot fault ends an episode truncated (or before its first step): a fault, not a failure to stop
      const bool fault = RobotFaulted(*e);
      faulted += fault;
      never += (*e)["truncated"].get<bool>() && !fault;
      if (e->contains("truth_available") && !(*e)["truth_available"].get<bool>()) continue;
      ++with_truth;
      bool hit = false;
      const int t5 = ActionsTo5Pct(*e, &hit);
      to5.push_back(t5);
      const std::pair<std::string, uint64_t> key = {(*e)["scenario"].get<std::string>(), (*e)["seed"].get<uint64_t>()};
      const auto ref = oracle[0].find(key);
      if (ref != oracle[0].end() && ref->second > 0) ratio.push_back(t5 / ref->second);
      unpaired += ref == oracle[0].end();
      bool hit_r = false;
      const int t5_r = ActionsTo5Pct(*e, &hit_r, true);
      if (const auto ref_r = oracle[1].find(key); ref_r != oracle[1].end() && ref_r->second > 0) {
        ratio_of_reachable.push_back(t5_r / ref_r->second);
      }
      if ((*e)["stopped"].get<bool>()) {
        const double left = (*e)["final_dirt_fraction"].get<double>();
        const double out_of_reach = UnreachableLeft(*e);
        early += left - out_of_reach > 0.05;
        early_unreachable += left > 0.05 && left - out_of_reach <= 0.05;
        const int stop_step = static_cast<int>((*e)["actions"].size());
        const bool prompt = stop_step - t5 <= 5;
        correct += hit && left <= 0.05 && prompt;
        late += hit && left <= 0.05 && !prompt;
        correct_of_reachable += hit_r && left - out_of_reach <= 0.05 && stop_step - t5_r <= 5;
      }
    }
    const auto share = [&](int count) { return with_truth > 0 ? nlohmann::json(static_cast<double>(count) / with_truth) : nlohmann::json(); };
    out[agent] = {{"episodes", eps.size()},
                  {"scenarios", scenarios.size()},
                  {"privileged", privileged},
                  {"actions_to_5pct", EstimateJson(to5, 11)},
                  {"ratio_to_oracle", EstimateJson(ratio, 12)},
                  // the same of the dirt a clean could reach: a bean the airflow blew off the
                  // table is not scored as the action limit
                  {"ratio_to_oracle_of_reachable", EstimateJson(ratio_of_reachable, 13)},
                  // episodes with ground truth whose oracle (same scenario and seed) never
                  // reached 5 % or did not run: in no ratio
                  {"unpaired_with_oracle", unpaired},
                  {"stopped_within_5_of_clean_share", share(correct)},
                  // the same of the reachable dirt: stopped with at most 5 % left besides what
                  // is out of reach, within 5 actions of first reaching that
                  {"stopped_within_5_of_reachable_clean_share", share(correct_of_reachable)},
                  {"failures",
                   {{"stopped_with_dirt_left", early},
                    {"stopped_with_only_unreachable_dirt_left", early_unreachable},
                    {"stopped_late", late},
                    {"never_stopped", never},
                    {"robot_fault", faulted},
                    {"stuck_recleaning", stuck}}}};
  }
  return out;
}

int RunTournamentCommand(const TournamentOptions& opt) {
  namespace fs = std::filesystem;
  if (opt.seeds < 1) throw std::invalid_argument("--seeds = " + std::to_string(opt.seeds) + ": must be >= 1");
  // by the scenario's own name (what every episode records), however it was given: a name or a file
  std::map<std::string, core::Scenario> scenarios;
  std::vector<std::string> scenario_names;
  if (opt.observation_noise && opt.fidelity != "grid") {
    throw std::invalid_argument("--observation-noise: applies to --fidelity grid only (the physics camera's noise is "
                                "what the renderer and perception make of the scene)");
  }
  // a family's split: its scenarios, drawn (each named <family>-<seed>)
  std::vector<core::Scenario> given_scenarios;
  std::optional<core::Family> family;
  if (!opt.family.empty()) {
    family = core::LoadFamily(opt.family);
    const core::SeedRange range = core::SplitSeeds(*family, core::ParseSplit(opt.split));
    if (opt.family_scenarios < 1 || static_cast<uint64_t>(opt.family_scenarios) > range.count) {
      throw std::invalid_argument("--family-scenarios = " + std::to_string(opt.family_scenarios) + ": must be in [1, " +
                                  std::to_string(range.count) + "] (the " + opt.split + " split of " + family->name() + ")");
    }
    for (int i = 0; i < opt.family_scenarios; ++i) given_scenarios.push_back(core::GenerateFromFamily(*family, range.first + static_cast<uint64_t>(i)));
  } else {
    for (const auto& given : opt.scenarios) given_scenarios.push_back(core::LoadScenario(given));
  }
  for (size_t g = 0; g < given_scenarios.size(); ++g) {
    const std::string given = family ? given_scenarios[g].name() : opt.scenarios[g];
    core::Scenario s = given_scenarios[g];
    if (opt.max_actions > 0) s.mutable_mdp()->set_max_actions(opt.max_actions);
    if (opt.observation_noise) s.mutable_grid_fidelity()->set_observation_noise(*opt.observation_noise);
    core::ValidateScenario(s);
    for (const std::string& w : core::ScenarioWarnings(s)) std::fprintf(stderr, "scenario %s: warning: %s\n", s.name().c_str(), w.c_str());
    if (!scenarios.emplace(s.name(), s).second) {
      throw std::invalid_argument("--scenarios: two scenarios are named \"" + s.name() + "\" (" + given +
                                  " is one): give each a distinct name");
    }
    scenario_names.push_back(s.name());
  }
  agents::AgentOptions agent_options;
  agent_options.alpha = opt.agent_alpha;
  for (const auto& a : opt.agents) agents::MakeAgent(a, agent_options);  // validates names and options up front
  // recorded with every episode: a resumed run reuses only episodes run with the same options
  const nlohmann::json options_json = {{"alpha", opt.agent_alpha ? nlohmann::json(*opt.agent_alpha) : nlohmann::json()}};
  nlohmann::json run_json = {{"mode", opt.mode}, {"max_actions", opt.max_actions}};
  if (family) run_json["family"] = family->name();
  if (opt.observation_noise) run_json["observation_noise"] = *opt.observation_noise;
  fs::create_directories(opt.out);
  const std::string episodes_path = opt.out + "/episodes.jsonl";

  // resume: keep every complete line of a previous run with the same fidelity
  agents::TournamentPlan plan;
  plan.scenarios = scenario_names;
  plan.agents = opt.agents;
  for (int i = 0; i < opt.seeds; ++i) plan.seeds.push_back(opt.seed_base + static_cast<uint64_t>(i));
  plan.threads = opt.threads;
  std::vector<nlohmann::json> episodes;
  std::string jsonl;
  size_t malformed = 0;
  std::string first_malformed;
  if (std::ifstream in(episodes_path); in) {
    std::string line;
    while (std::getline(in, line)) {
      nlohmann::json e = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
      if (e.is_discarded() || !e.is_object() || !e.contains("seed") || !e["seed"].is_number_unsigned() ||
          !e.contains("scenario") || !e["scenario"].is_string() || !e.contains("agent") || !e["agent"].is_string()) {
        continue;  // a torn line: run that episode again
      }
      // episodes of other runs (another fidelity, --mode, --max-actions, agent options, other
      // scenarios or agents) stay in the file, each with its options, but count only for their
      // own run; so do lines this version cannot read as its own (older ones without a field,
      // edited ones): kept, never counted, their episodes run again
      std::string why = report::CheckEpisodeJson(e);
      if (why.empty() && !(e.contains("agent_options") && e.contains("run_options"))) why = "no run options";
      if (!why.empty() && malformed++ == 0) first_malformed = why;
      const auto key = std::make_tuple(e["scenario"].get<std::string>(), e["agent"].get<std::string>(), e["seed"].get<uint64_t>());
      const bool ours = why.empty() && e["fidelity"] == opt.fidelity && e["agent_options"] == options_json &&
                        e["run_options"] == run_json && scenarios.count(std::get<0>(key)) &&
                        std::find(opt.agents.begin(), opt.agents.end(), std::get<1>(key)) != opt.agents.end();
      if (ours && plan.done.count(key)) continue;  // never counted twice
      jsonl += line + "\n";
      if (!ours) continue;
      plan.done.insert(key);
      episodes.push_back(std::move(e));
    }
  }
  if (malformed > 0) {
    std::fprintf(stderr, "resuming: %zu lines of %s are not this version's episode records (the first: %s): kept, not counted\n",
                 malformed, episodes_path.c_str(), first_malformed.c_str());
  }
  if (!plan.done.empty()) std::fprintf(stderr, "resuming: %zu episodes already in %s\n", plan.done.size(), episodes_path.c_str());

  const bool tty = isatty(fileno(stderr));
  std::shared_ptr<server::Remote> remote;
  if (!opt.remote.empty()) {
    server::RemoteOptions ro;
    if (const char* token = std::getenv("CLEANARENA_TOKEN"); token && *token) ro.token = token;
    if (!opt.tls_ca.empty()) ro.tls_root_certs = core::ReadFile(opt.tls_ca, "--tls-ca");
    ro.tls_server_name = opt.tls_server_name;
    ro.probs_encoding = opt.probs_encoding;
    if (!opt.tls_client_cert.empty()) ro.tls_client_cert = core::ReadFile(opt.tls_client_cert, "--tls-client-cert");
    if (!opt.tls_client_key.empty()) ro.tls_client_key = core::ReadFile(opt.tls_client_key, "--tls-client-key");
    // frames for the records that keep them (every session sends them: a session serves
    // every seed of its scenario, and a video needs only the first's)
    ro.send_images = !opt.record.empty() && (opt.record_frames || opt.videos);
    remote = std::make_shared<server::Remote>(opt.remote, ro);
  }
  const auto make_env = [&](const std::string& name) -> std::unique_ptr<core::Env> {
    if (remote) return std::make_unique<server::RemoteEnv>(remote, scenarios.at(name), opt.fidelity, opt.mode);
    return MakeEnv(scenarios.at(name), opt.fidelity, opt.mode);
  };
  const auto make_agent = [&](const std::string& name) { return agents::MakeAgent(name, agent_options); };
  // recording: one file per episode as it ends, on its own thread; the dataset at the end
  agents::SinkFactory make_sink;
  std::map<std::string, std::string> env_args;  // per scenario
  if (opt.probs_encoding != "float32" && opt.remote.empty()) {
    throw std::invalid_argument("--probs-encoding " + opt.probs_encoding + ": applies to --remote envs only (local envs hand over float32)");
  }
  if (opt.videos && opt.record.empty()) {
    throw std::invalid_argument("--videos: needs --record DIR (the videos are made from the records)");
  }
  if (!opt.record.empty()) {
    fs::create_directories(opt.record + "/episodes");
    for (const auto& [name, s] : scenarios) {
      std::string text;
      google::protobuf::TextFormat::PrintToString(s, &text);
      env_args[name] = record::EnvArgsJson(name, text, opt.fidelity, opt.mode);
    }
    make_sink = [&](const std::string& scenario, const std::string& agent, uint64_t seed) -> std::unique_ptr<agents::StepSink> {
      record::RecordOptions ro;
      ro.frames = opt.record_frames || (opt.videos && seed == opt.seed_base);  // a video's episode has its frames
      return std::make_unique<record::EpisodeRecorder>(record::EpisodePath(opt.record, scenario, agent, seed), env_args.at(scenario), ro);
    };
    size_t unrecorded = 0;
    for (const auto& [scenario, agent, seed] : plan.done) unrecorded += !fs::exists(record::EpisodePath(opt.record, scenario, agent, seed));
    if (unrecorded > 0) {
      std::fprintf(stderr, "record: %zu episodes of %s were run without --record %s and are not in its dataset (a new --out records them)\n",
                   unrecorded, episodes_path.c_str(), opt.record.c_str());
    }
  }
  agents::RunTournament(plan, make_env, make_agent,
                        [&](const agents::EpisodeRecord& r, int finished, int total) {
                          nlohmann::json e = report::EpisodeJson(r);
                          e["agent_options"] = options_json;
                          e["run_options"] = run_json;
                          jsonl += e.dump() + "\n";
                          episodes.push_back(std::move(e));
                          core::WriteFileAtomically(episodes_path, jsonl);
                          if (tty) {
                            const int width = 30, filled = total ? width * finished / total : width;
                            std::fprintf(stderr, "\r[%s%s] %d/%d  %s %s seed %llu   ", std::string(static_cast<size_t>(filled), '#').c_str(),
                                         std::string(static_cast<size_t>(width - filled), '.').c_str(), finished, total,
                                         r.scenario.c_str(), r.agent.c_str(), static_cast<unsigned long long>(r.seed));
                            if (finished == total) std::fprintf(stderr, "\n");
                          }
                        },
                        make_sink);
  if (!opt.record.empty()) {
    const int demos = record::AssembleDataset(opt.record);
    std::printf("record: %s/dataset.hdf5 (%d episodes; one file each in %s/episodes)\n", opt.record.c_str(), demos, opt.record.c_str());
  }
  if (opt.videos) {
    fs::create_directories(opt.out + "/videos");
    for (const std::string& scenario : scenario_names) {
      for (const std::string& agent : opt.agents) {
        const std::string file = record::EpisodePath(opt.record, scenario, agent, opt.seed_base);
        if (!fs::exists(file)) continue;  // run before without --record
        const std::string video = opt.out + "/videos/" + fs::path(file).stem().string() + ".mp4";
        const VideoResult v = WriteEpisodeVideo(record::ReadDemo(file, "demo_0"), video);
        std::printf("video: %s (%d frames, %s)\n", video.c_str(), v.frames, v.codec.c_str());
      }
    }
  }
  nlohmann::json summary = {{"fidelity", opt.fidelity}, {"mode", opt.mode}, {"scenarios", Summarize(episodes)}};
  if (family) {
    summary["family"] = {{"name", family->name()}, {"split", opt.split}, {"scenarios", opt.family_scenarios},
                         {"agents", SummarizeFamily(episodes)}};
  }
  core::WriteFileAtomically(opt.out + "/summary.json", summary.dump(2) + "\n");

  // the table on the terminal: per scenario, or for a family per agent over its scenarios
  if (family) {
    std::printf("family %s, %s split, %d scenarios x %d seeds\n", family->name().c_str(), opt.split.c_str(), opt.family_scenarios, opt.seeds);
    std::printf("%-28s %4s %18s %18s %18s %8s %9s %8s %8s %8s %8s %8s %8s\n", "agent", "eps", "actions to 5%", "x oracle",
                "x oracle, reach", "stop ok", "ok, reach", "early", "unreach", "late", "never", "stuck", "fault");
    for (const auto& [agent, s] : summary["family"]["agents"].items()) {
      char to5[40] = "n/a", ratio[40] = "n/a", ratio_r[40] = "n/a", ok[16] = "n/a", ok_r[16] = "n/a";
      if (!s["actions_to_5pct"].is_null()) {
        std::snprintf(to5, sizeof to5, "%8.1f [%4.0f,%4.0f]", s["actions_to_5pct"]["mean"].get<double>(),
                      s["actions_to_5pct"]["ci95"][0].get<double>(), s["actions_to_5pct"]["ci95"][1].get<double>());
        std::snprintf(ok, sizeof ok, "%.0f%%", 100 * s["stopped_within_5_of_clean_share"].get<double>());
        std::snprintf(ok_r, sizeof ok_r, "%.0f%%", 100 * s["stopped_within_5_of_reachable_clean_share"].get<double>());
      }
      if (!s["ratio_to_oracle"].is_null()) {
        std::snprintf(ratio, sizeof ratio, "%5.2f [%4.2f,%4.2f]", s["ratio_to_oracle"]["mean"].get<double>(),
                      s["ratio_to_oracle"]["ci95"][0].get<double>(), s["ratio_to_oracle"]["ci95"][1].get<double>());
      }
      if (!s["ratio_to_oracle_of_reachable"].is_null()) {
        std::snprintf(ratio_r, sizeof ratio_r, "%5.2f [%4.2f,%4.2f]", s["ratio_to_oracle_of_reachable"]["mean"].get<double>(),
                      s["ratio_to_oracle_of_reachable"]["ci95"][0].get<double>(), s["ratio_to_oracle_of_reachable"]["ci95"][1].get<double>());
      }
      const auto& f = s["failures"];
      std::printf("%-28s %4d %18s %18s %18s %8s %9s %8d %8d %8d %8d %8d %8d\n", (agent + (s["privileged"].get<bool>() ? " (privileged)" : "")).c_str(),
                  s["episodes"].get<int>(), to5, ratio, ratio_r, ok, ok_r, f["stopped_with_dirt_left"].get<int>(),
                  f["stopped_with_only_unreachable_dirt_left"].get<int>(), f["stopped_late"].get<int>(),
                  f["never_stopped"].get<int>(), f["stuck_recleaning"].get<int>(), f["robot_fault"].get<int>());
    }
    for (const auto& [agent, s] : summary["family"]["agents"].items()) {
      if (!summary["family"]["agents"].contains("oracle")) break;  // no ratios to leave anything out of
      if (const int unpaired = s["unpaired_with_oracle"].get<int>(); unpaired > 0 && agent != "oracle") {
        std::printf("x oracle of %s: %d episodes left out, their oracle never reached 5 %% (or did not run)\n", agent.c_str(), unpaired);
      }
    }
  }
  if (!family) {
    std::printf("%-14s %-28s %4s %18s %14s %12s %10s %12s\n", "scenario", "agent", "eps", "actions to 5%", "final dirt",
                "travel", "sim [s]", "stop clean");
  }
  for (const auto& [scenario, agents_json] : summary["scenarios"].items()) {
    if (family) break;
    for (const auto& [agent, s] : agents_json.items()) {
      // what needs ground truth is "n/a" where the env had none (a real robot)
      char to5[40] = "n/a", dirt[24] = "n/a", clean[24] = "n/a";
      if (!s["actions_to_5pct"].is_null()) {
        std::snprintf(to5, sizeof to5, "%8.1f [%4.0f,%4.0f]", s["actions_to_5pct"]["mean"].get<double>(),
                      s["actions_to_5pct"]["ci95"][0].get<double>(), s["actions_to_5pct"]["ci95"][1].get<double>());
        std::snprintf(dirt, sizeof dirt, "%.1f%%", 100 * s["final_dirt_fraction"]["mean"].get<double>());
        std::snprintf(clean, sizeof clean, "%.0f%%", 100 * s["stopped_clean_share"].get<double>());
      }
      std::printf("%-14s %-28s %4d %18s %14s %12.1f %10.1f %12s\n", scenario.c_str(),
                  (agent + (s["privileged"].get<bool>() ? " (privileged)" : "")).c_str(), s["episodes"].get<int>(), to5,
                  dirt, s["travel_cells"]["mean"].get<double>(), s["sim_seconds"]["mean"].get<double>(), clean);
    }
  }
  // episodes a robot fault ended or did not let start: said, not left to a share that leaves them out
  for (const auto& [scenario, agents_json] : summary["scenarios"].items()) {
    for (const auto& [agent, s] : agents_json.items()) {
      if (const int faults = s["robot_faults"].get<int>(); faults > 0) {
        std::printf("robot faults: %s %s: %d of %d episodes (episodes.jsonl has each one's)\n", scenario.c_str(), agent.c_str(),
                    faults, s["episodes"].get<int>());
      }
    }
  }
  std::set<std::string> settings_shown;  // a family's scenarios share their agents' settings: each line once
  for (const auto& [scenario, agents_json] : summary["scenarios"].items()) {
    for (const auto& [agent, s] : agents_json.items()) {
      for (const auto& setting : s["agent_settings"]) {
        const std::string where = family ? family->name() : scenario;
        const std::string line = "settings: " + where + " " + agent + ": " + setting.get<std::string>();
        if (settings_shown.insert(line).second) std::printf("%s\n", line.c_str());
      }
    }
  }
  std::fflush(stdout);
  if (!opt.plot_script.empty() && fs::exists(opt.plot_script)) {
    if (RunProgram({"/usr/bin/python3", opt.plot_script, opt.out}, false) != 0) {
      std::fprintf(stderr, "plots: /usr/bin/python3 %s failed (is python3-matplotlib installed?)\n", opt.plot_script.c_str());
    }
  }
  const std::string html = WriteHtmlReport(opt.out, summary, scenarios);
  std::printf("report: %s/summary.json, %s/episodes.jsonl, %s\n", opt.out.c_str(), opt.out.c_str(), html.c_str());
  return 0;
}

}  // namespace cleanarena::apps
