#include "core/backend.h"

namespace qc {

const char* backend_name(Backend b) {
  switch (b) {
    case Backend::kCpu: return "cpu";
    case Backend::kOpenCL: return "opencl";
    case Backend::kVulkan: return "vulkan";
  }
  return "unknown";
}

// The backend goes back to its idle pool when the handle is dropped, where
// the next make_backend for the same device takes it.
Status prepare_backend(const SimplifyOptions& options) {
  Status status;
  std::unique_ptr<ComputeBackend> b = make_backend(options, &status);
  return b ? Status::success() : status;
}

std::unique_ptr<ComputeBackend> make_backend(const SimplifyOptions& options, Status* status) {
  *status = Status::success();
  const Backend kind = options.backend;
  switch (kind) {
    case Backend::kCpu: return make_cpu_backend(options.threads);
    case Backend::kOpenCL:
#ifdef QUADCELL_HAVE_OPENCL
      return make_opencl_backend(options.device, status);
#else
      break;
#endif
    case Backend::kVulkan:
#ifdef QUADCELL_HAVE_VULKAN
      return make_vulkan_backend(options.device, status);
#else
      break;
#endif
  }
  std::string available = "cpu";
#ifdef QUADCELL_HAVE_OPENCL
  available += ", opencl";
#endif
#ifdef QUADCELL_HAVE_VULKAN
  available += ", vulkan";
#endif
  *status = Status::error(StatusCode::kUnsupported,
                          std::string("backend '") + backend_name(kind) +
                              "' is not built into this quadcell (available: " + available + ")");
  return nullptr;
}

}  // namespace qc
