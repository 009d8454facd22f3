#include "env/model/reward.h"

#include "env/core/check.h"

namespace cleanarena::model {

double Reward(double changed_fraction, double travel_m, double alpha) {
  return alpha * changed_fraction - (1.0 - alpha) * travel_m;
}

double ExpectedChange(const TransitionCounts& model, std::span<const float> cell_probs) {
  const int k = model.num_classes();
  CLEANARENA_CHECK(static_cast<int>(cell_probs.size()) == k);
  double change = 0.0;
  for (int j = 0; j < k; ++j) change += model.ChangeProbability(j) * cell_probs[static_cast<size_t>(j)];
  return change;
}

double ExpectedReward(const TransitionCounts& model, std::span<const float> cell_probs,
                      double travel_m, double alpha) {
  return alpha * ExpectedChange(model, cell_probs) - (1.0 - alpha) * travel_m;
}

double StopLambda(const TransitionCounts& model, std::span<const float> class_probs,
                  LambdaForm form) {
  const size_t k = static_cast<size_t>(model.num_classes());
  CLEANARENA_CHECK(class_probs.size() % k == 0);
  const size_t n = class_probs.size() / k;
  if (form == LambdaForm::kPrinted) {
    double per_cell = 0.0;
    for (size_t j = 0; j < k; ++j) per_cell += model.ChangeProbability(static_cast<int>(j));
    return static_cast<double>(n) * per_cell;
  }
  double lambda = 0.0;
  for (size_t a = 0; a < n; ++a) lambda += ExpectedChange(model, class_probs.subspan(a * k, k));
  return lambda;
}

}  // namespace cleanarena::model
