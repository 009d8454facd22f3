#include "env/core/scene.h"

#include <stdexcept>

#include <cmath>
#include <numbers>

#include "env/core/check.h"

namespace cleanarena::core {

std::vector<DebrisPlacement> PlaceDebris(const Scenario& scenario, Rng& rng) {
  std::vector<DebrisPlacement> placements;
  const double half_x = scenario.table().size_x_m() / 2;
  const double half_y = scenario.table().size_y_m() / 2;
  for (const auto& cluster : scenario.debris()) {
    int kind = -1;
    for (int k = 0; k < scenario.debris_kinds_size(); ++k) {
      if (scenario.debris_kinds(k).name() == cluster.kind()) kind = k;
    }
    CLEANARENA_CHECK(kind >= 0);  // ValidateScenario guarantees it
    for (int i = 0; i < cluster.count(); ++i) {
      DebrisPlacement d;
      d.kind = kind;
      // ValidateScenario refuses clusters with under 0.1 % of their draws on the table: 10^6
      // draws fail with probability below e^-1000 there, and bound the loop everywhere
      int draws = 0;
      do {
        if (++draws > 1000000) {
          throw std::invalid_argument("debris cluster of \"" + cluster.kind() + "\": no draw of 10^6 landed on the table");
        }
        d.p_T = {cluster.center_x_m() + cluster.spread_m() * rng.Normal(),
                 cluster.center_y_m() + cluster.spread_m() * rng.Normal()};
      } while (std::abs(d.p_T.x) > half_x || std::abs(d.p_T.y) > half_y);
      d.yaw_rad = rng.Uniform(0.0, 2.0 * std::numbers::pi);
      placements.push_back(d);
    }
  }
  return placements;
}

}  // namespace cleanarena::core
