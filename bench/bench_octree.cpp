// The octree: one build serving a chain of LODs, against the same chain made
// by separate runs (uniform grid and octree), so "N levels cost far less
// than N runs" is a ratio from one binary. items_processed is input
// triangles per chain.
#include <cmath>
#include <string>
#include <vector>

#include "bench_common.h"

namespace qc::bench {
namespace {

// Eight levels, each half the triangles of the one before, from 1/4 of the input.
std::vector<uint64_t> chain(const Mesh& m) {
  std::vector<uint64_t> t;
  uint64_t n = m.triangle_count() / 4;
  for (int i = 0; i < 8; ++i, n /= 2) t.push_back(n);
  return t;
}

void check_chain(benchmark::State& state, const std::vector<uint64_t>& targets,
                 const std::vector<Mesh>& lods, double tolerance) {
  for (size_t i = 0; i < lods.size(); ++i) {
    const double got = double(lods[i].triangle_count()), want = double(targets[i]);
    if (std::fabs(got / want - 1.0) > tolerance) {
      state.SkipWithError("a level missed its target");
      return;
    }
  }
}

// A level may miss 1% only where the octree cannot express the count: it
// must then say so (target_met false, a note naming the closest count).
void check_chain_stats(benchmark::State& state, const std::vector<uint64_t>& targets,
                       const std::vector<Mesh>& lods, const std::vector<SimplifyStats>& stats) {
  int missed = 0;
  for (size_t i = 0; i < lods.size(); ++i) {
    const double got = double(lods[i].triangle_count()), want = double(targets[i]);
    if (std::fabs(got / want - 1.0) <= 0.01) continue;
    if (stats[i].target_met || stats[i].target_note.find("closest") == std::string::npos) {
      state.SkipWithError("a level missed its target without saying so");
      return;
    }
    ++missed;
  }
  state.counters["levels_not_expressible"] = missed;
}

// One octree build, eight cuts.
void BM_lod_chain_octree(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  const auto targets = chain(*mesh);
  std::vector<Mesh> lods;
  std::vector<SimplifyStats> stats;
  for (auto _ : state) {
    const Status s = simplify_lods(*mesh, SimplifyOptions{}, targets, &lods, &stats);
    if (!s.ok()) {
      state.SkipWithError(s.message.c_str());
      return;
    }
  }
  check_chain_stats(state, targets, lods, stats);
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
  state.counters["levels"] = double(lods.size());
}
BENCHMARK(BM_lod_chain_octree)
    ->Arg(kSmall)
    ->Arg(kLarge)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The same chain as eight separate simplify() calls (octree: threshold cuts,
// octree_refine 0, as the chain's levels are).
void separate_runs(benchmark::State& state, bool octree) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  const auto targets = chain(*mesh);
  std::vector<Mesh> lods(targets.size());
  for (auto _ : state) {
    for (size_t i = 0; i < targets.size(); ++i) {
      SimplifyOptions o;
      o.octree = octree;
      o.octree_refine = 0;
      o.target_triangles = targets[i];
      const Status s = simplify(*mesh, o, &lods[i], nullptr);
      if (!s.ok()) {
        state.SkipWithError(s.message.c_str());
        return;
      }
    }
  }
  check_chain(state, targets, lods, octree ? 0.01 : 0.05);
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
}
void BM_lod_chain_separate_uniform(benchmark::State& state) { separate_runs(state, false); }
void BM_lod_chain_separate_octree(benchmark::State& state) { separate_runs(state, true); }
BENCHMARK(BM_lod_chain_separate_uniform)
    ->Arg(kSmall)
    ->Arg(kLarge)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_lod_chain_separate_octree)->Arg(kSmall)->Unit(benchmark::kMillisecond)->UseRealTime();

// One adaptive octree simplification at 1%: Arg 2 = 1 the default
// (aligned frames, threshold search, measured refinement), 0 the threshold
// cut alone (octree_refine 0).
void BM_simplify_octree(benchmark::State& state) {
  const Mesh* mesh = input(state);
  if (!mesh) return;
  SimplifyOptions o;
  o.octree = true;
  if (state.range(1) == 0) o.octree_refine = 0;
  o.target_triangles = target_triangles(*mesh);
  Mesh out;
  SimplifyStats stats;
  for (auto _ : state) {
    const Status s = simplify(*mesh, o, &out, &stats);
    if (!s.ok()) {
      state.SkipWithError(s.message.c_str());
      return;
    }
  }
  state.SetItemsProcessed(int64_t(mesh->triangle_count()) * state.iterations());
  state.counters["output_triangles"] = double(out.triangle_count());
  state.counters["octree_MB"] = double(stats.octree.bytes) / 1e6;
  state.counters["cut_searches"] = double(stats.grid_searches);
  state.counters["measurements"] = double(stats.octree.refine_measurements);
}
BENCHMARK(BM_simplify_octree)
    ->Args({kSmall, 0})
    ->Args({kSmall, 1})
    ->Args({kLarge, 0})
    ->Args({kLarge, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace qc::bench
