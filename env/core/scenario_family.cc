#include "env/core/scenario_family.h"

#include <stdexcept>
#include <string>

#include "env/core/rng.h"

namespace cleanarena::core {

Scenario GenerateTable(const Scenario& base, uint64_t seed) {
  if (base.debris_kinds_size() == 0) {
    throw std::invalid_argument("scenario " + base.name() + ": has no debris kind to generate tables from");
  }
  Rng rng(seed);
  Scenario s = base;
  s.set_name(base.name() + "-gen-" + std::to_string(seed));
  s.set_description("Generated from " + base.name() + " with seed " + std::to_string(seed) +
                    ": drawn colours, debris size and clusters, clean outcome and noise");
  for (auto& c : *s.mutable_classes()) {
    c.mutable_color()->set_r(rng.Uniform(0, 1));
    c.mutable_color()->set_g(rng.Uniform(0, 1));
    c.mutable_color()->set_b(rng.Uniform(0, 1));
  }
  // debris from about a fifth (0.45², by area) to twice (1.5²) the base's, in two to four clusters
  auto* kind = s.mutable_debris_kinds(0);
  const double scale = rng.Uniform(0.45, 1.5);
  kind->set_size_x_m(kind->size_x_m() * scale);
  kind->set_size_y_m(kind->size_y_m() * scale);
  s.clear_debris();
  const int clusters = 2 + static_cast<int>(rng.UniformInt(3));
  for (int i = 0; i < clusters; ++i) {
    auto* d = s.add_debris();
    d->set_kind(kind->name());
    d->set_count(static_cast<int>(rng.Uniform(6, 26) / scale));
    d->set_center_x_m(rng.Uniform(-0.12, 0.12));
    d->set_center_y_m(rng.Uniform(-0.2, 0.2));
    d->set_spread_m(rng.Uniform(0.006, 0.015));
  }
  // GridEnv: a clean leaves 5-25 % of the dirt, reveals 0-10 % as another class; noise 0-3 %
  const int k = s.mdp().num_classes();
  const int table = s.table().surface_class(), dirt = kind->surface_class();
  int revealed = -1;
  for (int j = 0; j < k && revealed < 0; ++j) {
    if (j != table && j != dirt) revealed = j;
  }
  const double stay = rng.Uniform(0.05, 0.25), reveal = revealed >= 0 ? rng.Uniform(0.0, 0.1) : 0.0;
  auto* fidelity = s.mutable_grid_fidelity();
  if (dirt < fidelity->true_transition_size()) {
    auto* row = fidelity->mutable_true_transition(dirt);
    row->clear_p();
    for (int j = 0; j < k; ++j) {
      row->add_p(j == dirt ? stay : j == table ? 1.0 - stay - reveal : j == revealed ? reveal : 0.0);
    }
  }
  fidelity->set_observation_noise(rng.Uniform(0.0, 0.03));
  ValidateScenario(s);
  return s;
}

}  // namespace cleanarena::core
