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
  MeshWelder(Mesh* mesh, uint64_t size) : mesh_(mesh), size_(size) {}

  Status begin(bool binary, uint64_t triangles) override {
    if (binary) {
      // The size vouches for the count.
      welder_.emplace(mesh_, size_t(triangles));
      reserve_huge(&mesh_->indices, size_t(3 * triangles));
      mesh_->indices.resize(size_t(3 * triangles));
    } else {
      // An ascii facet takes well over 100 bytes; a guess only sizes the
      // tables.
      welder_.emplace(mesh_, size_t(size_ / 200));
    }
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
  uint64_t size_;
  std::optional<Welder> welder_;
  size_t used_ = 0;
};

}  // namespace

Status read_stl(ByteSource* source, const std::string& name, Mesh* mesh) {
  uint64_t size = source->exact_size();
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
    size = used;
  }
  MeshWelder sink(mesh, size);
  return parse_stl(source, name, &sink);
}

}  // namespace qc::io
