#pragma once

/// WorkPool: a fixed set of worker threads for data-parallel loops, used to step the N envs of
/// a vector session across the cores (EnvPool-style). ParallelFor may be called from several
/// threads at once (one per gRPC request); the calling thread works on its own loop too, so a
/// pool of 1 runs everything inline.

#include <functional>
#include <memory>

namespace cleanarena::server {

class WorkPool {
 public:
  /// `threads` in [1, 1024]: the caller plus threads - 1 workers.
  explicit WorkPool(int threads);
  ~WorkPool();
  WorkPool(const WorkPool&) = delete;
  WorkPool& operator=(const WorkPool&) = delete;

  int threads() const;

  /// Calls fn(i) for every i in [0, count), in chunks of `grain` consecutive indices handed to
  /// whichever thread is free, and returns when all calls have returned. Each index is called
  /// exactly once. If calls throw, the first exception is rethrown here (after all have ended).
  void ParallelFor(int count, int grain, const std::function<void(int)>& fn);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cleanarena::server
