// The kernel files and the host/core headers they include (layout.h,
// quadric_math.h), embedded by cmake/embed_files.cmake.
#pragma once

#include <cstddef>

namespace qc::ocl {
struct EmbeddedFile {
  const char* name;
  const unsigned char* data;
  std::size_t size;
};
extern const EmbeddedFile kEmbeddedFiles[];
extern const std::size_t kEmbeddedFileCount;
}  // namespace qc::ocl
