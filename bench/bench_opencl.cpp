// The OpenCL backend (on this machine PoCL's CPU device), next to the CPU
// reference in the same binary: end to end (BM_simplify_opencl against
// BM_simplify_cpu, both at the 1% target), and each stage alone
// (BM_<stage>/opencl against BM_<stage>/cpu in bench_stages.cpp) at the grid the
// search settles on. A stage's time is wall time including transfers; the
// `kernel_ms` counter is the kernels' own time from profiling events, per
// iteration. Each benchmark checks its output against the reference once.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "bench_common.h"
#include "core/grid.h"
#include "cpu/stages.h"
#include "reference_stages.h"

#ifdef QUADCELL_HAVE_OPENCL
#include "opencl/cl_runtime.h"
#include "opencl/opencl_backend.h"

namespace qc::bench {
namespace {

void BM_simplify_opencl(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  SimplifyOptions options;
  options.target_triangles = target_triangles(*mesh);
  options.backend = Backend::kOpenCL;
  Mesh output;
  SimplifyStats stats;
  // Warm: the process-wide runtime (context, programs) is made once.
  if (Status s = simplify(*mesh, options, &output, &stats); !s.ok()) {
    state.SkipWithError(("simplify: " + s.message).c_str());
    return;
  }
  std::map<std::string, double> stage_s;
  for (auto _ : state) {
    const Status s = simplify(*mesh, options, &output, &stats);
    if (!s.ok()) {
      state.SkipWithError(("simplify: " + s.message).c_str());
      break;
    }
    for (const auto& st : stats.stage_times) stage_s[st.stage] += st.seconds;
    benchmark::DoNotOptimize(output.indices.data());
  }
  if (state.error_occurred()) return;
  SimplifyOptions ref_options = options;
  ref_options.backend = Backend::kCpu;
  Mesh ref;
  if (!simplify(*mesh, ref_options, &ref, nullptr).ok() || ref.indices != output.indices ||
      ref.positions != output.positions)
    state.SkipWithError("simplify: OpenCL output differs from the CPU reference");
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
  state.counters["output_triangles"] = double(output.triangle_count());
  state.counters["grid_searches"] = double(stats.grid_searches);
  for (const auto& [name, s] : stage_s)
    state.counters[name + "_ms"] = 1e3 * s / double(state.iterations());
}
BENCHMARK(BM_simplify_opencl)
    ->Arg(kSmall)
    ->Arg(kLarge)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Stage inputs at the grid of the 1% target, made once per size on the CPU.
struct StageInput : ReferenceStages {
  std::unique_ptr<ocl::OpenClBackend> backend;
};

StageInput* stage_input(benchmark::State& state) {
  static std::map<int64_t, std::unique_ptr<StageInput>> cache;
  auto& slot = cache[state.range(0)];
  if (!slot) {
    slot = std::make_unique<StageInput>();
    StageInput& in = *slot;
    if (build_reference_stages(state.range(0), &in)) {
      Status bs;
      in.backend = ocl::create_backend(ocl::BackendConfig{}, &bs);
      if (!in.backend) in.error = "opencl backend: " + bs.message;
    }
  }
  if (!slot->error.empty()) {
    state.SkipWithError(slot->error.c_str());
    return nullptr;
  }
  return slot.get();
}

// Times `body` per iteration; the kernel time comes from the backend's profile.
template <typename Body>
void time_stage(benchmark::State& state, StageInput& in, const char* stage, Body&& body,
                bool (*check)(const StageInput&, bool)) {
  bool ok = body();  // warm: first-launch specialisation and first-touch of buffers
  in.backend->reset_profile();
  for (auto _ : state) ok = ok && body();
  double kernel = 0;
  for (const auto& [name, s] : in.backend->kernel_seconds())
    if (name == stage) kernel = s;
  if (!ok || !check(in, ok))
    state.SkipWithError((std::string(stage) + ": failed or differs from the reference").c_str());
  state.SetItemsProcessed(int64_t(in.view.triangle_count) * state.iterations());
  state.counters["kernel_ms"] = 1e3 * kernel / double(std::max<int64_t>(1, state.iterations()));
  state.counters["cells"] = double(in.cells.cell_count());
}

void BM_bin_vertices_opencl(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  time_stage(
      state, *in, "bin_vertices",
      [&] {
        return in->backend->bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &cells)
            .ok();
      },
      [](const StageInput& i, bool) {
        return cells.keys == i.cells.keys && cells.vertex_cell == i.cells.vertex_cell;
      });
}

void BM_accumulate_quadrics_opencl(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  cells = in->cells;
  // The resident vertex -> cell map, as the driver leaves it.
  in->backend->bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &cells);
  time_stage(
      state, *in, "accumulate_quadrics",
      [&] {
        cells.quadrics.assign(cells.cell_count(), QcCellQuadric{});
        uint64_t zero = 0;
        TriangleRanges triangles(in->view);
        return in->backend->accumulate_quadrics(triangles, in->grid, &cells, &zero, nullptr).ok();
      },
      [](const StageInput& i, bool) {
        return std::equal(cells.quadrics.begin(), cells.quadrics.end(), i.cells.quadrics.begin(),
                          [](const auto& a, const auto& b) {
                            return std::equal(a.q, a.q + QC_QUADRIC_TERMS, b.q);
                          });
      });
}

void BM_solve_representatives_opencl(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  cells = in->cells;
  in->backend->bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &cells);
  cells.quadrics = in->cells.quadrics;
  time_stage(
      state, *in, "solve_representatives",
      [&] {
        return in->backend
            ->solve_representatives(in->view, in->grid, Representative::kQuadric, &cells)
            .ok();
      },
      [](const StageInput& i, bool) { return cells.representatives == i.cells.representatives; });
}

void BM_remap_filter_triangles_opencl(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CellTable cells;
  static TriangleCells tris;
  cells = in->cells;
  in->backend->bin_vertices(in->view, in->bounds.referenced.data(), in->grid, &cells);
  time_stage(
      state, *in, "remap_filter_triangles",
      [&] {
        tris.cells.clear();
        tris.dropped_degenerate = 0;
        TriangleRanges triangles(in->view);
        return in->backend->remap_filter_triangles(triangles, cells, &tris).ok();
      },
      [](const StageInput& i, bool) { return tris.cells == i.triangles.cells; });
}

void BM_dedupe_compact_opencl(benchmark::State& state) {
  StageInput* in = stage_input(state);
  if (!in) return;
  static CompactMesh compact;
  const uint64_t small_before = in->backend->small_work_calls();
  time_stage(
      state, *in, "dedupe_compact",
      [&] {
        return in->backend->dedupe_compact(in->triangles, in->cells.cell_count(), false, &compact)
            .ok();
      },
      [](const StageInput& i, bool) { return compact.indices == i.compact.indices; });
  // 1 when the dedupes ran on the small-work device (PoCL's basic), else 0.
  state.counters["on_small_work_device"] = in->backend->small_work_calls() > small_before ? 1 : 0;
}

// The floor under any stage on this device: one kernel that does nothing
// (two work-groups, as the owned dedupe insert runs) and a blocking map of
// a small host-visible buffer, the least a stage that returns data costs.
// Arg: microseconds the device sits idle before each round trip, untimed (0:
// back to back; in the pipeline the device idles while the host works). On
// PoCL this is a worker wake-up and a host wake-up; set against the
// reference's dedupe at 1M (about 70 us), it says what a small stage can win.
void BM_opencl_round_trip(benchmark::State& state) {
  ocl::Runtime* rt = nullptr;
  if (Status s = ocl::Runtime::shared("", &rt); !s.ok()) {
    state.SkipWithError(s.message.c_str());
    return;
  }
  ocl::Program program;
  if (Status s = rt->build("round_trip.cl", R"(__kernel void touch(__global uint* a) {
                                                 if (get_global_id(0) == 0) a[0] += 1;
                                               })",
                           &program);
      !s.ok()) {
    state.SkipWithError(s.message.c_str());
    return;
  }
  cl_int err = CL_SUCCESS;
  ocl::Kernel kernel(clCreateKernel(program.get(), "touch", &err));
  ocl::Mem buffer(
      clCreateBuffer(rt->context(), CL_MEM_READ_WRITE | CL_MEM_ALLOC_HOST_PTR, 64, nullptr, &err));
  cl_mem arg = buffer.get();
  if (!kernel || !buffer || clSetKernelArg(kernel.get(), 0, sizeof arg, &arg) != CL_SUCCESS) {
    state.SkipWithError("round trip: kernel or buffer not made");
    return;
  }
  std::lock_guard<std::mutex> lock(rt->mutex());
  const auto idle = std::chrono::microseconds(state.range(0));
  for (auto _ : state) {
    if (idle.count() > 0) {
      state.PauseTiming();
      std::this_thread::sleep_for(idle);
      state.ResumeTiming();
    }
    const size_t global = 2, local = 1;
    err = clEnqueueNDRangeKernel(rt->queue(), kernel.get(), 1, nullptr, &global, &local, 0, nullptr,
                                 nullptr);
    void* mapped = err == CL_SUCCESS
                       ? clEnqueueMapBuffer(rt->queue(), buffer.get(), CL_TRUE, CL_MAP_READ, 0, 64,
                                            0, nullptr, nullptr, &err)
                       : nullptr;
    if (!mapped || clEnqueueUnmapMemObject(rt->queue(), buffer.get(), mapped, 0, nullptr,
                                           nullptr) != CL_SUCCESS) {
      state.SkipWithError("round trip: enqueue or map failed");
      break;
    }
  }
  clFinish(rt->queue());
}
BENCHMARK(BM_opencl_round_trip)->Arg(0)->Arg(1000)->Unit(benchmark::kMicrosecond)->UseRealTime();

#define QC_STAGE_BENCH(f, name) \
  BENCHMARK(f)->Name(name)->Arg(kSmall)->Arg(kLarge)->Unit(benchmark::kMillisecond)->UseRealTime()
QC_STAGE_BENCH(BM_bin_vertices_opencl, "BM_bin_vertices/opencl");
QC_STAGE_BENCH(BM_accumulate_quadrics_opencl, "BM_accumulate_quadrics/opencl");
QC_STAGE_BENCH(BM_solve_representatives_opencl, "BM_solve_representatives/opencl");
QC_STAGE_BENCH(BM_remap_filter_triangles_opencl, "BM_remap_filter_triangles/opencl");
QC_STAGE_BENCH(BM_dedupe_compact_opencl, "BM_dedupe_compact/opencl");

}  // namespace
}  // namespace qc::bench
#endif  // QUADCELL_HAVE_OPENCL
