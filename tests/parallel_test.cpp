// The CPU thread pool's contract (host/core/parallel.h).
#include "core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <new>
#include <thread>
#include <vector>

#include "core/out_of_memory.h"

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

// Loops of a few tasks back to back, as a simplification runs them, with
// pauses past the workers' spin so some loops find them asleep (a loop
// must neither wait for a sleeping worker nor lose a task to one that
// wakes late), while a second thread runs loops of its own (inline, the
// pool being busy). Each loop's tasks must each run once, on workers in
// range.
TEST(ParallelFor, ShortLoopsWithPausesRunEveryTaskOnce) {
  std::atomic<bool> failed{false};
  auto loops = [&failed](int seed) {
    for (int i = 0; i < 3000 && !failed; ++i) {
      const unsigned threads = 1 + unsigned(i + seed) % 4;
      const size_t tasks = 1 + size_t(i * 7 + seed) % 37;
      std::vector<std::atomic<int>> runs(tasks);
      parallel_for(threads, tasks, [&](size_t task, unsigned worker) {
        runs[task].fetch_add(1);
        if (worker >= threads) failed = true;
      });
      for (const auto& r : runs)
        if (r.load() != 1) failed = true;
      if (i % 300 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  };
  std::thread other(loops, 1);
  loops(0);
  other.join();
  EXPECT_FALSE(failed);
}

// A task that throws (an allocation failing in a worker) ends the loop in
// the caller, not the process: the exception arrives in the caller, tasks
// not yet begun are skipped, and the pool works for the next loop.
TEST(ParallelFor, AThrowingTaskIsRethrownInTheCaller) {
  for (unsigned threads : {1u, 2u, 4u}) {
    std::atomic<size_t> ran{0};
    EXPECT_THROW(parallel_for(threads, 10000,
                              [&](size_t task, unsigned) {
                                ran.fetch_add(1);
                                if (task == 7) throw std::bad_alloc();
                              }),
                 std::bad_alloc)
        << threads;
    EXPECT_LT(ran.load(), 10000u) << threads;
    std::atomic<size_t> after{0};
    parallel_for(threads, 1000, [&](size_t, unsigned) { after.fetch_add(1); });
    EXPECT_EQ(after.load(), 1000u) << threads;
  }
}

// The guard names the innermost stage the failure unwound through, even
// when the allocation failed on a pool worker.
TEST(OutOfMemory, TheGuardNamesTheStageThatFailed) {
  Status s = guard_out_of_memory([]() -> Status {
    StageLabel outer("simplifying");
    {
      StageLabel done("binning vertices");  // finished: not the one that failed
    }
    StageLabel inner("accumulating quadrics");
    parallel_for(2, 100, [](size_t task, unsigned) {
      if (task == 50) throw std::bad_alloc();
    });
    return Status::success();
  });
  EXPECT_EQ(s.code, StatusCode::kOutOfMemory);
  EXPECT_EQ(s.message, "out of memory while accumulating quadrics");
  // An earlier, handled failure is not reported by a later one.
  s = guard_out_of_memory([]() -> Status {
    StageLabel outer("assembling the output");
    throw std::bad_alloc();
  });
  EXPECT_EQ(s.message, "out of memory while assembling the output");
  EXPECT_TRUE(guard_out_of_memory([] { return Status::success(); }).ok());
}

}  // namespace
}  // namespace qc
