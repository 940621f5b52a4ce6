// `quadcell devices`: what each compute backend can run on.
#include "app/devices_command.h"

#include <quadcell/quadcell.h>

#include <cstdio>
#include <string>

namespace qc::app {
namespace {

std::string g_which = "all";

// One backend's listing on stdout, or its one-line error on stderr: the exit code.
int print_devices(Backend backend) {
  std::string text;
  if (Status s = describe_devices(backend, &text); !s.ok()) {
    std::fprintf(stderr, "quadcell: error: %s\n", s.message.c_str());
    return 1;
  }
  std::fputs(text.c_str(), stdout);
  return 0;
}

}  // namespace

CLI::App* add_devices_command(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("devices", "List the OpenCL and Vulkan devices the backends can use");
  cmd->add_option("--backend", g_which, "opencl | vulkan | all (default)")
      ->check(CLI::IsMember({"opencl", "vulkan", "all"}));
  return cmd;
}

// One backend: its exit code. All: 0 when at least one backend has a
// device (each one that has none says so in one line).
int run_devices_command() {
  if (g_which == "opencl") return print_devices(Backend::kOpenCL);
  if (g_which == "vulkan") return print_devices(Backend::kVulkan);
  const int cl = print_devices(Backend::kOpenCL);
  const int vk = print_devices(Backend::kVulkan);
  return cl == 0 || vk == 0 ? 0 : 1;
}

}  // namespace qc::app
