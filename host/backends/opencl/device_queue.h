// What every OpenCL stage uses to talk to the device: the shared runtime
// (context, queue, built programs), device buffers that grow and are
// reused, the commands that fill, write, read and launch, and the kernel
// time each stage's profiling events add up to. One DeviceQueue per
// backend; its stages take turns on it, each naming itself (set_stage) so
// errors and timings say which stage they belong to.
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "opencl/cl_runtime.h"

namespace qc::ocl {

// Two kinds of kernel: one element per work-item (local size 64, which PoCL
// vectorises across work-items), and "range" kernels where one item walks a
// contiguous block (run-length tricks, order-preserving compaction). Range
// kernels run with local size 1: PoCL executes a work-group's items in
// lockstep, which for range kernels turns each step into a 64-way strided
// gather, several times slower than local size 1
// (docs/design.md#what-the-kernels-cost-on-cpu-drivers).
constexpr size_t kLocal = 64;
constexpr size_t kRange = 1;
constexpr cl_uint kVertexBlock = 4096;  // vertices per item of the vertex range kernels

// A device buffer that grows (never shrinks) and is reused.
struct Buffer {
  Mem mem;
  size_t bytes = 0;
};

// An output buffer over host memory the kernels write and the host maps (no
// copy on CPU devices).
struct HostOutput {
  std::unique_ptr<uint32_t[]> host;
  Mem mem;
  size_t words = 0;
};

class DeviceQueue {
 public:
  DeviceQueue(Runtime* rt, uint64_t device_max_alloc)
      : rt_(rt), device_max_alloc_(device_max_alloc) {}

  Runtime* runtime() const { return rt_; }
  const DeviceInfo& device() const { return rt_->device(); }
  cl_command_queue queue() const { return rt_->queue(); }
  // The device's largest single allocation, bytes.
  uint64_t device_max_alloc() const { return device_max_alloc_; }

  // The stage the next commands belong to, for errors and kernel time.
  void set_stage(const char* stage) { stage_ = stage; }
  const char* stage() const { return stage_; }

  // The kernels `names` of the embedded kernel file `file` (the caller holds
  // the runtime's mutex).
  Status make_kernels(const char* file,
                      std::initializer_list<std::pair<const char*, Kernel*>> names);

  template <typename... A>
  Status set_args(cl_kernel k, const A&... args) {
    cl_uint i = 0;
    cl_int err = CL_SUCCESS;
    ((err = err == CL_SUCCESS ? set_one(k, i++, args) : err), ...);
    if (err != CL_SUCCESS)
      return cl_error(
          std::string("clSetKernelArg in ") + stage_ + " (arg " + std::to_string(i - 1) + ")", err);
    return Status::success();
  }
  // `items` work-items in groups of `local`; its event is timed by finish_stage.
  Status enqueue(cl_kernel k, size_t items, size_t local = kLocal);
  // Waits for the stage's commands and adds their kernel time to the stage.
  // waited: the caller already waited on a command queued after all of the
  // stage's kernels (a blocking map or read), so their events are complete.
  Status finish_stage(bool waited = false);

  // At least `bytes` in `b` (contents undefined when it grows).
  Status ensure(Buffer* b, size_t bytes);
  Status fill(Buffer* b, const void* pattern, size_t pattern_size, size_t bytes);
  // Queued, not waited for: `src` must stay valid until the queue drains.
  Status write(cl_mem m, size_t offset, size_t bytes, const void* src);
  // Blocking.
  Status read(cl_mem m, size_t offset, size_t bytes, void* dst);
  // A read-only buffer over host memory (no copy on CPU devices).
  Status host_buffer(const void* p, size_t bytes, Mem* out);
  // A read-only buffer holding a copy of host memory.
  Status copy_buffer(const void* p, size_t bytes, Mem* out);
  // `b` over host memory `p`, remade only when `p` or `bytes` differ from
  // the last call's (`*key` remembers `p`).
  Status bind_host(Buffer* b, const void** key, const void* p, size_t bytes);
  // `o` of at least `words` words. Growing remakes it; the old one may still
  // have an unmap queued, so the queue drains first (only when growing).
  Status ensure_host_output(HostOutput* o, size_t words);

  // Kernel seconds per stage name since the last reset.
  const std::map<std::string, double>& kernel_seconds() const { return kernel_seconds_; }
  void reset_profile() { kernel_seconds_.clear(); }
  // Between loans: no events pending, no profile.
  void end_lease() {
    events_.clear();
    kernel_seconds_.clear();
  }

 private:
  template <typename T>
  static cl_int set_one(cl_kernel k, cl_uint i, const T& v) {
    return clSetKernelArg(k, i, sizeof(T), &v);
  }

  Runtime* rt_;
  uint64_t device_max_alloc_ = 0;
  const char* stage_ = "";
  std::vector<Event> events_;
  std::map<std::string, double> kernel_seconds_;
};

}  // namespace qc::ocl
