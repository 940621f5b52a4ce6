// Measured refinement of an octree cut for a triangle target.
//
// A threshold on the cells' quadric error equalises an RMS distance, which
// is blind to what sets the two-sided error of vertex clustering: a thin
// part whose triangles all collapse (no cell sees any error, the part
// vanishes), two sheets sharing a cell, a corner cut off. So a count-target
// cut is improved with the measure itself (Metro-style sampling through
// octree/candidate_measure.h, which the measurement library provides): each round measures the
// current output, splits the cells where the largest distances were found, merges the sibling
// groups whose measured and quadric errors are the smallest to hold the count, and keeps the new
// cut only when neither the mean nor the max two-sided error got worse and one of them got better.
// Every candidate's count is exact (the ordinary remap/dedupe stages count it); the input is never
// re-read.
#pragma once

#include <cstdint>
#include <memory>

#include "octree/candidate_measure.h"
#include "octree/octree.h"
#include "pipeline/clusterer.h"

namespace qc {

// A result beats the reference only when both its errors are below it by
// this relative margin: the refinement's sparse measurements are not the
// final measure's.
constexpr double kReferenceMargin = 0.003;

// A result's (mean, max) error against the reference's: the worse of the
// two ratios plus a tenth of the other (lower is better), and a rank that
// puts results below the reference on both by kReferenceMargin (by that
// objective) before the others (by the worse ratio). The refinement keeps
// its result by these, and the pipeline picks a frame by them.
double reference_objective(double mean, double max, double ref_mean, double ref_max);
double reference_rank(double mean, double max, double ref_mean, double ref_max);

struct RefineOptions {
  uint64_t target = 0;      // output triangles
  double tolerance = 0.01;  // relative, on the count
  uint32_t rounds = 8;      // measured rounds (0: only fit the count)
  // Face samples per triangle of the larger mesh for each measurement
  // (`quadcell measure` uses 10; fewer keep the rounds cheap), and the most
  // face samples and vertices per direction (a large input's are thinned).
  double samples_per_face = 0.25;
  uint64_t sample_budget = uint64_t(1) << 17;
  // Report the last start's error as given (before fitting) in
  // RefineInfo::reference_*: the uniform grid's, when that start is the
  // level equal to it.
  bool measure_reference = false;
  // The error to beat (relative; 0: none): cuts are then judged by their
  // ratios to it (see Judge in the .cpp) rather than Pareto.
  double reference_mean = 0, reference_max = 0;
};

struct RefineInfo {
  uint32_t measurements = 0;
  uint32_t accepted = 0;                 // rounds whose cut was kept
  double start_mean = 0, start_max = 0;  // relative to the input's diagonal
  double mean = 0, max = 0;
  double samples_per_face = 0;
  double reference_mean = 0, reference_max = 0;
  OctreeCut cut;  // the cut chosen (also left in `run`)
};

// What the calls on one input share: its measure (the input's scene and
// sample plan), built by the first call that needs it.
struct RefineShared {
  std::unique_ptr<CandidateMeasure> measure;
};

// Fits `cut` to the target (merging the cheapest sibling groups or
// splitting the cells of largest quadric error) and then refines it for
// options.rounds rounds. `run` is left holding the chosen cut, filtered.
// `starts` are alternative cuts (already near the target); the one with
// the smallest measured error after fitting begins the rounds.
Status refine_octree_cut(Clusterer& clusterer, const Octree& tree, const RefineOptions& options,
                         std::vector<OctreeCut> starts, ClusterRun* run, RefineInfo* info,
                         RefineShared* shared = nullptr);

}  // namespace qc
