// The pipeline driver: the one place the stage order is written.
//
//   bounds -> choose grid -> bin_vertices -> accumulate_quadrics
//     -> solve_representatives -> remap_filter_triangles -> dedupe_compact
//     -> attributes -> output
//
// Every backend implements the five stages (pipeline/backend.h); this file
// decides nothing about how they run, only what runs when.
#include "simplify/simplify.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "backends/registry.h"
#include "collapse/edge_collapse.h"
#include "core/grid.h"
#include "core/out_of_memory.h"
#include "core/quadric.h"
#include "core/timing.h"
#include "octree/octree.h"
#include "octree/octree_refine.h"
#include "octree/octree_search.h"
#include "pipeline/attributes.h"
#include "pipeline/backend.h"
#include "pipeline/clusterer.h"
#include "pipeline/grid_search.h"

namespace qc {
namespace {

Status check_octree_options(const SimplifyOptions& o) {
  if (o.max_depth < 1 || o.max_depth > QC_MORTON_BITS)
    return Status::error(StatusCode::kInvalidArgument, "octree depth must be in 1..21");
  if (o.octree_build != OctreeBuild::kProbabilistic) return Status::success();
  return check_probabilistic_options(o.octree_writes, o.max_depth, o.octree_capacity);
}

}  // namespace

Status check_options(const SimplifyOptions& o) {
  if (o.grid == 0 && o.target_triangles == 0 && o.ratio == 0.0 && o.target_error == 0.0)
    return Status::error(StatusCode::kInvalidArgument,
                         "no size given: set grid, target_triangles, ratio or target_error");
  if (o.grid > QC_MAX_GRID)
    return Status::error(StatusCode::kInvalidArgument,
                         "grid " + std::to_string(o.grid) + " is above the maximum " +
                             std::to_string(QC_MAX_GRID) + " cells per axis");
  if (o.ratio < 0.0 || o.ratio > 1.0 || std::isnan(o.ratio))
    return Status::error(StatusCode::kInvalidArgument, "ratio must be in (0, 1]");
  if (o.target_error < 0.0 || !std::isfinite(o.target_error))
    return Status::error(StatusCode::kInvalidArgument, "target error must be a positive number");
  if (!(o.target_tolerance >= 0.0 && o.target_tolerance < 1.0))
    return Status::error(StatusCode::kInvalidArgument, "target tolerance must be in [0, 1)");
  if (o.octree && o.grid > 0)
    return Status::error(StatusCode::kInvalidArgument,
                         "the octree takes a target error, triangle count or ratio, not a grid "
                         "(its finest level is 2^max_depth cells per axis)");
  if (o.chunk_triangles == 0)
    return Status::error(StatusCode::kInvalidArgument, "chunk size must be at least 1 triangle");
  if (o.multiphase) {
    if (o.grid > 0 || (o.target_triangles == 0 && o.ratio == 0.0))
      return Status::error(StatusCode::kInvalidArgument,
                           "multiphase takes a triangle count or ratio (the collapses finish at "
                           "an exact count)");
    if (o.octree)
      return Status::error(StatusCode::kUnsupported,
                           "multiphase clusters on the uniform grid: not with the octree or LOD "
                           "chains yet");
    if (!(o.multiphase_factor > 1.0) || !std::isfinite(o.multiphase_factor))
      return Status::error(StatusCode::kInvalidArgument, "multiphase factor must be above 1");
  }
  if (o.octree) return check_octree_options(o);
  return Status::success();
}

namespace {

// The first vertex with a non-finite coordinate, or SIZE_MAX.
size_t first_non_finite(const MeshView& m) {
  for (size_t i = 0; i < 3 * m.vertex_count; ++i)
    if (!std::isfinite(m.positions[i])) return i / 3;
  return SIZE_MAX;
}

}  // namespace

// ------------------------------------------------------------------ driver

namespace {

// Option and input checks, the backend, and the bounds pass: what every
// simplification starts with.
struct Prepared {
  std::unique_ptr<ComputeBackend> backend;
  MeshBounds bounds;
};

Status prepare(const MeshView& input, const SimplifyOptions& options, Prepared* p,
               SimplifyStats* stats) {
  if (Status s = check_options(options); !s.ok()) return s;
  if (input.triangle_count > 0 && (!input.positions || !input.indices))
    return Status::error(StatusCode::kInvalidArgument, "mesh has triangles but no buffers");
  if (input.vertex_count >= QC_NO_CELL)
    return Status::error(StatusCode::kInvalidArgument, "more than 2^32-1 vertices");
  stats->input_vertices = input.vertex_count;
  stats->input_triangles = input.triangle_count;
  stats->backend = backend_name(options.backend);

  // The device backends' start-up (context, device, programs or pipelines;
  // once per process: later calls reuse an idle backend) is its own line, so
  // a one-shot run does not hide it in the first stage.
  Status status;
  const auto setup_t0 = Clock::now();
  {
    StageLabel stage("starting the backend");
    p->backend = make_backend(options, &status);
  }
  if (!p->backend) return status;
  stats->stage_times.push_back({"backend_setup", seconds_since(setup_t0)});

  // Bounds, with the input check folded into the same pass.
  const auto t0 = Clock::now();
  {
    StageLabel stage("computing the bounds");
    // The attribute means weigh each vertex by its triangles' areas, which
    // this pass computes anyway: kept for them.
    const bool areas = options.keep_attributes && (input.normals || input.uvs || input.colors);
    p->bounds = compute_bounds(input, options.weight, options.threads, areas);
  }
  const MeshBounds& bounds = p->bounds;
  if (bounds.bad_triangle != SIZE_MAX) {
    const uint32_t* t = input.indices + 3 * bounds.bad_triangle;
    const uint32_t bad = t[0] >= input.vertex_count   ? t[0]
                         : t[1] >= input.vertex_count ? t[1]
                                                      : t[2];
    return Status::error(StatusCode::kInvalidArgument,
                         "triangle " + std::to_string(bounds.bad_triangle) + " references vertex " +
                             std::to_string(bad) + " but the mesh has " +
                             std::to_string(input.vertex_count) + " vertices");
  }
  if (!std::isfinite(bounds.weight_sum_model) || !std::isfinite(bounds.box.diagonal())) {
    const size_t v = first_non_finite(input);
    return Status::error(StatusCode::kInvalidArgument,
                         v != SIZE_MAX
                             ? "vertex " + std::to_string(v) + " has a non-finite coordinate"
                             : std::string("mesh is too large to measure in float"));
  }
  if (Status s = check_extent(bounds.box); !s.ok()) return s;
  for (int a = 0; a < 3; ++a) {
    stats->bbox_min[a] = bounds.box.min[a];
    stats->bbox_max[a] = bounds.box.max[a];
  }
  stats->stage_times.push_back({"bounds", seconds_since(t0)});
  return Status::success();
}

void push_stage_times(const StageTimes& st, SimplifyStats* stats) {
  stats->stage_times.push_back({"bin_vertices", st.bin_vertices});
  stats->stage_times.push_back({"accumulate_quadrics", st.accumulate_quadrics});
  stats->stage_times.push_back({"solve_representatives", st.solve_representatives});
  stats->stage_times.push_back({"remap_filter_triangles", st.remap_filter_triangles});
  stats->stage_times.push_back({"dedupe_compact", st.dedupe_compact});
}

// Output: one vertex per surviving cell, at its representative, with the
// cell means of the attributes.
void assemble(const MeshView& input, const SimplifyOptions& options, const ClusterRun& run,
              Mesh* output, SimplifyStats* stats, const double* vertex_weights = nullptr,
              const MeshBounds* bounds = nullptr) {
  StageLabel stage("assembling the output");
  const auto t0 = Clock::now();
  *output = Mesh{};
  const CompactMesh& compact = run.compact;
  output->indices = compact.indices;
  output->positions.resize(3 * compact.vertex_cells.size());
  double max_error = 0.0;
  for (size_t o = 0; o < compact.vertex_cells.size(); ++o) {
    const uint32_t c = compact.vertex_cells[o];
    for (int a = 0; a < 3; ++a) output->positions[3 * o + a] = run.cells.representatives[3 * c + a];
    max_error = std::max(max_error, run.cells.errors[c]);
  }
  if (options.keep_attributes)
    average_attributes(input, run.cells, compact, output, vertex_weights, options.threads,
                       bounds && bounds->triangle_area.size() == input.triangle_count
                           ? bounds->triangle_area.data()
                           : nullptr);
  stats->stage_times.push_back({"output", seconds_since(t0)});

  for (int a = 0; a < 3; ++a) stats->grid[a] = run.grid.params.dims[a];
  stats->cell_size = run.grid.extent / double(run.grid.resolution);
  stats->occupied_cells = run.cells.cell_count();
  stats->zero_area_triangles = run.zero_area;
  stats->dropped_degenerate = run.triangles.dropped_degenerate;
  stats->dropped_duplicate = compact.dropped_duplicate;
  stats->dropped_opposite = compact.dropped_opposite;
  stats->output_vertices = output->vertex_count();
  stats->output_triangles = output->triangle_count();
  stats->max_cell_error =
      run.grid.diagonal > 0 ? max_error * run.grid.extent / run.grid.diagonal : 0.0;
}

// One octree over `clusterer`'s frame: build, cut by the threshold search,
// and (when `refine`) refine the cut by measurement from two starts: the
// threshold cut and the level equal to the uniform grid of `resolution`.
struct FrameResult {
  Octree tree;
  ClusterRun run;
  SearchResult chosen;
  CutPolicy policy;
  RefineInfo refine;
  StageTimes build_times;
  double build_seconds = 0, cut_seconds = 0, refine_seconds = 0;
};

// Whether a refined cut's count meets the refinement's target, and if not
// the note naming the closest count; judged again after every refinement,
// since each may move the count.
void judge_refined_count(const RefineOptions& refine, FrameResult* r) {
  const uint64_t f = r->run.output_triangles(), target = refine.target;
  r->chosen.met = double(f > target ? f - target : target - f) <= refine.tolerance * double(target);
  r->chosen.note = r->chosen.met ? std::string()
                                 : "target of " + std::to_string(target) +
                                       " triangles not reachable within " +
                                       std::to_string(int(std::round(refine.tolerance * 100))) +
                                       "% by this octree (depth " + std::to_string(r->tree.depth) +
                                       "): closest is " + std::to_string(f) + " triangles";
}

Status octree_in_frame(Clusterer& clusterer, ComputeBackend& backend,
                       const SimplifyOptions& options, const OctreeFrame& frame,
                       const RefineOptions* refine, RefineShared* shared, FrameResult* r) {
  auto t0 = Clock::now();
  if (Status s = build_octree(clusterer, backend, options, frame.depth, &r->tree, &r->build_times,
                              frame.base);
      !s.ok())
    return s;
  r->tree.uniform_level = frame.uniform_level;
  r->build_seconds = seconds_since(t0);
  clusterer.reset_times();
  t0 = Clock::now();
  if (Status s = choose_octree_cut(clusterer, r->tree, options, &r->run, &r->chosen, &r->policy);
      !s.ok())
    return s;
  r->cut_seconds = seconds_since(t0);
  if (!refine) return Status::success();
  t0 = Clock::now();
  std::vector<OctreeCut> starts(1);
  const MeshBounds& b = clusterer.bounds();
  threshold_cut(r->tree, r->policy, b.box.diagonal(), b.box.longest_extent(), &starts[0]);
  if (frame.uniform_level > 0) {
    starts.emplace_back();
    level_cut(r->tree, frame.uniform_level, &starts.back());
  }
  if (Status s = refine_octree_cut(clusterer, r->tree, *refine, std::move(starts), &r->run,
                                   &r->refine, shared);
      !s.ok())
    return s;
  judge_refined_count(*refine, r);
  r->refine_seconds = seconds_since(t0);
  return Status::success();
}

// Frame j of `frames`: its shift along each axis, in cells of the uniform
// grid. Up to three frames move along the diagonal by thirds (or halves);
// more frames add shifts from the R3 low-discrepancy sequence (Roberts
// 2018: fractional parts of j x (1/g, 1/g^2, 1/g^3), g the real root of
// x^4 = x + 1), which spread over the cell's offsets on every axis apart
// instead of only its diagonal. On inputs of a few thousand triangles
// whose uniform grid has ~70 cells, the offset decides the error as much as
// the cut: on some, no diagonal offset beats the uniform grid on both
// measures (docs/octree.md#count-targets-measured-refinement).
void frame_shift(uint32_t j, uint32_t frames, double fraction[3]) {
  if (frames <= 3 || j < 3) {
    const double f = double(j) / double(std::min<uint32_t>(frames, 3));
    fraction[0] = fraction[1] = fraction[2] = f;
    return;
  }
  const double g = 1.2207440846057596;
  const double alpha[3] = {1.0 / g, 1.0 / (g * g), 1.0 / (g * g * g)};
  for (int a = 0; a < 3; ++a) {
    const double x = 0.5 + alpha[a] * double(j);
    fraction[a] = x - std::floor(x);
  }
}

// The octree path: build every level once, then cut it. With a count
// target (in-core, no focus) the cut is refined by measurement, in
// several frames: the uniform grid's, and copies shifted by a fraction of a
// cell (frame_shift; each its own build). Where a cell boundary falls
// decides a coarse result's error as much as the cut does; the frame whose
// result beats the uniform grid's measured error by the most is kept.
Status octree_simplify(Clusterer& clusterer, ComputeBackend& backend,
                       const SimplifyOptions& options, Octree* tree, ClusterRun* run,
                       SimplifyStats* stats) {
  auto t0 = Clock::now();
  const uint64_t target = target_count(options, clusterer.mesh().triangle_count);
  // The refinement measures, so it needs the triangles in memory; the
  // probabilistic build's cells are samples (some unsampled, of unknown
  // error), so it keeps the paper's threshold cut.
  const bool refine = target > 0 && options.octree_refine > 0 && !clusterer.chunks() &&
                      !options.has_focus && options.octree_build == OctreeBuild::kExact &&
                      clusterer.mesh().triangle_count <= kOctreeRefineUpTo;
  if (refine && !candidate_measure_factory())
    return measurement_unavailable(
        "the octree's cut refinement (octree_refine, on by default for a count target)");
  float resolution = 0;
  if (refine)
    if (Status s = uniform_resolution(clusterer, options, &resolution); !s.ok()) return s;
  const double search_s = seconds_since(t0);
  RefineOptions ro;
  ro.target = target;
  ro.tolerance = std::min(options.target_tolerance, 0.01);
  ro.rounds = 0;  // frames are compared on their fitted starts; the rounds run in the best
  const uint64_t input_triangles = clusterer.mesh().triangle_count;
  const uint32_t frames_asked = options.octree_frames                      ? options.octree_frames
                                : input_triangles <= kOctreeManyFramesUpTo ? kOctreeManyFrames
                                : input_triangles <= kOctreeFramesUpTo     ? 3
                                                                           : 1;
  const uint32_t frames = refine && resolution >= 1.0f ? frames_asked : 1;
  const MeshBounds& bounds = clusterer.bounds();
  const double extent = bounds.box.longest_extent();
  RefineShared shared;  // the input's Embree scene and sample plan, for every frame
  std::vector<std::unique_ptr<FrameResult>> results(frames);
  double ref_mean = 0, ref_max = 0;
  uint32_t measurements = 0;
  std::vector<MeshBounds> shifted(frames, bounds);
  for (uint32_t j = 0; j < frames; ++j) {
    auto r = std::make_unique<FrameResult>();
    ro.measure_reference = j == 0;
    if (j == 0) {
      // Without the refinement, the power-of-two frame of max_depth: the
      // one a LOD chain cuts, so a single run equals that chain's level.
      const OctreeFrame frame = refine ? octree_frame(resolution, options.max_depth)
                                       : OctreeFrame{options.max_depth, 1.0f, 0};
      if (Status s = octree_in_frame(clusterer, backend, options, frame, refine ? &ro : nullptr,
                                     &shared, r.get());
          !s.ok())
        return s;
      ref_mean = r->refine.reference_mean;
      ref_max = r->refine.reference_max;
    } else {
      // The same cells, moved: the box grows by the shift at its low corner.
      double fraction[3];
      frame_shift(j, frames, fraction);
      for (int a = 0; a < 3; ++a)
        shifted[j].box.min[a] =
            float(double(bounds.box.min[a]) - extent / double(resolution) * fraction[a]);
      // The shifted frame's own uniform grid for the target (its count
      // differs from the unshifted grid's): so its level needs no fitting.
      Clusterer cj(clusterer.mesh(), options, backend, shifted[j]);
      float rj = 0;
      if (Status s = uniform_resolution(cj, options, &rj); !s.ok()) return s;
      const OctreeFrame frame = octree_frame(rj, options.max_depth);
      if (frame.uniform_level == 0) continue;
      if (Status s = octree_in_frame(cj, backend, options, frame, &ro, &shared, r.get()); !s.ok())
        return s;
    }
    measurements += r->refine.measurements;
    results[j] = std::move(r);
  }
  // How a frame's result ranks against the uniform grid's error (lowest first).
  auto rank = [&](const FrameResult& r) {
    if (!refine || !(ref_mean > 0 && ref_max > 0)) return 0.0;
    return reference_rank(r.refine.mean, r.refine.max, ref_mean, ref_max);
  };
  // The rounds run in the kRefinedFrames frames whose fitted starts rank best.
  const size_t kRefinedFrames = 2;
  std::vector<uint32_t> order;
  for (uint32_t j = 0; j < frames; ++j)
    if (results[j]) order.push_back(j);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t x, uint32_t y) { return rank(*results[x]) < rank(*results[y]); });
  if (refine && options.octree_refine > 0) {
    for (size_t i = 0; i < std::min<size_t>(kRefinedFrames, order.size()); ++i) {
      FrameResult& r = *results[order[i]];
      t0 = Clock::now();
      Clusterer cb(clusterer.mesh(), options, backend, shifted[order[i]]);
      RefineOptions rounds = ro;
      rounds.rounds = clusterer.mesh().triangle_count <= kOctreeFramesUpTo
                          ? options.octree_refine
                          : std::max<uint32_t>(1, options.octree_refine / 4);
      rounds.measure_reference = false;
      rounds.reference_mean = ref_mean;
      rounds.reference_max = ref_max;
      const RefineInfo first = r.refine;
      if (Status s = refine_octree_cut(cb, r.tree, rounds, {first.cut}, &r.run, &r.refine, &shared);
          !s.ok())
        return s;
      r.refine.start_mean = first.start_mean;
      r.refine.start_max = first.start_max;
      judge_refined_count(rounds, &r);
      r.refine_seconds += seconds_since(t0);
      measurements += r.refine.measurements;
    }
    std::stable_sort(order.begin(), order.begin() + std::min<size_t>(kRefinedFrames, order.size()),
                     [&](uint32_t x, uint32_t y) { return rank(*results[x]) < rank(*results[y]); });
  }
  const uint32_t best_frame = order[0];
  std::unique_ptr<FrameResult> best = std::move(results[best_frame]);
  *tree = std::move(best->tree);
  *run = std::move(best->run);
  const SearchResult& chosen = best->chosen;
  const CutPolicy& policy = best->policy;
  StageTimes build_times = best->build_times;
  stats->stage_times.push_back({"choose_grid", search_s});
  stats->stage_times.push_back({"build_octree", best->build_seconds});
  stats->stage_times.push_back({"cut_octree", best->cut_seconds});
  if (refine) {
    const RefineInfo& ri = best->refine;
    stats->octree.refine_measurements = measurements;
    stats->octree.refine_accepted = ri.accepted;
    stats->octree.refine_start_mean = ri.start_mean;
    stats->octree.refine_start_max = ri.start_max;
    stats->octree.refine_mean = ri.mean;
    stats->octree.refine_max = ri.max;
    stats->octree.uniform_mean = ref_mean;
    stats->octree.uniform_max = ref_max;
    stats->octree.frames = frames;
    stats->octree.frame = best_frame;
    stats->stage_times.push_back({"refine_cut", best->refine_seconds});
  }
  run->grid = tree->leaf_grid;
  run->zero_area = 0;
  stats->grid_searches = chosen.evaluations;
  stats->target_met = chosen.met;
  stats->target_note = chosen.note;
  stats->octree.depth = tree->depth;
  stats->octree.level_min = run->level_min;
  stats->octree.level_max = run->level_max;
  stats->octree.threshold = policy.error;
  stats->octree.bytes = tree->memory_bytes();
  octree_build_stats(*tree, stats);
  push_stage_times(build_times, stats);
  return Status::success();
}

}  // namespace

namespace {

// Multiphase's second phase: quadric edge collapses of the clustered
// output to `target` triangles, each output vertex starting from its cell's
// quadric (the first phase's memory of the input surface). The collapses
// run in the cells' normalised frame, where the quadrics are.
Status finish_by_collapses(const ClusterRun& run, uint64_t target, const SimplifyOptions& options,
                           Mesh* output, SimplifyStats* stats) {
  StageLabel stage("collapsing edges");
  const auto t0 = Clock::now();
  const QcGridParams& g = run.grid.params;
  const CompactMesh& compact = run.compact;
  std::vector<QuadricD> quadrics(compact.vertex_cells.size());
  for (size_t o = 0; o < quadrics.size(); ++o)
    quadrics[o] =
        quadric_from_fixed(run.cells.quadrics[compact.vertex_cells[o]], run.grid.quadric_shift);
  std::vector<float>& p = output->positions;
  for (size_t i = 0; i < p.size(); ++i) p[i] = (p[i] - g.origin[i % 3]) * g.scale;
  CollapseOptions co;
  co.target_triangles = target;
  CollapseStats cs;
  stats->multiphase.clustered_triangles = output->triangle_count();
  Status s = collapse_edges(&output->positions, &output->indices, std::move(quadrics), co,
                            &output->normals, &output->uvs, &output->colors, &cs);
  if (!s.ok()) return s;
  const double inv_scale = 1.0 / double(g.scale);
  for (size_t i = 0; i < p.size(); ++i) {
    const int a = int(i % 3);
    p[i] = std::clamp(float(double(g.origin[a]) + double(p[i]) * inv_scale), run.grid.box.min[a],
                      run.grid.box.max[a]);
  }
  stats->multiphase.collapses = cs.collapses;
  stats->multiphase.refused_flip = cs.refused_flip;
  stats->multiphase.refused_link = cs.refused_link;
  stats->output_vertices = output->vertex_count();
  stats->output_triangles = output->triangle_count();
  const uint64_t f = stats->output_triangles;
  const uint64_t d = f > target ? f - target : target - f;
  stats->target_met = double(d) <= options.target_tolerance * double(target) || d <= 1;
  stats->target_note = stats->target_met
                           ? std::string()
                           : "target of " + std::to_string(target) +
                                 " triangles not reached: the "
                                 "clustering gave " +
                                 std::to_string(stats->multiphase.clustered_triangles) +
                                 " and the collapses stopped at " + std::to_string(f);
  stats->stage_times.push_back({"collapse_edges", seconds_since(t0)});
  return Status::success();
}

}  // namespace

Status simplify_prepared(const MeshView& input, const SimplifyOptions& options,
                         ComputeBackend& backend, const MeshBounds& bounds, TriangleChunks* chunks,
                         const double* vertex_weights, Mesh* output, SimplifyStats* stats_io) {
  SimplifyStats& stats = *stats_io;
  *output = Mesh{};
  // Multiphase: the clustering aims at multiphase_factor x the target, and
  // the collapses below finish at the target.
  const uint64_t final_target = target_count(options, input.triangle_count);
  SimplifyOptions clustering = options;
  if (options.multiphase) {
    clustering.ratio = 0.0;
    clustering.target_triangles =
        std::min<uint64_t>(input.triangle_count,
                           uint64_t(std::ceil(options.multiphase_factor * double(final_target))));
  }
  if (input.triangle_count > 0) {
    Clusterer clusterer(input, clustering, backend, bounds, chunks);
    ClusterRun run;
    if (options.octree) {
      Octree tree;
      if (Status s = octree_simplify(clusterer, backend, options, &tree, &run, &stats); !s.ok())
        return s;
    } else {
      auto t0 = Clock::now();
      SearchResult chosen;
      if (Status s = choose_resolution(clusterer, clustering, &run, &chosen,
                                       /*final_pass_follows=*/true);
          !s.ok())
        return s;
      stats.grid_searches = chosen.evaluations;
      stats.target_met = chosen.met;
      stats.target_note = chosen.note;
      // Stage times below are the final pass's. An accumulation the search's
      // kept grid already made (Need::kTopologyWithSums: it holds only that
      // evaluation) is the final pass's work, and is reported as such.
      const double kept_accumulation =
          run.accumulated ? clusterer.times().accumulate_quadrics : 0.0;
      clusterer.reset_times();
      stats.stage_times.push_back({"choose_grid", seconds_since(t0) - kept_accumulation});
      // The chosen grid, finished: any stage the search did not run.
      if (Status s = clusterer.run(chosen.resolution, Need::kAll, &run); !s.ok()) return s;
      StageTimes final_pass = clusterer.times();
      final_pass.accumulate_quadrics += kept_accumulation;
      push_stage_times(final_pass, &stats);
    }
    assemble(input, options, run, output, &stats, vertex_weights, &bounds);
    if (options.multiphase) return finish_by_collapses(run, final_target, options, output, &stats);
  }
  return Status::success();
}

namespace {

// An in-memory mesh handed to the stages in chunks, as the streaming path
// hands out a file's: for a backend whose largest buffer cannot hold every
// triangle (ComputeBackend::max_triangles_per_call). Each chunk is a view of
// its own triangles (its indices pointer at the chunk), so a backend binds
// only that much at a time; the result is the one-chunk result, as for a
// streamed run.
class InMemoryChunks final : public TriangleChunks {
 public:
  InMemoryChunks(const MeshView& mesh, size_t chunk) : mesh_(mesh), chunk_(chunk) {}
  Status for_each(const Visit& visit) override {
    for (size_t first = 0; first < mesh_.triangle_count; first += chunk_) {
      MeshView view = mesh_;
      view.indices = mesh_.indices + 3 * first;
      view.triangle_count = std::min(chunk_, mesh_.triangle_count - first);
      if (Status s = visit(view, 0, view.triangle_count); !s.ok()) return s;
    }
    return Status::success();
  }
  // The count search's sample, gathered once per stride.
  const MeshView* sample(size_t stride) override {
    if (stride == 0) return nullptr;
    if (stride != sample_stride_) {
      sample_indices_.clear();
      for (size_t t = 0; t < mesh_.triangle_count; t += stride)
        sample_indices_.insert(sample_indices_.end(), mesh_.indices + 3 * t,
                               mesh_.indices + 3 * t + 3);
      sample_view_ = mesh_;
      sample_view_.indices = sample_indices_.data();
      sample_view_.triangle_count = sample_indices_.size() / 3;
      sample_stride_ = stride;
    }
    return &sample_view_;
  }

 private:
  MeshView mesh_;
  size_t chunk_;
  size_t sample_stride_ = 0;
  std::vector<uint32_t> sample_indices_;
  MeshView sample_view_;
};

}  // namespace

namespace {

Status run_simplify(const MeshView& input, const SimplifyOptions& options, Mesh* output,
                    SimplifyStats* stats_out) {
  StageLabel stage("simplifying");
  const auto t_start = Clock::now();
  SimplifyStats stats;
  Prepared prep;
  if (Status s = prepare(input, options, &prep, &stats); !s.ok()) return s;
  const uint64_t per_call = prep.backend->max_triangles_per_call();
  if (input.triangle_count > per_call) {
    if (per_call == 0)
      return Status::error(
          StatusCode::kOutOfMemory,
          std::string(prep.backend->name()) + ": the device's largest buffer holds no triangles");
    // The stages see only chunks; the vertices stay whole.
    const size_t chunk = size_t(std::min<uint64_t>(per_call, options.chunk_triangles));
    InMemoryChunks chunks(input, chunk);
    MeshView vertices = input;
    vertices.indices = nullptr;
    std::vector<double> weights;
    if (options.keep_attributes && (input.normals || input.uvs || input.colors)) {
      weights.assign(input.vertex_count, 0.0);
      add_vertex_weights(input, 0, input.triangle_count, weights.data());
    }
    stats.stream.input_mode = "in memory, in chunks of " + std::to_string(chunk) +
                              " triangles (the " + prep.backend->name() +
                              " device's largest buffer holds " + std::to_string(per_call) + ")";
    if (Status s = simplify_prepared(vertices, options, *prep.backend, prep.bounds, &chunks,
                                     weights.empty() ? nullptr : weights.data(), output, &stats);
        !s.ok())
      return s;
  } else if (Status s = simplify_prepared(input, options, *prep.backend, prep.bounds, nullptr,
                                          nullptr, output, &stats);
             !s.ok()) {
    return s;
  }
  stats.total_seconds = seconds_since(t_start);
  if (stats_out) *stats_out = stats;
  return Status::success();
}

Status run_simplify_lods(const MeshView& input, const SimplifyOptions& options_in,
                         const std::vector<uint64_t>& targets, std::vector<Mesh>* lods,
                         std::vector<SimplifyStats>* stats_out) {
  StageLabel stage("building levels of detail");
  if (targets.empty()) return Status::error(StatusCode::kInvalidArgument, "no LOD targets given");
  for (uint64_t t : targets)
    if (t == 0) return Status::error(StatusCode::kInvalidArgument, "LOD targets must be positive");
  if (options_in.multiphase)
    return Status::error(StatusCode::kUnsupported,
                         "multiphase LOD chains are not supported yet: simplify to each count "
                         "on its own");
  SimplifyOptions options = options_in;
  options.octree = true;
  options.grid = 0;
  options.ratio = 0.0;
  options.target_error = 0.0;
  options.target_triangles = targets.front();  // passes check_options; each cut sets its own
  SimplifyStats base;
  Prepared prep;
  if (Status s = prepare(input, options, &prep, &base); !s.ok()) return s;
  lods->assign(targets.size(), Mesh{});
  std::vector<SimplifyStats> stats(targets.size(), base);
  if (input.triangle_count > 0) {
    Clusterer clusterer(input, options, *prep.backend, prep.bounds);
    auto t0 = Clock::now();
    Octree tree;
    StageTimes build_times;
    if (Status s =
            build_octree(clusterer, *prep.backend, options, options.max_depth, &tree, &build_times);
        !s.ok())
      return s;
    const double build_s = seconds_since(t0);
    for (size_t i = 0; i < targets.size(); ++i) {
      SimplifyOptions level = options;
      level.target_triangles = targets[i];
      clusterer.reset_times();
      t0 = Clock::now();
      ClusterRun run;
      SearchResult chosen;
      CutPolicy policy;
      if (Status s = choose_octree_cut(clusterer, tree, level, &run, &chosen, &policy); !s.ok())
        return s;
      run.grid = tree.leaf_grid;
      SimplifyStats& st = stats[i];
      // The build is shared: the first level carries its cost.
      st.stage_times.push_back({"build_octree", i == 0 ? build_s : 0.0});
      st.stage_times.push_back({"cut_octree", seconds_since(t0)});
      st.grid_searches = chosen.evaluations;
      st.target_met = chosen.met;
      st.target_note = chosen.note;
      st.octree.depth = tree.depth;
      st.octree.level_min = run.level_min;
      st.octree.level_max = run.level_max;
      st.octree.threshold = policy.error;
      st.octree.bytes = tree.memory_bytes();
      octree_build_stats(tree, &st);
      assemble(input, level, run, &(*lods)[i], &st);
      for (const auto& t : st.stage_times) st.total_seconds += t.seconds;
    }
  }
  if (stats_out) *stats_out = stats;
  return Status::success();
}

}  // namespace

// The entry points: no exception leaves them, and a failure leaves no
// partial output.
Status simplify(const MeshView& input, const SimplifyOptions& options, Mesh* output,
                SimplifyStats* stats_out) {
  if (!output) return Status::error(StatusCode::kInvalidArgument, "no output mesh given");
  Status s = guard_out_of_memory([&] { return run_simplify(input, options, output, stats_out); });
  if (!s.ok()) *output = Mesh{};
  return s;
}

Status simplify_lods(const MeshView& input, const SimplifyOptions& options,
                     const std::vector<uint64_t>& targets, std::vector<Mesh>* lods,
                     std::vector<SimplifyStats>* stats_out) {
  if (!lods) return Status::error(StatusCode::kInvalidArgument, "no output given");
  Status s = guard_out_of_memory(
      [&] { return run_simplify_lods(input, options, targets, lods, stats_out); });
  if (!s.ok()) lods->clear();
  return s;
}

const char* version() {
#ifdef QUADCELL_VERSION
  return QUADCELL_VERSION;
#else
  return "dev";
#endif
}

}  // namespace qc
