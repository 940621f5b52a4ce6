// Objects kept idle between uses, one per key: the GPU backends keep one
// backend (its buffers and queues) per device between simplify() calls,
// since a fresh one allocates and first touches all its memory again.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

namespace qc {

template <typename T>
class IdlePool {
 public:
  // The idle object `same` accepts, taken out of the pool, or null.
  template <typename Same>
  std::unique_ptr<T> take(Same same) {
    std::lock_guard<std::mutex> lock(m_);
    for (auto it = idle_.begin(); it != idle_.end(); ++it)
      if (same(**it)) {
        std::unique_ptr<T> b = std::move(*it);
        idle_.erase(it);
        return b;
      }
    return nullptr;
  }
  // Keeps `b` idle, unless one `same` accepts is idle already or the pool
  // is closed; then `b` is destroyed on return.
  template <typename Same>
  void give_back(std::unique_ptr<T> b, Same same) {
    std::lock_guard<std::mutex> lock(m_);
    if (closed_) return;
    for (const auto& other : idle_)
      if (same(*other)) return;
    idle_.push_back(std::move(b));
  }
  // Destroys the idle objects now (outside the lock); later give_backs
  // destroy theirs.
  void close() {
    std::vector<std::unique_ptr<T>> idle;
    {
      std::lock_guard<std::mutex> lock(m_);
      closed_ = true;
      idle.swap(idle_);
    }
  }

 private:
  std::mutex m_;
  bool closed_ = false;
  std::vector<std::unique_ptr<T>> idle_;
};

}  // namespace qc
