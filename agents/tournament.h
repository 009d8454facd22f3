#pragma once

/// Tournaments: agents × scenarios × paired seeds (every agent meets the same seeds), run on
/// worker threads, each with envs of its own. Depends only on env/core: the envs come from a
/// factory, so the same tournament runs on GridEnv, CleaningEnv or a remote env. Persistence
/// and reports belong to the caller (on_episode sees each finished episode, under a lock).

#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "agents/agent.h"
#include "agents/episode.h"
#include "env/core/env.h"

namespace cleanarena::agents {

using EnvFactory = std::function<std::unique_ptr<core::Env>(const std::string& scenario)>;
using AgentFactory = std::function<std::unique_ptr<Agent>(const std::string& agent)>;
/// A StepSink for one episode (a recorder), or nullptr for none.
using SinkFactory = std::function<std::unique_ptr<StepSink>(const std::string& scenario, const std::string& agent, uint64_t seed)>;

struct TournamentPlan {
  std::vector<std::string> scenarios;
  std::vector<std::string> agents;
  std::vector<uint64_t> seeds;
  int threads = 1;  // worker threads, [1, 64]
  /// (scenario, agent, seed) already done (a resumed run): skipped.
  std::set<std::tuple<std::string, std::string, uint64_t>> done;
};

/// Runs every missing episode; on_episode(record, finished, total) is called once per
/// episode, serialised; make_sink, when given, makes each episode's StepSink (called on the
/// episode's thread, as the sink's hooks are). Throws what an env, agent or sink throws
/// (after the workers stop).
void RunTournament(const TournamentPlan& plan, const EnvFactory& make_env, const AgentFactory& make_agent,
                   const std::function<void(const EpisodeRecord&, int finished, int total)>& on_episode,
                   const SinkFactory& make_sink = nullptr);

/// Settings a tournament applies to every agent that has them.
struct AgentOptions {
  /// Overrides the learners' α (eq. 5/6), [0, 1]; unset: each env's own (Spec::reward_alpha).
  std::optional<double> alpha = std::nullopt;
};

/// The agents every tournament knows: transition-learner, lookahead, boustrophedon, random,
/// oracle and oracle-nearest (both privileged). Throws std::invalid_argument naming the known
/// ones, or an option out of range.
std::unique_ptr<Agent> MakeAgent(const std::string& name, const AgentOptions& options = {});
std::vector<std::string> KnownAgents();

}  // namespace cleanarena::agents
