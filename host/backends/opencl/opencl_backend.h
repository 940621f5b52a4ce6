// The OpenCL backend: the five stages of pipeline/backend.h as kernels from
// kernels/ (one .cl file per stage), with results identical to the CPU
// reference by construction (64-bit fixed-point sums, the reference's float
// and double operation order, deterministic tie-breaks). Includes no OpenCL
// header, so the tool, tests and benchmarks can use it freely.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/backend.h"

namespace qc {

// The OpenCL backend on the device `device` names ("" = first GPU, else the
// device with the most compute units; digits = index in `quadcell devices`;
// else a name substring),
// or null with *status saying why (no platform, no such device, missing
// extensions, kernel build failure with the file name and build log).
std::unique_ptr<ComputeBackend> make_opencl_backend(const std::string& device, Status* status);

namespace ocl {

enum class Accumulation { kAuto, kPrivate, kAtomic };
enum class DedupeInsert { kAuto, kOwned, kAtomic };

struct BackendConfig {
  std::string device;
  // Largest single input buffer, bytes; 0 = the device's
  // CL_DEVICE_MAX_MEM_ALLOC_SIZE. Inputs above it are processed in chunks.
  // Also set by QUADCELL_CL_MAX_ALLOC (tests use it to force chunking).
  uint64_t max_alloc = 0;
  // kAuto: private per-compute-unit tables on CPU devices when they fit,
  // atom_add on long otherwise. Also QUADCELL_CL_ACCUMULATE=private|atomic.
  Accumulation accumulation = Accumulation::kAuto;
  // dedupe_compact's hash insert. kAuto: one owning item per table region
  // walking the triangles in order (plain stores) on CPU devices,
  // compare-and-swap per triangle otherwise. Also QUADCELL_CL_DEDUPE=owned|atomic.
  DedupeInsert dedupe = DedupeInsert::kAuto;
};

// The backend with its profile: kernel time from profiling events, per stage.
class OpenClBackend : public ComputeBackend {
 public:
  // Seconds of kernel execution (profiling events) per stage name since the
  // last reset, e.g. {"bin_vertices", 0.012}.
  virtual std::vector<std::pair<std::string, double>> kernel_seconds() const = 0;
  virtual void reset_profile() = 0;
  virtual std::string device_name() const = 0;
  // Which accumulation the last accumulate_quadrics call used.
  virtual Accumulation last_accumulation() const = 0;
  // The device small dedupes run on ("" if none): PoCL's basic device, beside
  // its pthread device, when request_pocl_basic_device() made it visible.
  virtual std::string small_work_device() const = 0;
  // How many dedupe_compact calls it ran.
  virtual uint64_t small_work_calls() const = 0;
};

std::unique_ptr<OpenClBackend> create_backend(const BackendConfig& config, Status* status);

// Call first thing in main, before any thread starts (it may set an
// environment variable): unless POCL_DEVICES is set, asks PoCL for both of its
// CPU drivers, "pthread basic". pthread runs a command's work-groups on every
// core; basic runs them on the calling thread, with no hand-off, and the
// backend on pthread sends small dedupes there. The default device stays the
// one with the most compute units.
void request_pocl_basic_device();

// Start-up cost of the process-wide runtime for `device`: context + queue
// creation and each kernel file's program build, and whether each came from
// the program-binary cache. Fills `lines` with "name seconds cached".
struct StartupReport {
  double context_seconds = 0;
  std::vector<std::pair<std::string, double>> builds;
  std::vector<bool> cached;
};
Status startup_report(const std::string& device, StartupReport* out);

// Builds `source` under `file_name` on the device (tests check that a broken
// kernel's error names its file and carries the build log).
Status build_kernel_source(const std::string& device, const std::string& file_name,
                           const std::string& source);

// `quadcell devices`: platforms and devices with their limits, as text.
Status describe_devices(std::string* text);

}  // namespace ocl
}  // namespace qc
