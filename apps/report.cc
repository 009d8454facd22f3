#include "apps/report.h"

#include <cmath>

namespace cleanarena::report {

nlohmann::json EpisodeJson(const agents::EpisodeRecord& r) {
  return {{"scenario", r.scenario},
          {"fidelity", r.fidelity},
          {"agent", r.agent},
          {"privileged", r.privileged},
          {"agent_settings", r.agent_settings},
          {"seed", r.seed},
          {"actions", r.actions},
          {"dirt_fraction", r.dirt_fraction},
          {"unreachable_fraction", r.unreachable_fraction},
          {"total_reward", r.total_reward},
          {"travel_m", r.travel_m},
          {"seconds", r.seconds},
          {"stopped", r.stopped},
          {"truncated", r.truncated},
          {"truth_available", r.truth_available},
          {"final_dirt_fraction", r.truth_available ? nlohmann::json(r.final_dirt_fraction) : nlohmann::json(nullptr)},
          {"final_unreachable_fraction", r.truth_available ? nlohmann::json(r.final_unreachable_fraction) : nlohmann::json(nullptr)},
          {"fault", r.fault},
          {"cell_size_m", r.cell_size_m},
          {"rows", r.rows},
          {"cols", r.cols},
          {"max_actions", r.max_actions},
          {"learned_transition", r.learned_transition},
          {"learned_removal", r.learned_removal},
          {"true_transition_counts", r.true_transition_counts},
          {"final_dominant_class", r.final_dominant_class},
          {"class_colors", r.class_colors}};
}

std::string CheckEpisodeJson(const nlohmann::json& e) {
  if (!e.is_object()) return "the line is not an object";
  auto is = [&](const char* field, auto test) { return e.contains(field) && test(e[field]); };
  auto all = [](const nlohmann::json& v, auto test) {
    if (!v.is_array()) return false;
    for (const auto& x : v) {
      if (!test(x)) return false;
    }
    return true;
  };
  auto number = [](const nlohmann::json& v) { return v.is_number() && std::isfinite(v.get<double>()); };
  auto integer = [](const nlohmann::json& v) { return v.is_number_integer(); };
  auto unsigned_int = [](const nlohmann::json& v) { return v.is_number_unsigned(); };
  auto text = [](const nlohmann::json& v) { return v.is_string(); };
  auto flag = [](const nlohmann::json& v) { return v.is_boolean(); };
  for (const char* f : {"scenario", "fidelity", "agent", "agent_settings", "fault"}) {
    if (!is(f, text)) return std::string(f) + ": must be a string";
  }
  for (const char* f : {"privileged", "stopped", "truncated", "truth_available"}) {
    if (!is(f, flag)) return std::string(f) + ": must be true or false";
  }
  for (const char* f : {"total_reward", "travel_m", "seconds"}) {
    if (!is(f, number)) return std::string(f) + ": must be a finite number";
  }
  if (!is("cell_size_m", [&](const nlohmann::json& v) { return number(v) && v.get<double>() > 0; })) {
    return "cell_size_m: must be a number > 0";
  }
  for (const char* f : {"seed", "rows", "cols", "max_actions"}) {
    if (!is(f, unsigned_int)) return std::string(f) + ": must be an integer >= 0";
  }
  if (!is("actions", [&](const nlohmann::json& v) { return all(v, integer); })) return "actions: must be integers";
  // without ground truth (a real robot) the record has no dirt curve; with it, one value a step
  const bool truth = e["truth_available"].get<bool>();
  if (!is("dirt_fraction", [&](const nlohmann::json& v) { return (!truth || !v.empty()) && all(v, number); })) {
    return "dirt_fraction: must be numbers, at least one where there is ground truth";
  }
  if (!is("final_dirt_fraction", [&](const nlohmann::json& v) { return number(v) || (v.is_null() && !truth); })) {
    return "final_dirt_fraction: must be a number (null only without ground truth)";
  }
  if (!is("learned_transition", [&](const nlohmann::json& v) { return all(v, number); })) return "learned_transition: must be numbers";
  // optional: episodes written before they existed have none
  if (e.contains("final_unreachable_fraction") && !(number(e["final_unreachable_fraction"]) || (e["final_unreachable_fraction"].is_null() && !truth))) {
    return "final_unreachable_fraction: must be a number (null only without ground truth)";
  }
  // a value a step as dirt_fraction's, each at most that step's dirt; optional (episodes
  // written before it existed), empty where a record has none
  if (e.contains("unreachable_fraction") && !(e["unreachable_fraction"].is_array() && e["unreachable_fraction"].empty())) {
    const nlohmann::json& u = e["unreachable_fraction"];
    bool ok = all(u, number) && u.size() == e["dirt_fraction"].size();
    for (size_t t = 0; ok && t < u.size(); ++t) {
      ok = u[t].get<double>() >= 0.0 && u[t].get<double>() <= e["dirt_fraction"][t].get<double>();
    }
    if (!ok) return "unreachable_fraction: must be numbers in [0, dirt_fraction], one per dirt_fraction value";
  }
  if (e.contains("learned_removal") && !all(e["learned_removal"], [&](const nlohmann::json& v) {
        return number(v) && v.get<double>() >= 0.0 && v.get<double>() <= 1.0;
      })) {
    return "learned_removal: must be numbers in [0, 1]";
  }
  if (e.contains("true_transition_counts") && !all(e["true_transition_counts"], unsigned_int)) {
    return "true_transition_counts: must be integers >= 0";
  }
  if (!is("final_dominant_class", [&](const nlohmann::json& v) { return all(v, integer); })) return "final_dominant_class: must be integers";
  if (!is("class_colors", [&](const nlohmann::json& v) { return all(v, number); })) return "class_colors: must be numbers";
  return "";
}

}  // namespace cleanarena::report
