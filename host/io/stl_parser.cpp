#include "io/stl_parser.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string_view>
#include <vector>

#include "io/text_scan.h"

namespace qc::io {

namespace {

const char* nonfinite(float v) { return std::isnan(v) ? "NaN" : "infinite"; }

// Binary triangles handed to the sink at most at once (a window of the
// reader holds fewer); ascii facets are batched to about as many corners.
constexpr uint64_t kBinaryBatch = uint64_t(1) << 16;
constexpr size_t kAsciiBatchFloats = size_t(9) << 12;

Status parse_binary(BufferedReader& r, const std::string& name, StlSink* sink) {
  uint32_t n;
  std::memcpy(&n, r.data() + 80, 4);
  r.consume(84);
  if (Status s = sink->begin(true, n, safe_reserve(n, 50, r.vouched_remaining())); !s.ok())
    return s;
  // One window of triangles at a time: corners are checked, then welded in
  // batches by the sink (the welder overlaps its cache misses).
  std::vector<float> soup;
  uint64_t i = 0;
  while (i < n) {
    if (r.available() < 50 && !r.fill(50))
      return truncated_error(
          name, r, "truncated: triangle " + std::to_string(i) + " of " + std::to_string(n));
    const uint64_t here =
        std::min<uint64_t>(std::min<uint64_t>(r.available() / 50, n - i), kBinaryBatch);
    soup.resize(size_t(9 * here));
    const uint8_t* p = r.data();
    for (uint64_t j = 0; j < here; ++j, p += 50, ++i) {
      float v[9];
      std::memcpy(v, p + 12, 36);  // after the facet normal, which is recomputed downstream
      for (int c = 0; c < 9; ++c)
        if (!std::isfinite(v[c]))
          return parse_error(
              name, "triangle " + std::to_string(i) + ": vertex coordinate is " + nonfinite(v[c]));
      std::memcpy(&soup[9 * j], v, sizeof v);
    }
    if (Status s = sink->soup(soup.data(), size_t(3 * here)); !s.ok()) return s;
    r.consume(size_t(here * 50));
  }
  if (r.source()->exact_size() == kUnknownSize) {  // a pipe: the size check comes at the end
    if (r.available() > 0 || r.fill_more())
      return parse_error(name, "binary STL header declares " + std::to_string(n) +
                                   " triangles, but more data follows them");
    if (r.failed()) return truncated_error(name, r, "");
  }
  return Status::success();
}

class AsciiStl {
 public:
  AsciiStl(BufferedReader* r, const std::string& name, StlSink* sink)
      : r_(r), tokens_(r), name_(name), sink_(sink) {}

  Status parse() {
    // An ascii facet takes well over 200 bytes: a guess that only sizes the
    // tables (a modest start where the size is unknown).
    const uint64_t left = r_->vouched_remaining();
    if (Status s =
            sink_->begin(false, 0, left == kUnknownSize ? kBlindReserve : size_t(left / 200));
        !s.ok())
      return s;
    soup_.reserve(kAsciiBatchFloats + 256);
    std::string_view tok;
    if (!tokens_.next(&tok) || !iequals(tok, "solid"))
      return at("ascii STL does not start with 'solid'");
    tokens_.skip_line();  // the solid's name
    uint64_t facets = 0;
    Status s;
    for (;;) {
      if (!tokens_.next(&tok)) {
        // A missing final endsolid is common enough to forgive.
        if (tokens_.too_long()) return at("token is too long");
        if (r_->failed()) return truncated_error(name_, *r_, "");
        return flush();
      }
      if (iequals(tok, "endsolid")) {
        tokens_.skip_line();
        if (!tokens_.next(&tok)) {
          if (r_->failed()) return truncated_error(name_, *r_, "");
          return flush();
        }
        if (!iequals(tok, "solid"))
          return at("expected 'solid' or the end of the file after 'endsolid', found '" +
                    printable(tok) + "'");
        tokens_.skip_line();
        continue;
      }
      if (!iequals(tok, "facet"))
        return at("expected 'facet' or 'endsolid', found '" + printable(tok) + "'");
      if (!(s = facet(facets)).ok()) return s;
      ++facets;
      if (soup_.size() >= kAsciiBatchFloats && !(s = flush()).ok()) return s;
    }
  }

 private:
  Status at(std::string_view what) const {
    return parse_error(name_, "line " + std::to_string(tokens_.line()) + ": " + std::string(what));
  }
  Status expect(const char* word) {
    std::string_view tok;
    if (!tokens_.next(&tok))
      return truncated_error(name_, *r_,
                             "line " + std::to_string(tokens_.line()) +
                                 ": unexpected end of file, expected '" + word + "'");
    if (!iequals(tok, word))
      return at("expected '" + std::string(word) + "', found '" + printable(tok) + "'");
    return Status::success();
  }
  Status number(float* out) {
    std::string_view tok;
    if (!tokens_.next(&tok))
      return truncated_error(
          name_, *r_,
          "line " + std::to_string(tokens_.line()) + ": unexpected end of file, expected a number");
    if (!parse_float(tok, out)) return at(quoted(tok) + " is not a number");
    return Status::success();
  }
  Status flush() {
    if (soup_.empty()) return Status::success();
    Status s = sink_->soup(soup_.data(), soup_.size() / 3);
    soup_.clear();
    return s;
  }

  Status facet(uint64_t index) {
    Status s;
    std::string_view tok;
    if (!tokens_.next(&tok))
      return truncated_error(
          name_, *r_,
          "line " + std::to_string(tokens_.line()) + ": unexpected end of file in a facet");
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
    poly_.clear();
    for (;;) {
      if (!tokens_.next(&tok))
        return truncated_error(
            name_, *r_,
            "line " + std::to_string(tokens_.line()) + ": unexpected end of file in a facet");
      if (iequals(tok, "endloop")) break;
      if (!iequals(tok, "vertex"))
        return at("expected 'vertex' or 'endloop', found '" + printable(tok) + "'");
      float v[3];
      for (int c = 0; c < 3; ++c) {
        if (!(s = number(&v[c])).ok()) return s;
        if (!std::isfinite(v[c]))
          return at("triangle " + std::to_string(index) + ": vertex coordinate is " +
                    nonfinite(v[c]));
      }
      poly_.insert(poly_.end(), v, v + 3);
    }
    const size_t k = poly_.size() / 3;
    if (k < 3) return at("facet has " + std::to_string(k) + " vertices (a facet needs 3 or more)");
    if (!(s = expect("endfacet")).ok()) return s;
    // The fan (first, previous, current) meets the facet's vertices in their
    // order, so welding the soup numbers them as welding them one by one.
    for (size_t j = 2; j < k; ++j) {
      soup_.insert(soup_.end(), poly_.begin(), poly_.begin() + 3);
      soup_.insert(soup_.end(), poly_.begin() + 3 * (j - 1), poly_.begin() + 3 * (j + 1));
    }
    return Status::success();
  }

  BufferedReader* r_;
  TokenScanner tokens_;
  const std::string& name_;
  StlSink* sink_;
  std::vector<float> poly_;  // the current facet's vertices
  std::vector<float> soup_;  // the facets read since the last flush
};

}  // namespace

bool stl_starts_with_solid(const uint8_t* p, size_t n) {
  size_t i = 0;
  while (i < n && is_space(p[i])) ++i;
  return n - i >= 5 && iequals(std::string_view(reinterpret_cast<const char*>(p + i), 5), "solid");
}

Status parse_stl(ByteSource* source, const std::string& name, StlSink* sink) {
  BufferedReader r(source);
  r.fill(1024);
  if (r.failed()) return truncated_error(name, r, "");
  if (r.available() == 0) return parse_error(name, "file is empty");
  const uint64_t size = source->exact_size();
  const bool solid = stl_starts_with_solid(r.data(), r.available());
  bool binary;
  if (size != kUnknownSize) {
    binary = false;
    if (size >= 84) {
      uint32_t n;
      std::memcpy(&n, r.data() + 80, 4);
      binary = size == 84 + 50 * uint64_t(n);
      if (!binary && !solid)
        return parse_error(name, "binary STL header declares " + std::to_string(n) +
                                     " triangles (" + std::to_string(84 + 50 * uint64_t(n)) +
                                     " bytes) but the file has " + std::to_string(size) + " bytes");
    } else if (!solid) {
      return parse_error(name, "file of " + std::to_string(size) +
                                   " bytes is neither ascii STL nor binary STL (which needs at "
                                   "least 84 bytes)");
    }
  } else {
    const std::string_view head(reinterpret_cast<const char*>(r.data()),
                                std::min<size_t>(r.available(), 1024));
    binary = !(solid && head.find("facet") != std::string_view::npos);
    if (binary && r.available() < 84)
      return parse_error(name, "binary STL needs at least 84 bytes");
  }
  if (binary) return parse_binary(r, name, sink);
  AsciiStl ascii(&r, name, sink);
  return ascii.parse();
}

}  // namespace qc::io
