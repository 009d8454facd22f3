#include "env/grid_env.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <type_traits>

#include "env/core/check.h"
#include "env/core/scene.h"
#include "env/core/state_hash.h"
#include "env/model/reward.h"

namespace cleanarena::env {
namespace {

using core::StepResult;
using core::Vec2;

constexpr uint64_t kTruthStream = 1;  // DeriveSeed stream of the env's generator

// Point in an axis-aligned shape of full extents (sx, sy) centred at the origin.
bool InShape(v1::Shape shape, double x, double y, double sx, double sy) {
  if (shape == v1::ELLIPSE) {
    const double u = 2.0 * x / sx, v = 2.0 * y / sy;
    return u * u + v * v <= 1.0;
  }
  return std::abs(x) <= sx / 2 && std::abs(y) <= sy / 2;
}

// Rotates points by -yaw (into a shape's own frame); the sine and cosine computed once per
// shape, not per pixel.
struct Unrotation {
  explicit Unrotation(double yaw_rad) : c(std::cos(yaw_rad)), s(std::sin(yaw_rad)) {}
  Vec2 operator()(Vec2 p) const { return {c * p.x + s * p.y, -s * p.x + c * p.y}; }
  double c, s;
};

}  // namespace

GridEnv::GridEnv(const core::Scenario& scenario)
    : core::Env((core::ValidateScenario(scenario),
                 core::MakeSpec(scenario.name(), "grid", core::MakeCellGrid(scenario),
                                scenario.mdp().num_classes(), scenario.mdp().max_actions(),
                                scenario.mdp().alpha()))),
      scenario_(scenario) {
  n_ = spec().num_cells();
  k_ = spec().num_classes;
  CLEANARENA_CHECK(k_ * k_ <= 64);  // ValidateScenario bounds k to [2, 8]
  m_ = scenario.grid_fidelity().pixels_per_cell();
  alpha_ = scenario.mdp().alpha();
  terminate_when_clean_ = scenario.mdp().terminate_when_clean();
  every_cell_ = scenario.grid_fidelity().reobserve() == v1::GridFidelity::EVERY_CELL;

  dirt_class_.resize(static_cast<size_t>(k_));
  for (int j = 0; j < k_; ++j) dirt_class_[static_cast<size_t>(j)] = scenario.classes(j).dirt();

  // each true-transition row as a chain of conditional binomials
  const std::vector<double> t = core::TrueTransition(scenario);
  immutable_.resize(static_cast<size_t>(k_));
  rows_.resize(static_cast<size_t>(k_));
  for (int i = 0; i < k_; ++i) {
    const double* row = &t[static_cast<size_t>(i * k_)];
    immutable_[static_cast<size_t>(i)] = row[i] == 1.0;
    int last = -1;
    for (int j = 0; j < k_; ++j) {
      if (row[j] > 0.0) last = j;
    }
    double left = 1.0;
    for (int j = 0; j < k_; ++j) {
      if (row[j] <= 0.0) continue;
      if (j == last) {
        rows_[static_cast<size_t>(i)].push_back({j, -1});
        break;
      }
      rows_[static_cast<size_t>(i)].push_back({j, AddSampler(std::min(1.0, row[j] / left))});
      left -= row[j];
    }
  }
  noise_sampler_ = AddSampler(scenario.grid_fidelity().observation_noise());
  SelectKernels();

  // pixel sub-grid: side columns, ceil(m / side) rows
  const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(m_))));
  const int px_rows = (m_ + side - 1) / side;
  pixel_cols_ = side;
  pixel_rows_ = px_rows;
  const double s = spec().grid.cell_size_m();
  for (int p = 0; p < m_; ++p) {
    pixel_offset_.push_back({((p % side) + 0.5) / side * s - s / 2,
                             ((p / side) + 0.5) / px_rows * s - s / 2});
  }

  // the table and its stains: the same in every episode
  stain_class_.assign(static_cast<size_t>(n_ * m_), static_cast<uint8_t>(scenario_.table().surface_class()));
  stain_count_.assign(static_cast<size_t>(n_ * k_), 0);
  for (int cell = 0; cell < n_; ++cell) stain_count_[static_cast<size_t>(cell * k_ + scenario_.table().surface_class())] = m_;
  constexpr double kDegToRad = std::numbers::pi / 180.0;
  for (const auto& stain : scenario_.stains()) {
    const Unrotation unrotate(stain.yaw_deg() * kDegToRad);
    const double radius = std::hypot(stain.size_x_m(), stain.size_y_m()) / 2;
    Paint(
        {stain.center_x_m(), stain.center_y_m()}, radius, static_cast<uint8_t>(stain.surface_class()),
        [&](Vec2 d) {
          const Vec2 u = unrotate(d);
          return InShape(stain.shape(), u.x, u.y, stain.size_x_m(), stain.size_y_m());
        },
        stain_class_, stain_count_);
  }

  pixel_class_.resize(static_cast<size_t>(n_ * m_));
  true_count_.resize(static_cast<size_t>(n_ * k_));
  joint_.resize(static_cast<size_t>(n_ * k_ * k_));
  dirt_pixels_.resize(static_cast<size_t>(n_));
}

// The hot loops are compiled for each k in [2, 8], so that they unroll fully.
void GridEnv::SelectKernels() {
  switch (k_) {
#define CLEANARENA_GRID_KERNELS(K)   \
  case K:                            \
    step_ = &GridEnv::StepK<K>;      \
    reobserve_ = &GridEnv::ReobserveK<K>; \
    publish_ = &GridEnv::PublishK<K>; \
    return;
    CLEANARENA_GRID_KERNELS(2)
    CLEANARENA_GRID_KERNELS(3)
    CLEANARENA_GRID_KERNELS(4)
    CLEANARENA_GRID_KERNELS(5)
    CLEANARENA_GRID_KERNELS(6)
    CLEANARENA_GRID_KERNELS(7)
    CLEANARENA_GRID_KERNELS(8)
#undef CLEANARENA_GRID_KERNELS
  }
  CLEANARENA_CHECK(false && "k outside [2, 8]");
}

int GridEnv::AddSampler(double p) {
  for (size_t i = 0; i < samplers_.size(); ++i) {
    if (samplers_[i].p() == p) return static_cast<int>(i);
  }
  samplers_.emplace_back(p, m_);
  return static_cast<int>(samplers_.size()) - 1;
}

std::vector<float> GridEnv::class_colors() const {
  std::vector<float> colors;
  for (const auto& c : scenario_.classes()) {
    colors.insert(colors.end(), {static_cast<float>(c.color().r()), static_cast<float>(c.color().g()),
                                 static_cast<float>(c.color().b())});
  }
  return colors;
}

int GridEnv::TruePixels(int cell, int cls) const {
  CLEANARENA_CHECK(cell >= 0 && cell < n_ && cls >= 0 && cls < k_);
  int count = 0;
  const uint16_t* q = &joint_[static_cast<size_t>((cell * k_ + cls) * k_)];
  for (int o = 0; o < k_; ++o) count += q[o];
  return count;
}

template <typename Inside>
void GridEnv::Paint(Vec2 centre, double radius, uint8_t cls, Inside inside, std::vector<uint8_t>& pixels,
                    std::vector<int32_t>& counts) const {
  const core::CellGrid& grid = spec().grid;
  const double s = grid.cell_size_m();
  const int c0 = std::max(0, static_cast<int>(std::floor((centre.x - radius) / s + grid.cols() / 2.0)));
  const int c1 = std::min(grid.cols() - 1, static_cast<int>(std::floor((centre.x + radius) / s + grid.cols() / 2.0)));
  const int r0 = std::max(0, static_cast<int>(std::floor((centre.y - radius) / s + grid.rows() / 2.0)));
  const int r1 = std::min(grid.rows() - 1, static_cast<int>(std::floor((centre.y + radius) / s + grid.rows() / 2.0)));
  // a pixel's offset is ((i + 0.5) / cols) s - s/2 along x (rows along y): the indices whose
  // offsets can lie within the radius, a pixel more on each side (rounding must not drop one)
  const double pitch_x = s / pixel_cols_, pitch_y = s / pixel_rows_;
  auto span = [](double lo, double hi, double pitch, int count) {
    const int first = std::max(0, static_cast<int>(std::floor(lo / pitch - 0.5)) - 1);
    const int last = std::min(count - 1, static_cast<int>(std::ceil(hi / pitch - 0.5)) + 1);
    return std::pair<int, int>{first, last};
  };
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) {
      const int cell = grid.Index(r, c);
      const Vec2 cell_centre = grid.Centre(cell);
      // the centre relative to the cell's corner (where offset + s/2 is 0)
      const double x = centre.x - cell_centre.x + s / 2, y = centre.y - cell_centre.y + s / 2;
      const auto [i0, i1] = span(x - radius, x + radius, pitch_x, pixel_cols_);
      const auto [j0, j1] = span(y - radius, y + radius, pitch_y, pixel_rows_);
      for (int j = j0; j <= j1; ++j) {
        for (int i = i0; i <= i1; ++i) {
          const int p = j * pixel_cols_ + i;
          if (p >= m_) break;  // the last row of pixels may be short
          const Vec2 o = pixel_offset_[static_cast<size_t>(p)];
          const Vec2 q{cell_centre.x + o.x, cell_centre.y + o.y};
          if (!inside(Vec2{q.x - centre.x, q.y - centre.y})) continue;
          uint8_t& was = pixels[static_cast<size_t>(cell * m_ + p)];
          --counts[static_cast<size_t>(cell * k_ + was)];
          ++counts[static_cast<size_t>(cell * k_ + cls)];
          was = cls;
        }
      }
    }
  }
}

void GridEnv::PaintTruth() {
  pixel_class_ = stain_class_;
  true_count_ = stain_count_;
  for (const core::DebrisPlacement& d : core::PlaceDebris(scenario_, rng_)) {
    const v1::DebrisKind& kind = scenario_.debris_kinds(d.kind);
    const v1::Shape footprint = kind.shape() == v1::BOX ? v1::RECTANGLE : v1::ELLIPSE;
    const double sx = kind.size_x_m();
    const double sy = kind.shape() == v1::SPHERE ? sx : kind.size_y_m();
    const Unrotation unrotate(d.yaw_rad);
    Paint(
        d.p_T, std::hypot(sx, sy) / 2, static_cast<uint8_t>(kind.surface_class()),
        [&](Vec2 v) {
          const Vec2 u = unrotate(v);
          return InShape(footprint, u.x, u.y, sx, sy);
        },
        pixel_class_, true_count_);
  }
}

template <int K>
void GridEnv::ReobserveK(uint16_t* joint, int32_t* transitions) {
  int next[K * K] = {};  // group t * K + o: pixels of true class t now read as class o
  const core::BinomialSampler& noise = samplers_[static_cast<size_t>(noise_sampler_)];
  // Each pixel's label flips on its own with probability noise, so the flips among the `count`
  // pixels of true class t are Binomial(count, noise), whatever they read before; each flipped
  // pixel reads a uniform one of the k-1 other classes.
  for (int t = 0; t < K; ++t) {
    uint16_t* before = &joint[t * K];  // pixels of true class t by their previous label
    int count = 0;
    for (int o = 0; o < K; ++o) count += before[o];
    if (count == 0) continue;
    const int flips = noise.Sample(rng_, count);
    if (transitions == nullptr) {  // the previous labels need not be paired with the new ones
      next[t * K + t] += count - flips;
      if constexpr (K == 2) {  // one other class: every flipped pixel reads it
        next[t * K + 1 - t] += flips;
      } else if constexpr (K == 3) {
        // two other classes, each flipped pixel one of them by a fair bit: how many read the
        // second is the number of ones among `flips` random bits (64 per draw)
        for (int left = flips; left > 0; left -= 64) {
          const int bits = left < 64 ? left : 64;
          const uint64_t draw = rng_.NextU64();
          const int second = core::CountOnes(bits == 64 ? draw : draw & ((uint64_t{1} << bits) - 1));
          next[t * K + (t == 0 ? 1 : 0)] += bits - second;
          next[t * K + (t == 2 ? 1 : 2)] += second;
        }
      } else {
        for (int f = 0; f < flips; f += 2) {  // two flipped pixels' classes from one 64-bit draw
          uint32_t first, second;
          rng_.UniformInt2(K - 1, K - 1, first, second);
          ++next[t * K + static_cast<int>(first) + (static_cast<int>(first) >= t)];
          if (f + 1 < flips) ++next[t * K + static_cast<int>(second) + (static_cast<int>(second) >= t)];
        }
      }
      continue;
    }
    // Paired: which pixels flipped, drawn without replacement from the `count` (given their
    // number, the flips per previous label are multivariate hypergeometric — the same law as
    // a Binomial(pixels, noise) per previous label, at one draw per flip, not one per label).
    int kept[K];
    for (int o = 0; o < K; ++o) kept[o] = before[o];
    for (int f = 0, left = count; f < flips; ++f, --left) {
      uint32_t pixel, shift = 0;  // the flipped pixel's rank among those left; its new class
      if constexpr (K == 2) {
        pixel = static_cast<uint32_t>(rng_.UniformInt(static_cast<uint64_t>(left)));
      } else {
        rng_.UniformInt2(static_cast<uint32_t>(left), K - 1, pixel, shift);
      }
      // its previous label: the group its rank falls in (kept[] indexed by constants only, so
      // that it stays in registers: through memory, each flip waited on the last one's store)
      int o = 0;
      for (int q = 0, below = 0; q < K - 1; ++q) {
        below += kept[q];
        o += static_cast<int>(pixel) >= below;
      }
      for (int q = 0; q < K; ++q) kept[q] -= q == o ? 1 : 0;
      const int seen = K == 2 ? 1 - t : static_cast<int>(shift) + (static_cast<int>(shift) >= t);
      ++next[t * K + seen];
      ++transitions[o * K + seen];
    }
    for (int o = 0; o < K; ++o) {
      next[t * K + t] += kept[o];
      transitions[o * K + t] += kept[o];
    }
  }
  for (int g = 0; g < K * K; ++g) joint[g] = static_cast<uint16_t>(next[g]);
}

template <int K>
void GridEnv::PublishK(int cell, StepResult& result) {
  const uint16_t* q = &joint_[static_cast<size_t>(cell * K * K)];
  float* probs = &result.observation.class_probs[static_cast<size_t>(cell * K)];
  const float inv_m = 1.0f / static_cast<float>(m_);
  int dirt = 0;
  for (int o = 0; o < K; ++o) {
    int seen = 0;
    for (int t = 0; t < K; ++t) seen += q[t * K + o];
    probs[o] = static_cast<float>(seen) * inv_m;
  }
  for (int t = 0; t < K; ++t) {
    if (!dirt_class_[static_cast<size_t>(t)]) continue;
    for (int o = 0; o < K; ++o) dirt += q[t * K + o];
  }
  dirt_total_ += dirt - dirt_pixels_[static_cast<size_t>(cell)];
  dirt_pixels_[static_cast<size_t>(cell)] = dirt;
  result.info.privileged.dirt_per_cell[static_cast<size_t>(cell)] = static_cast<float>(dirt) * inv_m;
}

void GridEnv::PublishTotals(StepResult& result) const {
  core::GroundTruth& truth = result.info.privileged;
  truth.dirt_fraction =
      dirt_initial_ > 0 ? static_cast<double>(dirt_total_) / static_cast<double>(dirt_initial_) : 0.0;
  truth.table_clean = dirt_total_ == 0;
}

void GridEnv::DoReset(uint64_t seed, StepResult& result) {
  rng_.Seed(core::DeriveSeed(seed, kTruthStream));
  PaintTruth();

  const size_t k = static_cast<size_t>(k_);
  result.observation.tool_cell = scenario_.mdp().start_cell();
  core::Info& info = result.info;
  info.privileged.dirt_classes = dirt_class_;

  std::fill(joint_.begin(), joint_.end(), 0);
  std::fill(dirt_pixels_.begin(), dirt_pixels_.end(), 0);
  dirt_total_ = 0;
  dirt_initial_ = 0;
  for (int cell = 0; cell < n_; ++cell) {
    const int32_t* true_count = &true_count_[static_cast<size_t>(cell * k_)];
    uint16_t* joint = &joint_[static_cast<size_t>(cell) * k * k];
    for (int t = 0; t < k_; ++t) joint[t * k_ + t] = static_cast<uint16_t>(true_count[t]);
    (this->*reobserve_)(joint, nullptr);
    (this->*publish_)(cell, result);
  }
  dirt_initial_ = dirt_total_;
  PublishTotals(result);
  info.privileged.dirt_fraction = dirt_initial_ > 0 ? 1.0 : 0.0;
}

template <int K>
void GridEnv::StepK(int cell, StepResult& result) {
  core::Info& info = result.info;
  core::Observation& obs = result.observation;
  info.travel_m = spec().grid.Distance(obs.tool_cell, cell);
  obs.tool_cell = cell;

  // true transitions, group by group; the previous observed class stays attached
  uint16_t* joint = &joint_[static_cast<size_t>(cell * K * K)];
  int32_t* truth = info.privileged.true_transitions.data();  // the true classes' moves (privileged)
  std::fill(truth, truth + K * K, 0);
  for (int t = 0; t < K; ++t) {
    if (immutable_[static_cast<size_t>(t)]) {
      for (int o = 0; o < K; ++o) truth[t * K + t] += joint[t * K + o];
      continue;
    }
    for (int o = 0; o < K; ++o) {
      int left = joint[t * K + o];
      if (left == 0) continue;
      joint[t * K + o] = 0;
      for (const Stage& stage : rows_[static_cast<size_t>(t)]) {
        const int x = stage.sampler < 0
                          ? left
                          : samplers_[static_cast<size_t>(stage.sampler)].Sample(rng_, left);
        joint[stage.to * K + o] = static_cast<uint16_t>(joint[stage.to * K + o] + x);
        truth[t * K + stage.to] += x;
        left -= x;
        if (left == 0) break;
      }
    }
  }
  int32_t* transitions = info.cell_transitions.data();
  std::fill(transitions, transitions + K * K, 0);
  ReobserveK<K>(joint, transitions);

  int unchanged = 0;
  for (int j = 0; j < K; ++j) unchanged += transitions[j * K + j];
  info.changed_fraction = static_cast<double>(m_ - unchanged) / m_;
  info.action_seconds = 0.0;
  PublishK<K>(cell, result);
  if (every_cell_) {  // a new frame: the untouched cells' noise drawn anew (their truth stays)
    for (int other = 0; other < n_; ++other) {
      if (other == cell) continue;
      ReobserveK<K>(&joint_[static_cast<size_t>(other * K * K)], nullptr);
      PublishK<K>(other, result);
    }
  }
  PublishTotals(result);
  result.reward = model::Reward(info.changed_fraction, info.travel_m, alpha_);
  result.terminated = terminate_when_clean_ && dirt_total_ == 0;
}

void GridEnv::DoStep(int cell, StepResult& result) { (this->*step_)(cell, result); }

std::optional<uint64_t> GridEnv::StateHash() const {
  core::StateHasher h;
  h.Add(std::span<const uint16_t>(joint_));
  h.Add(rng_.state()[0]), h.Add(rng_.state()[1]), h.Add(rng_.state()[2]), h.Add(rng_.state()[3]);
  h.Add(last().observation.tool_cell);
  h.Add(dirt_total_);
  return h.Digest();
}

}  // namespace cleanarena::env
