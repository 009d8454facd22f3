#include "agents/tournament.h"

#include <atomic>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "agents/coverage_agents.h"
#include "agents/lookahead_planner.h"
#include "agents/random_agent.h"
#include "agents/transition_learner.h"
#include "env/core/errors.h"

namespace cleanarena::agents {

std::vector<std::string> KnownAgents() {
  return {"transition-learner", "lookahead", "boustrophedon", "random", "oracle", "oracle-nearest"};
}

std::unique_ptr<Agent> MakeAgent(const std::string& name, const AgentOptions& options) {
  LearnerConfig learner;
  learner.alpha = options.alpha;
  if (name == "transition-learner") return std::make_unique<TransitionLearner>(learner);
  if (name == "lookahead") return std::make_unique<LookaheadPlanner>(learner);
  if (name == "boustrophedon") return std::make_unique<Boustrophedon>();
  if (name == "random") return std::make_unique<RandomAgent>();
  if (name == "oracle") return std::make_unique<Oracle>();
  if (name == "oracle-nearest") return std::make_unique<NearestDirtOracle>();
  std::string known;
  for (const auto& a : KnownAgents()) known += (known.empty() ? "" : ", ") + a;
  throw std::invalid_argument(core::FieldError("agent", name, "must be one of " + known));
}

void RunTournament(const TournamentPlan& plan, const EnvFactory& make_env, const AgentFactory& make_agent,
                   const std::function<void(const EpisodeRecord&, int, int)>& on_episode, const SinkFactory& make_sink) {
  if (plan.threads < 1 || plan.threads > 64) {
    throw std::invalid_argument(core::FieldError("threads", plan.threads, "must be in [1, 64]"));
  }
  struct Job {
    std::string scenario, agent;
    uint64_t seed;
  };
  std::vector<Job> jobs;
  // scenario-major, then seed, then agent: paired seeds finish close together
  for (const auto& s : plan.scenarios) {
    for (uint64_t seed : plan.seeds) {
      for (const auto& a : plan.agents) {
        if (!plan.done.count({s, a, seed})) jobs.push_back({s, a, seed});
      }
    }
  }
  const int total = static_cast<int>(jobs.size());
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex mutex;
  std::exception_ptr error;
  int finished = 0;
  auto worker = [&] {
    // this thread's env, of the scenario of its latest job: jobs are handed out in order and are
    // scenario-major, so a thread that has taken a job of the next scenario is never handed one of
    // the last again — its env goes before the next one is built (a family's hundreds of
    // scenarios would otherwise hold a simulator each to the end: 5 GB at 100)
    std::string env_scenario;
    std::unique_ptr<core::Env> env;
    try {
      for (size_t i; !failed && (i = next++) < jobs.size();) {
        const Job& job = jobs[i];
        if (job.scenario != env_scenario) env.reset();
        if (!env) {
          env_scenario = job.scenario;
          env = make_env(job.scenario);
        }
        std::unique_ptr<Agent> agent = make_agent(job.agent);
        std::unique_ptr<StepSink> sink = make_sink ? make_sink(job.scenario, job.agent, job.seed) : nullptr;
        EpisodeRecord record = RunEpisode(*env, *agent, job.seed, sink.get());
        // a robot fault ends its episode and leaves the robot stopped (latched, as a real one
        // must stay until someone clears it): the scenario's next episode gets a new env, and a
        // robot that is still stopped then fails that Reset, as it should
        if (!record.fault.empty()) env.reset();
        std::lock_guard lock(mutex);
        on_episode(record, ++finished, total);
      }
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
  };
  std::vector<std::thread> threads;
  const int n = std::min(plan.threads, std::max(1, total));
  for (int t = 0; t < n; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace cleanarena::agents
