// libFuzzer entry for one mesh reader; the build compiles this file once
// per format with QC_FUZZ_FORMAT set (fuzz_ply, fuzz_obj, ...).
//
// The contract under test: any bytes give either a mesh that satisfies the
// Mesh invariants or a one-line error naming the file; never a crash, an
// out-of-bounds read, a hang or an absurd allocation.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "io/mesh_io.h"

#ifndef QC_FUZZ_FORMAT
#error "QC_FUZZ_FORMAT must name a qc::io::MeshFormat enumerator"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string kName = "fuzz-input";
  qc::Mesh mesh;
  const qc::Status s =
      qc::io::read_mesh_from_memory(data, size, qc::io::MeshFormat::QC_FUZZ_FORMAT, kName, &mesh);
  if (!s.ok()) {
    if (s.message.find('\n') != std::string::npos || s.message.rfind(kName, 0) != 0) std::abort();
    if (mesh.vertex_count() != 0 || mesh.triangle_count() != 0) std::abort();
    return 0;
  }
  const size_t n = mesh.vertex_count();
  if (mesh.positions.size() != 3 * n || mesh.indices.size() % 3 != 0) std::abort();
  if (mesh.has_normals() && mesh.normals.size() != 3 * n) std::abort();
  if (mesh.has_uvs() && mesh.uvs.size() != 2 * n) std::abort();
  if (mesh.has_colors() && mesh.colors.size() != 4 * n) std::abort();
  for (uint32_t i : mesh.indices)
    if (i >= n) std::abort();
  for (float v : mesh.positions)
    if (!std::isfinite(v)) std::abort();
  for (float c : mesh.colors)
    if (!(c >= 0.0f && c <= 1.0f)) std::abort();
  return 0;
}
