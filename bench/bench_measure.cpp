// Error measurement (host/measure): the two-sided Metro-style distance between
// the generated 1M-triangle blob and its 1% simplification, as
// `quadcell simplify --measure` and `quadcell measure` run it, and the
// Embree scene build it stands on.
//
// items_processed is input triangles (the suite's convention); the number
// that matters here is the `samples_per_s` counter: closest-point samples,
// both directions, per second of wall time (scene builds excluded: they
// are timed by BM_measure_scene).
#include <quadcell/measure.h>

#include <cmath>
#include <map>
#include <memory>

#include "bench_common.h"
#include "measure/embree_scene.h"
#include "measure/sample_plan.h"

namespace qc::bench {
namespace {

// The 1% simplification of blob(triangles), made once.
const Mesh* simplified(const Mesh& input, int64_t triangles) {
  static std::map<int64_t, std::unique_ptr<Mesh>> cache;
  auto& slot = cache[triangles];
  if (!slot) {
    slot = std::make_unique<Mesh>();
    SimplifyOptions o;
    o.target_triangles = target_triangles(input);
    if (!simplify(input, o, slot.get(), nullptr).ok()) slot.reset();
  }
  return slot.get();
}

// Args: input triangles, samples per face of the larger mesh (Metro's
// default is 10: 20M samples for the 1M-triangle blob), threads (0: all).
void BM_measure(benchmark::State& state) {
  const Mesh* a = input(state);
  if (!a) return;
  const Mesh* b = simplified(*a, state.range(0));
  if (!b) return state.SkipWithError("simplify failed");
  MeasureOptions o;
  o.samples_per_face = double(state.range(1));
  o.threads = unsigned(state.range(2));
  std::unique_ptr<EmbreeScene> sa, sb;
  if (!EmbreeScene::build(*a, &sa).ok() || !EmbreeScene::build(*b, &sb).ok())
    return state.SkipWithError("scene build failed");
  MeasureReport r;
  double samples = 0, query_s = 0;
  for (auto _ : state) {
    const Status s = detail::measure_with_scenes(*a, *sa, *b, *sb, o, &r);
    if (!s.ok()) return state.SkipWithError(s.message.c_str());
    samples += double(r.a_to_b.samples() + r.b_to_a.samples());
    query_s += r.query_seconds;
  }
  // Check once: a 1% clustering of the blob is off by a small, nonzero
  // fraction of the diagonal, and the statistics are ordered.
  const double h = r.relative(r.combined.max);
  if (!(h > 1e-5 && h < 0.05) ||
      !(r.combined.mean < r.combined.p99 && r.combined.p99 <= r.combined.max))
    return state.SkipWithError("implausible distances for a 1% simplification");
  state.SetItemsProcessed(int64_t(a->triangle_count()) * state.iterations());
  state.counters["samples"] = samples / double(state.iterations());
  state.counters["samples_per_s"] = benchmark::Counter(samples, benchmark::Counter::kIsRate);
  state.counters["query_samples_per_s"] = samples / query_s;  // sampling + queries only
  state.counters["hausdorff_pct"] = 100.0 * h;
  state.counters["mean_pct"] = 100.0 * r.relative(r.combined.mean);
}
BENCHMARK(BM_measure)
    ->Args({kSmall, 10, 0})
    ->Args({kSmall, 10, 1})
    ->ArgNames({"triangles", "samples_per_face", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Building the Embree scene of the input (once per mesh per measurement).
void BM_measure_scene(benchmark::State& state) {
  const Mesh* a = input(state);
  if (!a) return;
  std::unique_ptr<EmbreeScene> scene;
  for (auto _ : state) {
    if (!EmbreeScene::build(*a, &scene).ok()) return state.SkipWithError("scene build failed");
    benchmark::DoNotOptimize(scene.get());
  }
  if (scene->scene_triangles() != a->triangle_count())
    state.SkipWithError("the blob has no degenerate triangles");
  state.SetItemsProcessed(int64_t(a->triangle_count()) * state.iterations());
}
BENCHMARK(BM_measure_scene)->Arg(kSmall)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace qc::bench
