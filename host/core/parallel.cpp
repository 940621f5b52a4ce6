#include "core/parallel.h"

#include <algorithm>
#include <atomic>
#include <chrono>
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
// works on it too. Tasks are claimed from an atomic counter.
//
// A simplification runs a dozen loops back to back, some of a few tens of
// microseconds, and waking a sleeping thread costs that much or more (on
// a VM whose idle vCPU has halted, sometimes milliseconds). So a worker
// that finishes a loop spins a while (kSpin) before it sleeps, and a loop
// never waits for a worker to wake: a worker joins a loop only while it is
// open, the caller closes it once it has run out of tasks itself, and then
// waits only for the workers that joined. One word holds the loop's
// generation, whether it is closed, and how many workers are in it, so
// joining and closing cannot cross.
//
// A task that throws (an allocation that fails) ends the loop: the first
// exception is kept, the tasks not yet claimed are skipped, and the caller
// rethrows it once every worker is out, so no worker thread ever terminates
// the process.
class Pool {
 public:
  static constexpr std::chrono::microseconds kSpin{300};

  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_.store(true, std::memory_order_relaxed);
      state_.store(next_generation() | kClosed, std::memory_order_release);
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
        state_.store(next_generation(), std::memory_order_release);  // open, nobody in
      }
    }
    if (helpers == 0) {
      for (size_t t = 0; t < tasks; ++t) fn(t, 0);
      return;
    }
    wake_.notify_all();
    drain(0);
    // Closed: no worker joins from here, so only those already in count.
    if (state_.fetch_or(kClosed, std::memory_order_acq_rel) & kInside) {
      if (!spin_until([&] { return (state_.load(std::memory_order_acquire) & kInside) == 0; })) {
        std::unique_lock<std::mutex> lock(mutex_);
        done_.wait(lock, [&] { return (state_.load(std::memory_order_acquire) & kInside) == 0; });
      }
    }
    if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
  }

 private:
  static constexpr uint64_t kClosed = uint64_t(1) << 31;
  static constexpr uint64_t kInside = kClosed - 1;  // the workers in the loop
  static constexpr int kGenerationShift = 32;

  uint64_t next_generation() const {
    return ((state_.load(std::memory_order_relaxed) >> kGenerationShift) + 1) << kGenerationShift;
  }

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
  // Spins until done() or kSpin has passed; whether done() came true.
  template <class Done>
  static bool spin_until(Done&& done) {
    const auto until = std::chrono::steady_clock::now() + kSpin;
    while (true) {
      for (int i = 0; i < 64; ++i) {
        if (done()) return true;
        spin_pause();
      }
      if (std::chrono::steady_clock::now() >= until) return false;
    }
  }
  static void spin_pause() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }

  void work(unsigned id) {
    uint64_t seen = 0;  // the generation last seen
    auto changed = [&] {
      return (state_.load(std::memory_order_acquire) >> kGenerationShift) != seen;
    };
    while (true) {
      if (!spin_until(changed)) {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, changed);
      }
      if (quit_.load(std::memory_order_relaxed)) return;
      // Join the loop of the generation seen, if it is still open.
      uint64_t s = state_.load(std::memory_order_acquire);
      seen = s >> kGenerationShift;
      bool joined = false;
      while ((s >> kGenerationShift) == seen && !(s & kClosed))
        if (state_.compare_exchange_weak(s, s + 1, std::memory_order_acq_rel)) {
          joined = true;
          break;
        }
      if (!joined) continue;
      // In: the job's fields are this generation's until the count drops.
      if (id <= helpers_) drain(id);  // else this loop asked for fewer threads
      s = state_.fetch_sub(1, std::memory_order_acq_rel);
      if ((s & kClosed) && (s & kInside) == 1) {
        // The caller may be asleep on done_: taking the mutex between the
        // count reaching zero and the notification means it cannot miss it.
        { std::lock_guard<std::mutex> lock(mutex_); }
        done_.notify_one();
      }
    }
  }

  std::mutex busy_;           // one loop at a time; others run inline
  std::mutex mutex_;          // guards publishing a job and the worker list
  std::mutex failure_mutex_;  // guards failure_ while the loop runs
  std::exception_ptr failure_;
  std::condition_variable wake_, done_;
  std::vector<std::thread> workers_;
  const TaskFn* fn_ = nullptr;
  size_t tasks_ = 0;
  std::atomic<size_t> next_{0};
  unsigned helpers_ = 0;
  // generation << 32 | closed << 31 | workers inside the loop
  std::atomic<uint64_t> state_{0};
  std::atomic<bool> quit_{false};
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
