// `quadcell devices`, the Vulkan part: the Vulkan devices (for --device with
// --backend vulkan) with their limits.
#pragma once

namespace qc::app {

// Prints the Vulkan devices to stdout and returns 0; with no Vulkan loader,
// no driver or no device (or no Vulkan in this build), prints one line on
// stderr and returns 1.
int print_vulkan_devices();

}  // namespace qc::app
