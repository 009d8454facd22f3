#pragma once

/// RandomAgent: a uniformly drawn allowed cell at every step, seeded; it never stops by
/// itself unless given a stop probability, so its episodes end at max_actions.

#include "agents/agent.h"
#include <vector>

#include "env/core/rng.h"

namespace cleanarena::agents {

class RandomAgent final : public Agent {
 public:
  /// stop_probability in [0, 1]: chance of STOP at each step.
  explicit RandomAgent(double stop_probability = 0.0);

  std::string name() const override { return "random"; }

 private:
  void DoReset(const core::StepResult& first, uint64_t seed) override;
  core::Action DoAct(const core::StepResult& latest) override;

  double stop_probability_;
  core::Rng rng_;
  std::vector<int32_t> allowed_;  // scratch
};

}  // namespace cleanarena::agents
