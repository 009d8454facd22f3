#include "server/admission.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <vector>

namespace cleanarena::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

std::string MiB(int64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f MiB", static_cast<double>(bytes) / (1 << 20));
  return text;
}

}  // namespace

SessionCost EstimateCost(const core::Scenario& s, v1::Fidelity fidelity, int num_envs, bool images, bool in_workers) {
  SessionCost cost;
  const int64_t n = int64_t{s.grid().rows()} * s.grid().cols(), k = s.mdp().num_classes();
  const int64_t pixels = int64_t{s.camera().width_px()} * s.camera().height_px();
  int64_t bodies = 0;
  for (const auto& cluster : s.debris()) bodies += cluster.count();
  const int64_t frame = images ? 3 * pixels : 0;
  // the reply: per env its class_probs (float), observed mask and mask (bytes), reward and
  // flags, the k×k transitions (int32), a frame when asked, and framing
  cost.reply_bytes = num_envs * (n * k * 4 + 2 * n + 1 + k * k * 4 + 64 + frame) + 1024;
  int64_t per_env = 0;
  double step_s = 0.0;
  switch (fidelity) {
    case v1::GRID: {
      // each cell's pixels are kept twice (a byte each: the stains' true classes, painted once,
      // and with the debris, each Reset) with their counts per class, and with EVERY_CELL all
      // re-drawn each step; a Reset paints and draws every pixel
      const v1::GridFidelity& g = s.grid_fidelity();
      const int64_t m = g.pixels_per_cell();
      // and its binomial samplers, 96 bytes per pixel count in [0, m] each (two tables of doubles,
      // the alias table and the window of the cumulative distribution: env/core/rng.h): one for
      // the noise and one per transition-row stage but the last of each row
      const std::vector<double> t = core::TrueTransition(s);
      int64_t samplers = 1;
      for (int64_t i = 0; i < k; ++i) {
        int64_t nonzero = 0;
        for (int64_t j = 0; j < k; ++j) nonzero += t[static_cast<size_t>(i * k + j)] > 0.0;
        samplers += std::max<int64_t>(0, nonzero - 1);
      }
      per_env = (16 << 10) + n * (2 * k * k + 16 * k + 64) + 2 * n * m + samplers * 96 * (m + 1);
      const double cells = static_cast<double>(n), noise = g.observation_noise();
      const double step = g.reobserve() == v1::GridFidelity::EVERY_CELL ? cells * (35e-9 + 10e-9 * static_cast<double>(m) * noise)
                                                                         : 1e-7 + 5e-9 * cells;
      const double reset = cells * (66e-9 + 3e-9 * static_cast<double>(m));
      step_s = std::max(step, reset);
      cost.breakdown = std::to_string(num_envs) + " grid env(s) of " + std::to_string(n) + " cells of " + std::to_string(m) + " pixels";
      break;
    }
    case v1::ROBOT:
      per_env = (int64_t{12} << 20) + 50 * pixels;
      step_s = 0.010 + 35e-9 * static_cast<double>(pixels);
      cost.breakdown = "a robot env with a " + std::to_string(s.camera().width_px()) + "x" +
                       std::to_string(s.camera().height_px()) + " camera";
      break;
    default: {  // PHYSICS
      // a pile's bumps: ~0.5-0.6 KiB each (a compound child, its tree node), and a body among
      // them touches more of them the closer they stand: Bullet's work per awake body measured
      // 1.8x / 3.4x / 8.3x the flat top's at 12 / 6 / 3 mm spacing (sim_test, paper-env-1)
      const int64_t bumps = core::PileBumps(s.table());
      const double spacing = s.table().pile().spacing_m();
      const double crowd = bumps > 0 ? 1.0 + 2.0 * (0.006 / spacing) * (0.006 / spacing) : 1.0;
      per_env = in_workers ? (int64_t{50} << 20) + 60 * pixels + (int64_t{80} << 10) * bodies
                           : (int64_t{12} << 20) + 50 * pixels + (int64_t{80} << 10) * bodies;
      per_env += 1024 * bumps;
      step_s = 0.010 + 35e-9 * static_cast<double>(pixels) + 1e-4 * crowd * static_cast<double>(bodies);
      cost.breakdown = std::to_string(num_envs) + " physics env(s)" + (in_workers ? " in worker processes" : "") + " of " +
                       MiB(per_env) + " (camera " +
                       std::to_string(s.camera().width_px()) + "x" + std::to_string(s.camera().height_px()) + ", " +
                       std::to_string(bodies) + " debris bodies" +
                       (bumps > 0 ? ", a pile of " + std::to_string(bumps) + " bumps" : "") + ")";
      break;
    }
  }
  cost.env_bytes = per_env;
  cost.memory_bytes = num_envs * per_env + 2 * cost.reply_bytes;
  cost.step_cpu_s = num_envs * step_s;
  return cost;
}

int64_t DefaultMemoryBudget() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return int64_t{4} << 30;  // unknown: 4 GiB
  return static_cast<int64_t>(pages) * page / 2;
}

Admission::Admission(int64_t memory_budget_bytes, double max_step_cpu_s)
    : budget_(memory_budget_bytes), max_step_cpu_s_(max_step_cpu_s) {
  if (budget_ <= 0) throw std::invalid_argument("memory budget: must be > 0 bytes");
  if (!(max_step_cpu_s_ > 0.0)) throw std::invalid_argument("max_step_cpu_s: must be > 0");
}

Status Admission::Reserve(const SessionCost& cost, std::shared_ptr<void>* token) {
  if (cost.step_cpu_s > max_step_cpu_s_) {
    char text[160];
    std::snprintf(text, sizeof text, "a step of this session would take about %.1f CPU seconds, more than the server's limit of %.1f s",
                  cost.step_cpu_s, max_step_cpu_s_);
    return Status(StatusCode::INVALID_ARGUMENT, std::string(text) + " (" + cost.breakdown + "): use fewer envs or a lighter scenario");
  }
  if (cost.memory_bytes > budget_) {
    return Status(StatusCode::INVALID_ARGUMENT, "memory: this session needs about " + MiB(cost.memory_bytes) + " (" +
                                                    cost.breakdown + "), more than the server's whole budget of " +
                                                    MiB(budget_) + ": use fewer envs or a smaller camera");
  }
  std::lock_guard lock(ledger_->mu);
  if (ledger_->reserved + cost.memory_bytes > budget_) {
    return Status(StatusCode::RESOURCE_EXHAUSTED, "memory: this session needs about " + MiB(cost.memory_bytes) + " (" +
                                                      cost.breakdown + "); the server has " +
                                                      MiB(budget_ - ledger_->reserved) + " of its " + MiB(budget_) +
                                                      " budget left: try later or use fewer envs");
  }
  ledger_->reserved += cost.memory_bytes;
  const int64_t bytes = cost.memory_bytes;
  *token = std::shared_ptr<void>(nullptr, [ledger = ledger_, bytes](void*) {
    std::lock_guard release(ledger->mu);
    ledger->reserved -= bytes;
  });
  return Status::OK;
}

int64_t Admission::reserved_bytes() const {
  std::lock_guard lock(ledger_->mu);
  return ledger_->reserved;
}

}  // namespace cleanarena::server
