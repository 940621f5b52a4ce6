// Helpers shared by the test executables: where data lives, temporary
// folders, running the tool, reading and writing files, the backends a test
// binary runs on, and the accumulate / remap stage calls.
#pragma once

#include <gtest/gtest.h>
#include <quadcell/quadcell.h>

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "pipeline/backend.h"

namespace qc::test {

// Bundled meshes (data/ in the repo): always present.
std::string repo_data(const std::string& name);
// Small fixtures (tests/data/): always present.
std::string test_data(const std::string& name);
// The shared mesh set beside the checkout, or "" when absent
// (QUADCELL_SHARED_DATA overrides the location).
std::string shared_data_dir();
// Every mesh file in the shared set (sorted), or empty when absent.
std::vector<std::string> shared_meshes();
// The bundled meshes (data/) followed by the shared set's others, if present.
std::vector<std::string> all_meshes();
// A fresh empty folder under the system temp dir, removed at exit.
std::string temp_dir();
// Runs the quadcell tool with arguments (already quoted where needed);
// returns the exit code and fills stdout+stderr into `output`.
int run_tool(const std::string& args, std::string* output);

// Runs `script` with sh, the tool as "$0" (for ulimit, umask, signals,
// pipes); returns the exit code (128 + the signal for a killed run) and
// fills stdout+stderr into `log`.
int run_sh(const std::string& script, std::string* log);
// `s` in double quotes, for a command line.
std::string quoted_arg(const std::string& s);
// Every file in `dir` with its size and a hash of its bytes: what a failed
// run must leave unchanged.
std::map<std::string, std::string> folder_snapshot(const std::string& dir);
// The form of every failure: one "quadcell: error:" line containing
// `what`, and a non-zero exit.
void expect_one_line_error(int rc, const std::string& log, const std::string& what);

// Reads or fails the test.
Mesh load(const std::string& path);

// A file's bytes ("" if it cannot be read), and bytes written to a file.
std::string slurp(const std::string& path);
void spit(const std::string& path, const std::string& bytes);
// `data` as one gzip member at `level` (0: stored blocks, whose size is the
// data's plus a few bytes a block); fails the test if zlib does.
std::string gzip_bytes(const std::string& data, int level = 6);

// Sets an environment variable for one scope (a backend reads its limits
// from the environment when it makes a buffer).
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value);
  ~ScopedEnv();
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::string old_;
  bool had_ = false;
};

// ---------------------------------------------------------------- backends
// The backends this build has: the reference first, then OpenCL and Vulkan
// where built. The sanitizer build lists the reference only (GPU drivers'
// JITs in an ASan process are out of scope).
std::vector<Backend> built_backends();
// built_backends() less the reference: what is compared against it.
std::vector<Backend> device_backends();
// Why `b` cannot run here, or "" when it can (the reference always can; a
// device backend when a device answers). A test on a backend that cannot
// run skips with this reason, never passes with no checks; a backend named
// in QUADCELL_REQUIRE_BACKENDS (comma-separated; ./run test names opencl and
// vulkan) fails the test instead.
std::string unavailable(Backend b);
// A gtest parameter name: the backend's name ("cpu", "opencl", "vulkan").
// tests/CMakeLists.txt labels each discovered test by it.
std::string backend_param_name(const ::testing::TestParamInfo<Backend>& info);

// ---------------------------------------------------------------- stage calls
// The only places the tests call a backend's accumulate and remap stages
// (accumulate_quadrics, with or without survivors, and
// remap_filter_triangles), so a change to that interface changes these and
// nothing else. Each runs the stage over the whole mesh in `chunk`-triangle
// chunks (as the pipeline's) and returns its failure, naming the stage.
//
// One accumulation: the triangles' quadrics added to cells->quadrics (which
// holds cell_count() entries: zeros, or sums to add to), the zero-area count
// to *zero_area.
Status accumulate_all(ComputeBackend& dev, const MeshView& mesh, const GridSpec& grid,
                      CellTable* cells, uint64_t* zero_area, size_t chunk = SIZE_MAX);
// The triangles mapped to cell triples, appended to `out`.
Status remap_all(ComputeBackend& dev, const MeshView& mesh, const CellTable& cells,
                 TriangleCells* out, size_t chunk = SIZE_MAX);
// Both in one accumulation: accumulate_quadrics given survivors.
Status accumulate_and_filter_all(ComputeBackend& dev, const MeshView& mesh, const GridSpec& grid,
                                 CellTable* cells, uint64_t* zero_area, TriangleCells* out,
                                 size_t chunk = SIZE_MAX);

}  // namespace qc::test
