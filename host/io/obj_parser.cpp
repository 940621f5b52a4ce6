#include "io/obj_parser.h"

#include <cmath>
#include <cstring>

namespace qc::io {

namespace {

// Corners handed to the sink at once: a virtual call per batch, not per
// face, and a buffer that stays in cache.
constexpr size_t kBatchCorners = size_t(3) << 12;

const char* const kKindName[] = {"vertex", "texture coordinate", "normal"};

bool is_ignored_statement(std::string_view kw) {
  static const char* const kIgnored[] = {
      "vp",       "l",        "p",    "g",      "o",      "s",          "usemtl",    "mtllib",
      "cstype",   "deg",      "bmat", "step",   "curv",   "curv2",      "surf",      "parm",
      "trim",     "hole",     "scrv", "sp",     "end",    "con",        "mg",        "bevel",
      "c_interp", "d_interp", "lod",  "maplib", "usemap", "shadow_obj", "trace_obj", "ctech",
      "stech",    "call",     "csh",  "res"};
  for (const char* k : kIgnored)
    if (kw == k) return true;
  return false;
}

inline uint64_t corner_hash(const ObjCorner& c) {
  uint64_t h = uint64_t(c.v) * 0x9E3779B97F4A7C15ull;
  h ^= (uint64_t(c.t) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
  h ^= (uint64_t(c.n) + 0x165667B19E3779F9ull) * 0x94D049BB133111EBull;
  h ^= h >> 31;
  return h;
}

}  // namespace

// ---------------------------------------------------------------- parser

Status ObjParser::read_floats(FieldSplitter* f, float* out, size_t max, size_t* count,
                              const char* what) {
  std::string_view tok;
  size_t n = 0;
  while (f->next(&tok)) {
    if (tok[0] == '#') break;
    if (n == max)
      return at("too many values (a " + std::string(what) + " has at most " + std::to_string(max) +
                ")");
    if (!parse_float(tok, &out[n])) return at(quoted(tok) + " is not a number");
    if (!std::isfinite(out[n]))
      return at(std::string(what) + " is " + (std::isnan(out[n]) ? "NaN" : "infinite"));
    ++n;
  }
  *count = n;
  return Status::success();
}

Status ObjParser::resolve(std::string_view text, uint8_t kind, uint32_t* out) {
  int64_t v;
  if (!parse_int(text, &v)) return at(quoted(text) + " is not a " + kKindName[kind] + " index");
  const size_t have = kind == 0   ? v_.pos.size() / 3
                      : kind == 1 ? v_.tex.size() / 2
                                  : v_.nrm.size() / 3;
  if (v == 0)
    return at(std::string(kKindName[kind]) + " index 0 is invalid (OBJ indices start at 1)");
  if (v < 0) {
    if (uint64_t(-(v + 1)) >= have)
      return at("relative " + std::string(kKindName[kind]) + " index " + std::to_string(v) +
                " refers before the first " + kKindName[kind] + " (only " + std::to_string(have) +
                " so far)");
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
  ObjCorner first{}, prev{};
  Status s;
  while (f->next(&tok)) {
    if (tok[0] == '#') break;
    ObjCorner c{kObjNone, kObjNone, kObjNone};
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
    if (k == 0)
      first = c;
    else if (k >= 2)
      batch_.insert(batch_.end(), {first, prev, c});
    // Every corner of a face that is kept ends up in some triangle (its
    // first two in the fan's first), so these track exactly the corners the
    // triangles hold.
    every_t_ &= c.t != kObjNone;
    every_n_ &= c.n != kObjNone;
    t_aligned_ &= c.t == kObjNone || c.t == c.v;
    n_aligned_ &= c.n == kObjNone || c.n == c.v;
    prev = c;
    ++k;
  }
  if (k < 3) return at("face has " + std::to_string(k) + " corners (a face needs 3 or more)");
  corners_ += 3 * (k - 2);
  if (batch_.size() >= kBatchCorners) return flush();
  return Status::success();
}

Status ObjParser::flush() {
  if (batch_.empty()) return Status::success();
  Status s = sink_->triangles(batch_.data(), batch_.size(), every_t_ || every_n_);
  batch_.clear();
  return s;
}

Status ObjParser::parse() {
  if (!r_.fill(1)) return truncated_error(name_, r_, "file is empty");
  batch_.reserve(kBatchCorners + 256);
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
      v_.pos.insert(v_.pos.end(), v, v + 3);
      // x y z r g b [a]: the vertex-colour extension (MeshLab, ZBrush);
      // x y z w is a weight, ignored.
      if (n >= 6) {
        v_.col.insert(v_.col.end(), {v[3], v[4], v[5], n == 7 ? v[6] : 1.0f});
        ++v_.colored;
      } else if (v_.colored > 0) {
        v_.col.insert(v_.col.end(), {0.0f, 0.0f, 0.0f, 1.0f});
      }
    } else if (kw == "vt") {
      float v[3];
      size_t n;
      if (!(s = read_floats(&f, v, 3, &n, "texture coordinate")).ok()) return s;
      if (n < 1) return at("texture coordinate has no values");
      v_.tex.insert(v_.tex.end(), {v[0], n > 1 ? v[1] : 0.0f});
    } else if (kw == "vn") {
      float v[3];
      size_t n;
      if (!(s = read_floats(&f, v, 3, &n, "normal")).ok()) return s;
      if (n != 3) return at("normal needs 3 values, found " + std::to_string(n));
      v_.nrm.insert(v_.nrm.end(), v, v + 3);
    } else if (kw == "f" || kw == "fo") {
      if (!(s = parse_face(&f)).ok()) return s;
    } else if (!is_ignored_statement(kw)) {
      return at("unknown statement '" + printable(kw) + "'");
    }
  }
  if (!(s = flush()).ok()) return s;
  if (lines_.too_long())
    return parse_error(name_,
                       "line " + std::to_string(lines_.line() + 1) + " is longer than 16 MB");
  if (r_.failed()) return truncated_error(name_, r_, "");
  const size_t nv = v_.pos.size() / 3, nt = v_.tex.size() / 2, nn = v_.nrm.size() / 3;
  for (const ForwardRef& f : forward_) {
    const size_t have = f.kind == 0 ? nv : f.kind == 1 ? nt : nn;
    if (f.index > have)
      return parse_error(name_, "line " + std::to_string(f.line) + ": face references " +
                                    kKindName[f.kind] + " " + std::to_string(f.index) +
                                    " but the file has " + std::to_string(have));
  }
  return Status::success();
}

ObjLayout ObjParser::layout() const {
  const size_t nv = v_.pos.size() / 3, nt = v_.tex.size() / 2, nn = v_.nrm.size() / 3;
  ObjLayout l;
  l.all_t = corners_ > 0 && every_t_;
  l.all_n = corners_ > 0 && every_n_;
  l.colors = v_.colored > 0 && v_.colored == nv;
  l.aligned = (!l.all_t || (nt == nv && t_aligned_)) && (!l.all_n || (nn == nv && n_aligned_));
  return l;
}

// ---------------------------------------------------------------- corner split

ObjCornerSplit::ObjCornerSplit(const ObjLayout& layout, size_t vertex_count) : layout_(layout) {
  size_t cap = 1024;
  while (cap < 2 * vertex_count) cap *= 2;
  slots_.assign(cap, kObjNone);
  keys_.reserve(vertex_count);
  mask_ = cap - 1;
}

uint32_t ObjCornerSplit::id(ObjCorner c) {
  if (!layout_.all_t) c.t = kObjNone;
  if (!layout_.all_n) c.n = kObjNone;
  size_t h = size_t(corner_hash(c)) & mask_;
  uint32_t id;
  for (;;) {
    id = slots_[h];
    if (id == kObjNone) {
      id = uint32_t(keys_.size());
      slots_[h] = id;
      keys_.push_back(c);
      break;
    }
    const ObjCorner& k = keys_[id];
    if (k.v == c.v && k.t == c.t && k.n == c.n) break;
    h = (h + 1) & mask_;
  }
  if (keys_.size() * 2 > slots_.size()) grow();
  return id;
}

void ObjCornerSplit::grow() {
  const size_t cap = 2 * slots_.size();
  mask_ = cap - 1;
  slots_.assign(cap, kObjNone);
  for (size_t j = 0; j < keys_.size(); ++j) {
    size_t g = size_t(corner_hash(keys_[j])) & mask_;
    while (slots_[g] != kObjNone) g = (g + 1) & mask_;
    slots_[g] = uint32_t(j);
  }
}

void ObjCornerSplit::gather(const ObjVertices& v, Mesh* out) const {
  const size_t n = keys_.size();
  out->positions.resize(3 * n);
  if (layout_.all_t) out->uvs.resize(2 * n);
  if (layout_.all_n) out->normals.resize(3 * n);
  if (layout_.colors) out->colors.resize(4 * n);
  for (size_t j = 0; j < n; ++j) {
    const ObjCorner& k = keys_[j];
    std::memcpy(&out->positions[3 * j], &v.pos[3 * size_t(k.v)], 3 * sizeof(float));
    if (layout_.all_t) std::memcpy(&out->uvs[2 * j], &v.tex[2 * size_t(k.t)], 2 * sizeof(float));
    if (layout_.all_n)
      std::memcpy(&out->normals[3 * j], &v.nrm[3 * size_t(k.n)], 3 * sizeof(float));
    if (layout_.colors)
      std::memcpy(&out->colors[4 * j], &v.col[4 * size_t(k.v)], 4 * sizeof(float));
  }
}

}  // namespace qc::io
