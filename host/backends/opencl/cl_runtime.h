// OpenCL plumbing for the backend: platform and device selection, a context
// and a profiling queue, programs built from the embedded kernel files (with
// the kernel's file name and the build log in any error), a program-binary
// cache across runs, and RAII holders for cl objects.
#pragma once

#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>
#include <quadcell/quadcell.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace qc::ocl {

// --- RAII ---------------------------------------------------------------------
template <typename T, cl_int (*Release)(T)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(T h) : h_(h) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      h_ = std::exchange(o.h_, nullptr);
    }
    return *this;
  }
  ~Handle() { reset(); }
  void reset(T h = nullptr) {
    if (h_) Release(h_);
    h_ = h;
  }
  T get() const { return h_; }
  explicit operator bool() const { return h_ != nullptr; }

 private:
  T h_ = nullptr;
};
using Context = Handle<cl_context, clReleaseContext>;
using Queue = Handle<cl_command_queue, clReleaseCommandQueue>;
using Program = Handle<cl_program, clReleaseProgram>;
using Kernel = Handle<cl_kernel, clReleaseKernel>;
using Mem = Handle<cl_mem, clReleaseMemObject>;
using Event = Handle<cl_event, clReleaseEvent>;

const char* error_name(cl_int err);
// "what: CL_OUT_OF_RESOURCES (-5)" as a backend error.
Status cl_error(const std::string& what, cl_int err);

// --- devices ------------------------------------------------------------------
struct DeviceInfo {
  cl_platform_id platform = nullptr;
  cl_device_id device = nullptr;
  int index = 0;  // flat index over all platforms, as `quadcell devices` lists it
  std::string platform_name, platform_version;
  std::string name, vendor, version, driver_version, c_version, extensions;
  cl_device_type type = 0;
  cl_uint compute_units = 0;
  cl_ulong max_alloc = 0, global_mem = 0, local_mem = 0;
  size_t max_work_group = 0;
  cl_bool available = CL_FALSE, compiler_available = CL_FALSE;
  bool has(const char* extension) const;
  std::string type_name() const;
};

// Every device of every platform. No platform: a kNotFound-style backend
// error with the one-line message the tool prints.
Status list_devices(std::vector<DeviceInfo>* out);
// `spec`: "" = first GPU, else the device with the most compute units;
// digits = flat index; otherwise a case-insensitive substring of the device
// (or platform) name.
Status select_device(const std::string& spec, DeviceInfo* out);
// Why the backend cannot run on `d`, or "" when it can (the extensions it needs).
std::string unusable_reason(const DeviceInfo& d);

// --- programs -----------------------------------------------------------------
// An embedded file by base name ("bin_vertices.cl", "layout.h"), or null.
const std::string* embedded_file(const std::string& name);
// The source with every `#include "X"` of an embedded file replaced by that
// file's text (once per file, recursively), with #line markers so build
// errors name the right file and line.
Status resolve_includes(const std::string& file_name, const std::string& source, std::string* out);

struct BuildTiming {
  double seconds = 0;  // create + build
  bool from_cache = false;
};

class Runtime {
 public:
  // A runtime for the device `spec` names; shared by every backend object in
  // the process that asks for the same spec (contexts and built programs are
  // costly to make: tens to hundreds of ms each on PoCL).
  static Status shared(const std::string& spec, Runtime** out);

  const DeviceInfo& device() const { return device_; }
  cl_context context() const { return context_.get(); }
  cl_command_queue queue() const { return queue_.get(); }
  // The program of an embedded kernel file, built once per runtime.
  Status program(const std::string& file_name, cl_program* out);
  // Builds `source` named `file_name` (tests use this with broken sources).
  Status build(const std::string& file_name, const std::string& source, Program* out,
               BuildTiming* timing = nullptr);
  // Seconds spent making the context and queue, and building each program.
  double setup_seconds() const { return setup_seconds_; }
  std::vector<std::pair<std::string, BuildTiming>> build_timings() const;
  std::mutex& mutex() { return mutex_; }

  static const char* kBuildOptions;

 private:
  Runtime() = default;
  DeviceInfo device_;
  Context context_;
  Queue queue_;
  std::vector<std::pair<std::string, Program>> programs_;
  std::vector<std::pair<std::string, BuildTiming>> timings_;
  double setup_seconds_ = 0;
  std::mutex mutex_;
};

// Where built program binaries are kept: $QUADCELL_CL_CACHE_DIR, else
// $XDG_CACHE_HOME/quadcell, else ~/.cache/quadcell; "" when disabled
// (QUADCELL_CL_CACHE=0).
std::string binary_cache_dir();

}  // namespace qc::ocl
