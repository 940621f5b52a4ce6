// Files built into the backends as byte arrays by cmake/embed_files.cmake:
// the OpenCL kernels with the host/core headers they include (layout.h,
// quadric_math.h), and the Vulkan shaders' SPIR-V ("<stage>.spv"). Each
// backend's table is generated into its own namespace.
#pragma once

#include <cstddef>

namespace qc {

struct EmbeddedFile {
  const char* name;  // the file's base name
  const unsigned char* data;
  std::size_t size;
};

namespace ocl {
extern const EmbeddedFile kEmbeddedFiles[];
extern const std::size_t kEmbeddedFileCount;
}  // namespace ocl

namespace vk {
extern const EmbeddedFile kEmbeddedFiles[];
extern const std::size_t kEmbeddedFileCount;
}  // namespace vk

}  // namespace qc
