#include "agents/episode.h"

#include <algorithm>
#include <limits>

#include "env/core/errors.h"
#include "env/core/rng.h"

namespace cleanarena::agents {

int ActionsToDirtFraction(const EpisodeRecord& record, double fraction) {
  const auto& d = record.dirt_fraction;
  const auto hit = std::find_if(d.begin(), d.end(), [&](double x) { return x <= fraction; });
  return hit == d.end() ? -1 : static_cast<int>(hit - d.begin());
}

uint64_t AgentSeed(uint64_t episode_seed) { return core::DeriveSeed(episode_seed, 0xA6E27); }

EpisodeRecord RunEpisode(core::Env& env, Agent& agent, uint64_t seed, StepSink* sink) {
  EpisodeRecord record;
  record.scenario = env.spec().scenario;
  record.fidelity = env.spec().fidelity;
  record.agent = agent.name();
  record.privileged = agent.privileged();
  record.seed = seed;
  record.cell_size_m = env.spec().grid.cell_size_m();
  record.rows = env.spec().grid.rows();
  record.cols = env.spec().grid.cols();
  record.max_actions = env.spec().max_actions;
  const core::StepResult* reset = nullptr;
  try {
    reset = &env.Reset(seed);
  } catch (const core::RobotFault& e) {
    record.fault = std::string("reset: ") + e.what();
    record.truth_available = false;
    record.truncated = true;
    record.final_dirt_fraction = record.final_unreachable_fraction = std::numeric_limits<double>::quiet_NaN();
    return record;
  }
  const core::StepResult& first = *reset;
  record.truth_available = first.info.privileged.available;
  bool true_counts = !first.info.privileged.true_transitions.empty();
  record.true_transition_counts.assign(first.info.privileged.true_transitions.size(), 0);
  record.dirt_fraction.push_back(first.info.privileged.dirt_fraction);
  record.unreachable_fraction.push_back(first.info.privileged.unreachable_fraction);
  if (sink) sink->OnReset(env, seed, first);
  agent.Reset(env.spec(), first, AgentSeed(seed));
  while (env.episode_running()) {
    const core::Action action = agent.Act(env.last());
    const core::StepResult& result = env.Step(action);
    if (sink) sink->OnStep(env, action, result);
    agent.Observe(result);
    record.actions.push_back(action.index);
    record.truth_available = record.truth_available && result.info.privileged.available;
    record.dirt_fraction.push_back(result.info.privileged.dirt_fraction);
    record.unreachable_fraction.push_back(result.info.privileged.unreachable_fraction);
    const std::vector<int32_t>& moved = result.info.privileged.true_transitions;
    true_counts = true_counts && moved.size() == record.true_transition_counts.size();
    if (true_counts) {
      for (size_t i = 0; i < moved.size(); ++i) record.true_transition_counts[i] += moved[i];
    }
    record.fault = result.info.fault;
    record.total_reward += result.reward;
    record.travel_m += result.info.travel_m;
    record.seconds += result.info.action_seconds;
    record.stopped = action.index == env.spec().stop_action();
    record.truncated = result.truncated;
  }
  record.final_dirt_fraction = record.dirt_fraction.back();
  record.final_unreachable_fraction = env.last().info.privileged.unreachable_fraction;
  if (!true_counts || !record.truth_available) record.true_transition_counts.clear();
  if (!record.truth_available) {  // zeros would read as a clean table
    record.dirt_fraction.clear();
    record.unreachable_fraction.clear();
    record.final_dirt_fraction = std::numeric_limits<double>::quiet_NaN();
    record.final_unreachable_fraction = std::numeric_limits<double>::quiet_NaN();
  }
  record.learned_transition = agent.LearnedTransition();
  record.learned_removal = agent.LearnedRemoval();
  record.agent_settings = agent.settings();
  const core::Observation& obs = env.last().observation;
  const int k = env.spec().num_classes;
  for (int c = 0; c < env.spec().num_cells(); ++c) {
    const float* p = &obs.class_probs[static_cast<size_t>(c * k)];
    record.final_dominant_class.push_back(static_cast<int>(std::max_element(p, p + k) - p));
  }
  record.class_colors = env.class_colors();
  if (sink) sink->OnEnd(record);
  return record;
}

}  // namespace cleanarena::agents
