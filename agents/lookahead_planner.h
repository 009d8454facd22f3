#pragma once

/// LookaheadPlanner — beyond the paper, the fix it names for when travel matters (§IV): the
/// learner's model, but instead of the greedy one-step choice of eq. 6 it plans `horizon`
/// cleans ahead (receding horizon): over the `beam` cells of highest expected change it
/// searches every ordered sequence, scoring α·(expected change) − (1 − α)·travel per step
/// (discounted by 0.9 a step) with each cell's change counted once, and executes the first
/// cell of the best sequence.

#include "agents/transition_learner.h"

namespace cleanarena::agents {

class LookaheadPlanner final : public TransitionLearner {
 public:
  /// horizon in [1, 6], beam in [1, 16].
  LookaheadPlanner(LearnerConfig config = {}, int horizon = 3, int beam = 8);

  std::string name() const override { return "lookahead"; }

 private:
  core::Action DoAct(const core::StepResult& latest) override;

  int horizon_;
  int beam_;
};

}  // namespace cleanarena::agents
