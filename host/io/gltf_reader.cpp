// glTF 2.0 (.gltf / .glb) through Debian's tinygltf shared library (its
// implementation is compiled into the .so: no TINYGLTF_IMPLEMENTATION here).
// Every triangle primitive reached from the scene is expanded once per node
// instance, in world space. tinygltf's own accessor checks are not relied on:
// every read below is bounds-checked against the buffer.
#include <fcntl.h>
#include <sys/stat.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

namespace {

using Mat4 = std::array<double, 16>;  // column-major, as glTF stores it

constexpr Mat4 kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
constexpr int kMaxDepth = 128;
constexpr size_t kMaxInstances = size_t(1) << 20;

Mat4 mul(const Mat4& a, const Mat4& b) {
  Mat4 r{};
  for (int c = 0; c < 4; ++c)
    for (int rw = 0; rw < 4; ++rw) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + rw] * b[c * 4 + k];
      r[c * 4 + rw] = s;
    }
  return r;
}

Mat4 local_matrix(const tinygltf::Node& n) {
  if (n.matrix.size() == 16) {
    Mat4 m;
    for (int i = 0; i < 16; ++i) m[i] = n.matrix[i];
    return m;
  }
  double t[3] = {0, 0, 0}, s[3] = {1, 1, 1}, q[4] = {0, 0, 0, 1};
  if (n.translation.size() == 3)
    for (int i = 0; i < 3; ++i) t[i] = n.translation[i];
  if (n.scale.size() == 3)
    for (int i = 0; i < 3; ++i) s[i] = n.scale[i];
  if (n.rotation.size() == 4)
    for (int i = 0; i < 4; ++i) q[i] = n.rotation[i];
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  // T * R * S, column-major.
  Mat4 m = {(1 - 2 * (y * y + z * z)) * s[0],
            (2 * (x * y + z * w)) * s[0],
            (2 * (x * z - y * w)) * s[0],
            0,
            (2 * (x * y - z * w)) * s[1],
            (1 - 2 * (x * x + z * z)) * s[1],
            (2 * (y * z + x * w)) * s[1],
            0,
            (2 * (x * z + y * w)) * s[2],
            (2 * (y * z - x * w)) * s[2],
            (1 - 2 * (x * x + y * y)) * s[2],
            0,
            t[0],
            t[1],
            t[2],
            1};
  return m;
}

struct Instance {
  int mesh;
  Mat4 world;
};

// A bounds-checked window onto an accessor's elements.
struct View {
  const uint8_t* base = nullptr;
  size_t stride = 0;
  size_t count = 0;
  int comp_type = 0;
  int comps = 0;
  bool normalized = false;
};

size_t component_size(int t) {
  switch (t) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

int component_count(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    default:
      return 0;
  }
}

class GltfBuilder {
 public:
  GltfBuilder(const tinygltf::Model& model, const std::string& name, size_t file_size)
      : m_(model), name_(name), file_size_(file_size) {}
  Status build(Mesh* mesh);

 private:
  Status err(const std::string& what) const { return parse_error(name_, what); }
  Status view(int accessor, const std::string& what, View* v) const;
  float load(const View& v, size_t i, int c) const;
  Status visit(int node, const Mat4& parent, int depth, std::vector<uint8_t>* on_path);
  Status collect(std::vector<Instance>* out);

  const tinygltf::Model& m_;
  const std::string& name_;
  size_t file_size_;
  std::vector<Instance> instances_;
};

Status GltfBuilder::view(int index, const std::string& what, View* v) const {
  if (index < 0 || size_t(index) >= m_.accessors.size())
    return err(what + ": accessor " + std::to_string(index) + " does not exist");
  const tinygltf::Accessor& a = m_.accessors[size_t(index)];
  const std::string an = "accessor " + std::to_string(index);
  if (a.sparse.isSparse)
    return Status::error(StatusCode::kUnsupported,
                         name_ + ": " + an + ": sparse accessors are not supported");
  const size_t cs = component_size(a.componentType);
  const int comps = component_count(a.type);
  if (cs == 0 || comps == 0)
    return err(what + ": " + an + " has an unsupported component type or shape");
  const size_t elem = cs * size_t(comps);
  if (a.bufferView < 0 || size_t(a.bufferView) >= m_.bufferViews.size())
    return err(what + ": " + an + " has no valid bufferView");
  const tinygltf::BufferView& bv = m_.bufferViews[size_t(a.bufferView)];
  if (bv.buffer < 0 || size_t(bv.buffer) >= m_.buffers.size())
    return err(what + ": " + an + ": bufferView " + std::to_string(a.bufferView) +
               " has no valid buffer");
  const tinygltf::Buffer& buf = m_.buffers[size_t(bv.buffer)];
  using U = unsigned __int128;
  if (U(bv.byteOffset) + bv.byteLength > buf.data.size())
    return err(what + ": bufferView " + std::to_string(a.bufferView) + " (offset " +
               std::to_string(bv.byteOffset) + ", length " + std::to_string(bv.byteLength) +
               ") runs past its buffer of " + std::to_string(buf.data.size()) + " bytes");
  const size_t stride = bv.byteStride ? bv.byteStride : elem;
  if (stride < elem)
    return err(what + ": bufferView " + std::to_string(a.bufferView) +
               " stride is smaller than an element");
  if (a.count > 0 && U(a.byteOffset) + U(stride) * (a.count - 1) + elem > bv.byteLength)
    return err(what + ": " + an + " (" + std::to_string(a.count) + " elements from offset " +
               std::to_string(a.byteOffset) + ") runs past its bufferView of " +
               std::to_string(bv.byteLength) + " bytes");
  v->base = buf.data.data() + bv.byteOffset + (a.count > 0 ? a.byteOffset : 0);
  v->stride = stride;
  v->count = a.count;
  v->comp_type = a.componentType;
  v->comps = comps;
  v->normalized = a.normalized;
  return Status::success();
}

float GltfBuilder::load(const View& v, size_t i, int c) const {
  const uint8_t* p = v.base + i * v.stride;
  switch (v.comp_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p + 4 * c, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      const float x = float(p[c]);
      return v.normalized ? x / 255.0f : x;
    }
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const float x = float(int8_t(p[c]));
      return v.normalized ? std::fmax(x / 127.0f, -1.0f) : x;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t u;
      std::memcpy(&u, p + 2 * c, 2);
      return v.normalized ? float(u) / 65535.0f : float(u);
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t s;
      std::memcpy(&s, p + 2 * c, 2);
      return v.normalized ? std::fmax(float(s) / 32767.0f, -1.0f) : float(s);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t u;
      std::memcpy(&u, p + 4 * c, 4);
      return float(u);
    }
    default:
      return 0.0f;
  }
}

Status GltfBuilder::visit(int node, const Mat4& parent, int depth, std::vector<uint8_t>* on_path) {
  if (node < 0 || size_t(node) >= m_.nodes.size())
    return err("node " + std::to_string(node) + " does not exist");
  if ((*on_path)[size_t(node)])
    return err("node " + std::to_string(node) + " is its own ancestor (a cycle)");
  if (depth > kMaxDepth) return err("node hierarchy is deeper than " + std::to_string(kMaxDepth));
  const tinygltf::Node& n = m_.nodes[size_t(node)];
  const Mat4 world = mul(parent, local_matrix(n));
  if (n.mesh >= 0) {
    if (size_t(n.mesh) >= m_.meshes.size())
      return err("node " + std::to_string(node) + " references mesh " + std::to_string(n.mesh) +
                 ", which does not exist");
    if (instances_.size() >= kMaxInstances)
      return err("more than " + std::to_string(kMaxInstances) + " mesh instances");
    instances_.push_back({n.mesh, world});
  }
  (*on_path)[size_t(node)] = 1;
  for (int child : n.children) {
    Status s = visit(child, world, depth + 1, on_path);
    if (!s.ok()) return s;
  }
  (*on_path)[size_t(node)] = 0;
  return Status::success();
}

bool is_triangles(int mode) {
  return mode == TINYGLTF_MODE_TRIANGLES || mode == TINYGLTF_MODE_TRIANGLE_STRIP ||
         mode == TINYGLTF_MODE_TRIANGLE_FAN || mode == -1;
}

Status GltfBuilder::build(Mesh* mesh) {
  // Which meshes, where: the default scene, else every scene, else every
  // mesh once as it stands.
  if (!m_.scenes.empty()) {
    std::vector<uint8_t> on_path(m_.nodes.size(), 0);
    std::vector<int> scenes;
    if (m_.defaultScene >= 0 && size_t(m_.defaultScene) < m_.scenes.size())
      scenes.push_back(m_.defaultScene);
    else
      for (size_t i = 0; i < m_.scenes.size(); ++i) scenes.push_back(int(i));
    for (int sc : scenes)
      for (int root : m_.scenes[size_t(sc)].nodes) {
        Status s = visit(root, kIdentity, 0, &on_path);
        if (!s.ok()) return s;
      }
  } else {
    for (size_t i = 0; i < m_.meshes.size(); ++i) instances_.push_back({int(i), kIdentity});
  }

  // First pass: what every primitive has, and how much it all comes to.
  bool all_n = true, all_t = true, all_c = true;
  unsigned __int128 total_vertices = 0;
  size_t prims = 0;
  for (const Instance& inst : instances_) {
    const tinygltf::Mesh& gm = m_.meshes[size_t(inst.mesh)];
    for (size_t p = 0; p < gm.primitives.size(); ++p) {
      const tinygltf::Primitive& pr = gm.primitives[p];
      if (!is_triangles(pr.mode)) continue;
      const std::string what =
          "mesh " + std::to_string(inst.mesh) + " primitive " + std::to_string(p);
      auto pos = pr.attributes.find("POSITION");
      if (pos == pr.attributes.end()) return err(what + " has no POSITION");
      View v;
      Status s = view(pos->second, what + " POSITION", &v);
      if (!s.ok()) return s;
      if (v.comps != 3 || v.comp_type != TINYGLTF_COMPONENT_TYPE_FLOAT)
        return Status::error(
            StatusCode::kUnsupported,
            name_ + ": " + what +
                ": POSITION is not float VEC3 (quantized positions are not supported)");
      total_vertices += v.count;
      all_n &= pr.attributes.count("NORMAL") > 0;
      all_t &= pr.attributes.count("TEXCOORD_0") > 0;
      all_c &= pr.attributes.count("COLOR_0") > 0;
      ++prims;
    }
  }
  if (prims == 0) return Status::success();
  if (total_vertices > UINT32_MAX)
    return err("instanced meshes add up to more than 4294967295 vertices");
  // Instancing multiplies data; past this, a small file would ask for
  // absurd memory.
  if (total_vertices * 12 > (unsigned __int128)file_size_ * 1024 + (size_t(16) << 20))
    return err("node instances expand to " + std::to_string(uint64_t(total_vertices)) +
               " vertices, far more than the file's size supports");

  const size_t nv = size_t(total_vertices);
  mesh->positions.resize(3 * nv);
  if (all_n) mesh->normals.resize(3 * nv);
  if (all_t) mesh->uvs.resize(2 * nv);
  if (all_c) mesh->colors.resize(4 * nv);

  size_t base = 0;
  std::vector<uint32_t> prim_indices;
  for (const Instance& inst : instances_) {
    const Mat4& w = inst.world;
    // Normals go by the cofactor matrix (the inverse transpose times the
    // determinant); a mirroring transform also flips the winding.
    const double a00 = w[0], a10 = w[1], a20 = w[2], a01 = w[4], a11 = w[5], a21 = w[6], a02 = w[8],
                 a12 = w[9], a22 = w[10];
    const double c00 = a11 * a22 - a12 * a21, c01 = a12 * a20 - a10 * a22,
                 c02 = a10 * a21 - a11 * a20;
    const double c10 = a02 * a21 - a01 * a22, c11 = a00 * a22 - a02 * a20,
                 c12 = a01 * a20 - a00 * a21;
    const double c20 = a01 * a12 - a02 * a11, c21 = a02 * a10 - a00 * a12,
                 c22 = a00 * a11 - a01 * a10;
    const double det = a00 * c00 + a01 * c01 + a02 * c02;
    const double sgn = det < 0 ? -1.0 : 1.0;
    const bool flip = det < 0;

    const tinygltf::Mesh& gm = m_.meshes[size_t(inst.mesh)];
    for (size_t p = 0; p < gm.primitives.size(); ++p) {
      const tinygltf::Primitive& pr = gm.primitives[p];
      if (!is_triangles(pr.mode)) continue;
      const std::string what =
          "mesh " + std::to_string(inst.mesh) + " primitive " + std::to_string(p);
      View pos, nrm, tex, col;
      Status s = view(pr.attributes.at("POSITION"), what + " POSITION", &pos);
      if (!s.ok()) return s;
      const size_t n = pos.count;
      auto check_count = [&](const View& v, const char* attr) -> Status {
        if (v.count != n)
          return err(what + ": " + attr + " has " + std::to_string(v.count) +
                     " elements but POSITION has " + std::to_string(n));
        return Status::success();
      };
      if (all_n) {
        if (!(s = view(pr.attributes.at("NORMAL"), what + " NORMAL", &nrm)).ok()) return s;
        if (nrm.comps != 3) return err(what + ": NORMAL is not VEC3");
        if (!(s = check_count(nrm, "NORMAL")).ok()) return s;
      }
      if (all_t) {
        if (!(s = view(pr.attributes.at("TEXCOORD_0"), what + " TEXCOORD_0", &tex)).ok()) return s;
        if (tex.comps != 2) return err(what + ": TEXCOORD_0 is not VEC2");
        if (!(s = check_count(tex, "TEXCOORD_0")).ok()) return s;
      }
      if (all_c) {
        if (!(s = view(pr.attributes.at("COLOR_0"), what + " COLOR_0", &col)).ok()) return s;
        if (col.comps != 3 && col.comps != 4) return err(what + ": COLOR_0 is not VEC3 or VEC4");
        if (!(s = check_count(col, "COLOR_0")).ok()) return s;
      }
      for (size_t i = 0; i < n; ++i) {
        const double x = load(pos, i, 0), y = load(pos, i, 1), z = load(pos, i, 2);
        float* out = &mesh->positions[3 * (base + i)];
        out[0] = float(w[0] * x + w[4] * y + w[8] * z + w[12]);
        out[1] = float(w[1] * x + w[5] * y + w[9] * z + w[13]);
        out[2] = float(w[2] * x + w[6] * y + w[10] * z + w[14]);
        if (all_n) {
          const double nx = load(nrm, i, 0), ny = load(nrm, i, 1), nz = load(nrm, i, 2);
          double tx = sgn * (c00 * nx + c01 * ny + c02 * nz);
          double ty = sgn * (c10 * nx + c11 * ny + c12 * nz);
          double tz = sgn * (c20 * nx + c21 * ny + c22 * nz);
          const double len = std::sqrt(tx * tx + ty * ty + tz * tz);
          if (len > 0) {
            tx /= len;
            ty /= len;
            tz /= len;
          }
          float* o = &mesh->normals[3 * (base + i)];
          o[0] = float(tx);
          o[1] = float(ty);
          o[2] = float(tz);
        }
        if (all_t) {
          mesh->uvs[2 * (base + i)] = load(tex, i, 0);
          mesh->uvs[2 * (base + i) + 1] = load(tex, i, 1);
        }
        if (all_c) {
          float* o = &mesh->colors[4 * (base + i)];
          for (int c = 0; c < 4; ++c) o[c] = c < col.comps ? load(col, i, c) : 1.0f;
        }
      }

      // The primitive's own vertex order (indexed or not), then triangles.
      prim_indices.clear();
      if (pr.indices >= 0) {
        View ix;
        if (!(s = view(pr.indices, what + " indices", &ix)).ok()) return s;
        if (ix.comps != 1 || (ix.comp_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
                              ix.comp_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
                              ix.comp_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
          return err(what + ": indices are not unsigned integer scalars");
        prim_indices.resize(ix.count);
        for (size_t i = 0; i < ix.count; ++i) {
          const uint8_t* q = ix.base + i * ix.stride;
          uint32_t v;
          if (ix.comp_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE)
            v = q[0];
          else if (ix.comp_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
            uint16_t u;
            std::memcpy(&u, q, 2);
            v = u;
          } else {
            std::memcpy(&v, q, 4);
          }
          if (v >= n)
            return err(what + ": index " + std::to_string(i) + " references vertex " +
                       std::to_string(v) + " but the primitive has " + std::to_string(n) +
                       " vertices");
          prim_indices[i] = v;
        }
      } else {
        prim_indices.resize(n);
        for (size_t i = 0; i < n; ++i) prim_indices[i] = uint32_t(i);
      }
      const uint32_t b = uint32_t(base);
      auto emit = [&](uint32_t i0, uint32_t i1, uint32_t i2) {
        if (flip) std::swap(i1, i2);
        mesh->indices.insert(mesh->indices.end(), {b + i0, b + i1, b + i2});
      };
      const size_t k = prim_indices.size();
      const uint32_t* ind = prim_indices.data();
      if (pr.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (size_t i = 0; i + 2 < k; ++i) {
          if (i % 2 == 0)
            emit(ind[i], ind[i + 1], ind[i + 2]);
          else
            emit(ind[i + 1], ind[i], ind[i + 2]);
        }
      } else if (pr.mode == TINYGLTF_MODE_TRIANGLE_FAN) {
        for (size_t i = 1; i + 1 < k; ++i) emit(ind[i], ind[i + 1], ind[0]);
      } else {
        for (size_t i = 0; i + 2 < k; i += 3) emit(ind[i], ind[i + 1], ind[i + 2]);
      }
      base += n;
    }
  }
  return Status::success();
}

// ---------------------------------------------------------------- file access

struct FsContext {
  bool allow_files = false;
};

bool fs_exists(const std::string& path, void* user) {
  if (!static_cast<FsContext*>(user)->allow_files) return false;
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// No ~ or $VAR expansion: a file's URI is a path, nothing more.
std::string fs_expand(const std::string& path, void*) { return path; }

bool fs_read(std::vector<unsigned char>* out, std::string* error, const std::string& path,
             void* user) {
  if (!static_cast<FsContext*>(user)->allow_files) {
    if (error) *error += "external file '" + path + "' cannot be read here; ";
    return false;
  }
  // Images are never decoded: do not read them either.
  static const char* const kImages[] = {".png",  ".jpg", ".jpeg", ".ktx", ".ktx2",
                                        ".webp", ".bmp", ".gif",  ".dds", ".basis"};
  std::string low = path;
  for (char& c : low)
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  for (const char* ext : kImages) {
    const size_t n = std::strlen(ext);
    if (low.size() >= n && low.compare(low.size() - n, n, ext) == 0) return false;
  }
  std::string why;
  auto src = open_file_source(path, &why);
  if (!src) {
    if (error) *error += "cannot open '" + path + "': " + why + "; ";
    return false;
  }
  const uint64_t size = src->exact_size();
  if (size == kUnknownSize || size > (uint64_t(1) << 32)) {
    if (error) *error += "'" + path + "' is not a regular file under 4 GiB; ";
    return false;
  }
  out->resize(size_t(size));
  if (src->read(out->data(), out->size()) != out->size()) {
    if (error) *error += "cannot read '" + path + "'; ";
    return false;
  }
  return true;
}

bool fs_write(std::string* error, const std::string&, const std::vector<unsigned char>&, void*) {
  if (error) *error += "writing is not supported; ";
  return false;
}

bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                const unsigned char*, int, void*) {
  return true;
}

}  // namespace

Status read_gltf(const uint8_t* data, size_t size, bool binary_only, const std::string& name,
                 const std::string& base_dir, Mesh* mesh) {
  if (size == 0) return parse_error(name, "file is empty");
  if (size > UINT32_MAX)
    return Status::error(StatusCode::kUnsupported,
                         name + ": glTF files over 4 GiB are not supported");
  const bool glb = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
  if (binary_only && !glb)
    return parse_error(name, "not a GLB file (it does not start with 'glTF')");
  if (!glb) {
    // JSON glTF starts with '{' (after whitespace or a UTF-8 BOM).
    size_t i = 0;
    if (size >= 3 && data[0] == 0xEF && data[1] == 0xBB && data[2] == 0xBF) i = 3;
    while (i < size && is_space(data[i])) ++i;
    if (i == size || data[i] != '{')
      return parse_error(name, "not a glTF file (neither 'glTF' magic nor a JSON object)");
  }

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  FsContext ctx;
  ctx.allow_files = !base_dir.empty();
  tinygltf::FsCallbacks fs{&fs_exists, &fs_expand, &fs_read, &fs_write, &ctx};
  loader.SetFsCallbacks(fs);
  loader.SetImageLoader(&skip_image, nullptr);
  std::string error, warning;
  bool ok;
  if (glb)
    ok = loader.LoadBinaryFromMemory(&model, &error, &warning, data, unsigned(size), base_dir);
  else
    ok = loader.LoadASCIIFromString(&model, &error, &warning, reinterpret_cast<const char*>(data),
                                    unsigned(size), base_dir);
  if (!ok) {
    while (!error.empty() && (error.back() == '\n' || error.back() == ' ' || error.back() == ';'))
      error.pop_back();
    if (error.empty()) error = "tinygltf could not load the file";
    if (error.size() > 300) error = error.substr(0, 300) + "...";
    for (char& c : error)
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = ' ';
    return parse_error(name, "invalid glTF: " + error);
  }
  GltfBuilder builder(model, name, size);
  return builder.build(mesh);
}

}  // namespace qc::io
