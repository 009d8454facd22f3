#include "env/core/cell_grid.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "env/core/check.h"
#include "env/core/errors.h"

namespace cleanarena::core {

std::string_view DistanceMetricName(DistanceMetric metric) {
  switch (metric) {
    case DistanceMetric::kEuclidean:
      return "euclidean";
    case DistanceMetric::kManhattan:
      return "manhattan";
    case DistanceMetric::kChebyshev:
      return "chebyshev";
  }
  return "unknown";
}

CellGrid::CellGrid(int rows, int cols, double cell_size_m, DistanceMetric metric)
    : rows_(rows), cols_(cols), cell_size_m_(cell_size_m), metric_(metric) {
  if (rows < 1 || rows > 200) throw std::invalid_argument(FieldError("rows", rows, "must be in [1, 200]"));
  if (cols < 1 || cols > 200) throw std::invalid_argument(FieldError("cols", cols, "must be in [1, 200]"));
  if (!(cell_size_m > 0.0 && cell_size_m <= 0.5)) {
    throw std::invalid_argument(FieldError("cell_size_m", cell_size_m, "must be in (0, 0.5]"));
  }
}

Vec2 CellGrid::Centre(int cell) const {
  CLEANARENA_CHECK(cell >= 0 && cell < num_cells());
  return {(Col(cell) + 0.5 - cols_ / 2.0) * cell_size_m_,
          (Row(cell) + 0.5 - rows_ / 2.0) * cell_size_m_};
}

int CellGrid::CellAt(Vec2 p_T) const {
  const double u = p_T.x / cell_size_m_ + cols_ / 2.0;
  const double v = p_T.y / cell_size_m_ + rows_ / 2.0;
  if (!(u >= 0.0 && u < cols_ && v >= 0.0 && v < rows_)) return -1;
  return Index(static_cast<int>(v), static_cast<int>(u));
}

double CellGrid::Distance(int from, int to) const {
  CLEANARENA_CHECK(from >= 0 && from < num_cells() && to >= 0 && to < num_cells());
  const double dx = std::abs(Col(from) - Col(to)) * cell_size_m_;
  const double dy = std::abs(Row(from) - Row(to)) * cell_size_m_;
  switch (metric_) {
    case DistanceMetric::kEuclidean:
      return std::sqrt(dx * dx + dy * dy);
    case DistanceMetric::kManhattan:
      return dx + dy;
    case DistanceMetric::kChebyshev:
      return std::max(dx, dy);
  }
  return 0.0;
}

}  // namespace cleanarena::core
