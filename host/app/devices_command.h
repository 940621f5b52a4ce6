// `quadcell devices`: the OpenCL platforms and devices with their limits.
#pragma once

#include <CLI/CLI.hpp>

namespace qc::app {

CLI::App* add_devices_command(CLI::App& app);
// Prints the listing; no platform (or no OpenCL in this build) gives one
// line on stderr and exit code 1.
int run_devices_command();

}  // namespace qc::app
