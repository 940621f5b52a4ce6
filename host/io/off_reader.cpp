// OFF and its variants [ST][C][N]OFF (ascii): a counts line, one vertex a
// line, then one face a line ("k i1 .. ik [colour]"). Colours are 3 or 4
// values, integers 0..255 or floats 0..1, told apart by how they are written.
#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "io/mesh_io.h"
#include "io/text_scan.h"

namespace qc::io {

namespace {

struct OffKind {
  bool tex = false, color = false, normal = false;
};

bool parse_keyword(std::string_view kw, OffKind* k) {
  if (kw.size() < 3 || kw.substr(kw.size() - 3) != "OFF") return false;
  std::string_view pre = kw.substr(0, kw.size() - 3);
  if (pre.substr(0, 2) == "ST") {
    k->tex = true;
    pre.remove_prefix(2);
  }
  if (!pre.empty() && pre[0] == 'C') {
    k->color = true;
    pre.remove_prefix(1);
  }
  if (!pre.empty() && pre[0] == 'N') {
    k->normal = true;
    pre.remove_prefix(1);
  }
  return pre.empty();
}

// A line without its '#' comment.
std::string_view strip_comment(std::string_view line) {
  const size_t h = line.find('#');
  return h == std::string_view::npos ? line : line.substr(0, h);
}

bool blank(std::string_view s) {
  for (char c : s)
    if (!is_space(uint8_t(c))) return false;
  return true;
}

bool looks_integer(std::string_view t) {
  for (char c : t)
    if (c == '.' || c == 'e' || c == 'E' || c == 'n' || c == 'N' || c == 'i' || c == 'I')
      return false;
  return true;
}

class OffParser {
 public:
  OffParser(ByteSource* source, const std::string& name) : name_(name), r_(source), lines_(&r_) {}
  Status parse(Mesh* mesh);

 private:
  Status at(std::string_view what) const {
    return parse_error(name_, "line " + std::to_string(lines_.line()) + ": " + std::string(what));
  }
  // The next line with content, comment removed.
  bool next_content(std::string_view* line) {
    while (lines_.next(line)) {
      *line = strip_comment(*line);
      if (!blank(*line)) return true;
    }
    return false;
  }
  Status ended(std::string_view what) const {
    if (lines_.too_long())
      return parse_error(name_,
                         "line " + std::to_string(lines_.line() + 1) + " is longer than 16 MB");
    return truncated_error(
        name_, r_,
        "line " + std::to_string(lines_.line()) + ": unexpected end of file " + std::string(what));
  }

  const std::string& name_;
  BufferedReader r_;
  LineScanner lines_;
};

Status OffParser::parse(Mesh* mesh) {
  if (!r_.fill(1)) return truncated_error(name_, r_, "file is empty");
  // The keyword, with the counts either after it or on the next line.
  std::string_view line;
  if (!next_content(&line)) return ended("before the OFF keyword");
  FieldSplitter f(line);
  std::string_view kw;
  f.next(&kw);
  OffKind kind;
  if (kw.size() > 3 && (kw.substr(kw.size() - 3) == "OFF") &&
      (kw[0] == '4' || kw[0] == 'n' || kw.find("4") != kw.npos))
    return Status::error(
        StatusCode::kUnsupported,
        name_ + ": " + printable(kw) + " (4D or n-dimensional OFF) is not supported");
  if (!parse_keyword(kw, &kind))
    return at("not an OFF file (expected OFF, COFF, NOFF, CNOFF or STOFF, found '" + printable(kw) +
              "')");
  std::string_view tok;
  std::vector<int64_t> counts;
  while (f.next(&tok)) {
    int64_t v;
    if (tok == "BINARY")
      return Status::error(StatusCode::kUnsupported, name_ + ": binary OFF is not supported");
    if (!parse_int(tok, &v)) return at(quoted(tok) + " is not a count");
    counts.push_back(v);
  }
  if (counts.empty()) {
    if (!next_content(&line)) return ended("before the counts line");
    FieldSplitter g(line);
    while (g.next(&tok)) {
      int64_t v;
      if (!parse_int(tok, &v)) return at(quoted(tok) + " is not a count");
      counts.push_back(v);
    }
  }
  if (counts.size() < 2 || counts.size() > 3)
    return at("counts line needs vertex, face and edge counts");
  if (counts[0] < 0 || counts[1] < 0) return at("negative count");
  const uint64_t nv = uint64_t(counts[0]), nf = uint64_t(counts[1]);
  if (nv > uint64_t(UINT32_MAX))
    return at("vertex count " + std::to_string(nv) + " is more than 4294967295");
  // "0 0 0\n" and "3 0 1 2\n": the least a vertex and a face can take.
  const uint64_t remaining = r_.max_remaining();
  if (remaining != kUnknownSize) {
    const unsigned __int128 need = (unsigned __int128)nv * 6 + (unsigned __int128)nf * 8;
    if (need > (unsigned __int128)remaining + 1)
      return at("header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                " faces, which cannot fit in the " + std::to_string(remaining) +
                " bytes that follow");
  }

  const size_t vcap = safe_reserve(nv, 6, r_.vouched_remaining());
  mesh->positions.reserve(3 * vcap);
  if (kind.normal) mesh->normals.reserve(3 * vcap);
  if (kind.color) mesh->colors.reserve(4 * vcap);
  if (kind.tex) mesh->uvs.reserve(2 * vcap);
  const size_t fixed = 3 + (kind.normal ? 3 : 0);
  for (uint64_t i = 0; i < nv; ++i) {
    if (!next_content(&line))
      return ended("in vertex " + std::to_string(i) + " (the header declares " +
                   std::to_string(nv) + ")");
    FieldSplitter g(line);
    float v[16];
    std::string_view toks[16];
    size_t n = 0;
    while (g.next(&tok)) {
      if (n == 16) return at("vertex " + std::to_string(i) + " has too many values");
      if (!parse_float(tok, &v[n]))
        return at("vertex " + std::to_string(i) + ": '" + printable(tok) + "' is not a number");
      toks[n++] = tok;
    }
    if (n < fixed)
      return at("vertex " + std::to_string(i) + " has " + std::to_string(n) +
                " values, expected at least " + std::to_string(fixed));
    mesh->positions.insert(mesh->positions.end(), v, v + 3);
    if (kind.normal) mesh->normals.insert(mesh->normals.end(), v + 3, v + 6);
    size_t k = fixed;
    if (kind.color) {
      const size_t nc = n - fixed - (kind.tex ? 2 : 0);
      if (n < fixed + (kind.tex ? 2 : 0) || (nc != 3 && nc != 4))
        return at("vertex " + std::to_string(i) + ": expected 3 or 4 colour values");
      bool ints = true;
      for (size_t c = 0; c < nc; ++c) ints &= looks_integer(toks[k + c]);
      // CGAL and Geomview write 0..255 integers; others 0..1 floats.
      const float scale = ints ? 1.0f / 255.0f : 1.0f;
      mesh->colors.insert(mesh->colors.end(), {v[k] * scale, v[k + 1] * scale, v[k + 2] * scale,
                                               nc == 4 ? v[k + 3] * scale : 1.0f});
      k += nc;
    }
    if (kind.tex) {
      if (n < k + 2) return at("vertex " + std::to_string(i) + ": missing texture coordinates");
      mesh->uvs.insert(mesh->uvs.end(), v + k, v + k + 2);
    }
  }

  mesh->indices.reserve(3 * safe_reserve(nf, 8, r_.vouched_remaining()));
  for (uint64_t i = 0; i < nf; ++i) {
    if (!next_content(&line))
      return ended("in face " + std::to_string(i) + " (the header declares " + std::to_string(nf) +
                   ")");
    FieldSplitter g(line);
    int64_t k;
    if (!g.next(&tok) || !parse_int(tok, &k))
      return at("face " + std::to_string(i) + ": '" + printable(tok) + "' is not a corner count");
    if (k < 3)
      return at("face " + std::to_string(i) + " has " + std::to_string(k) +
                " corners (a face needs 3 or more)");
    uint32_t first = 0, prev = 0;
    for (int64_t j = 0; j < k; ++j) {
      int64_t v;
      if (!g.next(&tok))
        return at("face " + std::to_string(i) + " lists " + std::to_string(j) + " of its " +
                  std::to_string(k) + " vertices");
      if (!parse_int(tok, &v))
        return at("face " + std::to_string(i) + ": '" + printable(tok) + "' is not a vertex index");
      if (v < 0)
        return at("face " + std::to_string(i) + ": negative vertex index " + std::to_string(v));
      if (uint64_t(v) >= nv)
        return at("face " + std::to_string(i) + " references vertex " + std::to_string(v) +
                  " but the file has " + std::to_string(nv) + " vertices");
      const uint32_t cur = uint32_t(v);
      if (j == 0)
        first = cur;
      else if (j >= 2)
        mesh->indices.insert(mesh->indices.end(), {first, prev, cur});
      prev = cur;
    }
    // Anything after the corners is a face colour: ignored.
  }
  return Status::success();
}

}  // namespace

Status read_off(ByteSource* source, const std::string& name, Mesh* mesh) {
  OffParser parser(source, name);
  return parser.parse(mesh);
}

}  // namespace qc::io
