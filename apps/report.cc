#include "apps/report.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace cleanarena::report {

nlohmann::json EpisodeJson(const agents::EpisodeRecord& r) {
  return {{"scenario", r.scenario},
          {"fidelity", r.fidelity},
          {"agent", r.agent},
          {"seed", r.seed},
          {"actions", r.actions},
          {"dirt_fraction", r.dirt_fraction},
          {"total_reward", r.total_reward},
          {"travel_m", r.travel_m},
          {"seconds", r.seconds},
          {"stopped", r.stopped},
          {"truncated", r.truncated},
          {"final_dirt_fraction", r.final_dirt_fraction}};
}

Moments ComputeMoments(const std::vector<double>& values) {
  Moments m;
  if (values.empty()) return m;
  double sum = 0.0;
  for (double v : values) sum += v;
  m.mean = sum / static_cast<double>(values.size());
  double sq = 0.0;
  for (double v : values) sq += (v - m.mean) * (v - m.mean);
  m.stddev = values.size() > 1 ? std::sqrt(sq / static_cast<double>(values.size() - 1)) : 0.0;
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  m.min = *lo;
  m.max = *hi;
  return m;
}

nlohmann::json MomentsJson(const Moments& m) {
  return {{"mean", m.mean}, {"stddev", m.stddev}, {"min", m.min}, {"max", m.max}};
}

nlohmann::json SummaryJson(const std::vector<agents::EpisodeRecord>& records) {
  std::map<std::string, std::vector<const agents::EpisodeRecord*>> by_agent;
  for (const auto& r : records) by_agent[r.agent].push_back(&r);
  nlohmann::json agents = nlohmann::json::object();
  for (const auto& [agent, episodes] : by_agent) {
    std::vector<double> actions, dirt, reward, travel;
    for (const auto* r : episodes) {
      actions.push_back(static_cast<double>(r->actions.size()));
      dirt.push_back(r->final_dirt_fraction);
      reward.push_back(r->total_reward);
      travel.push_back(r->travel_m);
    }
    agents[agent] = {{"episodes", episodes.size()},
                     {"actions", MomentsJson(ComputeMoments(actions))},
                     {"final_dirt_fraction", MomentsJson(ComputeMoments(dirt))},
                     {"total_reward", MomentsJson(ComputeMoments(reward))},
                     {"travel_m", MomentsJson(ComputeMoments(travel))}};
  }
  return agents;
}

}  // namespace cleanarena::report
