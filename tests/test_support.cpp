#include "test_support.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "backends/registry.h"

namespace fs = std::filesystem;

namespace qc::test {

std::string repo_data(const std::string& name) {
  return std::string(QUADCELL_REPO_DATA) + "/" + name;
}
std::string test_data(const std::string& name) {
  return std::string(QUADCELL_TEST_DATA) + "/" + name;
}

std::string shared_data_dir() {
  const char* env = std::getenv("QUADCELL_SHARED_DATA");
  std::string dir = env && *env ? env : QUADCELL_SHARED_DATA_DEFAULT;
  std::error_code ec;
  return fs::is_directory(dir, ec) ? dir : std::string();
}

std::vector<std::string> shared_meshes() {
  std::vector<std::string> out;
  const std::string dir = shared_data_dir();
  if (dir.empty()) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name == "README.md" || !e.is_regular_file()) continue;
    out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> all_meshes() {
  std::vector<std::string> files = {"cgal_cow.off",           "cgal_fandisk.off",
                                    "cgal_dino.off",          "cgal_armadillo.off",
                                    "cgal_colored_tetra.ply", "cgal_pig.stl",
                                    "assimp_cube_binary.ply", "assimp_2CylinderEngine.glb",
                                    "petsc_horse.ply.bz2",    "mujoco_mug.obj"};
  for (auto& f : files) f = repo_data(f);
  for (const auto& f : shared_meshes()) {
    const std::string name = fs::path(f).filename().string();
    bool bundled = false;
    for (const auto& b : files) bundled |= fs::path(b).filename().string() == name;
    if (!bundled) files.push_back(f);
  }
  return files;
}

namespace {
struct TempRoot {
  fs::path path;
  TempRoot() {
    std::string tmpl = (fs::temp_directory_path() / "quadcell-test-XXXXXX").string();
    char* made = mkdtemp(tmpl.data());
    path = made ? fs::path(made) : fs::temp_directory_path();
  }
  ~TempRoot() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};
}  // namespace

std::string temp_dir() {
  static TempRoot root;
  static int counter = 0;
  // Appended, not "t" + std::to_string(...): that form's insert draws a
  // GCC 12 -Wrestrict false positive.
  std::string name = "t";
  name += std::to_string(counter++);
  fs::path p = root.path / name;
  fs::create_directories(p);
  return p.string();
}

int run_tool(const std::string& args, std::string* output) {
  const std::string cmd = std::string("\"") + QUADCELL_TOOL + "\" " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buf;
  std::string out;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  const int status = pclose(pipe);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int run_sh(const std::string& script, std::string* log) {
  const std::string cmd = "sh -c '" + script + "' \"" + QUADCELL_TOOL + "\" 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buf;
  size_t n;
  log->clear();
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) log->append(buf.data(), n);
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string quoted_arg(const std::string& s) { return "\"" + s + "\""; }

std::map<std::string, std::string> folder_snapshot(const std::string& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (!e.is_regular_file()) {
      files[e.path().filename().string()] = "<not a file>";
    } else {
      // Size and a hash: a mismatch prints two short lines, not the bytes.
      const std::string bytes = slurp(e.path().string());
      files[e.path().filename().string()] = std::to_string(bytes.size()) + " bytes, hash " +
                                            std::to_string(std::hash<std::string>{}(bytes));
    }
  return files;
}

void expect_one_line_error(int rc, const std::string& log, const std::string& what) {
  EXPECT_NE(rc, 0) << log;
  EXPECT_EQ(log.rfind("quadcell: error: ", 0), 0u) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  EXPECT_NE(log.find(what), std::string::npos) << log;
}

Mesh load(const std::string& path) {
  Mesh m;
  Status s = read_mesh(path, &m);
  EXPECT_TRUE(s.ok()) << s.message;
  return m;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void spit(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), std::streamsize(bytes.size()));
}

std::string gzip_bytes(const std::string& data, int level) {
  std::string out(compressBound(uLong(data.size())) + 1024, '\0');
  z_stream zs{};
  deflateInit2(&zs, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = uInt(data.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = uInt(out.size());
  EXPECT_EQ(deflate(&zs, Z_FINISH), Z_STREAM_END);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

ScopedEnv::ScopedEnv(const char* name, const std::string& value) : name_(name) {
  if (const char* old = std::getenv(name)) old_ = old, had_ = true;
  ::setenv(name, value.c_str(), 1);
}

ScopedEnv::~ScopedEnv() {
  if (had_)
    ::setenv(name_, old_.c_str(), 1);
  else
    ::unsetenv(name_);
}

std::vector<Backend> built_backends() {
  std::vector<Backend> out = {Backend::kCpu};
#ifndef QC_TEST_CPU_ONLY
#ifdef QUADCELL_HAVE_OPENCL
  out.push_back(Backend::kOpenCL);
#endif
#ifdef QUADCELL_HAVE_VULKAN
  out.push_back(Backend::kVulkan);
#endif
#endif
  return out;
}

std::vector<Backend> device_backends() {
  std::vector<Backend> out = built_backends();
  out.erase(out.begin());
  return out;
}

std::string unavailable(Backend b) {
  SimplifyOptions o;
  o.backend = b;
  Status s;
  if (make_backend(o, &s)) return "";
  const std::string why = std::string(backend_name(b)) + " backend unavailable here: " + s.message;
  // Where the backend must be there (./run test installs PoCL and lavapipe),
  // unavailable is a failure, not a skip: a kernel that no longer builds
  // must not turn the backend's tests into skips.
  const char* required = std::getenv("QUADCELL_REQUIRE_BACKENDS");
  if (required) {
    // ",a,b," holds ",name,": appended piece by piece (operator+ on a
    // literal draws GCC 12's -Wrestrict false positive).
    std::string list = ",", name = ",";
    list += required;
    list += ',';
    name += backend_name(b);
    name += ',';
    if (list.find(name) != std::string::npos)
      ADD_FAILURE() << why << " (QUADCELL_REQUIRE_BACKENDS=" << required << ")";
  }
  return why;
}

std::string backend_param_name(const ::testing::TestParamInfo<Backend>& info) {
  return backend_name(info.param);
}

namespace {
// A failure names the stage.
Status named(Status s, const char* stage) {
  if (!s.ok()) s.message = std::string(stage) + ": " + s.message;
  return s;
}
}  // namespace

Status accumulate_all(ComputeBackend& dev, const MeshView& mesh, const GridSpec& grid,
                      CellTable* cells, uint64_t* zero_area, size_t chunk) {
  TriangleRanges triangles(mesh, 0, mesh.triangle_count, chunk);
  return named(dev.accumulate_quadrics(triangles, grid, cells, zero_area, nullptr),
               "accumulate_quadrics");
}

Status remap_all(ComputeBackend& dev, const MeshView& mesh, const CellTable& cells,
                 TriangleCells* out, size_t chunk) {
  TriangleRanges triangles(mesh, 0, mesh.triangle_count, chunk);
  return named(dev.remap_filter_triangles(triangles, cells, out), "remap_filter_triangles");
}

Status accumulate_and_filter_all(ComputeBackend& dev, const MeshView& mesh, const GridSpec& grid,
                                 CellTable* cells, uint64_t* zero_area, TriangleCells* out,
                                 size_t chunk) {
  TriangleRanges triangles(mesh, 0, mesh.triangle_count, chunk);
  return named(dev.accumulate_quadrics(triangles, grid, cells, zero_area, out),
               "accumulate_quadrics with survivors");
}

}  // namespace qc::test
