// One glTF file holding a chain of LODs (MSFT_lod), through Debian's tinygltf.
#include <quadcell/quadcell.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <new>
#include <sstream>

namespace qc {
namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (size_t i = 0; i < suffix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i])
      return false;
  return true;
}

// Appends `bytes` to the single buffer (4-byte aligned) and returns a view on it.
int add_view(tinygltf::Model& model, const void* bytes, size_t size, int target) {
  auto& data = model.buffers[0].data;
  while (data.size() % 4) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  view.target = target;
  const auto* p = static_cast<const unsigned char*>(bytes);
  data.insert(data.end(), p, p + size);
  model.bufferViews.push_back(view);
  return int(model.bufferViews.size() - 1);
}

int add_accessor(tinygltf::Model& model, int view, int component, int type, size_t count,
                 const std::vector<double>& min = {}, const std::vector<double>& max = {}) {
  tinygltf::Accessor a;
  a.bufferView = view;
  a.componentType = component;
  a.type = type;
  a.count = count;
  a.minValues = min;
  a.maxValues = max;
  model.accessors.push_back(a);
  return int(model.accessors.size() - 1);
}

int add_mesh(tinygltf::Model& model, const Mesh& m, size_t level) {
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  std::vector<double> lo(3, 0.0), hi(3, 0.0);
  for (int a = 0; a < 3 && m.vertex_count() > 0; ++a) {
    lo[a] = hi[a] = m.positions[a];
    for (size_t v = 0; v < m.vertex_count(); ++v) {
      lo[a] = std::min(lo[a], double(m.positions[3 * v + a]));
      hi[a] = std::max(hi[a], double(m.positions[3 * v + a]));
    }
  }
  const size_t nv = m.vertex_count();
  prim.attributes["POSITION"] = add_accessor(
      model,
      add_view(model, m.positions.data(), m.positions.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
      TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, nv, lo, hi);
  if (m.has_normals())
    prim.attributes["NORMAL"] = add_accessor(
        model,
        add_view(model, m.normals.data(), m.normals.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
        TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, nv);
  if (m.has_uvs())
    prim.attributes["TEXCOORD_0"] = add_accessor(
        model, add_view(model, m.uvs.data(), m.uvs.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
        TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, nv);
  if (m.has_colors())
    prim.attributes["COLOR_0"] = add_accessor(
        model, add_view(model, m.colors.data(), m.colors.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
        TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, nv);
  prim.indices = add_accessor(
      model,
      add_view(model, m.indices.data(), m.indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
      TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, m.indices.size());
  tinygltf::Mesh mesh;
  mesh.name = "lod" + std::to_string(level);
  mesh.primitives.push_back(prim);
  model.meshes.push_back(mesh);
  return int(model.meshes.size() - 1);
}

Status write_gltf_lods_unguarded(const std::string& path, const std::vector<Mesh>& lods) {
  if (lods.empty())
    return Status::error(StatusCode::kInvalidArgument, path + ": no levels to write");
  const bool binary = ends_with(path, ".glb");
  if (!binary && !ends_with(path, ".gltf"))
    return Status::error(StatusCode::kUnsupported,
                         path + ": LOD files are written as .gltf or .glb");
  // glTF has no empty primitive (an accessor's count is at least 1), so a
  // level that kept no triangle cannot be written as one.
  for (size_t i = 0; i < lods.size(); ++i)
    if (lods[i].triangle_count() == 0)
      return Status::error(
          StatusCode::kInvalidArgument,
          path + ": level " + std::to_string(i) +
              " has no triangles (its target is coarser than the mesh can express)");
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = std::string("quadcell ") + version();
  model.buffers.resize(1);
  model.extensionsUsed.push_back("MSFT_lod");
  tinygltf::Value::Array ids;
  for (size_t i = 0; i < lods.size(); ++i) {
    tinygltf::Node node;
    node.name = "lod" + std::to_string(i);
    node.mesh = add_mesh(model, lods[i], i);
    model.nodes.push_back(node);
    if (i > 0) ids.push_back(tinygltf::Value(int(i)));
  }
  // MSFT_lod: the finest node names the coarser ones, in order.
  tinygltf::Value::Object ext;
  ext["ids"] = tinygltf::Value(ids);
  if (lods.size() > 1) model.nodes[0].extensions["MSFT_lod"] = tinygltf::Value(ext);
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  // Serialised in memory, then written whole (write_file): tinygltf's own
  // file writer does not report a failed write (a full disk).
  std::ostringstream bytes;
  tinygltf::TinyGLTF writer;
  bool ok = false;
  try {
    ok = writer.WriteGltfSceneToStream(&model, bytes, /*prettyPrint=*/!binary,
                                       /*writeBinary=*/binary);
  } catch (const std::exception&) {
    ok = false;
  }
  if (!ok || !bytes)
    return Status::error(StatusCode::kIoError, path + ": cannot serialise the glTF file");
  return write_file(path, bytes.view());
}

}  // namespace

Status write_gltf_lods(const std::string& path, const std::vector<Mesh>& lods) {
  try {
    return write_gltf_lods_unguarded(path, lods);
  } catch (const std::bad_alloc&) {
    return Status::error(StatusCode::kOutOfMemory, path + ": out of memory while writing");
  }
}

}  // namespace qc
