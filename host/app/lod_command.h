// `quadcell simplify IN OUT --lods SPEC`: a chain of levels of detail from one
// octree build, as separate files or one glTF file (MSFT_lod).
#pragma once

#include <quadcell/quadcell.h>

#include <string>
#include <vector>

namespace qc::app {

// SPEC is a level count N (each level half the triangles of the one before,
// starting from half the input) or a comma-separated list of triangle counts.
Status parse_lod_spec(const std::string& spec, uint64_t input_triangles,
                      std::vector<uint64_t>* targets);

// Where level i goes when OUT is not glTF: "out.ply" -> "out.lod0.ply".
std::string lod_path(const std::string& out, size_t level);

// Before the work: every file the chain may write can be written, and none
// is the input.
int check_lod_outputs(const std::string& in, const std::string& out, const std::string& spec);

int run_lods(const std::string& in, const std::string& out, const SimplifyOptions& options,
             const std::string& spec, const std::string& stats_path, bool ascii, bool quiet,
             bool measure);

}  // namespace qc::app
