// Wavefront OBJ, in-core: the shared parser (obj_parser.h) with every corner
// kept in memory, then the mesh built from them. Corners that pair one
// position with different vt/vn become separate output vertices.
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/obj_parser.h"

namespace qc::io {

namespace {

class CornerList final : public ObjSink {
 public:
  Status triangles(const ObjCorner* corners, size_t count, bool) override {
    all.insert(all.end(), corners, corners + count);
    return Status::success();
  }
  std::vector<ObjCorner> all;  // 3 per triangle
};

}  // namespace

Status read_obj(ByteSource* source, const std::string& name, Mesh* mesh) {
  CornerList corners;
  ObjParser parser(source, name, &corners);
  ObjVertices& v = parser.vertices();
  // Typical large files spend ~30 bytes on a "v" line and ~25 on an "f"
  // line; reserving for that (address space only until touched) saves
  // most of the regrowth copies.
  const uint64_t size = source->exact_size();
  if (size != kUnknownSize && size > (uint64_t(1) << 20)) {
    reserve_huge(&v.pos, size_t(3 * (size / 64)));
    reserve_huge(&corners.all, size_t(3 * (size / 40)));
  }
  if (Status s = parser.parse(); !s.ok()) return s;
  const ObjLayout layout = parser.layout();
  const std::vector<ObjCorner>& all = corners.all;

  if (layout.aligned) {
    // Vertices stay as written, unreferenced ones included.
    mesh->positions = std::move(v.pos);
    if (layout.colors) mesh->colors = std::move(v.col);
    if (layout.all_t) mesh->uvs = std::move(v.tex);
    if (layout.all_n) mesh->normals = std::move(v.nrm);
    reserve_huge(&mesh->indices, all.size());
    mesh->indices.resize(all.size());
    for (size_t i = 0; i < all.size(); ++i) mesh->indices[i] = all[i].v;
    return Status::success();
  }
  ObjCornerSplit split(layout, v.pos.size() / 3);
  mesh->indices.resize(all.size());
  for (size_t i = 0; i < all.size(); ++i) mesh->indices[i] = split.id(all[i]);
  split.gather(v, mesh);
  return Status::success();
}

}  // namespace qc::io
