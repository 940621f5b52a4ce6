// The backends' registry: which ComputeBackend an options' backend names,
// made on its device (device backends come from an idle pool, so a process
// pays their start-up once).
#pragma once

#include <memory>
#include <string>

#include "pipeline/backend.h"

namespace qc {

// threads: 0 = every core, 1 = the single-threaded reference (the default
// here: tests and benchmarks compare against it); any count gives the same bits.
std::unique_ptr<ComputeBackend> make_cpu_backend(unsigned threads = 1);
// The backend options.backend names (on options.device), or null with
// *status saying why (not built, no device).
std::unique_ptr<ComputeBackend> make_backend(const SimplifyOptions& options, Status* status);
#ifdef QUADCELL_HAVE_OPENCL
// host/backends/opencl: the OpenCL backend on `device` (index or name substring; "" = first GPU,
// else first device).
std::unique_ptr<ComputeBackend> make_opencl_backend(const std::string& device, Status* status);
#endif
#ifdef QUADCELL_HAVE_VULKAN
// host/backends/vulkan: the Vulkan backend on `device` (index or name substring; "" = first GPU,
// else first usable device).
std::unique_ptr<ComputeBackend> make_vulkan_backend(const std::string& device, Status* status);
#endif

}  // namespace qc
