// The tool's global operator new: the library's, with one addition. A
// request that cannot be met is recorded before std::bad_alloc is thrown,
// so the error line can say how much was asked for. The library itself
// replaces nothing (other programs embed it); this is the tool's alone.
#include "app/failure.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

namespace {

std::atomic<size_t> g_failed_bytes{0};

void* allocate(size_t n) {
  if (n == 0) n = 1;
  for (;;) {
    if (void* p = std::malloc(n)) return p;
    // As the standard's operator new: a handler may free memory and retry.
    std::new_handler handler = std::get_new_handler();
    if (!handler) {
      g_failed_bytes.store(n, std::memory_order_relaxed);
      throw std::bad_alloc();
    }
    handler();
  }
}

void* allocate_aligned(size_t n, std::align_val_t align) {
  const size_t a = std::max(size_t(align), sizeof(void*));
  if (n == 0) n = 1;
  for (;;) {
    void* p = nullptr;
    if (posix_memalign(&p, a, n) == 0) return p;
    std::new_handler handler = std::get_new_handler();
    if (!handler) {
      g_failed_bytes.store(n, std::memory_order_relaxed);
      throw std::bad_alloc();
    }
    handler();
  }
}

}  // namespace

// Every form is replaced, the nothrow ones too, so each allocation and its
// delete meet the same allocator (malloc and free).
void* operator new(size_t n) { return allocate(n); }
void* operator new[](size_t n) { return allocate(n); }
void* operator new(size_t n, std::align_val_t a) { return allocate_aligned(n, a); }
void* operator new[](size_t n, std::align_val_t a) { return allocate_aligned(n, a); }
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  try {
    return allocate(n);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  try {
    return allocate_aligned(n, a);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](size_t n, std::align_val_t a, const std::nothrow_t& t) noexcept {
  return operator new(n, a, t);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }

namespace qc::app {

int fail(const std::string& message) {
  std::string line = message;
  const size_t failed = g_failed_bytes.load(std::memory_order_relaxed);
  if (failed > 0 && message.find("out of memory") != std::string::npos) {
    const size_t mib = (failed + (size_t(1) << 20) - 1) >> 20;
    line += " (needed " + std::to_string(mib) + " MiB)";
  }
  std::fprintf(stderr, "quadcell: error: %s\n", line.c_str());
  return 1;
}

}  // namespace qc::app
