#pragma once

/// Baselines at opposite ends: full coverage without looking (Boustrophedon, the paper's
/// "initial plan") and privileged references that know where the dirt is (Oracle,
/// NearestDirtOracle).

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

/// PRIVILEGED reference for the measure the tables report, actions to <= 5 % dirt: reads the
/// true dirt per cell (info.privileged), cleans the cell holding the most dirt (ties: the
/// nearest, then the lowest index) and stops once at most `stop_fraction` of the dirt is left,
/// or no allowed cell holds any. Cleaning the largest cells first reaches a dirt fraction in
/// the fewest cleans when a clean removes its cell's dirt; where cleans can fail (GridEnv's
/// transition matrix, physics) it is the greedy choice with the truth at every step. Not a
/// competitor: every table labels it.
class Oracle final : public Agent {
 public:
  /// stop_fraction in [0, 1]: the dirt fraction (of the dirt at reset) it stops at.
  explicit Oracle(double stop_fraction = 0.05);

  std::string name() const override { return "oracle"; }
  bool privileged() const override { return true; }

 private:
  void DoReset(const core::StepResult& first, uint64_t seed) override;
  core::Action DoAct(const core::StepResult& latest) override;

  double stop_fraction_;
};

/// PRIVILEGED, the shortest-travel reference: always cleans the nearest cell that still holds
/// any dirt, slivers included, and stops when the table is clean. Low travel, but more
/// actions to <= 5 % than Oracle.
class NearestDirtOracle final : public Agent {
 public:
  std::string name() const override { return "oracle-nearest"; }
  bool privileged() const override { return true; }

 private:
  void DoReset(const core::StepResult& first, uint64_t seed) override;
  core::Action DoAct(const core::StepResult& latest) override;
};

}  // namespace cleanarena::agents
