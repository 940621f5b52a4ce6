// The one STL parser, ascii and binary, shared by the in-core reader
// (stl_reader.cpp) and the streaming reader (host/stream/): its checks and
// messages live here once. It hands out the triangles as a soup of checked
// positions, a batch at a time; the sink welds them (io::Welder), into a
// mesh or into spooled chunks.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "io/mesh_io.h"

namespace qc::io {

class StlSink {
 public:
  virtual ~StlSink() = default;
  // Once the layout is known, before any triangle: binary, with the count its
  // header declares, or ascii (count 0). `reserve` is how many triangles the
  // bytes that can still follow vouch for (the count where the size is
  // known, a modest start where it is not: a pipe, a compressed stream):
  // sinks size their tables by it, never by the bare count, and grow them
  // as triangles arrive.
  virtual Status begin(bool binary, uint64_t triangles, size_t reserve) = 0;
  // `corners` positions (3 floats each, 3 corners a triangle, an ascii
  // facet's fan whole), every coordinate finite.
  virtual Status soup(const float* positions, size_t corners) = 0;
};

// Whether the first non-blank bytes of [p, p + n) are "solid" (any case).
bool stl_starts_with_solid(const uint8_t* p, size_t n);

// Parses `source` into `sink`; `name` stands for the file in messages.
// Binary files may start with "solid" too, so where the source knows its
// exact size, binary is recognised by it (84 + 50 n bytes). Where it does
// not (a pipe, a compressed stream), the first bytes decide: "solid"
// followed by text with "facet" is ascii; and a binary file's declared
// count is checked against what follows instead.
Status parse_stl(ByteSource* source, const std::string& name, StlSink* sink);

}  // namespace qc::io
