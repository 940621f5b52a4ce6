// STL, ascii and binary, in-core: the shared parser (stl_parser.h), welded
// into the mesh as it is read. The binary layout is recognised by its size,
// which needs the exact size: compressed input is decompressed into memory
// first.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/stl_parser.h"

namespace qc::io {

namespace {

class MeshWelder final : public StlSink {
 public:
  explicit MeshWelder(Mesh* mesh) : mesh_(mesh) {}

  Status begin(bool binary, uint64_t, size_t reserve) override {
    // The parser vouches for `reserve` (here the size does, the input being
    // in memory); the arrays grow past it as triangles arrive.
    welder_.emplace(mesh_, reserve);
    if (binary) reserve_huge(&mesh_->indices, 3 * reserve);
    return Status::success();
  }
  Status soup(const float* positions, size_t corners) override {
    if (used_ + corners > mesh_->indices.size()) mesh_->indices.resize(used_ + corners);
    welder_->add(positions, corners, mesh_->indices.data() + used_);
    used_ += corners;
    return Status::success();
  }

 private:
  Mesh* mesh_;
  std::optional<Welder> welder_;
  size_t used_ = 0;
};

}  // namespace

Status read_stl(ByteSource* source, const std::string& name, Mesh* mesh) {
  const uint64_t size = source->exact_size();
  std::vector<uint8_t> whole;
  std::unique_ptr<ByteSource> in_memory;
  if (size == kUnknownSize) {
    size_t used = 0;
    whole.resize(size_t(1) << 20);
    for (;;) {
      if (used == whole.size()) whole.resize(2 * whole.size());
      const size_t got = source->read(whole.data() + used, whole.size() - used);
      if (source->failed()) return source_error(name, *source);
      if (got == 0) break;
      used += got;
    }
    whole.resize(used);
    in_memory = memory_source(whole.data(), whole.size());
    source = in_memory.get();
  }
  MeshWelder sink(mesh);
  return parse_stl(source, name, &sink);
}

}  // namespace qc::io
