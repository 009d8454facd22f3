#include "server/work_pool.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace cleanarena::server {
namespace {

struct Job {
  int count = 0;
  int grain = 1;
  const std::function<void(int)>* fn = nullptr;
  std::atomic<int> next{0};  // first index not yet handed out
  std::mutex mutex;          // guards done, error
  std::condition_variable finished;
  int done = 0;
  std::exception_ptr error;

  // Runs chunks until every index has been handed out.
  void Work() {
    for (;;) {
      const int begin = next.fetch_add(grain);
      if (begin >= count) return;
      const int end = std::min(count, begin + grain);
      std::exception_ptr e;
      for (int i = begin; i < end; ++i) {
        try {
          (*fn)(i);
        } catch (...) {
          if (!e) e = std::current_exception();
        }
      }
      std::lock_guard lock(mutex);
      if (e && !error) error = e;
      done += end - begin;
      if (done == count) finished.notify_all();
    }
  }
};

}  // namespace

struct WorkPool::Impl {
  std::mutex mutex;
  std::condition_variable wake;
  std::deque<std::shared_ptr<Job>> jobs;  // jobs with indices left to hand out
  bool stopping = false;
  std::vector<std::thread> workers;

  void Run() {
    for (;;) {
      std::shared_ptr<Job> job;
      {
        std::unique_lock lock(mutex);
        wake.wait(lock, [&] { return stopping || !jobs.empty(); });
        if (stopping) return;
        job = jobs.front();
        if (job->next.load() >= job->count) {  // handed out: drop it and look again
          jobs.pop_front();
          continue;
        }
      }
      job->Work();
    }
  }
};

WorkPool::WorkPool(int threads) : impl_(std::make_unique<Impl>()) {
  if (threads < 1 || threads > 1024) {
    throw std::invalid_argument("worker threads = " + std::to_string(threads) + ": must be in [1, 1024]");
  }
  for (int t = 1; t < threads; ++t) impl_->workers.emplace_back([this] { impl_->Run(); });
}

WorkPool::~WorkPool() {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stopping = true;
  }
  impl_->wake.notify_all();
  for (std::thread& t : impl_->workers) t.join();
}

int WorkPool::threads() const { return static_cast<int>(impl_->workers.size()) + 1; }

void WorkPool::ParallelFor(int count, int grain, const std::function<void(int)>& fn) {
  if (count <= 0) return;
  auto job = std::make_shared<Job>();
  job->count = count;
  job->grain = std::max(1, grain);
  job->fn = &fn;
  const bool share = !impl_->workers.empty() && count > job->grain;
  if (share) {
    {
      std::lock_guard lock(impl_->mutex);
      impl_->jobs.push_back(job);
    }
    impl_->wake.notify_all();
  }
  job->Work();
  {
    std::unique_lock lock(job->mutex);
    job->finished.wait(lock, [&] { return job->done == job->count; });
  }
  if (share) {
    std::lock_guard lock(impl_->mutex);
    const auto it = std::find(impl_->jobs.begin(), impl_->jobs.end(), job);
    if (it != impl_->jobs.end()) impl_->jobs.erase(it);
  }
  if (job->error) std::rethrow_exception(job->error);
}

}  // namespace cleanarena::server
