#include "app/vulkan_devices.h"

#include <cstdio>
#include <string>

#ifdef QUADCELL_HAVE_VULKAN
#include "vulkan/vulkan_backend.h"
#endif

namespace qc::app {

int print_vulkan_devices() {
#ifdef QUADCELL_HAVE_VULKAN
  std::string text;
  if (qc::Status s = qc::vk::describe_devices(&text); !s.ok()) {
    std::fprintf(stderr, "quadcell: error: %s\n", s.message.c_str());
    return 1;
  }
  std::fputs(text.c_str(), stdout);
  return 0;
#else
  std::fprintf(stderr, "quadcell: error: this quadcell was built without Vulkan\n");
  return 1;
#endif
}

}  // namespace qc::app
