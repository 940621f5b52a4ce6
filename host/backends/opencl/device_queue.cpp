#include "opencl/device_queue.h"

#include <algorithm>

#include "backends/device_sizing.h"

namespace qc::ocl {

Status DeviceQueue::make_kernels(const char* file,
                                 std::initializer_list<std::pair<const char*, Kernel*>> names) {
  for (const auto& [name, kernel] : names) {
    cl_program p = nullptr;
    if (Status s = rt_->program(file, &p); !s.ok()) return s;
    cl_int err = CL_SUCCESS;
    kernel->reset(clCreateKernel(p, name, &err));
    if (err != CL_SUCCESS)
      return cl_error(std::string("clCreateKernel(") + file + ": " + name + ")", err);
  }
  return Status::success();
}

Status DeviceQueue::enqueue(cl_kernel k, size_t items, size_t local) {
  if (items == 0) return Status::success();
  const size_t global = round_up(items, local);
  cl_event ev = nullptr;
  cl_int err =
      clEnqueueNDRangeKernel(rt_->queue(), k, 1, nullptr, &global, &local, 0, nullptr, &ev);
  if (err != CL_SUCCESS) {
    char name[128] = {0};
    clGetKernelInfo(k, CL_KERNEL_FUNCTION_NAME, sizeof name - 1, name, nullptr);
    return cl_error(std::string("enqueue ") + name + " (" + stage_ + ")", err);
  }
  events_.emplace_back(ev);
  return Status::success();
}

Status DeviceQueue::finish_stage(bool waited) {
  if (!waited) {
    cl_int err = clFinish(rt_->queue());
    if (err != CL_SUCCESS) return cl_error(std::string("clFinish after ") + stage_, err);
  }
  double t = 0;
  for (Event& e : events_) {
    cl_ulong a = 0, b = 0;
    if (clGetEventProfilingInfo(e.get(), CL_PROFILING_COMMAND_START, sizeof a, &a, nullptr) ==
            CL_SUCCESS &&
        clGetEventProfilingInfo(e.get(), CL_PROFILING_COMMAND_END, sizeof b, &b, nullptr) ==
            CL_SUCCESS &&
        b > a)
      t += double(b - a) * 1e-9;
  }
  events_.clear();
  kernel_seconds_[stage_] += t;
  return Status::success();
}

Status DeviceQueue::ensure(Buffer* b, size_t bytes) {
  bytes = std::max<size_t>(bytes, 16);
  if (b->mem && b->bytes >= bytes) return Status::success();
  // Grow with headroom: the grid search asks for similar sizes repeatedly.
  // Whole 64-byte blocks, so that filling the whole buffer with any pattern
  // is valid (clEnqueueFillBuffer needs a multiple of the pattern's size).
  size_t want = round_up(b->mem ? std::max(bytes, b->bytes + b->bytes / 2) : bytes, 64);
  if (want > device_max_alloc_)
    want = round_up(bytes, 64) <= device_max_alloc_ ? round_up(bytes, 64) : bytes;
  if (bytes > device_max_alloc_)
    return Status::error(StatusCode::kOutOfMemory,
                         std::string("opencl: ") + stage_ + " needs a buffer of " +
                             std::to_string(bytes) +
                             " bytes, above the device's largest allocation");
  b->mem.reset();
  cl_int err = CL_SUCCESS;
  b->mem.reset(clCreateBuffer(rt_->context(), CL_MEM_READ_WRITE, want, nullptr, &err));
  if (err != CL_SUCCESS) {
    b->bytes = 0;
    return cl_error(std::string("clCreateBuffer(") + std::to_string(want) + " bytes) in " + stage_,
                    err);
  }
  b->bytes = want;
  return Status::success();
}

Status DeviceQueue::fill(Buffer* b, const void* pattern, size_t pattern_size, size_t bytes) {
  cl_event ev = nullptr;
  cl_int err = clEnqueueFillBuffer(rt_->queue(), b->mem.get(), pattern, pattern_size, 0, bytes, 0,
                                   nullptr, &ev);
  if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueFillBuffer in ") + stage_, err);
  events_.emplace_back(ev);
  return Status::success();
}

Status DeviceQueue::write(cl_mem m, size_t offset, size_t bytes, const void* src) {
  if (bytes == 0) return Status::success();
  cl_int err =
      clEnqueueWriteBuffer(rt_->queue(), m, CL_FALSE, offset, bytes, src, 0, nullptr, nullptr);
  if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueWriteBuffer in ") + stage_, err);
  return Status::success();
}

Status DeviceQueue::read(cl_mem m, size_t offset, size_t bytes, void* dst) {
  if (bytes == 0) return Status::success();
  cl_int err =
      clEnqueueReadBuffer(rt_->queue(), m, CL_TRUE, offset, bytes, dst, 0, nullptr, nullptr);
  if (err != CL_SUCCESS) return cl_error(std::string("clEnqueueReadBuffer in ") + stage_, err);
  return Status::success();
}

Status DeviceQueue::host_buffer(const void* p, size_t bytes, Mem* out) {
  cl_int err = CL_SUCCESS;
  out->reset(clCreateBuffer(rt_->context(), CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR,
                            std::max<size_t>(bytes, 4), const_cast<void*>(p), &err));
  if (err != CL_SUCCESS)
    return cl_error(std::string("clCreateBuffer(host memory) in ") + stage_, err);
  return Status::success();
}

Status DeviceQueue::copy_buffer(const void* p, size_t bytes, Mem* out) {
  cl_int err = CL_SUCCESS;
  out->reset(clCreateBuffer(rt_->context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                            std::max<size_t>(bytes, 4), const_cast<void*>(p), &err));
  if (err != CL_SUCCESS) return cl_error(std::string("clCreateBuffer(copy) in ") + stage_, err);
  return Status::success();
}

Status DeviceQueue::bind_host(Buffer* b, const void** key, const void* p, size_t bytes) {
  if (b->mem && *key == p && b->bytes == bytes) return Status::success();
  if (Status s = host_buffer(p, bytes, &b->mem); !s.ok()) return s;
  b->bytes = bytes;
  *key = p;
  return Status::success();
}

Status DeviceQueue::ensure_host_output(HostOutput* o, size_t words) {
  if (o->mem && o->words >= words) return Status::success();
  if (o->mem) {
    cl_int err = clFinish(rt_->queue());
    if (err != CL_SUCCESS) return cl_error(std::string("clFinish in ") + stage_, err);
    o->mem.reset();
  }
  const size_t want = std::max(words, o->words + o->words / 2);
  // Not value-initialised: pages the kernels never write are never touched.
  o->host.reset(new uint32_t[want]);
  cl_int err = CL_SUCCESS;
  o->mem.reset(clCreateBuffer(rt_->context(), CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, want * 4,
                              o->host.get(), &err));
  if (err != CL_SUCCESS) {
    o->words = 0;
    return cl_error(std::string("clCreateBuffer(host output) in ") + stage_, err);
  }
  o->words = want;
  return Status::success();
}

}  // namespace qc::ocl
