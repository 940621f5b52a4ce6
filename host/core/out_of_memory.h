// Out of memory as an error, not an abort. Every public entry point runs its
// body through guard_out_of_memory, which turns a failed allocation (thrown
// in this thread, or in a pool worker and carried back by parallel_for) into
// a Status naming the stage that ran out: "out of memory while accumulating
// quadrics". A stage names itself with a StageLabel for as long as it runs.
#pragma once

#include <quadcell/quadcell.h>

#include <cstdint>
#include <new>
#include <stdexcept>

namespace qc {

// Names what this thread is doing while it is in scope. An exception that
// unwinds through labels leaves the innermost one on record, for the guard
// that catches it. `what` is a string literal (kept by pointer).
class StageLabel {
 public:
  explicit StageLabel(const char* what);
  ~StageLabel();
  StageLabel(const StageLabel&) = delete;
  StageLabel& operator=(const StageLabel&) = delete;
  // The next stage of the same scope.
  void relabel(const char* what);

 private:
  const char* previous_;
  int exceptions_;  // std::uncaught_exceptions() at construction
};

// The innermost label an exception unwound through since the last call (or
// the current label, or "working"), and forgets it.
const char* take_failed_stage();

// The memory this process may use: the machine's physical memory, or the
// address-space limit (ulimit -v) where that is lower. An option whose
// tables need more is refused before any work.
uint64_t usable_memory_bytes();

// Status for an allocation that failed while `stage` ran.
Status out_of_memory_status(const char* stage);

// Runs body() (which returns a Status); an allocation that fails inside it
// comes back as StatusCode::kOutOfMemory naming the stage it failed in. A
// length_error is the same failure (a size past what a vector can hold).
// Whatever the body made is destroyed by the unwinding before this returns.
template <typename Body>
Status guard_out_of_memory(Body&& body) {
  (void)take_failed_stage();
  try {
    return body();
  } catch (const std::bad_alloc&) {
  } catch (const std::length_error&) {
  }
  return out_of_memory_status(take_failed_stage());
}

}  // namespace qc
