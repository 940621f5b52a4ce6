// STL, ascii and binary, welded as it is read. Binary files may start with
// "solid" too, so the binary layout is recognised by its size
// (84 + 50 * n bytes), which needs the exact size: compressed input is
// decompressed into memory first.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

namespace {

const char* nonfinite(float v) { return std::isnan(v) ? "NaN" : "infinite"; }

Status read_binary(BufferedReader& r, uint64_t n, const std::string& name, Mesh* mesh) {
  r.consume(84);
  Welder welder(mesh, size_t(n));
  reserve_huge(&mesh->indices, size_t(3 * n));
  mesh->indices.resize(size_t(3 * n));
  // One window of triangles at a time: corners are checked, then welded in
  // batches (the welder overlaps its cache misses).
  std::vector<float> soup;
  uint32_t* out = mesh->indices.data();
  uint64_t i = 0;
  while (i < n) {
    if (r.available() < 50 && !r.fill(50))
      return truncated_error(name, r, "truncated: triangle " + std::to_string(i) + " of " + std::to_string(n));
    const uint64_t here = std::min<uint64_t>(r.available() / 50, n - i);
    soup.resize(size_t(9 * here));
    const uint8_t* p = r.data();
    for (uint64_t j = 0; j < here; ++j, p += 50, ++i) {
      float v[9];
      std::memcpy(v, p + 12, 36);  // after the facet normal, which is recomputed downstream
      for (int c = 0; c < 9; ++c)
        if (!std::isfinite(v[c]))
          return parse_error(name, "triangle " + std::to_string(i) + ": vertex coordinate is " + nonfinite(v[c]));
      std::memcpy(&soup[9 * j], v, sizeof v);
    }
    welder.add(soup.data(), size_t(3 * here), out + 3 * (i - here));
    r.consume(size_t(here * 50));
  }
  return Status::success();
}

class AsciiStl {
 public:
  AsciiStl(BufferedReader* r, const std::string& name, Mesh* mesh, size_t expected)
      : r_(r), tokens_(r), name_(name), mesh_(mesh), welder_(mesh, expected) {}

  Status parse() {
    std::string_view tok;
    if (!tokens_.next(&tok) || !iequals(tok, "solid")) return at("ascii STL does not start with 'solid'");
    tokens_.skip_line();  // the solid's name
    uint64_t facets = 0;
    Status s;
    for (;;) {
      if (!tokens_.next(&tok)) {
        // A missing final endsolid is common enough to forgive.
        if (tokens_.too_long()) return at("token is too long");
        if (r_->failed()) return truncated_error(name_, *r_, "");
        return Status::success();
      }
      if (iequals(tok, "endsolid")) {
        tokens_.skip_line();
        if (!tokens_.next(&tok)) {
          if (r_->failed()) return truncated_error(name_, *r_, "");
          return Status::success();
        }
        if (!iequals(tok, "solid")) return at("expected 'solid' or the end of the file after 'endsolid', found '" + printable(tok) + "'");
        tokens_.skip_line();
        continue;
      }
      if (!iequals(tok, "facet")) return at("expected 'facet' or 'endsolid', found '" + printable(tok) + "'");
      if (!(s = facet(facets)).ok()) return s;
      ++facets;
    }
  }

 private:
  Status at(std::string_view what) const {
    return parse_error(name_, "line " + std::to_string(tokens_.line()) + ": " + std::string(what));
  }
  Status expect(const char* word) {
    std::string_view tok;
    if (!tokens_.next(&tok))
      return truncated_error(name_, *r_, "line " + std::to_string(tokens_.line()) + ": unexpected end of file, expected '" + word + "'");
    if (!iequals(tok, word)) return at("expected '" + std::string(word) + "', found '" + printable(tok) + "'");
    return Status::success();
  }
  Status number(float* out) {
    std::string_view tok;
    if (!tokens_.next(&tok))
      return truncated_error(name_, *r_, "line " + std::to_string(tokens_.line()) + ": unexpected end of file, expected a number");
    if (!parse_float(tok, out)) return at(quoted(tok) + " is not a number");
    return Status::success();
  }

  Status facet(uint64_t index) {
    Status s;
    std::string_view tok;
    if (!tokens_.next(&tok)) return truncated_error(name_, *r_, "line " + std::to_string(tokens_.line()) + ": unexpected end of file in a facet");
    bool have_outer = false;
    if (iequals(tok, "normal")) {
      float n;
      for (int c = 0; c < 3; ++c)
        if (!(s = number(&n)).ok()) return s;
    } else if (iequals(tok, "outer")) {
      have_outer = true;
    } else {
      return at("expected 'normal' or 'outer', found '" + printable(tok) + "'");
    }
    if (!have_outer && !(s = expect("outer")).ok()) return s;
    if (!(s = expect("loop")).ok()) return s;
    uint32_t first = 0, prev = 0;
    int k = 0;
    for (;;) {
      if (!tokens_.next(&tok)) return truncated_error(name_, *r_, "line " + std::to_string(tokens_.line()) + ": unexpected end of file in a facet");
      if (iequals(tok, "endloop")) break;
      if (!iequals(tok, "vertex")) return at("expected 'vertex' or 'endloop', found '" + printable(tok) + "'");
      float v[3];
      for (int c = 0; c < 3; ++c) {
        if (!(s = number(&v[c])).ok()) return s;
        if (!std::isfinite(v[c]))
          return at("triangle " + std::to_string(index) + ": vertex coordinate is " + nonfinite(v[c]));
      }
      uint32_t cur;
      welder_.add(v, 1, &cur);
      if (k == 0) first = cur;
      else if (k >= 2) mesh_->indices.insert(mesh_->indices.end(), {first, prev, cur});
      prev = cur;
      ++k;
    }
    if (k < 3) return at("facet has " + std::to_string(k) + " vertices (a facet needs 3 or more)");
    return expect("endfacet");
  }

  BufferedReader* r_;
  TokenScanner tokens_;
  const std::string& name_;
  Mesh* mesh_;
  Welder welder_;
};

bool starts_with_solid(const uint8_t* p, size_t n) {
  size_t i = 0;
  while (i < n && is_space(p[i])) ++i;
  return n - i >= 5 && iequals(std::string_view(reinterpret_cast<const char*>(p + i), 5), "solid");
}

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
      if (source->failed()) return parse_error(name, source->error());
      if (got == 0) break;
      used += got;
    }
    whole.resize(used);
    in_memory = memory_source(whole.data(), whole.size());
    source = in_memory.get();
    size = used;
  }
  if (size == 0) return parse_error(name, "file is empty");
  BufferedReader r(source);
  r.fill(84);
  if (r.failed()) return truncated_error(name, r, "");
  const bool solid = starts_with_solid(r.data(), r.available());
  if (size >= 84) {
    uint32_t n;
    std::memcpy(&n, r.data() + 80, 4);
    if (size == 84 + 50 * uint64_t(n)) return read_binary(r, n, name, mesh);
    if (!solid)
      return parse_error(name, "binary STL header declares " + std::to_string(n) + " triangles (" +
                                   std::to_string(84 + 50 * uint64_t(n)) + " bytes) but the file has " +
                                   std::to_string(size) + " bytes");
  } else if (!solid) {
    return parse_error(name, "file of " + std::to_string(size) +
                                 " bytes is neither ascii STL nor binary STL (which needs at least 84 bytes)");
  }
  // An ascii facet takes well over 100 bytes; a guess only sizes the tables.
  AsciiStl ascii(&r, name, mesh, size_t(size / 200));
  return ascii.parse();
}

}  // namespace qc::io
