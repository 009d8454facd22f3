// belief_trace: one episode of a learner, step by step, its belief against the simulator's
// truth — what showed why the occluded learner stopped late (docs/mdp.md#noise-aware-value-and-
// stopping: a clean's reach, hidden cells, Uncover). SEED is the episode's, as a tournament's
// episodes.jsonl records it: the env and the agent are seeded as in a tournament, so the trace
// is that episode.
//
//   belief_trace SCENARIO SEED [--fidelity physics|grid] [--mode retract|occluded]
//                [--agent transition-learner|lookahead] [--actions N]
//
// Per step, before the agent acts on it: the action it chooses, the true dirt fraction, its stop
// statistic (the bound over what the first observation showed, stop at <= 0.05), E[Σu] and its
// sd, the bound, the rate a clean leaves (± sd), the reaches, the cells in view, the pending
// cells, the outcomes seen; then every cell the belief holds dirt in, or the truth does:
// "cell: E[u]/sd (u E[u] before the efficacy, e efficacy, t true dirt share, in view, p observed
// class shares)"; then each class's observed share summed over the table's cells ("SUM": what
// the camera shows of it in all, however it spreads over cells). Privileged: a study tool, never an agent.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "agents/episode.h"
#include "agents/lookahead_planner.h"
#include "agents/transition_learner.h"
#include "env/core/scenario.h"
#include "env/grid_env.h"
#include "env/sim/sim_env.h"

namespace {

using namespace cleanarena;

int Usage(const char* why) {
  std::fprintf(stderr,
               "belief_trace: %s\nusage: belief_trace SCENARIO SEED [--fidelity physics|grid] [--mode retract|occluded] "
               "[--agent transition-learner|lookahead] [--actions N (1..1000)]\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return Usage("a scenario (name or file) and a seed are required");
  char* end = nullptr;
  const unsigned long long seed = std::strtoull(argv[2], &end, 10);
  if (*end != '\0' || argv[2][0] == '-') return Usage("SEED must be a non-negative integer");
  std::string fidelity = "physics", mode = "retract", agent_name = "transition-learner";
  long actions = 40;
  for (int i = 3; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) return Usage(("flag " + flag + " needs a value").c_str());
    const std::string value = argv[++i];
    auto one_of = [&](std::string& into, const char* a, const char* b) {
      if (value != a && value != b) return false;
      into = value;
      return true;
    };
    if (flag == "--fidelity") {
      if (!one_of(fidelity, "physics", "grid")) return Usage(("--fidelity " + value + ": must be physics or grid").c_str());
    } else if (flag == "--mode") {
      if (!one_of(mode, "retract", "occluded")) return Usage(("--mode " + value + ": must be retract or occluded").c_str());
    } else if (flag == "--agent") {
      if (!one_of(agent_name, "transition-learner", "lookahead")) {
        return Usage(("--agent " + value + ": must be transition-learner or lookahead").c_str());
      }
    } else if (flag == "--actions") {
      actions = std::strtol(value.c_str(), &end, 10);
      if (*end != '\0' || actions < 1 || actions > 1000) return Usage(("--actions " + value + ": must be an integer in 1..1000").c_str());
    } else {
      return Usage((flag + ": not a flag of this tool").c_str());
    }
  }
  try {
    const core::Scenario scenario = core::LoadScenario(argv[1]);
    std::unique_ptr<core::Env> env;
    if (fidelity == "grid") {
      env = std::make_unique<env::GridEnv>(scenario);
    } else {
      env = sim::MakeSimCleaningEnv(scenario, mode == "occluded" ? env::ObservationMode::kOccluded : env::ObservationMode::kRetract);
    }
    std::unique_ptr<agents::TransitionLearner> agent;
    if (agent_name == "lookahead") {
      agent = std::make_unique<agents::LookaheadPlanner>();
    } else {
      agent = std::make_unique<agents::TransitionLearner>();
    }
    core::StepResult r = env->Reset(seed);
    agent->Reset(env->spec(), r, agents::AgentSeed(seed));  // as RunEpisode seeds it
    const int n = env->spec().num_cells();
    for (long t = 0; t < actions; ++t) {
      const core::Action a = agent->Act(r);
      const agents::DirtBelief::Expectation& d = agent->dirt();
      int in_view = 0;
      for (int c = 0; c < n; ++c) in_view += r.observation.observed[static_cast<size_t>(c)];
      std::string pending;
      for (int c = 0; c < n; ++c) {
        if (!agent->pending().empty() && agent->pending()[static_cast<size_t>(c)] > 0) pending += (pending.empty() ? "" : ",") + std::to_string(c);
      }
      std::printf("t=%ld act=%d truth=%.3f stat=%.4f E=%.3f sd=%.3f upper=%.3f shown=%.3f stay=%.3f+-%.3f reach=%.2f,%.2f in_view=%d pending=%s seen=%d\n",
                  t, a.index, r.info.privileged.dirt_fraction, agent->StopStatistic(r.observation), d.total, std::sqrt(d.variance),
                  d.Upper(1.645), d.at_reset, d.stay, d.stay_sd, d.reach[0], d.reach[1], in_view, pending.empty() ? "-" : pending.c_str(),
                  agent->seen_cleans());
      const agents::ReadingModel reading = agent->Reading();
      std::string rates;
      for (size_t j = 0; j < reading.removal.size(); ++j) {
        char rate[64];
        std::snprintf(rate, sizeof rate, " %zu:%.4f+-%.4f(%.4f)", j, reading.removal[j],
                      reading.removal_variance.empty() ? 0.0 : std::sqrt(reading.removal_variance[j]),
                      j < reading.measured.size() ? reading.measured[j] : reading.removal[j]);
        rates += rate;
      }
      std::printf("   removal%s\n", rates.c_str());
      std::string cells;
      const auto& truth = r.info.privileged.dirt_per_cell;
      for (int c = 0; c < n; ++c) {
        const size_t i = static_cast<size_t>(c);
        const double true_share = i < truth.size() ? truth[i] : 0.0;
        if (d.now.size() <= i || (d.now[i] < 0.002 && true_share <= 0.0)) continue;
        char cell[128];
        std::snprintf(cell, sizeof cell, " %d:%.3f/%.3f(u%.3f,e%.2f,t%.2f,%s,p", c, d.now[i], std::sqrt(d.var[i]), d.unscaled[i], d.efficacy[i], true_share,
                      r.observation.observed[i] ? "seen" : "hidden");
        cells += cell;
        const int k = env->spec().num_classes;
        for (int j = 0; j < k; ++j) {  // the cell's observed class distribution
          char prob[16];
          std::snprintf(prob, sizeof prob, "%s%.3f", j == 0 ? "" : "/", r.observation.class_probs[i * static_cast<size_t>(k) + static_cast<size_t>(j)]);
          cells += prob;
        }
        cells += ")";
      }
      std::printf("   %s\n", cells.c_str());
      const int k = env->spec().num_classes;
      std::printf("   SUM");
      for (int j = 0; j < k; ++j) {
        double total = 0.0;
        for (int c = 0; c < n; ++c) total += r.observation.class_probs[static_cast<size_t>(c * k + j)];
        std::printf(" %d:%.3f", j, total);
      }
      std::printf("\n");
      if (a.index == env->spec().stop_action() || !env->episode_running()) break;
      r = env->Step(a);
      agent->Observe(r);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "belief_trace: %s\n", e.what());
    return 2;
  }
  return 0;
}
