// PLY: ascii and binary (either endianness), any scalar types, polygons fan
// triangulated, unknown elements and properties skipped.
//
// Shaped as "open the header, then pull elements" (PlyReader) so the
// streaming reader can pull vertex and face blocks the same way later.
#include "io/ply_reader.h"

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

namespace {

PlyType parse_type(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::kInt8;
  if (s == "uchar" || s == "uint8") return PlyType::kUint8;
  if (s == "short" || s == "int16") return PlyType::kInt16;
  if (s == "ushort" || s == "uint16") return PlyType::kUint16;
  if (s == "int" || s == "int32") return PlyType::kInt32;
  if (s == "uint" || s == "uint32") return PlyType::kUint32;
  if (s == "float" || s == "float32") return PlyType::kFloat32;
  if (s == "double" || s == "float64") return PlyType::kFloat64;
  return PlyType::kInvalid;
}

size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
    case PlyType::kInvalid:
      break;
  }
  return 0;
}

}  // namespace

size_t ply_type_size(PlyType t) { return type_size(t); }

namespace {

bool is_integer(PlyType t) {
  return t != PlyType::kFloat32 && t != PlyType::kFloat64 && t != PlyType::kInvalid;
}
bool is_signed(PlyType t) {
  return t == PlyType::kInt8 || t == PlyType::kInt16 || t == PlyType::kInt32;
}

// Colour channels of integer type are fractions of the type's range.
float colour_scale(PlyType t) {
  switch (t) {
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 1.0f / 65535.0f;
    case PlyType::kFloat32:
    case PlyType::kFloat64:
      return 1.0f;
    default:
      return 1.0f / 255.0f;  // 8 bits, and 32-bit ints holding 0..255
  }
}

template <bool kSwap>
inline double load_value(const uint8_t* p, PlyType t) {
  switch (t) {
    case PlyType::kInt8:
      return double(int8_t(p[0]));
    case PlyType::kUint8:
      return double(p[0]);
    case PlyType::kInt16:
    case PlyType::kUint16: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      if constexpr (kSwap) v = __builtin_bswap16(v);
      return t == PlyType::kInt16 ? double(int16_t(v)) : double(v);
    }
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      if constexpr (kSwap) v = __builtin_bswap32(v);
      if (t == PlyType::kInt32) return double(int32_t(v));
      if (t == PlyType::kUint32) return double(v);
      float f;
      std::memcpy(&f, &v, 4);
      return double(f);
    }
    case PlyType::kFloat64: {
      uint64_t v;
      std::memcpy(&v, p, 8);
      if constexpr (kSwap) v = __builtin_bswap64(v);
      double d;
      std::memcpy(&d, &v, 8);
      return d;
    }
    case PlyType::kInvalid:
      break;
  }
  return 0.0;
}

template <bool kSwap>
inline int64_t load_int(const uint8_t* p, PlyType t) {
  switch (t) {
    case PlyType::kInt8:
      return int8_t(p[0]);
    case PlyType::kUint8:
      return p[0];
    case PlyType::kInt16:
    case PlyType::kUint16: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      if constexpr (kSwap) v = __builtin_bswap16(v);
      return t == PlyType::kInt16 ? int64_t(int16_t(v)) : int64_t(v);
    }
    case PlyType::kInt32:
    case PlyType::kUint32: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      if constexpr (kSwap) v = __builtin_bswap32(v);
      return t == PlyType::kInt32 ? int64_t(int32_t(v)) : int64_t(v);
    }
    default:
      break;
  }
  return 0;
}

// Where a vertex property goes: an array and a component.
enum Target : int8_t {
  kSkip = -1,
  kPosX = 0,
  kPosY,
  kPosZ,
  kNrmX,
  kNrmY,
  kNrmZ,
  kTexU,
  kTexV,
  kColR,
  kColG,
  kColB,
  kColA,
  kTargetCount
};

int target_of(const std::string& n) {
  if (n == "x") return kPosX;
  if (n == "y") return kPosY;
  if (n == "z") return kPosZ;
  if (n == "nx") return kNrmX;
  if (n == "ny") return kNrmY;
  if (n == "nz") return kNrmZ;
  if (n == "u" || n == "s" || n == "texture_u" || n == "texture_s") return kTexU;
  if (n == "v" || n == "t" || n == "texture_v" || n == "texture_t") return kTexV;
  if (n == "red" || n == "diffuse_red" || n == "r") return kColR;
  if (n == "green" || n == "diffuse_green" || n == "g") return kColG;
  if (n == "blue" || n == "diffuse_blue" || n == "b") return kColB;
  if (n == "alpha" || n == "diffuse_alpha" || n == "a") return kColA;
  return kSkip;
}

std::string plural(uint64_t n, const std::string& what) { return std::to_string(n) + " " + what; }

}  // namespace

constexpr size_t kMaxHeaderBytes = size_t(1) << 20;

Status PlyReader::open() {
  if (!r_.fill(4)) {
    if (r_.failed()) return truncated_error(name_, r_, "");
    if (r_.available() == 0) return parse_error(name_, "file is empty");
    return parse_error(name_, "not a PLY file (it does not start with 'ply')");
  }
  const uint8_t* p = r_.data();
  if (std::memcmp(p, "ply", 3) != 0 || !is_space(p[3]))
    return parse_error(name_, "not a PLY file (it does not start with 'ply')");

  LineScanner lines(&r_);
  std::string_view line;
  bool have_format = false;
  size_t header_bytes = 0;
  for (;;) {
    if (!lines.next(&line)) {
      if (r_.failed()) return truncated_error(name_, r_, "");
      return parse_error(name_, "header has no end_header line");
    }
    header_bytes += line.size() + 1;
    if (header_bytes > kMaxHeaderBytes)
      return parse_error(name_, "header is longer than 1 MB without end_header");
    const std::string at = "line " + std::to_string(lines.line()) + ": ";
    if (lines.line() == 1) continue;  // "ply"
    FieldSplitter f(line);
    std::string_view kw;
    if (!f.next(&kw)) continue;
    if (kw == "comment" || kw == "obj_info") continue;
    if (kw == "end_header") {
      lines.release();
      break;
    }
    if (kw == "format") {
      std::string_view enc, version;
      if (!f.next(&enc)) return parse_error(name_, at + "format line names no encoding");
      if (enc == "ascii")
        encoding_ = PlyEncoding::kAscii;
      else if (enc == "binary_little_endian")
        encoding_ = PlyEncoding::kBinaryLittle;
      else if (enc == "binary_big_endian")
        encoding_ = PlyEncoding::kBinaryBig;
      else
        return parse_error(name_, at + "unknown format '" + printable(enc) + "'");
      if (f.next(&version) && version != "1.0" && version != "1")
        return parse_error(name_, at + "unsupported PLY version '" + printable(version) + "'");
      have_format = true;
      continue;
    }
    if (kw == "element") {
      std::string_view ename, count;
      int64_t n = -1;
      if (!f.next(&ename) || !f.next(&count) || !parse_int(count, &n) || n < 0)
        return parse_error(name_, at + "element line needs a name and a count");
      PlyElement e;
      e.name = std::string(ename);
      e.count = uint64_t(n);
      elements_.push_back(std::move(e));
      continue;
    }
    if (kw == "property") {
      if (elements_.empty()) return parse_error(name_, at + "property before any element");
      std::string_view t1, t2, t3, pname;
      if (!f.next(&t1)) return parse_error(name_, at + "property line needs a type and a name");
      PlyProperty prop;
      if (t1 == "list") {
        if (!f.next(&t2) || !f.next(&t3) || !f.next(&pname))
          return parse_error(name_,
                             at + "list property needs a count type, an item type and a name");
        prop.is_list = true;
        prop.count_type = parse_type(t2);
        prop.type = parse_type(t3);
        if (prop.count_type == PlyType::kInvalid)
          return parse_error(name_, at + "unknown property type '" + printable(t2) + "'");
        if (prop.type == PlyType::kInvalid)
          return parse_error(name_, at + "unknown property type '" + printable(t3) + "'");
        if (!is_integer(prop.count_type))
          return parse_error(name_,
                             at + "list count type '" + printable(t2) + "' is not an integer type");
      } else {
        if (!f.next(&pname))
          return parse_error(name_, at + "property line needs a type and a name");
        prop.type = parse_type(t1);
        if (prop.type == PlyType::kInvalid)
          return parse_error(name_, at + "unknown property type '" + printable(t1) + "'");
      }
      prop.name = std::string(pname);
      elements_.back().props.push_back(std::move(prop));
      continue;
    }
    return parse_error(name_, at + "unknown header keyword '" + printable(kw) + "'");
  }
  header_lines_ = lines.line();
  tokens_ = TokenScanner(&r_, header_lines_ + 1);
  if (!have_format) return parse_error(name_, "header has no format line");

  // Refuse counts the file cannot hold before anything is allocated for them:
  // every element needs at least its fixed part (two bytes a value in ascii).
  const uint64_t remaining = r_.max_remaining();
  if (remaining == kUnknownSize) return Status::success();
  const bool ascii = encoding_ == PlyEncoding::kAscii;
  unsigned __int128 need = 0;
  for (const PlyElement& e : elements_) {
    uint64_t min_bytes = 0;
    const bool is_face = e.name == "face";
    for (const PlyProperty& prop : e.props) {
      const bool index_list =
          is_face && prop.is_list && (prop.name == "vertex_indices" || prop.name == "vertex_index");
      if (ascii)
        min_bytes += 2 * (1 + (index_list ? 3 : 0));
      else
        min_bytes += prop.is_list
                         ? type_size(prop.count_type) + (index_list ? 3 * type_size(prop.type) : 0)
                         : type_size(prop.type);
    }
    need += (unsigned __int128)e.count * min_bytes;
    // ascii: the last value needs no separator.
    if (need > (unsigned __int128)remaining + (ascii ? 1 : 0)) {
      const std::string what = e.name == "vertex" ? plural(e.count, "vertices")
                               : e.name == "face" ? plural(e.count, "faces")
                                                  : plural(e.count, "'" + e.name + "' elements");
      const bool first = &e == &elements_.front();
      return parse_error(
          name_, "header declares " + what + (first ? "" : " (after the elements before them)") +
                     ", which need at least " +
                     std::to_string(uint64_t(std::min<unsigned __int128>(need, UINT64_MAX))) +
                     " bytes, but only " + std::to_string(remaining) + " bytes follow the header");
    }
  }
  return Status::success();
}

Status PlyReader::ascii_end(const PlyElement& e, uint64_t i) const {
  return truncated_error(name_, r_,
                         "line " + std::to_string(tokens_.line()) + ": unexpected end of file in " +
                             e.name + " " + std::to_string(i) + " (the header declares " +
                             plural(e.count, e.name) + ")");
}

Status PlyReader::binary_end(const PlyElement& e, uint64_t i, uint64_t start) const {
  return truncated_error(name_, r_,
                         "truncated: " + e.name + " " + std::to_string(i) + " of " +
                             std::to_string(e.count) + " is incomplete (file ends after " +
                             std::to_string(r_.offset() + r_.available() - start) + " bytes of " +
                             e.name + " data)");
}

Status PlyReader::ascii_value(const PlyElement& e, uint64_t i, PlyType t, double* out) {
  std::string_view tok;
  if (!tokens_.next(&tok)) {
    if (tokens_.too_long())
      return error_at(e.name + " " + std::to_string(i) + ": value is too long to be a number");
    return ascii_end(e, i);
  }
  bool ok;
  if (t == PlyType::kFloat32) {
    float f;
    ok = parse_float(tok, &f);
    *out = f;
  } else {
    int64_t v;
    if (is_integer(t) && parse_int(tok, &v)) {
      *out = double(v);
      ok = true;
    } else {
      ok = parse_double(tok, out);
    }
  }
  if (!ok)
    return error_at(e.name + " " + std::to_string(i) + ": '" + printable(tok) +
                    "' is not a number");
  return Status::success();
}

Status PlyReader::ascii_count(const PlyElement& e, uint64_t i, int64_t* out) {
  std::string_view tok;
  if (!tokens_.next(&tok)) {
    if (tokens_.too_long())
      return error_at(e.name + " " + std::to_string(i) + ": value is too long to be a number");
    return ascii_end(e, i);
  }
  if (!parse_int(tok, out))
    return error_at(e.name + " " + std::to_string(i) + ": '" + printable(tok) +
                    "' is not an integer");
  return Status::success();
}

namespace {

// Vertex attribute arrays that grow with the data when the file's size is
// unknown (compressed), and are sized once otherwise.
struct VertexArrays {
  Mesh* mesh;
  bool has_normals, has_uvs, has_colors;
  size_t cap = 0;

  void grow_to(size_t n) {
    if (n > cap) {  // each growth asks for huge pages again (ensure doubles)
      reserve_huge(&mesh->positions, 3 * n);
      if (has_normals) reserve_huge(&mesh->normals, 3 * n);
      if (has_uvs) reserve_huge(&mesh->uvs, 2 * n);
      if (has_colors) reserve_huge(&mesh->colors, 4 * n);
    }
    cap = n;
    mesh->positions.resize(3 * n);
    if (has_normals) mesh->normals.resize(3 * n);
    if (has_uvs) mesh->uvs.resize(2 * n);
    if (has_colors) mesh->colors.resize(4 * n, 1.0f);
  }
  // Room for vertex i (< count): at least doubled, and never past the count.
  void ensure(size_t i, uint64_t count) {
    if (i < cap) return;
    uint64_t want = std::max<uint64_t>(std::max<uint64_t>(2 * uint64_t(cap), 1024), i + 1);
    if (claim_credible(i + 1, count)) want = count;  // sized once for the rest
    grow_to(size_t(std::min<uint64_t>(count, want)));
  }
  inline void store(size_t i, int target, float v) {
    switch (target) {
      case kPosX:
      case kPosY:
      case kPosZ:
        mesh->positions[3 * i + size_t(target - kPosX)] = v;
        break;
      case kNrmX:
      case kNrmY:
      case kNrmZ:
        mesh->normals[3 * i + size_t(target - kNrmX)] = v;
        break;
      case kTexU:
      case kTexV:
        mesh->uvs[2 * i + size_t(target - kTexU)] = v;
        break;
      case kColR:
      case kColG:
      case kColB:
      case kColA:
        mesh->colors[4 * i + size_t(target - kColR)] = v;
        break;
      default:
        break;
    }
  }
};

// Room in `out` for the faces [i, end) of a read that started at `first`,
// reserved at once when the claim has become credible (3 indices a face;
// polygons' fans grow past it by doubling). Before that, `out` grows by
// doubling from what safe_reserve gave it.
void reserve_faces(std::vector<uint32_t>* out, uint64_t first, uint64_t i, uint64_t end) {
  if (!claim_credible(i - first, end - first)) return;
  if (out->capacity() - out->size() >= 3 * (end - i)) return;
  reserve_huge(out, out->size() + size_t(3 * (end - i)));
}

}  // namespace

Status PlyReader::read_vertices(const PlyElement& e, Mesh* mesh) {
  if (e.count > uint64_t(UINT32_MAX))
    return parse_error(name_,
                       "header declares " + plural(e.count, "vertices") + ", more than 4294967295");
  // Which property feeds which attribute. An attribute is read only when all
  // its components are there; a list property named like one is skipped.
  std::vector<int> targets(e.props.size(), kSkip);
  bool seen[kTargetCount] = {};
  for (size_t k = 0; k < e.props.size(); ++k) {
    if (e.props[k].is_list) continue;
    const int t = target_of(e.props[k].name);
    if (t == kSkip || seen[t]) continue;
    seen[t] = true;
    targets[k] = t;
  }
  if (!seen[kPosX] || !seen[kPosY] || !seen[kPosZ])
    return parse_error(name_, "vertex element lacks x, y or z");
  const bool has_normals = seen[kNrmX] && seen[kNrmY] && seen[kNrmZ];
  const bool has_uvs = seen[kTexU] && seen[kTexV];
  const bool has_colors = seen[kColR] && seen[kColG] && seen[kColB];
  for (size_t k = 0; k < targets.size(); ++k) {
    const int t = targets[k];
    if ((t >= kNrmX && t <= kNrmZ && !has_normals) || (t >= kTexU && t <= kTexV && !has_uvs) ||
        (t >= kColR && t <= kColA && !has_colors))
      targets[k] = kSkip;
  }

  VertexArrays va{mesh, has_normals, has_uvs, has_colors};
  uint64_t min_bytes = 0;
  for (const PlyProperty& p : e.props)
    min_bytes += p.is_list ? type_size(p.count_type) : type_size(p.type);
  if (encoding_ == PlyEncoding::kAscii) min_bytes = 2 * e.props.size();
  va.grow_to(safe_reserve(e.count, std::max<uint64_t>(min_bytes, 1), r_.vouched_remaining()));

  Status s;
  if (encoding_ == PlyEncoding::kBinaryLittle)
    s = read_vertices_binary<false>(e, targets, mesh);
  else if (encoding_ == PlyEncoding::kBinaryBig)
    s = read_vertices_binary<true>(e, targets, mesh);
  else {
    for (uint64_t i = 0; i < e.count; ++i) {
      va.ensure(size_t(i), e.count);
      for (size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        if (p.is_list) {
          int64_t n;
          if (!(s = ascii_count(e, i, &n)).ok()) return s;
          if (n < 0) return error_at("vertex " + std::to_string(i) + ": negative list length");
          for (int64_t j = 0; j < n; ++j) {
            double ignored;
            if (!(s = ascii_value(e, i, p.type, &ignored)).ok()) return s;
          }
          continue;
        }
        double v;
        if (!(s = ascii_value(e, i, p.type, &v)).ok()) return s;
        const int t = targets[k];
        if (t == kSkip) continue;
        float f = float(v);
        if (t >= kColR) f *= colour_scale(p.type);
        va.store(size_t(i), t, f);
      }
    }
  }
  if (!s.ok()) return s;
  va.grow_to(size_t(e.count));
  return Status::success();
}

template <bool kSwap>
Status PlyReader::read_vertices_binary(const PlyElement& e, const std::vector<int>& targets,
                                       Mesh* mesh) {
  VertexArrays va{mesh, !mesh->normals.empty(), !mesh->uvs.empty(), !mesh->colors.empty()};
  va.cap = mesh->vertex_count();
  const uint64_t start = r_.offset();
  bool fixed = true;
  size_t stride = 0;
  struct Field {
    size_t offset;
    PlyType type;
    int target;
    float scale;
  };
  std::vector<Field> fields;
  for (size_t k = 0; k < e.props.size(); ++k) {
    const PlyProperty& p = e.props[k];
    if (p.is_list) {
      fixed = false;
      continue;
    }
    if (targets[k] != kSkip)
      fields.push_back(
          {stride, p.type, targets[k], targets[k] >= kColR ? colour_scale(p.type) : 1.0f});
    stride += type_size(p.type);
  }

  bool xyz_only = !kSwap && fields.size() == 3;
  size_t xyz_offset = 0;
  if (xyz_only) {
    for (size_t k = 0; k < 3; ++k)
      xyz_only &= fields[k].type == PlyType::kFloat32 && fields[k].target == kPosX + int(k) &&
                  fields[k].offset == fields[0].offset + 4 * k;
    xyz_offset = fields[0].offset;
  }
  if (fixed) {
    // The common case: fixed-size records, decoded a window at a time.
    uint64_t i = 0;
    while (i < e.count) {
      if (r_.available() < stride && !r_.fill(stride)) {
        return truncated_error(name_, r_,
                               "truncated: expected " + std::to_string(e.count * stride) +
                                   " bytes of vertex data, file ends after " +
                                   std::to_string(r_.offset() + r_.available() - start));
      }
      const uint64_t in_window = std::min<uint64_t>(r_.available() / stride, e.count - i);
      va.ensure(size_t(i + in_window - 1), e.count);
      const uint8_t* p = r_.data();
      if (xyz_only) {
        // Positions only, as float x y z together: a copy per record.
        float* dst = mesh->positions.data() + 3 * size_t(i);
        if (stride == 12) {
          std::memcpy(dst, p, size_t(in_window) * 12);
        } else {
          for (uint64_t j = 0; j < in_window; ++j, p += stride)
            std::memcpy(dst + 3 * j, p + xyz_offset, 12);
        }
        r_.consume(size_t(in_window * stride));
        i += in_window;
        continue;
      }
      for (uint64_t j = 0; j < in_window; ++j, p += stride) {
        const size_t v = size_t(i + j);
        for (const Field& f : fields)
          va.store(v, f.target, float(load_value<kSwap>(p + f.offset, f.type)) * f.scale);
      }
      r_.consume(size_t(in_window * stride));
      i += in_window;
    }
    return Status::success();
  }

  for (uint64_t i = 0; i < e.count; ++i) {
    va.ensure(size_t(i), e.count);
    for (size_t k = 0; k < e.props.size(); ++k) {
      const PlyProperty& p = e.props[k];
      if (p.is_list) {
        const size_t cs = type_size(p.count_type);
        if (r_.available() < cs && !r_.fill(cs)) return binary_end(e, i, start);
        const int64_t n = load_int<kSwap>(r_.data(), p.count_type);
        r_.consume(cs);
        if (n < 0)
          return parse_error(name_, "vertex " + std::to_string(i) + ": negative list length");
        if (!r_.skip(uint64_t(n) * type_size(p.type))) return binary_end(e, i, start);
        continue;
      }
      const size_t sz = type_size(p.type);
      if (r_.available() < sz && !r_.fill(sz)) return binary_end(e, i, start);
      const int t = targets[k];
      if (t != kSkip) {
        float f = float(load_value<kSwap>(r_.data(), p.type));
        if (t >= kColR) f *= colour_scale(p.type);
        va.store(size_t(i), t, f);
      }
      r_.consume(sz);
    }
  }
  return Status::success();
}

Status PlyReader::face_list(const PlyElement& e, size_t* out) {
  size_t list_prop = SIZE_MAX;
  for (size_t k = 0; k < e.props.size(); ++k) {
    const PlyProperty& p = e.props[k];
    if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
      list_prop = k;
      break;
    }
  }
  *out = list_prop;
  if (list_prop == SIZE_MAX) {
    if (e.count == 0) return Status::success();
    return parse_error(name_, "face element has no vertex_indices list");
  }
  if (!is_integer(e.props[list_prop].type))
    return parse_error(name_,
                       "face list '" + e.props[list_prop].name + "' has non-integer item type");
  return Status::success();
}

Status PlyReader::read_faces(const PlyElement& e, uint64_t vertex_count, Mesh* mesh) {
  size_t list_prop = SIZE_MAX;
  if (Status s = face_list(e, &list_prop); !s.ok()) return s;
  if (list_prop == SIZE_MAX) return skip_element(e);  // no faces
  const size_t min_bytes =
      encoding_ == PlyEncoding::kAscii ? 8 : 1 + 3 * type_size(e.props[list_prop].type);
  reserve_huge(&mesh->indices, 3 * safe_reserve(e.count, min_bytes, r_.vouched_remaining()));

  face_start_ = r_.offset();
  if (encoding_ == PlyEncoding::kBinaryLittle)
    return read_faces_binary<false>(e, list_prop, vertex_count, 0, e.count, &mesh->indices);
  if (encoding_ == PlyEncoding::kBinaryBig)
    return read_faces_binary<true>(e, list_prop, vertex_count, 0, e.count, &mesh->indices);
  return read_faces_ascii(e, list_prop, vertex_count, 0, e.count, &mesh->indices);
}

Status PlyReader::read_faces_range(const PlyElement& e, uint64_t vertex_count, uint64_t first,
                                   uint64_t count, std::vector<uint32_t>* out) {
  size_t list_prop = SIZE_MAX;
  if (Status s = face_list(e, &list_prop); !s.ok()) return s;
  if (list_prop == SIZE_MAX) return skip_element(e);
  if (first == 0) face_start_ = r_.offset();
  const uint64_t end = std::min(e.count, first + count);
  if (encoding_ == PlyEncoding::kBinaryLittle)
    return read_faces_binary<false>(e, list_prop, vertex_count, first, end, out);
  if (encoding_ == PlyEncoding::kBinaryBig)
    return read_faces_binary<true>(e, list_prop, vertex_count, first, end, out);
  return read_faces_ascii(e, list_prop, vertex_count, first, end, out);
}

Status PlyReader::read_faces_ascii(const PlyElement& e, size_t list_prop, uint64_t vertex_count,
                                   uint64_t first_face, uint64_t end, std::vector<uint32_t>* out) {
  Status s;
  for (uint64_t i = first_face; i < end; ++i) {
    reserve_faces(out, first_face, i, end);
    for (size_t k = 0; k < e.props.size(); ++k) {
      const PlyProperty& p = e.props[k];
      if (!p.is_list) {
        double ignored;
        if (!(s = ascii_value(e, i, p.type, &ignored)).ok()) return s;
        continue;
      }
      int64_t n;
      if (!(s = ascii_count(e, i, &n)).ok()) return s;
      if (n < 0) return error_at("face " + std::to_string(i) + ": negative list length");
      if (k != list_prop) {
        for (int64_t j = 0; j < n; ++j) {
          double ignored;
          if (!(s = ascii_value(e, i, p.type, &ignored)).ok()) return s;
        }
        continue;
      }
      if (n < 3)
        return error_at("face " + std::to_string(i) + " has " + std::to_string(n) +
                        " corners (a face needs 3 or more)");
      uint32_t first = 0, prev = 0;
      for (int64_t j = 0; j < n; ++j) {
        int64_t v;
        if (!(s = ascii_count(e, i, &v)).ok()) return s;
        if (v < 0)
          return error_at("face " + std::to_string(i) + ": negative vertex index " +
                          std::to_string(v));
        if (uint64_t(v) >= vertex_count)
          return error_at("face " + std::to_string(i) + " references vertex " + std::to_string(v) +
                          " but the file has " + plural(vertex_count, "vertices"));
        const uint32_t cur = uint32_t(v);
        if (j == 0)
          first = cur;
        else if (j >= 2)
          out->insert(out->end(), {first, prev, cur});
        prev = cur;
      }
    }
  }
  return Status::success();
}

template <bool kSwap>
Status PlyReader::read_faces_binary(const PlyElement& e, size_t list_prop, uint64_t vertex_count,
                                    uint64_t first, uint64_t end,
                                    std::vector<uint32_t>* out_indices) {
  const uint64_t start = face_start_;
  const PlyType item = e.props[list_prop].type;
  const size_t is = type_size(item);
  const bool item_signed = is_signed(item);
  std::vector<uint32_t>& out = *out_indices;
  // Triangles as "uchar 3, three 4-byte indices" and nothing else: checked
  // and copied a window at a time. Anything else (a polygon, other
  // properties) goes through the general loop below, face by face.
  const bool simple = e.props.size() == 1 && type_size(e.props[0].count_type) == 1 && is == 4;
  uint64_t i = first;
  while (i < end) {
    reserve_faces(&out, first, i, end);
    if (simple) {
      if (r_.available() < 13) r_.fill(13);
      const uint8_t* p = r_.data();
      const uint64_t fit = std::min<uint64_t>(r_.available() / 13, end - i);
      uint64_t k = 0;
      while (k < fit && p[13 * k] == 3) ++k;
      if (k > 0) {
        // Decoded through a small stack batch and appended with insert: a
        // resize would zero-fill every chunk before it is overwritten (a
        // whole extra pass over the indices in streamed runs).
        constexpr uint64_t kBatch = 1024;
        uint32_t batch[3 * kBatch];
        for (uint64_t j0 = 0; j0 < k; j0 += kBatch) {
          const uint64_t nb = std::min(kBatch, k - j0);
          uint32_t* dst = batch;
          for (uint64_t j = j0; j < j0 + nb; ++j, p += 13, dst += 3) {
            uint32_t v[3];
            std::memcpy(v, p + 1, 12);
            for (int c = 0; c < 3; ++c) {
              if constexpr (kSwap) v[c] = __builtin_bswap32(v[c]);
              const uint64_t f = i + j;
              if (item_signed && int32_t(v[c]) < 0)
                return parse_error(name_, "face " + std::to_string(f) + ": negative vertex index " +
                                              std::to_string(int32_t(v[c])));
              if (v[c] >= vertex_count) {
                return parse_error(name_, "face " + std::to_string(f) + " references vertex " +
                                              std::to_string(v[c]) + " but the file has " +
                                              plural(vertex_count, "vertices"));
              }
            }
            std::memcpy(dst, v, 12);
          }
          out.insert(out.end(), batch, batch + 3 * nb);
        }
        r_.consume(size_t(13 * k));
        i += k;
        continue;
      }
    }
    Status s = read_face<kSwap>(e, list_prop, i, vertex_count, start, &out);
    if (!s.ok()) return s;
    ++i;
  }
  return Status::success();
}

template <bool kSwap>
Status PlyReader::read_face(const PlyElement& e, size_t list_prop, uint64_t i,
                            uint64_t vertex_count, uint64_t start,
                            std::vector<uint32_t>* out_indices) {
  const PlyType item = e.props[list_prop].type;
  const size_t is = type_size(item);
  const bool item_signed = is_signed(item);
  std::vector<uint32_t>& out = *out_indices;
  {
    for (size_t k = 0; k < e.props.size(); ++k) {
      const PlyProperty& p = e.props[k];
      if (!p.is_list) {
        if (!r_.skip(type_size(p.type))) return binary_end(e, i, start);
        continue;
      }
      const size_t cs = type_size(p.count_type);
      if (r_.available() < cs && !r_.fill(cs)) return binary_end(e, i, start);
      const int64_t n = load_int<kSwap>(r_.data(), p.count_type);
      r_.consume(cs);
      if (n < 0) return parse_error(name_, "face " + std::to_string(i) + ": negative list length");
      if (k != list_prop) {
        if (!r_.skip(uint64_t(n) * type_size(p.type))) return binary_end(e, i, start);
        continue;
      }
      if (n < 3)
        return parse_error(name_, "face " + std::to_string(i) + " has " + std::to_string(n) +
                                      " corners (a face needs 3 or more)");
      uint32_t first = 0, prev = 0;
      // Lists are read a window at a time: a huge claimed length cannot
      // make the window grow beyond what the file holds.
      int64_t j = 0;
      while (j < n) {
        if (r_.available() < is && !r_.fill(is)) return binary_end(e, i, start);
        const int64_t here = std::min<int64_t>(n - j, int64_t(r_.available() / is));
        const uint8_t* q = r_.data();
        for (int64_t m = 0; m < here; ++m, q += is, ++j) {
          const int64_t v = load_int<kSwap>(q, item);
          if (item_signed && v < 0)
            return parse_error(name_, "face " + std::to_string(i) + ": negative vertex index " +
                                          std::to_string(v));
          if (uint64_t(v) >= vertex_count)
            return parse_error(name_, "face " + std::to_string(i) + " references vertex " +
                                          std::to_string(v) + " but the file has " +
                                          plural(vertex_count, "vertices"));
          const uint32_t cur = uint32_t(v);
          if (j == 0)
            first = cur;
          else if (j >= 2)
            out.insert(out.end(), {first, prev, cur});
          prev = cur;
        }
        r_.consume(size_t(here) * is);
      }
    }
  }
  return Status::success();
}

Status PlyReader::skip_element(const PlyElement& e) {
  if (e.props.empty() || e.count == 0) return Status::success();
  if (encoding_ == PlyEncoding::kBinaryLittle) return skip_binary<false>(e);
  if (encoding_ == PlyEncoding::kBinaryBig) return skip_binary<true>(e);
  Status s;
  for (uint64_t i = 0; i < e.count; ++i) {
    for (const PlyProperty& p : e.props) {
      int64_t n = 1;
      if (p.is_list) {
        if (!(s = ascii_count(e, i, &n)).ok()) return s;
        if (n < 0) return error_at(e.name + " " + std::to_string(i) + ": negative list length");
      }
      for (int64_t j = 0; j < n; ++j) {
        double ignored;
        if (!(s = ascii_value(e, i, p.type, &ignored)).ok()) return s;
      }
    }
  }
  return Status::success();
}

template <bool kSwap>
Status PlyReader::skip_binary(const PlyElement& e) {
  const uint64_t start = r_.offset();
  bool fixed = true;
  uint64_t stride = 0;
  for (const PlyProperty& p : e.props) {
    if (p.is_list) fixed = false;
    stride += type_size(p.type);
  }
  if (fixed) {
    if (!r_.skip(e.count * stride))
      return truncated_error(name_, r_,
                             "truncated: expected " + std::to_string(e.count * stride) +
                                 " bytes of " + e.name + " data, file ends after " +
                                 std::to_string(r_.offset() - start));
    return Status::success();
  }
  for (uint64_t i = 0; i < e.count; ++i) {
    for (const PlyProperty& p : e.props) {
      if (!p.is_list) {
        if (!r_.skip(type_size(p.type))) return binary_end(e, i, start);
        continue;
      }
      const size_t cs = type_size(p.count_type);
      if (r_.available() < cs && !r_.fill(cs)) return binary_end(e, i, start);
      const int64_t n = load_int<kSwap>(r_.data(), p.count_type);
      r_.consume(cs);
      if (n < 0)
        return parse_error(name_, e.name + " " + std::to_string(i) + ": negative list length");
      if (!r_.skip(uint64_t(n) * type_size(p.type))) return binary_end(e, i, start);
    }
  }
  return Status::success();
}

Status read_ply(ByteSource* source, const std::string& name, Mesh* mesh) {
  PlyReader reader(source, name);
  Status s = reader.open();
  if (!s.ok()) return s;
  const PlyElement* vertex = nullptr;
  const PlyElement* face = nullptr;
  for (const PlyElement& e : reader.elements()) {
    if (!vertex && e.name == "vertex") vertex = &e;
    if (!face && e.name == "face") face = &e;
  }
  if (!vertex) return parse_error(name, "header has no vertex element");
  for (const PlyElement& e : reader.elements()) {
    if (&e == vertex)
      s = reader.read_vertices(e, mesh);
    else if (&e == face)
      s = reader.read_faces(e, vertex->count, mesh);
    else
      s = reader.skip_element(e);
    if (!s.ok()) return s;
  }
  return Status::success();
}

}  // namespace qc::io
