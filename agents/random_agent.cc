#include "agents/random_agent.h"

#include <stdexcept>

#include "env/core/errors.h"

namespace cleanarena::agents {

RandomAgent::RandomAgent(double stop_probability) : stop_probability_(stop_probability) {
  if (!(stop_probability >= 0.0 && stop_probability <= 1.0)) {
    throw std::invalid_argument(
        core::FieldError("stop_probability", stop_probability, "must be in [0, 1]"));
  }
}

void RandomAgent::DoReset(const core::StepResult& /*first*/, uint64_t seed) { rng_.Seed(seed); }

core::Action RandomAgent::DoAct(const core::StepResult& latest) {
  const int n = spec().num_cells();
  if (stop_probability_ > 0.0 && rng_.Uniform01() < stop_probability_) return {n};
  const auto& mask = latest.info.action_mask;
  allowed_.clear();
  for (int a = 0; a < n; ++a) {
    if (mask[static_cast<size_t>(a)]) allowed_.push_back(a);
  }
  if (allowed_.empty()) return {n};
  return {allowed_[rng_.UniformInt(allowed_.size())]};
}

}  // namespace cleanarena::agents
