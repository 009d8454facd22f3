#pragma once

/// Geometry of the grid of cells over the table surface (paper §III.B step 2, docs/mdp.md).
///
/// Frame T (table): origin at the centre of the table's top surface, x along the columns,
/// y along the rows, z up. Cell (row r, col c) has index i = r * cols + c and its centre at
/// p_TCell_T = ((c + 0.5 - cols/2) * s, (r + 0.5 - rows/2) * s), s = cell_size_m.

#include <cstdint>
#include <string_view>
#include <vector>

#include "env/core/check.h"

namespace cleanarena::core {

enum class DistanceMetric { kEuclidean, kManhattan, kChebyshev };

/// "euclidean", "manhattan", "chebyshev".
std::string_view DistanceMetricName(DistanceMetric metric);

/// A point or vector in the table plane, metres, frame T.
struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

class CellGrid {
 public:
  /// rows, cols in [1, 200]; cell_size_m in (0, 0.5]. Throws std::invalid_argument otherwise.
  CellGrid(int rows, int cols, double cell_size_m,
           DistanceMetric metric = DistanceMetric::kEuclidean);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int num_cells() const { return rows_ * cols_; }
  /// Side of a cell, metres.
  double cell_size_m() const { return cell_size_m_; }
  DistanceMetric metric() const { return metric_; }
  /// Extent of the grid along T's x and y, metres.
  double size_x_m() const { return cols_ * cell_size_m_; }
  double size_y_m() const { return rows_ * cell_size_m_; }

  int Index(int row, int col) const { return row * cols_ + col; }
  int Row(int cell) const { return cell / cols_; }
  int Col(int cell) const { return cell % cols_; }

  /// Centre of a cell in T, metres. cell in [0, num_cells).
  Vec2 Centre(int cell) const;

  /// The cell containing point p (T, metres), or -1 outside the grid. Points on an inner
  /// edge belong to the cell of higher index.
  int CellAt(Vec2 p_T) const;

  /// Travel distance between the centres of two cells under the grid's metric, metres.
  double Distance(int from, int to) const {
    CLEANARENA_CHECK(from >= 0 && from < num_cells() && to >= 0 && to < num_cells());
    const Place a = place_[static_cast<size_t>(from)], b = place_[static_cast<size_t>(to)];
    const int dr = a.row > b.row ? a.row - b.row : b.row - a.row;
    const int dc = a.col > b.col ? a.col - b.col : b.col - a.col;
    return offset_distance_[static_cast<size_t>(dr * cols_ + dc)];
  }

  /// The largest Distance() between any two cells, metres.
  double MaxDistance() const { return Distance(0, num_cells() - 1); }

 private:
  struct Place {
    int16_t row;
    int16_t col;
  };

  int rows_;
  int cols_;
  double cell_size_m_;
  DistanceMetric metric_;
  std::vector<Place> place_;               // [n]: row and column of each cell
  std::vector<double> offset_distance_;    // [rows * cols]: distance for (|dr|, |dc|), metres
};

}  // namespace cleanarena::core
