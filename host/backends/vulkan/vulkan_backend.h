// The Vulkan backend: the five stages of pipeline/backend.h as GLSL compute
// shaders from shaders/ (one .comp per stage), with results identical to the
// CPU reference by construction (64-bit fixed-point sums, the reference's
// float and double operation order with `precise`, deterministic tie-breaks).
// Includes no Vulkan header, so the tool, tests and benchmarks can use it.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/backend.h"

namespace qc::vk {

// Start-up cost of the process-wide runtime the backend runs on, seconds.
struct Startup {
  double loader = 0, instance = 0, device = 0, pipelines = 0;
  bool pipeline_cache_loaded = false;
};

class VulkanBackend : public ComputeBackend {
 public:
  // Per stage since the last reset: GPU time from timestamp queries, and the
  // host's time copying into and out of the mapped buffers.
  virtual std::vector<std::pair<std::string, double>> gpu_seconds() const = 0;
  virtual std::vector<std::pair<std::string, double>> transfer_seconds() const = 0;
  virtual void reset_profile() = 0;
  virtual std::string device_name() const = 0;
  virtual Startup startup() const = 0;
};

// The backend on `device` ("" = first GPU, else the first usable device;
// digits = index in `quadcell devices`; else a name substring), or null with
// *status saying why (no loader, no device, no such device, missing features).
std::unique_ptr<VulkanBackend> create_backend(const std::string& device, Status* status);

// `quadcell devices`: the Vulkan devices with their limits, as text; an
// error when there is no loader or no device.
Status describe_devices(std::string* text);

// Validation-layer warnings and errors seen by this process (the layer is on
// when QUADCELL_VK_VALIDATION=1 at the first backend's creation).
uint64_t validation_messages();
bool validation_enabled();

}  // namespace qc::vk
