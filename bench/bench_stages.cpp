// The CPU reference stages one at a time (host/backends/cpu/stages.h), on the same
// generated meshes and at the grid BM_simplify_cpu's search picks for 1% of
// the input, so the stage times add up to (most of) one end-to-end run.
// Names follow the stages: BM_<stage>/cpu/<input triangles>.
//
// Each stage is timed from the state the driver (host/simplify/simplify.cpp)
// hands it: the earlier stages are run once in setup, and buffers keep their
// capacity between iterations, as they do between the driver's search runs.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <string>

#include "bench_common.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "reference_stages.h"

namespace qc::bench {
namespace {

// Everything the stages consume, built once per input size.
using StageInput = ReferenceStages;

const StageInput* stage_input(benchmark::State& state) {
  static std::map<int64_t, std::unique_ptr<StageInput>> cache;
  auto& slot = cache[state.range(0)];
  if (!slot) {
    slot = std::make_unique<StageInput>();
    StageInput& in = *slot;
    build_reference_stages(state.range(0), &in);
  }
  if (!slot->error.empty()) {
    state.SkipWithError(slot->error.c_str());
    return nullptr;
  }
  return slot.get();
}

void finish(benchmark::State& state, const StageInput& in, bool ok, const char* what) {
  if (!ok) state.SkipWithError(what);
  state.SetItemsProcessed(int64_t(in.view.triangle_count) * state.iterations());
  state.counters["cells"] = double(in.cells.cell_count());
  state.counters["grid"] = double(in.grid.resolution);
}

// threads: 1 (the reference) or 0 (every core, as the OpenCL and Vulkan
// paths run it: the bounds pass is host work on every backend).
void BM_compute_bounds(benchmark::State& state, unsigned threads) {
  const StageInput* in = stage_input(state);
  if (!in) return;
  MeshBounds bounds;
  for (auto _ : state) {
    bounds = compute_bounds(in->view, Weight::kArea, threads);
    benchmark::DoNotOptimize(bounds.box);
  }
  finish(state, *in, bounds.referenced_vertices == in->view.vertex_count,
         "compute_bounds: every generated vertex is referenced");
}

void BM_bin_vertices(benchmark::State& state) {
  const StageInput* in = stage_input(state);
  if (!in) return;
  CellTable cells;
  for (auto _ : state) {
    cpu::bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &cells);
    benchmark::DoNotOptimize(cells.keys.data());
  }
  finish(state, *in, cells.keys == in->cells.keys, "bin_vertices: cells differ from setup's");
}

void BM_accumulate_quadrics(benchmark::State& state) {
  const StageInput* in = stage_input(state);
  if (!in) return;
  CellTable cells = in->cells;
  uint64_t zero_area = 0;
  for (auto _ : state) {
    cells.quadrics.assign(cells.cell_count(), QcCellQuadric{});
    zero_area = cpu::accumulate_quadrics(in->view, 0, in->view.triangle_count, in->grid, &cells);
    benchmark::DoNotOptimize(cells.quadrics.data());
  }
  const bool same = std::equal(
      cells.quadrics.begin(), cells.quadrics.end(), in->cells.quadrics.begin(),
      [](const auto& a, const auto& b) { return std::equal(a.q, a.q + QC_QUADRIC_TERMS, b.q); });
  finish(state, *in, same && zero_area == 0,
         "accumulate_quadrics: sums differ from setup's, or zero-area triangles");
}

void BM_solve_representatives(benchmark::State& state) {
  const StageInput* in = stage_input(state);
  if (!in) return;
  CellTable cells = in->cells;
  for (auto _ : state) {
    cpu::solve_representatives(in->view, in->grid, Representative::kQuadric, &cells);
    benchmark::DoNotOptimize(cells.representatives.data());
  }
  finish(state, *in, cells.representatives == in->cells.representatives,
         "solve_representatives: positions differ from setup's");
}

void BM_remap_filter_triangles(benchmark::State& state) {
  const StageInput* in = stage_input(state);
  if (!in) return;
  TriangleCells triangles;
  for (auto _ : state) {
    triangles.cells.clear();
    triangles.dropped_degenerate = 0;
    cpu::remap_filter_triangles(in->view, 0, in->view.triangle_count, in->cells, &triangles);
    benchmark::DoNotOptimize(triangles.cells.data());
  }
  finish(state, *in, !triangles.cells.empty() && triangles.cells == in->triangles.cells,
         "remap_filter_triangles: no survivors, or not setup's");
}

void BM_dedupe_compact(benchmark::State& state) {
  const StageInput* in = stage_input(state);
  if (!in) return;
  CompactMesh compact;
  for (auto _ : state) {
    compact = CompactMesh();
    cpu::dedupe_compact(in->triangles, in->cells.cell_count(), false, &compact);
    benchmark::DoNotOptimize(compact.indices.data());
  }
  const double out = double(compact.indices.size() / 3);
  const double target = double(target_triangles(*in->mesh));
  finish(state, *in, std::fabs(out / target - 1.0) <= 0.05,
         "dedupe_compact: output not within 5% of the target");
  state.counters["output_triangles"] = out;
}

void stage_sizes(benchmark::internal::Benchmark* b) {
  b->Arg(kSmall)->Arg(kLarge)->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK_CAPTURE(BM_compute_bounds, cpu, 1u)->Name("BM_compute_bounds/cpu")->Apply(stage_sizes);
BENCHMARK_CAPTURE(BM_compute_bounds, all_cores, 0u)
    ->Name("BM_compute_bounds/all_cores")
    ->Apply(stage_sizes);
BENCHMARK(BM_bin_vertices)->Name("BM_bin_vertices/cpu")->Apply(stage_sizes);
BENCHMARK(BM_accumulate_quadrics)->Name("BM_accumulate_quadrics/cpu")->Apply(stage_sizes);
BENCHMARK(BM_solve_representatives)->Name("BM_solve_representatives/cpu")->Apply(stage_sizes);
BENCHMARK(BM_remap_filter_triangles)->Name("BM_remap_filter_triangles/cpu")->Apply(stage_sizes);
BENCHMARK(BM_dedupe_compact)->Name("BM_dedupe_compact/cpu")->Apply(stage_sizes);

}  // namespace
}  // namespace qc::bench
