// WorkPool: every index once, from several callers at once; exceptions reach the caller.
#include "server/work_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

namespace cleanarena::server {
namespace {

TEST(WorkPool, EveryIndexExactlyOnceWithConcurrentCallers) {
  WorkPool pool(3);
  EXPECT_EQ(pool.threads(), 3);
  constexpr int kCallers = 4, kCount = 1000;
  std::vector<std::vector<std::atomic<int>>> hits(kCallers);
  for (auto& h : hits) h = std::vector<std::atomic<int>>(kCount);
  std::vector<std::thread> callers;
  for (int c = 0; c < kCallers; ++c) {
    callers.emplace_back([&, c] {
      for (int round = 0; round < 20; ++round) {
        pool.ParallelFor(kCount, 7, [&](int i) { ++hits[static_cast<size_t>(c)][static_cast<size_t>(i)]; });
      }
    });
  }
  for (auto& t : callers) t.join();
  for (const auto& h : hits) {
    for (const auto& n : h) ASSERT_EQ(n.load(), 20);
  }
}

TEST(WorkPool, ThePoolOfOneRunsInlineAndErrorsReachTheCaller) {
  WorkPool one(1);
  const std::thread::id caller = std::this_thread::get_id();
  int sum = 0;
  one.ParallelFor(10, 1, [&](int i) {
    EXPECT_EQ(std::this_thread::get_id(), caller);
    sum += i;
  });
  EXPECT_EQ(sum, 45);
  WorkPool pool(2);
  std::atomic<int> ran{0};
  EXPECT_THROW(pool.ParallelFor(50, 1,
                                [&](int i) {
                                  ++ran;
                                  if (i == 17) throw std::runtime_error("env 17 failed");
                                }),
               std::runtime_error);
  EXPECT_EQ(ran.load(), 50) << "the other indices still ran";
  pool.ParallelFor(0, 1, [](int) { FAIL(); });
  EXPECT_THROW(WorkPool(0), std::invalid_argument);
}

}  // namespace
}  // namespace cleanarena::server
