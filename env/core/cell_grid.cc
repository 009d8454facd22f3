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
  for (int i = 0; i < num_cells(); ++i) {
    place_.push_back({static_cast<int16_t>(Row(i)), static_cast<int16_t>(Col(i))});
  }
  offset_distance_.resize(static_cast<size_t>(rows_ * cols_));
  for (int dr = 0; dr < rows_; ++dr) {
    for (int dc = 0; dc < cols_; ++dc) {
      const double dx = dc * cell_size_m_, dy = dr * cell_size_m_;
      double d = 0.0;
      switch (metric_) {
        case DistanceMetric::kEuclidean:
          d = std::sqrt(dx * dx + dy * dy);
          break;
        case DistanceMetric::kManhattan:
          d = dx + dy;
          break;
        case DistanceMetric::kChebyshev:
          d = std::max(dx, dy);
          break;
      }
      offset_distance_[static_cast<size_t>(dr * cols_ + dc)] = d;
    }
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

}  // namespace cleanarena::core
