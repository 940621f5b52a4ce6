#include "backends/registry.h"

#ifdef QUADCELL_HAVE_OPENCL
#include "opencl/opencl_backend.h"
#endif
#ifdef QUADCELL_HAVE_VULKAN
#include "vulkan/vulkan_backend.h"
#endif

namespace qc {

const char* backend_name(Backend b) {
  switch (b) {
    case Backend::kCpu:
      return "cpu";
    case Backend::kOpenCL:
      return "opencl";
    case Backend::kVulkan:
      return "vulkan";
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
    case Backend::kCpu:
      return make_cpu_backend(options.threads);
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

void prepare_device_drivers() {
#ifdef QUADCELL_HAVE_OPENCL
  ocl::request_pocl_basic_device();
#endif
}

Status describe_devices(Backend backend, std::string* text) {
  text->clear();
  switch (backend) {
    case Backend::kCpu:
      break;
    case Backend::kOpenCL:
#ifdef QUADCELL_HAVE_OPENCL
      return ocl::describe_devices(text);
#else
      return Status::error(StatusCode::kUnsupported, "this quadcell was built without OpenCL");
#endif
    case Backend::kVulkan:
#ifdef QUADCELL_HAVE_VULKAN
      return vk::describe_devices(text);
#else
      return Status::error(StatusCode::kUnsupported, "this quadcell was built without Vulkan");
#endif
  }
  return Status::error(StatusCode::kInvalidArgument, "the cpu backend has no devices to list");
}

}  // namespace qc
