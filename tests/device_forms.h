// The forms of each device backend that the stage tests compare against the
// reference: a backend with more than one way to run a stage (OpenCL's
// private tables or atomics for the accumulation; its owned, compare-and-
// swap and basic-device dedupe inserts) is checked in each, not only in the
// one its device picks. Named here once, for the conformance suite and the
// backend-specific files; the only place that knows each backend's configs.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "backends/registry.h"
#include "pipeline/backend.h"
#ifdef QUADCELL_HAVE_OPENCL
#include "opencl/opencl_backend.h"
#endif
#ifdef QUADCELL_HAVE_VULKAN
#include "vulkan/vulkan_backend.h"
#endif

namespace qc::test {

using MakeDevice = std::function<std::unique_ptr<ComputeBackend>(Status*)>;

// A backend as a stage test makes it (afresh each time, so every run starts
// from a new backend's state), and what it must say of itself.
struct StageForm {
  std::string name;
  MakeDevice make;
  // accumulates_while_filtering(): one pass for both, or the two calls.
  bool fused = false;
  // The backend's own facts after its accumulation and after all stages
  // (which accumulation ran; which stages were timed); empty when none.
  std::function<void(ComputeBackend&)> after_accumulate, after_stages;
};

struct StageForms {
  std::vector<StageForm> forced;  // each form the backend has, forced
  StageForm usual;                // as the pipeline makes it
};

#ifdef QUADCELL_HAVE_OPENCL
inline StageForm opencl_stage_form(ocl::Accumulation acc, const char* name) {
  StageForm f;
  f.name = std::string("opencl ") + name;
  f.make = [acc](Status* st) -> std::unique_ptr<ComputeBackend> {
    ocl::BackendConfig cfg;
    cfg.accumulation = acc;
    return ocl::create_backend(cfg, st);
  };
  // Both in one pass: one kernel on the private tables of a CPU device,
  // else the two calls.
  f.fused = acc != ocl::Accumulation::kAtomic;
  if (acc != ocl::Accumulation::kAuto)
    f.after_accumulate = [acc](ComputeBackend& dev) {
      EXPECT_EQ(static_cast<ocl::OpenClBackend&>(dev).last_accumulation(), acc);
    };
  return f;
}
#endif

inline StageForms stage_forms(Backend b) {
  StageForms s;
  switch (b) {
    case Backend::kOpenCL:
#ifdef QUADCELL_HAVE_OPENCL
      s.forced = {opencl_stage_form(ocl::Accumulation::kPrivate, "private tables"),
                  opencl_stage_form(ocl::Accumulation::kAtomic, "atomics")};
      s.usual = opencl_stage_form(ocl::Accumulation::kAuto, "auto");
#endif
      break;
    case Backend::kVulkan:
#ifdef QUADCELL_HAVE_VULKAN
      s.usual.name = "vulkan";
      s.usual.make = [](Status* st) -> std::unique_ptr<ComputeBackend> {
        return vk::create_backend("", st);
      };
      // What the pipeline asks of a backend that accumulates while it filters.
      s.usual.fused = true;
      // Every stage was timed on the GPU, and the fused pass as its own.
      s.usual.after_stages = [](ComputeBackend& dev) {
        EXPECT_EQ(static_cast<vk::VulkanBackend&>(dev).gpu_seconds().size(), 6u);
      };
      s.forced = {s.usual};
#endif
      break;
    case Backend::kCpu:
      break;
  }
  return s;
}

// A backend as a dedupe test makes it. `optional`: a form this platform may
// not have (PoCL's basic device), skipped where absent.
struct DedupeForm {
  std::string name;
  MakeDevice make;
  bool optional = false;
};

#ifdef QUADCELL_HAVE_OPENCL
// OpenCL's dedupe in its three forms: owning items per table region and
// compare-and-swap on the default device, and the one-item kernel a
// one-compute-unit device gets (PoCL's basic device, present where the test
// binary asked for it before main; on another platform that form is skipped).
inline DedupeForm opencl_dedupe_form(ocl::DedupeInsert insert, const char* device,
                                     const char* name) {
  DedupeForm f;
  f.name = std::string("opencl ") + name;
  f.make = [insert, device](Status* st) -> std::unique_ptr<ComputeBackend> {
    ocl::BackendConfig cfg;
    cfg.dedupe = insert;
    cfg.device = device;
    return ocl::create_backend(cfg, st);
  };
  f.optional = *device != 0;
  return f;
}
#endif

inline std::vector<DedupeForm> dedupe_forms(Backend b) {
  std::vector<DedupeForm> out;
  switch (b) {
    case Backend::kOpenCL:
#ifdef QUADCELL_HAVE_OPENCL
      out = {opencl_dedupe_form(ocl::DedupeInsert::kOwned, "", "owned insert"),
             opencl_dedupe_form(ocl::DedupeInsert::kAtomic, "", "compare-and-swap insert"),
             opencl_dedupe_form(ocl::DedupeInsert::kOwned, "basic", "basic device")};
#endif
      break;
    case Backend::kVulkan:
#ifdef QUADCELL_HAVE_VULKAN
      out.push_back({"vulkan", [](Status* st) { return make_vulkan_backend("", st); }, false});
#endif
      break;
    case Backend::kCpu:
      break;
  }
  return out;
}

// The backend `form` makes, or null: skipped (a form this platform lacks)
// or failed (the test fails, with the reason).
inline std::unique_ptr<ComputeBackend> make_form(const DedupeForm& form) {
  Status st;
  auto dev = form.make(&st);
  if (!dev && form.optional) return nullptr;  // no such device on this platform
  EXPECT_TRUE(dev) << form.name << ": " << st.message;
  return dev;
}

}  // namespace qc::test
