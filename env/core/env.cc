#include "env/core/env.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

#include "env/core/check.h"
#include "env/core/errors.h"

namespace cleanarena::core {

Env::Env(Spec spec) : spec_(std::move(spec)) {}

const StepResult& Env::Reset(uint64_t seed) {
  // every buffer sized by the spec and cleared; the env fills in what it observes
  const size_t n = static_cast<size_t>(spec_.num_cells());
  const size_t k = static_cast<size_t>(spec_.num_classes);
  result_.reward = 0.0;
  result_.terminated = false;
  result_.truncated = false;
  Observation& obs = result_.observation;
  obs.class_probs.assign(n * k, 0.0f);
  obs.observed.assign(n, 1);
  obs.tool_cell = 0;
  Info& info = result_.info;
  info.action_mask.assign(n + 1, 1);
  info.cell_transitions.assign(k * k, 0);
  info.changed_fraction = 0.0;
  info.travel_m = 0.0;
  info.action_seconds = 0.0;
  info.fault.clear();
  info.privileged.available = true;
  info.privileged.dirt_fraction = 0.0;
  info.privileged.dirt_per_cell.assign(n, 0.0f);
  info.privileged.dirt_classes.assign(k, 0);
  info.privileged.table_clean = false;
  info.privileged.unreachable_fraction = 0.0;
  info.privileged.true_transitions.assign(k * k, 0);
  DoReset(seed, result_);
  CLEANARENA_CHECK(result_.info.action_mask.size() == n + 1);
  CLEANARENA_CHECK(result_.info.cell_transitions.size() == k * k);
  result_.info.action_mask[n] = 1;
  result_.info.acted_cell = -1;
  result_.info.actions_taken = 0;
  running_ = true;
  return result_;
}

const StepResult& Env::Step(const Action& action) {
  if (!running_) {
    throw FailedPrecondition(result_.done()
                                 ? "Step() after the episode ended (terminated or truncated): "
                                   "call Reset() to start a new one"
                                 : "Step() before Reset(): call Reset() first");
  }
  const int n = spec_.num_cells();
  if (action.index < 0 || action.index > n) {
    throw std::invalid_argument(FieldError(
        "action.index", action.index,
        "must be in [0, " + std::to_string(n) + "] (" + std::to_string(n) + " = STOP)"));
  }
  if (!result_.info.action_mask[static_cast<size_t>(action.index)]) {
    throw std::invalid_argument(
        FieldError("action.index", action.index, "is masked out by info.action_mask now"));
  }
  Info& info = result_.info;
  if (action.index == n) {
    // STOP: no motion, nothing cleaned, nothing new observed
    result_.reward = 0.0;
    result_.terminated = true;
    info.acted_cell = -1;
    std::fill(info.cell_transitions.begin(), info.cell_transitions.end(), 0);
    std::fill(info.privileged.true_transitions.begin(), info.privileged.true_transitions.end(), 0);
    info.changed_fraction = 0.0;
    info.travel_m = 0.0;
    info.action_seconds = 0.0;
  } else {
    result_.terminated = false;
    result_.truncated = false;
    info.fault.clear();
    DoStep(action.index, result_);  // may end the episode truncated (a robot failure)
    info.acted_cell = action.index;
  }
  ++info.actions_taken;
  result_.truncated = !result_.terminated && (result_.truncated || info.actions_taken >= spec_.max_actions);
  running_ = !result_.done();
  return result_;
}

}  // namespace cleanarena::core
