#include "agents/agent.h"

#include "env/core/check.h"

namespace cleanarena::agents {

void Agent::Reset(const core::Spec& spec, const core::StepResult& first, uint64_t seed) {
  spec_ = spec;
  DoReset(first, seed);
}

core::Action Agent::Act(const core::StepResult& latest) {
  const core::Action action = DoAct(latest);
  CLEANARENA_CHECK(action.index >= 0 && action.index <= spec_.num_cells());
  CLEANARENA_CHECK(latest.info.action_mask[static_cast<size_t>(action.index)]);
  return action;
}

void Agent::Observe(const core::StepResult& result) { DoObserve(result); }

}  // namespace cleanarena::agents
