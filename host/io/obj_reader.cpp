// Wavefront OBJ: v (with optional colours), vt, vn, f in all four corner
// forms, relative indices, polygons fan triangulated. Corners that pair one
// position with different vt/vn become separate output vertices.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

namespace {

constexpr uint32_t kNone = UINT32_MAX;

struct Corner {
  uint32_t v, t, n;
};

// A reference to a vertex not yet defined when the face was read: legal in
// OBJ, rare, checked once everything is read.
struct ForwardRef {
  uint64_t line;
  uint64_t index;  // 1-based as written
  uint8_t kind;    // 0 v, 1 vt, 2 vn
};

bool is_ignored_statement(std::string_view kw) {
  static const char* const kIgnored[] = {
      "vp", "l", "p", "g", "o", "s", "usemtl", "mtllib", "cstype", "deg", "bmat", "step", "curv", "curv2",
      "surf", "parm", "trim", "hole", "scrv", "sp", "end", "con", "mg", "bevel", "c_interp", "d_interp",
      "lod", "maplib", "usemap", "shadow_obj", "trace_obj", "ctech", "stech", "call", "csh", "res"};
  for (const char* k : kIgnored)
    if (kw == k) return true;
  return false;
}

inline uint64_t corner_hash(const Corner& c) {
  uint64_t h = uint64_t(c.v) * 0x9E3779B97F4A7C15ull;
  h ^= (uint64_t(c.t) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
  h ^= (uint64_t(c.n) + 0x165667B19E3779F9ull) * 0x94D049BB133111EBull;
  h ^= h >> 31;
  return h;
}

const char* kKindName[] = {"vertex", "texture coordinate", "normal"};

class ObjParser {
 public:
  ObjParser(ByteSource* source, const std::string& name) : name_(name), r_(source), lines_(&r_) {}
  Status parse();
  Status build(Mesh* mesh);

 private:
  Status at(std::string_view what) const {
    return parse_error(name_, "line " + std::to_string(lines_.line()) + ": " + std::string(what));
  }
  Status read_floats(FieldSplitter* f, float* out, size_t max, size_t* count, const char* what);
  Status resolve(std::string_view text, uint8_t kind, uint32_t* out);
  Status parse_face(FieldSplitter* f);

  const std::string& name_;
  BufferedReader r_;
  LineScanner lines_;
  std::vector<float> pos_, tex_, nrm_, col_;
  size_t colored_ = 0;
  std::vector<Corner> corners_;  // 3 per triangle
  std::vector<ForwardRef> forward_;
  uint64_t faces_ = 0;
};

Status ObjParser::read_floats(FieldSplitter* f, float* out, size_t max, size_t* count, const char* what) {
  std::string_view tok;
  size_t n = 0;
  while (f->next(&tok)) {
    if (tok[0] == '#') break;
    if (n == max) return at("too many values (a " + std::string(what) + " has at most " + std::to_string(max) + ")");
    if (!parse_float(tok, &out[n])) return at(quoted(tok) + " is not a number");
    if (!std::isfinite(out[n])) return at(std::string(what) + " is " + (std::isnan(out[n]) ? "NaN" : "infinite"));
    ++n;
  }
  *count = n;
  return Status::success();
}

Status ObjParser::resolve(std::string_view text, uint8_t kind, uint32_t* out) {
  int64_t v;
  if (!parse_int(text, &v)) return at(quoted(text) + " is not a " + kKindName[kind] + " index");
  const size_t have = kind == 0 ? pos_.size() / 3 : kind == 1 ? tex_.size() / 2 : nrm_.size() / 3;
  if (v == 0) return at(std::string(kKindName[kind]) + " index 0 is invalid (OBJ indices start at 1)");
  if (v < 0) {
    if (uint64_t(-(v + 1)) >= have)
      return at("relative " + std::string(kKindName[kind]) + " index " + std::to_string(v) + " refers before the first " +
                kKindName[kind] + " (only " + std::to_string(have) + " so far)");
    *out = uint32_t(int64_t(have) + v);
    return Status::success();
  }
  if (uint64_t(v) > uint64_t(UINT32_MAX))
    return at(std::string(kKindName[kind]) + " index " + std::to_string(v) + " is too large");
  if (uint64_t(v) > have) forward_.push_back({lines_.line(), uint64_t(v), kind});
  *out = uint32_t(v - 1);
  return Status::success();
}

Status ObjParser::parse_face(FieldSplitter* f) {
  std::string_view tok;
  size_t k = 0;
  Corner first{}, prev{};
  Status s;
  while (f->next(&tok)) {
    if (tok[0] == '#') break;
    Corner c{kNone, kNone, kNone};
    const size_t s1 = tok.find('/');
    if (!(s = resolve(tok.substr(0, s1), 0, &c.v)).ok()) return s;
    if (s1 != std::string_view::npos) {
      std::string_view rest = tok.substr(s1 + 1);
      const size_t s2 = rest.find('/');
      const std::string_view vt = rest.substr(0, s2);
      if (!vt.empty() && !(s = resolve(vt, 1, &c.t)).ok()) return s;
      if (s2 != std::string_view::npos) {
        const std::string_view vn = rest.substr(s2 + 1);
        if (!vn.empty() && !(s = resolve(vn, 2, &c.n)).ok()) return s;
      }
    }
    if (k == 0) first = c;
    else if (k >= 2) corners_.insert(corners_.end(), {first, prev, c});
    prev = c;
    ++k;
  }
  if (k < 3) return at("face has " + std::to_string(k) + " corners (a face needs 3 or more)");
  ++faces_;
  return Status::success();
}

Status ObjParser::parse() {
  if (!r_.fill(1)) return truncated_error(name_, r_, "file is empty");
  // Typical large files spend ~30 bytes on a "v" line and ~25 on an "f"
  // line; reserving for that (address space only until touched) saves
  // most of the regrowth copies.
  const uint64_t size = r_.source()->exact_size();
  if (size != kUnknownSize && size > (uint64_t(1) << 20)) {
    reserve_huge(&pos_, size_t(3 * (size / 64)));
    reserve_huge(&corners_, size_t(3 * (size / 40)));
  }
  std::string_view line;
  Status s;
  while (lines_.next(&line)) {
    FieldSplitter f(line);
    std::string_view kw;
    if (!f.next(&kw) || kw[0] == '#') continue;
    if (kw == "v") {
      float v[7];
      size_t n;
      if (!(s = read_floats(&f, v, 7, &n, "vertex coordinate")).ok()) return s;
      if (n < 3) return at("vertex needs 3 coordinates, found " + std::to_string(n));
      pos_.insert(pos_.end(), v, v + 3);
      // x y z r g b [a]: the vertex-colour extension (MeshLab, ZBrush);
      // x y z w is a weight, ignored.
      if (n >= 6) {
        col_.insert(col_.end(), {v[3], v[4], v[5], n == 7 ? v[6] : 1.0f});
        ++colored_;
      } else if (colored_ > 0) {
        col_.insert(col_.end(), {0.0f, 0.0f, 0.0f, 1.0f});
      }
    } else if (kw == "vt") {
      float v[3];
      size_t n;
      if (!(s = read_floats(&f, v, 3, &n, "texture coordinate")).ok()) return s;
      if (n < 1) return at("texture coordinate has no values");
      tex_.insert(tex_.end(), {v[0], n > 1 ? v[1] : 0.0f});
    } else if (kw == "vn") {
      float v[3];
      size_t n;
      if (!(s = read_floats(&f, v, 3, &n, "normal")).ok()) return s;
      if (n != 3) return at("normal needs 3 values, found " + std::to_string(n));
      nrm_.insert(nrm_.end(), v, v + 3);
    } else if (kw == "f" || kw == "fo") {
      if (!(s = parse_face(&f)).ok()) return s;
    } else if (!is_ignored_statement(kw)) {
      return at("unknown statement '" + printable(kw) + "'");
    }
  }
  if (lines_.too_long()) return parse_error(name_, "line " + std::to_string(lines_.line() + 1) + " is longer than 16 MB");
  if (r_.failed()) return truncated_error(name_, r_, "");
  return Status::success();
}

Status ObjParser::build(Mesh* mesh) {
  const size_t nv = pos_.size() / 3, nt = tex_.size() / 2, nn = nrm_.size() / 3;
  for (const ForwardRef& f : forward_) {
    const size_t have = f.kind == 0 ? nv : f.kind == 1 ? nt : nn;
    if (f.index > have)
      return parse_error(name_, "line " + std::to_string(f.line) + ": face references " + kKindName[f.kind] + " " +
                                    std::to_string(f.index) + " but the file has " + std::to_string(have));
  }
  bool all_t = !corners_.empty(), all_n = !corners_.empty();
  for (const Corner& c : corners_) {
    all_t &= c.t != kNone;
    all_n &= c.n != kNone;
  }
  const bool colors = colored_ > 0 && colored_ == nv;

  // Aligned arrays (corner i/i/i everywhere, as most exporters write) need
  // no remapping: vertices stay as written.
  bool aligned = (!all_t || nt == nv) && (!all_n || nn == nv);
  for (size_t i = 0; aligned && i < corners_.size(); ++i) {
    const Corner& c = corners_[i];
    aligned = (!all_t || c.t == c.v) && (!all_n || c.n == c.v);
  }
  if (aligned) {
    mesh->positions = std::move(pos_);
    if (colors) mesh->colors = std::move(col_);
    if (all_t) mesh->uvs = std::move(tex_);
    if (all_n) mesh->normals = std::move(nrm_);
    reserve_huge(&mesh->indices, corners_.size());
    mesh->indices.resize(corners_.size());
    for (size_t i = 0; i < corners_.size(); ++i) mesh->indices[i] = corners_[i].v;
    return Status::success();
  }
  if (!all_t && !all_n) {
    // Positions only: vertices stay as written, unreferenced ones included.
    mesh->positions = std::move(pos_);
    if (colors) mesh->colors = std::move(col_);
    reserve_huge(&mesh->indices, corners_.size());
    mesh->indices.resize(corners_.size());
    for (size_t i = 0; i < corners_.size(); ++i) mesh->indices[i] = corners_[i].v;
    return Status::success();
  }

  // One output vertex per distinct (v, vt, vn), in order of first use.
  size_t cap = 1024;
  while (cap < 2 * nv) cap *= 2;
  std::vector<uint32_t> slots(cap, kNone);
  std::vector<Corner> keys;
  keys.reserve(nv);
  size_t mask = cap - 1;
  mesh->indices.resize(corners_.size());
  for (size_t i = 0; i < corners_.size(); ++i) {
    Corner c = corners_[i];
    if (!all_t) c.t = kNone;
    if (!all_n) c.n = kNone;
    size_t h = size_t(corner_hash(c)) & mask;
    uint32_t id;
    for (;;) {
      id = slots[h];
      if (id == kNone) {
        id = uint32_t(keys.size());
        slots[h] = id;
        keys.push_back(c);
        break;
      }
      const Corner& k = keys[id];
      if (k.v == c.v && k.t == c.t && k.n == c.n) break;
      h = (h + 1) & mask;
    }
    mesh->indices[i] = id;
    if (keys.size() * 2 > cap) {
      cap *= 2;
      mask = cap - 1;
      slots.assign(cap, kNone);
      for (size_t j = 0; j < keys.size(); ++j) {
        size_t g = size_t(corner_hash(keys[j])) & mask;
        while (slots[g] != kNone) g = (g + 1) & mask;
        slots[g] = uint32_t(j);
      }
    }
  }
  const size_t out = keys.size();
  mesh->positions.resize(3 * out);
  if (all_t) mesh->uvs.resize(2 * out);
  if (all_n) mesh->normals.resize(3 * out);
  if (colors) mesh->colors.resize(4 * out);
  for (size_t j = 0; j < out; ++j) {
    const Corner& k = keys[j];
    std::memcpy(&mesh->positions[3 * j], &pos_[3 * size_t(k.v)], 3 * sizeof(float));
    if (all_t) std::memcpy(&mesh->uvs[2 * j], &tex_[2 * size_t(k.t)], 2 * sizeof(float));
    if (all_n) std::memcpy(&mesh->normals[3 * j], &nrm_[3 * size_t(k.n)], 3 * sizeof(float));
    if (colors) std::memcpy(&mesh->colors[4 * j], &col_[4 * size_t(k.v)], 4 * sizeof(float));
  }
  return Status::success();
}

}  // namespace

Status read_obj(ByteSource* source, const std::string& name, Mesh* mesh) {
  ObjParser parser(source, name);
  Status s = parser.parse();
  if (!s.ok()) return s;
  return parser.build(mesh);
}

}  // namespace qc::io
