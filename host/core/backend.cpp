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

std::unique_ptr<ComputeBackend> make_backend(Backend kind, Status* status) {
  *status = Status::success();
  switch (kind) {
    case Backend::kCpu: return make_cpu_backend();
    case Backend::kOpenCL:
    case Backend::kVulkan: break;
  }
  *status = Status::error(StatusCode::kUnsupported,
                          std::string("backend '") + backend_name(kind) +
                              "' is not built into this quadcell (available: cpu)");
  return nullptr;
}

}  // namespace qc
