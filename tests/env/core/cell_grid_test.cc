#include "env/core/cell_grid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace cleanarena::core {
namespace {

TEST(CellGridTest, PaperTableGeometry) {
  const CellGrid grid(15, 9, 0.03);
  EXPECT_EQ(grid.num_cells(), 135);
  EXPECT_DOUBLE_EQ(grid.size_x_m(), 0.27);
  EXPECT_DOUBLE_EQ(grid.size_y_m(), 0.45);
  const Vec2 first = grid.Centre(0);
  EXPECT_NEAR(first.x, -0.12, 1e-12);
  EXPECT_NEAR(first.y, -0.21, 1e-12);
  const Vec2 last = grid.Centre(134);
  EXPECT_NEAR(last.x, 0.12, 1e-12);
  EXPECT_NEAR(last.y, 0.21, 1e-12);
  EXPECT_EQ(grid.Row(134), 14);
  EXPECT_EQ(grid.Col(134), 8);
  EXPECT_EQ(grid.Index(3, 4), 31);
}

TEST(CellGridTest, CellAtInvertsCentre) {
  const CellGrid grid(15, 9, 0.03);
  for (int i = 0; i < grid.num_cells(); ++i) EXPECT_EQ(grid.CellAt(grid.Centre(i)), i);
  EXPECT_EQ(grid.CellAt({0.14, 0.0}), -1);
  EXPECT_EQ(grid.CellAt({0.0, -0.23}), -1);
  EXPECT_EQ(grid.CellAt({-0.1349, -0.2249}), 0);  // just inside the corner
}

TEST(CellGridTest, MetricsInMetres) {
  const CellGrid euclid(15, 9, 0.03, DistanceMetric::kEuclidean);
  const CellGrid manhattan(15, 9, 0.03, DistanceMetric::kManhattan);
  const CellGrid chebyshev(15, 9, 0.03, DistanceMetric::kChebyshev);
  const int a = euclid.Index(2, 3), b = euclid.Index(6, 6);  // 4 rows, 3 cols apart
  EXPECT_NEAR(euclid.Distance(a, b), 0.15, 1e-12);
  EXPECT_NEAR(manhattan.Distance(a, b), 0.21, 1e-12);
  EXPECT_NEAR(chebyshev.Distance(a, b), 0.12, 1e-12);
  EXPECT_EQ(euclid.Distance(a, a), 0.0);
  EXPECT_DOUBLE_EQ(euclid.Distance(a, b), euclid.Distance(b, a));
  EXPECT_NEAR(euclid.MaxDistance(), std::hypot(0.24, 0.42), 1e-12);
}

TEST(CellGridTest, RejectsBadGeometryNamingTheField) {
  try {
    CellGrid(0, 9, 0.03);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "rows = 0: must be in [1, 200]");
  }
  EXPECT_THROW(CellGrid(15, 201, 0.03), std::invalid_argument);
  EXPECT_THROW(CellGrid(15, 9, 0.0), std::invalid_argument);
  EXPECT_THROW(CellGrid(15, 9, std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::core
