// The Vulkan backend (on this machine lavapipe, Vulkan on the CPU), next to
// the CPU reference in the same binary: end to end (BM_simplify_vulkan
// against BM_simplify_cpu, both at the 1% target, with each stage's wall time
// and the runtime's start-up cost as counters), and each stage alone
// (BM_<stage>/vulkan against BM_<stage>/cpu in bench_stages.cpp) at the grid
// the search settles on. A stage's benchmark time is wall time including
// transfers; `gpu_ms` is the GPU's own time from timestamp queries and
// `transfer_ms` the host's copies into and out of the mapped buffers, per
// iteration. Each benchmark checks its output against the reference once.
#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <string>

#include "bench_common.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "reference_stages.h"

#ifdef QUADCELL_HAVE_VULKAN
#include "vulkan/vulkan_backend.h"

namespace qc::bench {
namespace {

void BM_simplify_vulkan(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  SimplifyOptions options;
  options.target_triangles = target_triangles(*mesh);
  options.backend = Backend::kVulkan;
  Mesh output;
  SimplifyStats stats;
  // The first run pays the process-wide runtime (instance, device,
  // pipelines) and lavapipe's JIT at each pipeline's first dispatch.
  const auto t0 = std::chrono::steady_clock::now();
  if (Status s = simplify(*mesh, options, &output, &stats); !s.ok()) {
    state.SkipWithError(("simplify: " + s.message).c_str());
    return;
  }
  const double first_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::map<std::string, double> stage_s;
  double total = 0;
  for (auto _ : state) {
    const Status s = simplify(*mesh, options, &output, &stats);
    if (!s.ok()) {
      state.SkipWithError(("simplify: " + s.message).c_str());
      break;
    }
    for (const auto& st : stats.stage_times) stage_s[st.stage] += st.seconds;
    total += stats.total_seconds;
    benchmark::DoNotOptimize(output.indices.data());
  }
  if (state.error_occurred()) return;
  SimplifyOptions ref_options = options;
  ref_options.backend = Backend::kCpu;
  Mesh ref;
  if (!simplify(*mesh, ref_options, &ref, nullptr).ok() || ref.indices != output.indices ||
      ref.positions != output.positions)
    state.SkipWithError("simplify: Vulkan output differs from the CPU reference");
  Status bs;
  auto backend = vk::create_backend("", &bs);  // the same process-wide runtime
  if (backend) {
    const vk::Startup su = backend->startup();
    state.counters["startup_instance_ms"] = 1e3 * su.instance;
    state.counters["startup_device_ms"] = 1e3 * su.device;
    state.counters["startup_pipelines_ms"] = 1e3 * su.pipelines;
    state.counters["pipeline_cache_hit"] = su.pipeline_cache_loaded ? 1 : 0;
  }
  const double n = double(state.iterations());
  state.counters["first_run_ms"] = 1e3 * first_s;
  state.counters["total_ms"] = 1e3 * total / n;
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
  state.counters["output_triangles"] = double(output.triangle_count());
  state.counters["grid_searches"] = double(stats.grid_searches);
  for (const auto& [name, s] : stage_s) state.counters[name + "_ms"] = 1e3 * s / n;
}
BENCHMARK(BM_simplify_vulkan)
    ->Arg(kSmall)
    ->Arg(kLarge)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Stage inputs at the grid of the 1% target, made once per size on the CPU.
struct StageInput : ReferenceStages {
  std::unique_ptr<vk::VulkanBackend> backend;
};

StageInput* stage_input(benchmark::State& state) {
  static std::map<int64_t, std::unique_ptr<StageInput>> cache;
  auto& slot = cache[state.range(0)];
  if (!slot) {
    slot = std::make_unique<StageInput>();
    StageInput& in = *slot;
    if (build_reference_stages(state.range(0), &in)) {
      Status bs;
      in.backend = vk::create_backend("", &bs);
      if (!in.backend) in.error = "vulkan backend: " + bs.message;
    }
  }
  if (!slot->error.empty()) {
    state.SkipWithError(slot->error.c_str());
    return nullptr;
  }
  return slot.get();
}

double stage_seconds(const std::vector<std::pair<std::string, double>>& v, const char* stage) {
  for (const auto& [name, s] : v)
    if (name == stage) return s;
  return 0;
}

// Times `body` per iteration; GPU and transfer times come from the backend.
template <typename Body>
void time_stage(benchmark::State& state, StageInput& in, const char* stage, Body&& body,
                bool (*check)(const StageInput&)) {
  bool ok = body();  // warm: first-dispatch JIT and first touch of buffers
  in.backend->reset_profile();
  for (auto _ : state) ok = ok && body();
  if (!ok || !check(in))
    state.SkipWithError((std::string(stage) + ": failed or differs from the reference").c_str());
  const double n = double(std::max<int64_t>(1, state.iterations()));
  state.SetItemsProcessed(int64_t(in.view.triangle_count) * state.iterations());
  state.counters["gpu_ms"] = 1e3 * stage_seconds(in.backend->gpu_seconds(), stage) / n;
  state.counters["transfer_ms"] = 1e3 * stage_seconds(in.backend->transfer_seconds(), stage) / n;
  state.counters["cells"] = double(in.cells.cell_count());
}

void BM_bin_vertices_vulkan(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  time_stage(
      state, *in, "bin_vertices",
      [&] {
        return in->backend->bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &cells)
            .ok();
      },
      [](const StageInput& i) {
        return cells.keys == i.cells.keys && cells.vertex_cell == i.cells.vertex_cell;
      });
}

void BM_accumulate_quadrics_vulkan(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  cells = in->cells;
  time_stage(
      state, *in, "accumulate_quadrics",
      [&] {
        cells.quadrics.assign(cells.cell_count(), QcCellQuadric{});
        uint64_t zero = 0;
        TriangleRanges triangles(in->view);
        return in->backend->accumulate_quadrics(triangles, in->grid, &cells, &zero, nullptr).ok();
      },
      [](const StageInput& i) {
        return std::equal(cells.quadrics.begin(), cells.quadrics.end(), i.cells.quadrics.begin(),
                          [](const auto& a, const auto& b) {
                            return std::equal(a.q, a.q + QC_QUADRIC_TERMS, b.q);
                          });
      });
}

void BM_solve_representatives_vulkan(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  cells = in->cells;
  time_stage(
      state, *in, "solve_representatives",
      [&] {
        return in->backend
            ->solve_representatives(in->view, in->grid, Representative::kQuadric, &cells)
            .ok();
      },
      [](const StageInput& i) { return cells.representatives == i.cells.representatives; });
}

void BM_remap_filter_triangles_vulkan(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static TriangleCells tris;
  time_stage(
      state, *in, "remap_filter_triangles",
      [&] {
        tris.cells.clear();
        tris.dropped_degenerate = 0;
        TriangleRanges triangles(in->view);
        return in->backend->remap_filter_triangles(triangles, in->cells, &tris).ok();
      },
      [](const StageInput& i) { return tris.cells == i.triangles.cells; });
}

void BM_dedupe_compact_vulkan(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CompactMesh compact;
  time_stage(
      state, *in, "dedupe_compact",
      [&] {
        return in->backend->dedupe_compact(in->triangles, in->cells.cell_count(), false, &compact)
            .ok();
      },
      [](const StageInput& i) { return compact.indices == i.compact.indices; });
}

#define QC_STAGE_BENCH(f, name) \
  BENCHMARK(f)->Name(name)->Arg(kSmall)->Arg(kLarge)->Unit(benchmark::kMillisecond)->UseRealTime()
QC_STAGE_BENCH(BM_bin_vertices_vulkan, "BM_bin_vertices/vulkan");
QC_STAGE_BENCH(BM_accumulate_quadrics_vulkan, "BM_accumulate_quadrics/vulkan");
QC_STAGE_BENCH(BM_solve_representatives_vulkan, "BM_solve_representatives/vulkan");
QC_STAGE_BENCH(BM_remap_filter_triangles_vulkan, "BM_remap_filter_triangles/vulkan");
QC_STAGE_BENCH(BM_dedupe_compact_vulkan, "BM_dedupe_compact/vulkan");

}  // namespace
}  // namespace qc::bench

#endif  // QUADCELL_HAVE_VULKAN
