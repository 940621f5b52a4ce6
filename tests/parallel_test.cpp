// The CPU thread pool's contract (host/core/parallel.h).
#include "core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

namespace qc {
namespace {

// threads = 0 means every core, as SimplifyOptions::threads says. Two
// tasks each wait (up to 10 s) for the other to start: they only both see
// the other if two threads run them at once. The grid search's sampled
// count once passed 0 through and ran on one thread on every default run.
TEST(ParallelFor, ZeroThreadsIsEveryCore) {
  if (resolve_threads(0) < 2) GTEST_SKIP() << "one core";
  std::atomic<int> started{0};
  std::vector<int> saw_other(2, 0);
  parallel_for(0, 2, [&](size_t task, unsigned) {
    started.fetch_add(1);
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (started.load() < 2 && std::chrono::steady_clock::now() < give_up)
      std::this_thread::yield();
    saw_other[task] = started.load() == 2;
  });
  EXPECT_EQ(saw_other[0] + saw_other[1], 2);
}

TEST(ParallelFor, EveryTaskOnceWithWorkersInRange) {
  for (unsigned threads : {0u, 1u, 2u, 3u}) {
    const unsigned resolved = resolve_threads(threads);
    std::vector<std::atomic<int>> runs(1000);
    std::atomic<bool> worker_ok{true};
    parallel_for(threads, runs.size(), [&](size_t task, unsigned worker) {
      runs[task].fetch_add(1);
      if (worker >= resolved) worker_ok = false;
    });
    for (const auto& r : runs) ASSERT_EQ(r.load(), 1) << "threads " << threads;
    EXPECT_TRUE(worker_ok) << "threads " << threads;
  }
}

}  // namespace
}  // namespace qc
