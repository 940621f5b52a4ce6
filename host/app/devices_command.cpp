// `quadcell devices`: what each compute backend can run on.
#include "app/devices_command.h"

#include <cstdio>
#include <string>

#include "app/vulkan_devices.h"
#ifdef QUADCELL_HAVE_OPENCL
#include "opencl/opencl_backend.h"
#endif

namespace qc::app {
namespace {

std::string g_which = "all";

int print_opencl_devices() {
#ifdef QUADCELL_HAVE_OPENCL
  std::string text;
  if (qc::Status s = qc::ocl::describe_devices(&text); !s.ok()) {
    std::fprintf(stderr, "quadcell: error: %s\n", s.message.c_str());
    return 1;
  }
  std::fputs(text.c_str(), stdout);
  return 0;
#else
  std::fprintf(stderr, "quadcell: error: this quadcell was built without OpenCL\n");
  return 1;
#endif
}

}  // namespace

CLI::App* add_devices_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("devices", "List the OpenCL and Vulkan devices the backends can use");
  cmd->add_option("--backend", g_which, "opencl | vulkan | all (default)")
      ->check(CLI::IsMember({"opencl", "vulkan", "all"}));
  return cmd;
}

// One backend: its exit code. All: 0 when at least one backend has a
// device (each one that has none says so in one line).
int run_devices_command() {
  if (g_which == "opencl") return print_opencl_devices();
  if (g_which == "vulkan") return print_vulkan_devices();
  const int cl = print_opencl_devices();
  const int vk = print_vulkan_devices();
  return cl == 0 || vk == 0 ? 0 : 1;
}

}  // namespace qc::app
