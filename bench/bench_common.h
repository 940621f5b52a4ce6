// Shared by the benchmark files: the generated input meshes, made once per
// process and kept, so no benchmark times (or repeats) their generation.
#pragma once

#include <benchmark/benchmark.h>
#include <quadcell/quadcell.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>

namespace qc::bench {

// Input sizes, in triangles. 10M is the headline size; 1M runs quickly.
constexpr int64_t kSmall = 1000000;
constexpr int64_t kLarge = 10000000;

// The generated blob with about `triangles` triangles (seed 1), or null with
// `*error` set. Benchmarks run one at a time, so no lock is needed.
inline const Mesh* blob(int64_t triangles, std::string* error) {
  static std::map<int64_t, std::unique_ptr<Mesh>> cache;
  auto& slot = cache[triangles];
  if (!slot) {
    auto mesh = std::make_unique<Mesh>();
    GenerateOptions options;
    options.target_triangles = uint64_t(triangles);
    options.seed = 1;
    const Status s = generate_mesh(options, mesh.get());
    if (!s.ok()) {
      *error = "generate_mesh: " + s.message;
      cache.erase(triangles);
      return nullptr;
    }
    slot = std::move(mesh);
  }
  return slot.get();
}

// The mesh for state.range(0), or null after SkipWithError.
inline const Mesh* input(benchmark::State& state) {
  std::string error;
  const Mesh* mesh = blob(state.range(0), &error);
  if (!mesh) state.SkipWithError(error.c_str());
  return mesh;
}

// The output size every simplifier is asked for: 1% of the input.
inline uint64_t target_triangles(const Mesh& mesh) { return mesh.triangle_count() / 100; }

}  // namespace qc::bench
