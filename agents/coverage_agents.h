#pragma once

/// Two baselines at opposite ends: full coverage without looking (Boustrophedon, the paper's
/// "initial plan") and a privileged upper bound that knows where the dirt is (Oracle).

#include <vector>

#include "agents/agent.h"

namespace cleanarena::agents {

/// The serpentine over all n cells from the tool's start corner, then STOP (135 steps on
/// paper-env-1).
class Boustrophedon final : public Agent {
 public:
  std::string name() const override { return "boustrophedon"; }

 private:
  void DoReset(const core::StepResult& first, uint64_t seed) override;
  core::Action DoAct(const core::StepResult& latest) override;

  std::vector<int> order_;
  size_t next_ = 0;
};

/// PRIVILEGED upper bound: reads the true dirt per cell (info.privileged), always cleans the
/// nearest cell that still holds dirt, and stops when the table is clean. Not a competitor:
/// every table labels it.
class Oracle final : public Agent {
 public:
  std::string name() const override { return "oracle"; }
  bool privileged() const override { return true; }

 private:
  void DoReset(const core::StepResult& first, uint64_t seed) override;
  core::Action DoAct(const core::StepResult& latest) override;
};

}  // namespace cleanarena::agents
