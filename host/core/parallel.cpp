#include "core/parallel.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <utility>

namespace qc {
namespace {

// Workers sleep on a condition variable between loops; a loop hands them
// one job (the function, the task count, how many may join) and the caller
// works on it too. Tasks are claimed from an atomic counter. A task that
// throws (an allocation that fails) ends the loop: the first exception is
// kept, the tasks not yet claimed are skipped, and the caller rethrows it
// once every worker is out, so no worker thread ever terminates the process.
class Pool {
 public:
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = true;
      ++generation_;
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }

  void run(unsigned threads, size_t tasks, const TaskFn& fn) {
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock() || threads <= 1 || tasks <= 1) {
      for (size_t t = 0; t < tasks; ++t) fn(t, 0);
      return;
    }
    unsigned helpers = unsigned(std::min<size_t>(threads - 1, tasks - 1));
    {
      std::lock_guard<std::mutex> lock(mutex_);
      // A thread that cannot start (no memory for its stack, a process
      // limit) leaves the loop to the threads there are: same results.
      try {
        while (workers_.size() < helpers) {
          const unsigned id = unsigned(workers_.size()) + 1;
          workers_.emplace_back([this, id] { work(id); });
        }
      } catch (const std::system_error&) {
      } catch (const std::bad_alloc&) {
      }
      helpers = std::min(helpers, unsigned(workers_.size()));
      if (helpers > 0) {
        fn_ = &fn;
        failure_ = nullptr;
        tasks_ = tasks;
        next_.store(0, std::memory_order_relaxed);
        helpers_ = helpers;
        pending_ = helpers;
        ++generation_;
      }
    }
    if (helpers == 0) {
      for (size_t t = 0; t < tasks; ++t) fn(t, 0);
      return;
    }
    wake_.notify_all();
    drain(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    fn_ = nullptr;
    if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
  }

 private:
  void drain(unsigned worker) {
    try {
      for (size_t t; (t = next_.fetch_add(1, std::memory_order_relaxed)) < tasks_;)
        (*fn_)(t, worker);
    } catch (...) {
      next_.store(tasks_, std::memory_order_relaxed);  // no new tasks start
      std::lock_guard<std::mutex> lock(failure_mutex_);
      if (!failure_) failure_ = std::current_exception();
    }
  }
  void work(unsigned id) {
    uint64_t seen = 0;
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      wake_.wait(lock, [&] { return generation_ != seen; });
      seen = generation_;
      if (quit_) return;
      if (id > helpers_) continue;  // this loop asked for fewer threads
      lock.unlock();
      drain(id);
      lock.lock();
      if (--pending_ == 0) done_.notify_one();
    }
  }

  std::mutex busy_;           // one loop at a time; others run inline
  std::mutex mutex_;          // guards the job fields and the worker list
  std::mutex failure_mutex_;  // guards failure_ while the loop runs
  std::exception_ptr failure_;
  std::condition_variable wake_, done_;
  std::vector<std::thread> workers_;
  const TaskFn* fn_ = nullptr;
  size_t tasks_ = 0;
  std::atomic<size_t> next_{0};
  unsigned helpers_ = 0, pending_ = 0;
  uint64_t generation_ = 0;
  bool quit_ = false;
};

Pool& pool() {
  static Pool p;
  return p;
}

}  // namespace

unsigned resolve_threads(unsigned requested) {
  if (requested > 0) return std::min(requested, 256u);
  // Asked once: glibc counts the online CPUs from /sys on every call.
  static const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  return cores;
}

void parallel_for(unsigned threads, size_t tasks, const TaskFn& fn) {
  pool().run(resolve_threads(threads), tasks, fn);
}

}  // namespace qc
