// glTF LOD files (write_gltf_lods, `simplify --lods`): each file is read back
// with tinygltf and compared with the in-memory chain, and checked by the
// Khronos glTF validator.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test_meshes.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace qc {
namespace {

// The octree's count search accepts min(target_tolerance, 1%) (quadcell.h,
// SimplifyOptions::octree); simplify_lods cuts one octree per level.
double lod_tolerance(const SimplifyOptions& o) { return std::min(o.target_tolerance, 0.01); }

bool is_glb(const std::string& path) {
  return path.size() >= 4 && path.compare(path.size() - 4, 4, ".glb") == 0;
}

// Reads a .gltf or .glb (by extension, so a file of the other kind fails).
bool load_gltf(const std::string& path, tinygltf::Model* model, std::string* problem) {
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  const bool ok = is_glb(path) ? loader.LoadBinaryFromFile(model, &err, &warn, path)
                               : loader.LoadASCIIFromFile(model, &err, &warn, path);
  *problem = "tinygltf: " + err + (warn.empty() ? "" : " (warnings: " + warn + ")");
  return ok && err.empty();
}

// An accessor's elements widened to double, one vector per element, after
// checking that it lies in its buffer view and its view in the buffer.
std::vector<std::vector<double>> accessor_values(const tinygltf::Model& model, int index) {
  std::vector<std::vector<double>> out;
  if (index < 0 || size_t(index) >= model.accessors.size()) {
    ADD_FAILURE() << "accessor " << index << " does not exist";
    return out;
  }
  const tinygltf::Accessor& a = model.accessors[size_t(index)];
  if (a.bufferView < 0 || size_t(a.bufferView) >= model.bufferViews.size()) {
    ADD_FAILURE() << "accessor " << index << ": no buffer view";
    return out;
  }
  const tinygltf::BufferView& view = model.bufferViews[size_t(a.bufferView)];
  if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size()) {
    ADD_FAILURE() << "accessor " << index << ": view without a buffer";
    return out;
  }
  const std::vector<unsigned char>& buffer = model.buffers[size_t(view.buffer)].data;
  const int component = tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType));
  const int components = tinygltf::GetNumComponentsInType(uint32_t(a.type));
  if (component <= 0 || components <= 0) {
    ADD_FAILURE() << "accessor " << index << ": bad component or element type";
    return out;
  }
  const size_t element = size_t(component) * size_t(components);
  const size_t stride = view.byteStride ? view.byteStride : element;
  const size_t span = a.count == 0 ? 0 : (a.count - 1) * stride + element;
  if (view.byteOffset + view.byteLength > buffer.size() || a.byteOffset + span > view.byteLength) {
    ADD_FAILURE() << "accessor " << index << ": data past the end of its view or buffer";
    return out;
  }
  const unsigned char* base = buffer.data() + view.byteOffset + a.byteOffset;
  out.resize(a.count, std::vector<double>(size_t(components)));
  for (size_t e = 0; e < a.count; ++e)
    for (int c = 0; c < components; ++c) {
      const unsigned char* p = base + e * stride + size_t(c) * size_t(component);
      double v = 0;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: {
          float f;
          std::memcpy(&f, p, 4);
          v = f;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
          uint32_t u;
          std::memcpy(&u, p, 4);
          v = u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t u;
          std::memcpy(&u, p, 2);
          v = u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          v = *p;
          break;
        default:
          ADD_FAILURE() << "accessor " << index << ": component type " << a.componentType
                        << " not expected";
          return {};
      }
      out[e][size_t(c)] = v;
    }
  return out;
}

// A float attribute holds exactly `data` (same bytes), or is absent when
// `data` is empty.
void expect_float_attribute(const tinygltf::Model& model, const tinygltf::Primitive& prim,
                            const std::string& name, const std::vector<float>& data, int type,
                            size_t vertices, const std::string& where) {
  SCOPED_TRACE(where + " " + name);
  const auto it = prim.attributes.find(name);
  if (data.empty()) {
    EXPECT_TRUE(it == prim.attributes.end()) << "written though the level has none";
    return;
  }
  ASSERT_TRUE(it != prim.attributes.end()) << "missing";
  ASSERT_GE(it->second, 0);
  ASSERT_LT(size_t(it->second), model.accessors.size());
  const tinygltf::Accessor& a = model.accessors[size_t(it->second)];
  EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  EXPECT_EQ(a.type, type);
  EXPECT_FALSE(a.normalized);
  ASSERT_EQ(a.count, vertices);
  const auto values = accessor_values(model, it->second);
  ASSERT_EQ(values.size(), vertices);
  // Compared as float bits: a float widened to double and back is exact.
  const size_t n = size_t(tinygltf::GetNumComponentsInType(uint32_t(type)));
  std::vector<float> read;
  for (const auto& e : values)
    for (double v : e) read.push_back(float(v));
  ASSERT_EQ(read.size(), vertices * n);
  EXPECT_EQ(std::memcmp(read.data(), data.data(), read.size() * sizeof(float)), 0)
      << "bytes differ";
}

// Every accessor that declares min / max declares those of its data, and
// POSITION declares them (glTF 2.0 requires it).
void expect_bounds_match(const tinygltf::Model& model) {
  for (size_t i = 0; i < model.accessors.size(); ++i) {
    const tinygltf::Accessor& a = model.accessors[i];
    if (a.minValues.empty() && a.maxValues.empty()) continue;
    const auto values = accessor_values(model, int(i));
    if (values.empty()) continue;
    std::vector<double> lo = values[0], hi = values[0];
    for (const auto& e : values)
      for (size_t c = 0; c < e.size(); ++c) {
        lo[c] = std::min(lo[c], e[c]);
        hi[c] = std::max(hi[c], e[c]);
      }
    EXPECT_EQ(a.minValues, lo) << "accessor " << i << " min";
    EXPECT_EQ(a.maxValues, hi) << "accessor " << i << " max";
  }
  for (const auto& mesh : model.meshes)
    for (const auto& prim : mesh.primitives) {
      const auto it = prim.attributes.find("POSITION");
      if (it == prim.attributes.end() || it->second < 0 ||
          size_t(it->second) >= model.accessors.size())
        continue;
      const tinygltf::Accessor& a = model.accessors[size_t(it->second)];
      if (a.count == 0) continue;
      EXPECT_EQ(a.minValues.size(), 3u) << mesh.name << ": POSITION without min";
      EXPECT_EQ(a.maxValues.size(), 3u) << mesh.name << ": POSITION without max";
    }
}

// The file holds `lods` as MSFT_lod: one node per level in order, only the
// finest in the scene, its MSFT_lod ids naming the others finest first, and
// each node's mesh the level's exact data.
void expect_lod_file(const std::string& path, const std::vector<Mesh>& lods) {
  SCOPED_TRACE(path);
  tinygltf::Model model;
  std::string problem;
  ASSERT_TRUE(load_gltf(path, &model, &problem)) << problem;

  EXPECT_EQ(model.asset.version, "2.0");
  ASSERT_EQ(model.buffers.size(), 1u) << "one embedded buffer";
  if (lods.size() > 1) {
    EXPECT_TRUE(std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(), "MSFT_lod") !=
                model.extensionsUsed.end())
        << "MSFT_lod missing from extensionsUsed";
  }
  // A viewer without MSFT_lod still shows the finest level.
  EXPECT_TRUE(model.extensionsRequired.empty());

  ASSERT_EQ(model.nodes.size(), lods.size());
  ASSERT_EQ(model.scenes.size(), 1u);
  EXPECT_EQ(model.defaultScene, 0);
  EXPECT_EQ(model.scenes[0].nodes, std::vector<int>{0})
      << "the coarser levels are reached through MSFT_lod only";

  const auto ext = model.nodes[0].extensions.find("MSFT_lod");
  if (lods.size() > 1) {
    ASSERT_TRUE(ext != model.nodes[0].extensions.end()) << "the finest node has no MSFT_lod";
    ASSERT_TRUE(ext->second.IsObject());
    const tinygltf::Value& ids = ext->second.Get("ids");
    ASSERT_TRUE(ids.IsArray()) << "MSFT_lod without ids";
    ASSERT_EQ(ids.ArrayLen(), lods.size() - 1);
    for (size_t i = 0; i + 1 < lods.size(); ++i) {
      ASSERT_TRUE(ids.Get(int(i)).IsInt());
      EXPECT_EQ(ids.Get(int(i)).GetNumberAsInt(), int(i + 1)) << "ids[" << i << "]";
    }
  } else if (ext != model.nodes[0].extensions.end()) {
    EXPECT_EQ(ext->second.Get("ids").ArrayLen(), 0u);
  }
  for (size_t i = 1; i < lods.size(); ++i)
    EXPECT_TRUE(model.nodes[i].extensions.empty()) << "only the finest node carries MSFT_lod";

  std::vector<int> meshes;
  for (size_t i = 0; i < lods.size(); ++i) {
    const std::string where = "level " + std::to_string(i);
    SCOPED_TRACE(where);
    const tinygltf::Node& node = model.nodes[i];
    EXPECT_TRUE(node.children.empty());
    EXPECT_TRUE(node.matrix.empty() && node.translation.empty() && node.rotation.empty() &&
                node.scale.empty())
        << "levels share one placement";
    ASSERT_GE(node.mesh, 0);
    ASSERT_LT(size_t(node.mesh), model.meshes.size());
    EXPECT_EQ(std::count(meshes.begin(), meshes.end(), node.mesh), 0)
        << "mesh shared with another level";
    meshes.push_back(node.mesh);
    const tinygltf::Mesh& mesh = model.meshes[size_t(node.mesh)];
    ASSERT_EQ(mesh.primitives.size(), 1u);
    const tinygltf::Primitive& prim = mesh.primitives[0];
    EXPECT_EQ(prim.mode, TINYGLTF_MODE_TRIANGLES);

    const Mesh& lod = lods[i];
    expect_float_attribute(model, prim, "POSITION", lod.positions, TINYGLTF_TYPE_VEC3,
                           lod.vertex_count(), where);
    expect_float_attribute(model, prim, "NORMAL", lod.normals, TINYGLTF_TYPE_VEC3,
                           lod.vertex_count(), where);
    expect_float_attribute(model, prim, "TEXCOORD_0", lod.uvs, TINYGLTF_TYPE_VEC2,
                           lod.vertex_count(), where);
    expect_float_attribute(model, prim, "COLOR_0", lod.colors, TINYGLTF_TYPE_VEC4,
                           lod.vertex_count(), where);
    EXPECT_EQ(prim.attributes.size(), 1u + lod.has_normals() + lod.has_uvs() + lod.has_colors())
        << "an attribute the level does not have";

    ASSERT_GE(prim.indices, 0);
    ASSERT_LT(size_t(prim.indices), model.accessors.size());
    const tinygltf::Accessor& ia = model.accessors[size_t(prim.indices)];
    EXPECT_EQ(ia.type, TINYGLTF_TYPE_SCALAR);
    ASSERT_EQ(ia.count, lod.indices.size()) << "triangle count";
    std::vector<uint32_t> indices;
    for (const auto& e : accessor_values(model, prim.indices)) indices.push_back(uint32_t(e[0]));
    EXPECT_EQ(indices, lod.indices);
  }
  expect_bounds_match(model);
}

// Each level within the search's tolerance of its target, and said so.
void expect_targets_met(const std::vector<Mesh>& lods, const std::vector<SimplifyStats>& stats,
                        const std::vector<uint64_t>& targets, double tolerance) {
  ASSERT_EQ(lods.size(), targets.size());
  ASSERT_EQ(stats.size(), targets.size());
  for (size_t i = 0; i < targets.size(); ++i) {
    EXPECT_LE(std::abs(double(lods[i].triangle_count()) - double(targets[i])),
              tolerance * double(targets[i]))
        << "level " << i << ": " << lods[i].triangle_count() << " triangles for a target of "
        << targets[i];
    EXPECT_TRUE(stats[i].target_met) << "level " << i << ": " << stats[i].target_note;
    EXPECT_EQ(stats[i].output_triangles, lods[i].triangle_count());
    EXPECT_EQ(stats[i].output_vertices, lods[i].vertex_count());
  }
}

// A bumpy sphere with every optional attribute, so the writer's NORMAL,
// TEXCOORD_0 and COLOR_0 paths are exercised.
Mesh sphere_with_attributes() {
  Mesh m = test::uv_sphere(60, 120);
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const float x = m.positions[3 * v], y = m.positions[3 * v + 1], z = m.positions[3 * v + 2];
    const float r = std::sqrt(x * x + y * y + z * z);
    const float u = float(std::atan2(y, x) / (2 * M_PI) + 0.5), t = float(std::acos(z / r) / M_PI);
    m.normals.insert(m.normals.end(), {x / r, y / r, z / r});
    m.uvs.insert(m.uvs.end(), {u, t});
    m.colors.insert(m.colors.end(), {u, t, 0.5f, 1.0f});
  }
  return m;
}

// The chain every file test writes: the bundled fandisk at four targets.
const std::vector<uint64_t> kFandiskTargets = {6000, 2500, 1000, 400};

void fandisk_chain(std::vector<Mesh>* lods, std::vector<SimplifyStats>* stats) {
  const Mesh in = test::load(test::repo_data("cgal_fandisk.off"));
  ASSERT_EQ(in.triangle_count(), 12946u);
  const Status s = simplify_lods(in, SimplifyOptions{}, kFandiskTargets, lods, stats);
  ASSERT_TRUE(s.ok()) << s.message;
}

TEST(GltfLod, FandiskChainRoundTripsAsGltfAndGlb) {
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  ASSERT_NO_FATAL_FAILURE(fandisk_chain(&lods, &stats));
  ASSERT_NO_FATAL_FAILURE(
      expect_targets_met(lods, stats, kFandiskTargets, lod_tolerance(SimplifyOptions{})));
  for (const char* ext : {".gltf", ".glb"}) {
    const std::string dir = test::temp_dir(), path = dir + "/fandisk" + ext;
    const Status s = write_gltf_lods(path, lods);
    ASSERT_TRUE(s.ok()) << s.message;
    expect_lod_file(path, lods);
    // The buffer is embedded (no .bin beside a .gltf) and no temporary is left.
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().filename().string());
    EXPECT_EQ(files, std::vector<std::string>{std::string("fandisk") + ext});
  }
}

TEST(GltfLod, AttributesRoundTrip) {
  const Mesh in = sphere_with_attributes();
  const std::vector<uint64_t> targets = {4000, 1200, 300};
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  const Status s = simplify_lods(in, SimplifyOptions{}, targets, &lods, &stats);
  ASSERT_TRUE(s.ok()) << s.message;
  ASSERT_NO_FATAL_FAILURE(
      expect_targets_met(lods, stats, targets, lod_tolerance(SimplifyOptions{})));
  for (const Mesh& l : lods) ASSERT_TRUE(l.has_normals() && l.has_uvs() && l.has_colors());
  for (const char* ext : {".gltf", ".glb"}) {
    const std::string path = test::temp_dir() + "/sphere" + ext;
    const Status w = write_gltf_lods(path, lods);
    ASSERT_TRUE(w.ok()) << w.message;
    expect_lod_file(path, lods);
  }
}

TEST(GltfLod, OneLevelIsOneNode) {
  const Mesh in = test::load(test::repo_data("cgal_fandisk.off"));
  std::vector<Mesh> lods;
  ASSERT_TRUE(simplify_lods(in, SimplifyOptions{}, {2000}, &lods, nullptr).ok());
  const std::string path = test::temp_dir() + "/one.glb";
  ASSERT_TRUE(write_gltf_lods(path, lods).ok());
  expect_lod_file(path, lods);
}

// A target above what the octree expresses is not met: the note says why and
// what was reached, and that level is still written as reached.
TEST(GltfLod, UnreachableTargetIsNotedAndWrittenAsReached) {
  const Mesh in = test::load(test::repo_data("cgal_fandisk.off"));
  const std::vector<uint64_t> targets = {30000, 1000};
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  ASSERT_TRUE(simplify_lods(in, SimplifyOptions{}, targets, &lods, &stats).ok());
  ASSERT_EQ(stats.size(), 2u);
  EXPECT_FALSE(stats[0].target_met);
  EXPECT_LE(lods[0].triangle_count(), in.triangle_count());
  const std::string& note = stats[0].target_note;
  EXPECT_NE(note.find("target of 30000 triangles not reachable within 1%"), std::string::npos)
      << note;
  EXPECT_NE(note.find("closest is " + std::to_string(lods[0].triangle_count()) + " triangles"),
            std::string::npos)
      << note;
  EXPECT_NE(note.find("its finest cut"), std::string::npos) << note;
  EXPECT_TRUE(stats[1].target_met) << stats[1].target_note;
  EXPECT_LE(std::abs(double(lods[1].triangle_count()) - 1000.0),
            lod_tolerance(SimplifyOptions{}) * 1000.0);
  const std::string path = test::temp_dir() + "/unreachable.gltf";
  ASSERT_TRUE(write_gltf_lods(path, lods).ok());
  expect_lod_file(path, lods);
}

TEST(GltfLod, BadRequestsWriteNothing) {
  const std::string dir = test::temp_dir();
  Status s = write_gltf_lods(dir + "/none.glb", {});
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument) << s.message;
  s = write_gltf_lods(dir + "/lods.ply", {test::plane_grid(4)});
  EXPECT_EQ(s.code, StatusCode::kUnsupported) << s.message;
  EXPECT_NE(s.message.find("lods.ply"), std::string::npos) << s.message;
  s = write_gltf_lods(dir + "/no/such/dir/lods.glb", {test::plane_grid(4)});
  EXPECT_EQ(s.code, StatusCode::kIoError) << s.message;
  // A level that kept no triangle has no valid glTF form.
  s = write_gltf_lods(dir + "/empty.glb", {test::plane_grid(4), Mesh{}});
  EXPECT_EQ(s.code, StatusCode::kInvalidArgument) << s.message;
  EXPECT_NE(s.message.find("level 1 has no triangles"), std::string::npos) << s.message;
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(GltfLodCli, EmptyLevelIsOneErrorAndNoFile) {
  const std::string dir = test::temp_dir();
  std::string log;
  const int rc = test::run_tool("simplify \"" + test::repo_data("cgal_fandisk.off") + "\" \"" +
                                    dir + "/x.glb\" --lods 30000,4 -q",
                                &log);
  EXPECT_EQ(rc, 1) << log;
  EXPECT_NE(log.find("x.glb: level 1 has no triangles"), std::string::npos) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  EXPECT_TRUE(fs::is_empty(dir));
}

// ---------------------------------------------------------------- CLI

TEST(GltfLodCli, SimplifyLodsWritesOneFileWithEveryLevel) {
  const std::string dir = test::temp_dir();
  const std::string out = dir + "/fandisk.glb", stats_path = dir + "/fandisk.json";
  std::string log;
  const int rc = test::run_tool("simplify \"" + test::repo_data("cgal_fandisk.off") + "\" \"" +
                                    out + "\" --lods 4 -q --stats \"" + stats_path + "\"",
                                &log);
  ASSERT_EQ(rc, 0) << log;
  tinygltf::Model model;
  std::string problem;
  ASSERT_TRUE(load_gltf(out, &model, &problem)) << problem;
  ASSERT_EQ(model.nodes.size(), 4u);
  const auto ext = model.nodes[0].extensions.find("MSFT_lod");
  ASSERT_TRUE(ext != model.nodes[0].extensions.end()) << "the finest node has no MSFT_lod";
  ASSERT_EQ(ext->second.Get("ids").ArrayLen(), 3u);

  // --lods 4 halves the input's count four times; the stats name each
  // level's target and the file holds what they report.
  std::ifstream f(stats_path);
  const auto j = nlohmann::json::parse(f);
  ASSERT_EQ(j["levels"].size(), 4u);
  uint64_t target = 12946;
  for (size_t i = 0; i < 4; ++i) {
    SCOPED_TRACE("level " + std::to_string(i));
    const auto& level = j["levels"][i];
    target /= 2;
    EXPECT_EQ(level["target_triangles"], target);
    EXPECT_EQ(level["target_met"], true);
    const uint64_t triangles = level["triangles"];
    EXPECT_LE(std::abs(double(triangles) - double(target)),
              lod_tolerance(SimplifyOptions{}) * double(target));
    const tinygltf::Node& node = model.nodes[i];
    ASSERT_GE(node.mesh, 0);
    ASSERT_LT(size_t(node.mesh), model.meshes.size());
    const tinygltf::Primitive& prim = model.meshes[size_t(node.mesh)].primitives.at(0);
    EXPECT_EQ(model.accessors.at(size_t(prim.indices)).count, 3 * triangles);
    EXPECT_EQ(model.accessors.at(size_t(prim.attributes.at("POSITION"))).count,
              uint64_t(level["vertices"]));
  }
  expect_bounds_match(model);
  // quadcell's own reader, like any viewer without MSFT_lod, sees the finest level.
  EXPECT_EQ(test::load(out).triangle_count(), uint64_t(j["levels"][0]["triangles"]));
}

// ---------------------------------------------------------------- validator

// The Khronos validator: node (found by CMake) running tests/gltf_validate.mjs
// with the gltf-validator package that ./run installs in the build tree.
struct Validator {
  std::string node, script, modules;
  std::string missing;  // why it cannot run, or empty
};

Validator find_validator() {
  Validator v;
  v.node = QUADCELL_NODE;
  v.script = QUADCELL_GLTF_VALIDATE_SCRIPT;
  if (v.node.empty() || !fs::exists(v.node)) {
    v.missing = "node was not found when CMake configured (install nodejs; ./run does)";
    return v;
  }
  // Candidate folders, ':'-separated: this build tree's, then the release build's.
  std::stringstream dirs(QUADCELL_NODE_MODULES_DIRS);
  std::string d;
  while (std::getline(dirs, d, ':'))
    if (!d.empty() && fs::exists(d + "/gltf-validator/package.json")) {
      v.modules = d;
      return v;
    }
  v.missing = std::string("the npm package gltf-validator is not installed in any of ") +
              QUADCELL_NODE_MODULES_DIRS + " (./run installs it)";
  return v;
}

// Runs the validator on `path`: its exit code, and its report in `report`.
int validate(const Validator& v, const std::string& path, std::string* report) {
  const std::string cmd =
      "\"" + v.node + "\" \"" + v.script + "\" \"" + v.modules + "\" \"" + path + "\" 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buf;
  report->clear();
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) report->append(buf.data(), n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

void expect_valid(const Validator& v, const std::string& path) {
  std::string report;
  const int rc = validate(v, path, &report);
  EXPECT_EQ(rc, 0) << report;
  EXPECT_NE(report.find(": 0 errors,"), std::string::npos) << report;
}

TEST(GltfLodValidator, WrittenFilesHaveNoErrors) {
  const Validator v = find_validator();
  if (!v.missing.empty()) GTEST_SKIP() << "Khronos glTF validator not available: " << v.missing;
  std::vector<Mesh> fandisk;
  std::vector<SimplifyStats> stats;
  ASSERT_NO_FATAL_FAILURE(fandisk_chain(&fandisk, &stats));
  std::vector<Mesh> sphere;
  ASSERT_TRUE(simplify_lods(sphere_with_attributes(), SimplifyOptions{}, {4000, 1200, 300}, &sphere,
                            nullptr)
                  .ok());
  const std::string dir = test::temp_dir();
  for (const char* ext : {".gltf", ".glb"}) {
    for (const auto& [name, lods] :
         {std::pair{"fandisk", &fandisk}, std::pair{"sphere", &sphere}}) {
      const std::string path = dir + "/" + name + ext;
      ASSERT_TRUE(write_gltf_lods(path, *lods).ok());
      expect_valid(v, path);
    }
  }
}

// The harness reports errors: a file whose accessor claims one more element
// than its buffer view holds fails validation.
TEST(GltfLodValidator, BrokenFileFails) {
  const Validator v = find_validator();
  if (!v.missing.empty()) GTEST_SKIP() << "Khronos glTF validator not available: " << v.missing;
  const std::string dir = test::temp_dir(), good = dir + "/good.gltf", bad = dir + "/bad.gltf";
  ASSERT_TRUE(write_gltf_lods(good, {test::plane_grid(4), test::plane_grid(2)}).ok());
  expect_valid(v, good);
  auto j = nlohmann::json::parse(test::slurp(good));
  j["accessors"][0]["count"] = j["accessors"][0]["count"].get<int>() + 1;
  test::spit(bad, j.dump());
  std::string report;
  EXPECT_EQ(validate(v, bad, &report), 1) << report;
  EXPECT_EQ(report.find(": 0 errors,"), std::string::npos) << report;
}

}  // namespace
}  // namespace qc
