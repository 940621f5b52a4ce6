#include "core/out_of_memory.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <exception>
#include <string>

namespace qc {
namespace {

thread_local const char* t_current = nullptr;
thread_local const char* t_failed = nullptr;

}  // namespace

StageLabel::StageLabel(const char* what)
    : previous_(t_current), exceptions_(std::uncaught_exceptions()) {
  t_current = what;
  // A stage that starts means any failure on record was handled.
  t_failed = nullptr;
}

StageLabel::~StageLabel() {
  // The innermost label is destroyed first: keep the first one recorded.
  if (std::uncaught_exceptions() > exceptions_ && !t_failed) t_failed = t_current;
  t_current = previous_;
}

void StageLabel::relabel(const char* what) { t_current = what; }

const char* take_failed_stage() {
  const char* stage = t_failed ? t_failed : t_current ? t_current : "working";
  t_failed = nullptr;
  return stage;
}

uint64_t usable_memory_bytes() {
  uint64_t bytes = UINT64_MAX;
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages > 0 && page > 0) bytes = uint64_t(pages) * uint64_t(page);
  if (rlimit lim; getrlimit(RLIMIT_AS, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY)
    bytes = std::min<uint64_t>(bytes, lim.rlim_cur);
  return bytes;
}

Status out_of_memory_status(const char* stage) {
  return Status::error(StatusCode::kOutOfMemory, std::string("out of memory while ") + stage);
}

}  // namespace qc
