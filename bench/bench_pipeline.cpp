// End to end: quadcell's CPU pipeline against meshoptimizer's clustering
// simplifier (meshopt_simplifySloppy) on the same generated mesh, at the same
// target (1% of the input triangles), in one binary, so the ratio of their
// items_per_second comes from one run. Also the generator and mesh_info, the
// tools every other benchmark and test stands on.
//
// items_processed is always input triangles, so items_per_second is input
// throughput. Each benchmark checks its last output once, after timing.
#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "bench_common.h"

namespace qc::bench {
namespace {

// The generator itself: a fresh mesh per iteration (not the cache).
void BM_generate(benchmark::State& state) {
  GenerateOptions options;
  options.target_triangles = uint64_t(state.range(0));
  Mesh mesh;
  for (auto _ : state) {
    mesh = Mesh();
    const Status s = generate_mesh(options, &mesh);
    if (!s.ok()) {
      state.SkipWithError(s.message.c_str());
      break;
    }
    benchmark::DoNotOptimize(mesh.indices.data());
  }
  if (state.error_occurred()) return;
  const double miss = double(mesh.triangle_count()) / double(options.target_triangles) - 1.0;
  if (std::fabs(miss) > 0.1) state.SkipWithError("generated count is not within 10% of the target");
  state.SetItemsProcessed(int64_t(mesh.triangle_count()) * state.iterations());
  state.counters["triangles"] = double(mesh.triangle_count());
  state.counters["vertices"] = double(mesh.vertex_count());
}
BENCHMARK(BM_generate)->Arg(kSmall)->Arg(kLarge)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_mesh_info(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  MeshInfo info;
  for (auto _ : state) {
    info = mesh_info(*mesh);
    benchmark::DoNotOptimize(info);
  }
  // The generated blob is closed, manifold and connected.
  if (info.boundary_edges != 0 || info.non_manifold_edges != 0 || info.components != 1)
    state.SkipWithError("mesh_info: the generated blob should be closed and connected");
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
}
BENCHMARK(BM_mesh_info)->Arg(kSmall)->Arg(kLarge)->Unit(benchmark::kMillisecond)->UseRealTime();

// quadcell end to end on the CPU backend: bounds, the grid search for the
// target, every stage, and the output mesh (no file I/O).
void BM_simplify_cpu(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  SimplifyOptions options;
  options.target_triangles = target_triangles(*mesh);
  options.backend = Backend::kCpu;
  options.threads =
      1;  // the single-threaded reference the peers and other backends are compared with
  Mesh output;
  SimplifyStats stats;
  for (auto _ : state) {
    const Status s = simplify(*mesh, options, &output, &stats);
    if (!s.ok()) {
      state.SkipWithError(("simplify: " + s.message).c_str());
      break;
    }
    benchmark::DoNotOptimize(output.indices.data());
  }
  if (state.error_occurred()) return;
  const double target = double(options.target_triangles);
  const double out = double(output.triangle_count());
  if (out == 0.0 || std::fabs(out / target - 1.0) > options.target_tolerance)
    state.SkipWithError("simplify: output is not within the target tolerance");
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
  state.counters["output_triangles"] = out;
  state.counters["target_triangles"] = target;
  state.counters["grid_searches"] = double(stats.grid_searches);
  state.counters["grid"] = double(std::max({stats.grid[0], stats.grid[1], stats.grid[2]}));
}
BENCHMARK(BM_simplify_cpu)->Arg(kSmall)->Arg(kLarge)->Unit(benchmark::kMillisecond)->UseRealTime();

// meshoptimizer's clustering simplifier at the same target index count on the
// same mesh. Its target_error of 1 (the whole mesh extent) leaves the count
// alone to decide the grid. It writes indices into the original vertex
// buffer; quadcell also builds a compact vertex buffer, so this is the
// cheaper contract.
void BM_meshopt_sloppy(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  const size_t target_indices = 3 * size_t(target_triangles(*mesh));
  std::vector<unsigned int> destination(mesh->indices.size());
  size_t result = 0;
  float error = 0.0f;
  for (auto _ : state) {
    result = meshopt_simplifySloppy(destination.data(), mesh->indices.data(), mesh->indices.size(),
                                    mesh->positions.data(), mesh->vertex_count(), 3 * sizeof(float),
                                    target_indices, 1.0f, &error);
    benchmark::DoNotOptimize(destination.data());
  }
  if (result == 0) state.SkipWithError("meshopt_simplifySloppy returned no triangles");
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
  state.counters["output_triangles"] = double(result / 3);
  state.counters["target_triangles"] = double(target_indices / 3);
  state.counters["result_error"] = double(error);
}
BENCHMARK(BM_meshopt_sloppy)
    ->Arg(kSmall)
    ->Arg(kLarge)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace qc::bench
