#include "app/devices_command.h"

#include <cstdio>
#include <string>

#ifdef QUADCELL_HAVE_OPENCL
#include "opencl/opencl_backend.h"
#endif

namespace qc::app {

CLI::App* add_devices_command(CLI::App& app) {
  return app.add_subcommand("devices", "List OpenCL platforms and devices (for --device) with their limits");
}

int run_devices_command() {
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

}  // namespace qc::app
