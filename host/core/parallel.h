// A small process-wide thread pool for the CPU stages (and the bounds pass).
//
// Every parallel loop here is written so its result does not depend on the
// thread count or on which thread ran which block: integer sums (quadrics,
// position sums) go to per-worker tables merged afterwards (integer addition
// is associative), ordered outputs are kept per block and joined in block
// order, and double sums are taken per fixed block of the input and the
// blocks added in order. So threads = 1 (the single-threaded reference) and
// threads = N give the same bits, and the backends still agree buffer for
// buffer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "core/layout.h"

namespace qc {

// SimplifyOptions::threads: 0 = every core, else that many (1 = the caller alone).
unsigned resolve_threads(unsigned requested);

// Calls fn(task, worker) once for every task in [0, tasks), on up to
// `threads` threads (0: every core, as resolve_threads says); worker is in
// [0, threads), the calling thread is worker
// 0, and each worker takes tasks in increasing order (claimed one at a time,
// so a thread the scheduler slows down -- the streaming reader shares the
// cores -- just takes fewer). Returns when every task is done. A task that
// throws stops the loop: tasks not yet begun are skipped, and the first
// exception is rethrown here once every thread is out. A call made
// while the pool is busy (from another thread, or from inside fn) runs its
// tasks inline on the caller: same results, no deadlock.
using TaskFn = std::function<void(size_t task, unsigned worker)>;
void parallel_for(unsigned threads, size_t tasks, const TaskFn& fn);

// Per-cell values of one worker that are added into a shared table later:
// dense per cell (`slot`, one uint32 per cell, kept at kNone between uses)
// into a compact list of the cells this worker touched, so a chunk's merge
// costs what the worker touched, not the whole table, and nothing is
// allocated once the buffers have grown.
template <class T>
struct LocalCells {
  static constexpr uint32_t kNone = 0xffffffffu;
  std::vector<uint32_t> slot;  // per cell: index into values/cells, or kNone
  std::vector<T> values;
  std::vector<uint32_t> cells;  // which cell each value is

  void prepare(size_t cell_count) {
    if (slot.size() < cell_count) slot.resize(cell_count, kNone);
  }
  T& at(uint32_t c) {
    uint32_t s = slot[c];
    if (s == kNone) {
      s = slot[c] = uint32_t(values.size());
      values.push_back(T{});
      cells.push_back(c);
    }
    return values[s];
  }
  // Adds every touched cell into `dst` (with add(dst_cell, value)) and resets.
  template <class Add>
  void merge_into(Add&& add) {
    for (size_t i = 0; i < cells.size(); ++i) {
      add(cells[i], values[i]);
      slot[cells[i]] = kNone;
    }
    values.clear();
    cells.clear();
  }
};

}  // namespace qc
