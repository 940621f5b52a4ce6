#include "octree/octree_refine.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

namespace qc {
namespace {

inline uint32_t node_level(uint64_t n) { return uint32_t(n >> 32); }
inline uint32_t node_index(uint64_t n) { return uint32_t(n); }

struct NodeErrors {
  std::vector<std::vector<float>> bad, sum;  // per level, per cell
};

struct Score {
  double mean = std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
};

// Which of two measured cuts is better. Against a reference (the uniform
// grid's error): the one whose worse ratio to it is lower, so a move may
// trade a sliver of the mean for a real drop of the max (or back) while
// both stay below the reference, with the other ratio as a tenth-weight
// tie-break. Without one: Pareto, no worse on either and better on one.
struct Judge {
  double ref_mean = 0, ref_max = 0;
  double objective(const Score& s) const {
    return reference_objective(s.mean, s.max, ref_mean, ref_max);
  }
  double worst(const Score& s) const { return std::max(s.mean / ref_mean, s.max / ref_max); }
  bool has_reference() const { return ref_mean > 0 && ref_max > 0; }
  bool better(const Score& s, const Score& o) const {
    if (has_reference()) return objective(s) < objective(o);
    return s.mean <= o.mean && s.max <= o.max && (s.mean < o.mean || s.max < o.max);
  }
};

// The rounds explore by Judge::better, which may pass through cuts worse
// than the reference on one measure; the result is the best cut below it on
// both by a margin (the rounds' thin sampling is not the final measure's),
// else the one of lowest worse ratio.
struct Kept {
  OctreeCut cut;
  Score score;
  bool any = false;
};
void offer(const Judge& judge, const OctreeCut& cut, const Score& sc, Kept* safe, Kept* lowest) {
  if (!judge.has_reference()) return;
  const double w = judge.worst(sc);
  if (w < 1.0 - kReferenceMargin &&
      (!safe->any || judge.objective(sc) < judge.objective(safe->score)))
    *safe = Kept{cut, sc, true};
  if (!lowest->any || w < judge.worst(lowest->score) ||
      (w == judge.worst(lowest->score) && judge.objective(sc) < judge.objective(lowest->score)))
    *lowest = Kept{cut, sc, true};
}

class Refiner {
 public:
  Refiner(Clusterer& clusterer, const Octree& tree, const RefineOptions& options, ClusterRun* run)
      : cl_(clusterer), tree_(tree), o_(options), run_(run) {
    const uint32_t depth = tree.depth;
    // Children of cell c of level l: [first_child_[l][c], first_child_[l][c + 1]) of level l + 1
    // (children are consecutive: keys are sorted and a parent's key is its child's >> 3).
    first_child_.resize(depth);
    for (uint32_t l = 0; l < depth; ++l) {
      const std::vector<uint32_t>& parent = tree.levels[l + 1].parent;
      std::vector<uint32_t>& fc = first_child_[l];
      fc.assign(tree.levels[l].keys.size() + 1, 0);
      for (uint32_t p : parent) ++fc[p + 1];
      for (size_t c = 1; c < fc.size(); ++c) fc[c] += fc[c - 1];
    }
    tol_ = uint64_t(std::floor(double(o_.target) * o_.tolerance));
    extent_ = cl_.bounds().box.longest_extent();
    if (!(extent_ > 0)) extent_ = 1.0;
  }

  Status init(RefineShared* shared) {
    shared_ = shared ? shared : &own_;
    if (shared_->measure) return Status::success();
    const CandidateMeasureFactory factory = candidate_measure_factory();
    if (!factory) return measurement_unavailable("the octree's cut refinement (octree_refine)");
    Status status;
    shared_->measure = factory(cl_.mesh(), &status);
    return status;
  }

  // The cut's clusters, filtered: run_ holds them, nodes_ names each cluster's cell.
  Status evaluate(const OctreeCut& cut, uint64_t* count) {
    cut_clusters(tree_, cut, &run_->cells, &run_->level_min, &run_->level_max, &nodes_);
    run_->binned = run_->solved = true;
    run_->filtered = false;
    cl_.cells_changed(*run_);
    if (Status s = cl_.filter(run_); !s.ok()) return s;
    *count = run_->output_triangles();
    ++evaluations_;
    return Status::success();
  }

  // Measures run_'s output against the input; fills the per-cluster
  // largest distance (bad_) and summed face distance (sum_).
  Status measure(double samples_per_face, uint32_t vertex_stride, Score* score) {
    const CompactMesh& cm = run_->compact;
    Mesh out;
    out.indices = cm.indices;
    out.positions.resize(3 * cm.vertex_cells.size());
    for (size_t v = 0; v < cm.vertex_cells.size(); ++v)
      for (int a = 0; a < 3; ++a)
        out.positions[3 * v + a] = run_->cells.representatives[3 * cm.vertex_cells[v] + a];
    const size_t nc = run_->cells.cell_count();
    bad_.assign(nc, 0.0f);
    sum_.assign(nc, 0.0f);
    *score = Score{};
    ++measurements_;
    MeasureOptions mo;
    mo.samples_per_face = samples_per_face;
    mo.vertex_stride = vertex_stride;
    mo.element_distances = true;
    MeasureReport rep;
    const MeshView& in = cl_.mesh();
    bool measured = false;
    if (Status s = shared_->measure->measure(out, mo, &rep, &measured); !s.ok()) return s;
    if (!measured) return Status::success();  // nothing left: infinitely bad
    score->mean = rep.relative(rep.combined.mean);
    score->max = rep.relative(rep.combined.max);
    auto add = [&](uint32_t cluster, float d, float s) {
      if (cluster == QC_NO_CELL) return;
      bad_[cluster] = std::max(bad_[cluster], d);
      sum_[cluster] += s;
    };
    const std::vector<uint32_t>& vc = run_->cells.vertex_cell;
    const ElementDistances& ea = rep.elements[0];  // input -> output
    for (size_t v = 0; v < in.vertex_count; ++v)
      if (!std::isnan(ea.vertex[v])) add(vc[v], ea.vertex[v], 0.0f);
    for (size_t t = 0; t < in.triangle_count; ++t)
      for (int k = 0; k < 3; ++k) add(vc[in.indices[3 * t + k]], ea.face_max[t], ea.face_sum[t]);
    const ElementDistances& eb = rep.elements[1];  // output -> input
    for (size_t v = 0; v < cm.vertex_cells.size(); ++v)
      if (!std::isnan(eb.vertex[v])) add(cm.vertex_cells[v], eb.vertex[v], 0.0f);
    for (size_t t = 0; t < out.triangle_count(); ++t)
      for (int k = 0; k < 3; ++k)
        add(cm.vertex_cells[out.indices[3 * t + k]], eb.face_max[t], eb.face_sum[t]);
    return Status::success();
  }

  // Per cell of the tree, the measured largest and summed distance of the
  // cluster it is (0 elsewhere or when nothing was measured), normalised units.
  void spread(NodeErrors* ne) const {
    ne->bad.assign(tree_.depth + 1, {});
    ne->sum.assign(tree_.depth + 1, {});
    for (uint32_t l = 0; l <= tree_.depth; ++l) {
      ne->bad[l].assign(tree_.levels[l].keys.size(), 0.0f);
      ne->sum[l].assign(tree_.levels[l].keys.size(), 0.0f);
    }
    if (bad_.size() != nodes_.size()) return;
    for (size_t c = 0; c < nodes_.size(); ++c) {
      ne->bad[node_level(nodes_[c])][node_index(nodes_[c])] = float(bad_[c] / extent_);
      ne->sum[node_level(nodes_[c])][node_index(nodes_[c])] = float(sum_[c] / extent_);
    }
  }

  void split(OctreeCut* cut, uint64_t node) const {
    const uint32_t l = node_level(node), c = node_index(node);
    cut->chosen[l][c] = 0;
    for (uint32_t k = first_child_[l][c]; k < first_child_[l][c + 1]; ++k)
      cut->chosen[l + 1][k] = 1;
  }
  void merge(OctreeCut* cut, uint64_t node) const {
    const uint32_t l = node_level(node), c = node_index(node);
    cut->chosen[l][c] = 1;
    for (uint32_t k = first_child_[l][c]; k < first_child_[l][c + 1]; ++k)
      cut->chosen[l + 1][k] = 0;
  }

  // Cells whose children are all chosen, cheapest merge first: the larger
  // of the parent's quadric error and its children's measured distance.
  std::vector<uint64_t> merge_candidates(const OctreeCut& cut, const NodeErrors& ne,
                                         const OctreeCut* keep_split) const {
    std::vector<std::pair<double, uint64_t>> c;
    for (uint32_t l = 0; l < tree_.depth; ++l) {
      const std::vector<uint32_t>& fc = first_child_[l];
      for (uint32_t p = 0; p + 1 < fc.size(); ++p) {
        if (cut.chosen[l][p] || (keep_split && keep_split->chosen[l][p])) continue;
        bool all = fc[p + 1] > fc[p];
        double cost = tree_.levels[l].errors[p];
        for (uint32_t k = fc[p]; k < fc[p + 1] && all; ++k) {
          all = cut.chosen[l + 1][k] != 0;
          cost = std::max(cost, double(ne.bad[l + 1][k]));
        }
        if (all) c.push_back({cost, uint64_t(l) << 32 | p});
      }
    }
    std::sort(c.begin(), c.end());
    std::vector<uint64_t> out(c.size());
    for (size_t i = 0; i < c.size(); ++i) out[i] = c[i].second;
    return out;
  }

  // Chosen cells above the finest level to split: alternately the next of
  // largest measured distance (the max) and of largest summed distance (the
  // mean); by quadric error where nothing was measured.
  std::vector<uint64_t> split_candidates(const OctreeCut& cut, const NodeErrors& ne) const {
    std::vector<std::pair<double, uint64_t>> by_max, by_sum;
    for (uint32_t l = 0; l < tree_.depth; ++l)
      for (uint32_t i = 0; i < cut.chosen[l].size(); ++i)
        if (cut.chosen[l][i]) {
          const uint64_t n = uint64_t(l) << 32 | i;
          by_max.push_back({-std::max(tree_.levels[l].errors[i], double(ne.bad[l][i])), n});
          by_sum.push_back({-double(ne.sum[l][i]), n});
        }
    std::sort(by_max.begin(), by_max.end());
    std::sort(by_sum.begin(), by_sum.end());
    const bool measured = !by_sum.empty() && by_sum[0].first < 0;
    std::vector<uint64_t> out;
    out.reserve(by_max.size());
    std::vector<std::vector<uint8_t>> taken(tree_.depth + 1);
    for (uint32_t l = 0; l < tree_.depth; ++l) taken[l].assign(cut.chosen[l].size(), 0);
    auto take = [&](uint64_t n) {
      uint8_t& t = taken[node_level(n)][node_index(n)];
      if (!t) out.push_back(n);
      t = 1;
    };
    for (size_t i = 0; i < by_max.size(); ++i) {
      take(by_max[i].second);
      if (measured) take(by_sum[i].second);
    }
    return out;
  }

  // Brings the cut's count to the target, or as close as the tree allows:
  // merges (count too high) or splits (too low) a prefix of the ranked
  // candidates, the prefix length found by bisection on the exact count.
  // Cells split this round (keep_split) are not merged back.
  Status fit(OctreeCut* cut, const NodeErrors& ne, const OctreeCut* keep_split, uint64_t* count) {
    if (Status s = evaluate(*cut, count); !s.ok()) return s;
    auto dist = [&](uint64_t f) { return f > o_.target ? f - o_.target : o_.target - f; };
    for (int pass = 0; pass < 12 && dist(*count) > 0; ++pass) {
      const bool too_many = *count > o_.target;
      const std::vector<uint64_t> cand =
          too_many ? merge_candidates(*cut, ne, keep_split) : split_candidates(*cut, ne);
      if (cand.empty()) break;
      auto apply = [&](size_t m, OctreeCut* c) {
        *c = *cut;
        for (size_t i = 0; i < m; ++i) too_many ? merge(c, cand[i]) : split(c, cand[i]);
      };
      // Bisect the prefix length: the count moves monotonically with it,
      // up to the odd triangle, so keep the closest seen.
      size_t a = 0, b = cand.size();
      OctreeCut trial, best_cut = *cut;
      uint64_t best_count = *count;
      while (a < b) {
        const size_t m = a + (b - a + 1) / 2;
        apply(m, &trial);
        uint64_t f;
        if (Status s = evaluate(trial, &f); !s.ok()) return s;
        if (dist(f) < dist(best_count)) best_count = f, best_cut = trial;
        if (f == o_.target) break;
        const bool past = too_many ? f < o_.target : f > o_.target;
        if (past)
          b = m - 1;
        else
          a = m;
      }
      if (best_count == *count) break;  // no progress
      const bool crossed = too_many ? best_count < o_.target : best_count > o_.target;
      *cut = best_cut;
      *count = best_count;
      if (crossed || dist(best_count) <= tol_) break;  // next pass would undo it, or close enough
    }
    // Still outside the tolerance (the prefixes step over it): single moves,
    // one candidate at a time from the top of the list, closest kept.
    for (int polish = 0; polish < 2 && dist(*count) > tol_; ++polish) {
      const bool too_many = *count > o_.target;
      const std::vector<uint64_t> cand =
          too_many ? merge_candidates(*cut, ne, keep_split) : split_candidates(*cut, ne);
      OctreeCut trial, best_cut;
      uint64_t best_count = *count;
      for (size_t i = 0; i < std::min<size_t>(cand.size(), 12); ++i) {
        trial = *cut;
        too_many ? merge(&trial, cand[i]) : split(&trial, cand[i]);
        uint64_t f;
        if (Status s = evaluate(trial, &f); !s.ok()) return s;
        if (dist(f) < dist(best_count)) best_count = f, best_cut = trial;
        if (dist(f) <= tol_) break;
      }
      if (best_count == *count) break;
      *cut = best_cut;
      *count = best_count;
    }
    return evaluate(*cut, count);  // leave run_ and nodes_ on the cut
  }

  uint32_t measurements_ = 0, evaluations_ = 0;
  std::vector<float> bad_, sum_;  // per cluster of run_, model units
  std::vector<uint64_t> nodes_;   // per cluster of run_: its cell
  uint64_t tol_ = 0;              // counts within this of the target meet it

 private:
  Clusterer& cl_;
  const Octree& tree_;
  RefineOptions o_;
  ClusterRun* run_;
  double extent_ = 1.0;
  std::vector<std::vector<uint32_t>> first_child_;
  RefineShared own_;
  RefineShared* shared_ = nullptr;
};

}  // namespace

double reference_objective(double mean, double max, double ref_mean, double ref_max) {
  const double a = mean / ref_mean, b = max / ref_max;
  return std::max(a, b) + 0.1 * std::min(a, b);
}

double reference_rank(double mean, double max, double ref_mean, double ref_max) {
  const double worst = std::max(mean / ref_mean, max / ref_max);
  // Objectives of results below the reference are under 1.1; minus 10, they
  // all come before any worse ratio (>= 0).
  return worst < 1.0 - kReferenceMargin ? reference_objective(mean, max, ref_mean, ref_max) - 10.0
                                        : worst;
}

Status refine_octree_cut(Clusterer& clusterer, const Octree& tree, const RefineOptions& options,
                         std::vector<OctreeCut> starts, ClusterRun* run, RefineInfo* info,
                         RefineShared* shared) {
  *info = RefineInfo{};
  if (starts.empty()) return Status::error(StatusCode::kInvalidArgument, "refine: no starting cut");
  Refiner r(clusterer, tree, options, run);
  if (Status s = r.init(shared); !s.ok()) return s;
  const MeshView& in = clusterer.mesh();
  // Every measurement here uses one density, thinner than `quadcell
  // measure`'s 10 face samples per triangle (which a rerun with --measure
  // reports): samples_per_face of the larger mesh's triangles, within the
  // budget; vertices (Metro's Hausdorff includes them) thinned to the
  // budget as well.
  const double n_max = double(std::max<uint64_t>(in.triangle_count, options.target));
  const double spf = std::min(options.samples_per_face, double(options.sample_budget) / n_max);
  const uint32_t stride = uint32_t(
      std::max<uint64_t>(1, (in.vertex_count + options.sample_budget - 1) / options.sample_budget));
  info->samples_per_face = spf;
  const uint64_t target = options.target;
  auto dist = [&](uint64_t f) { return f > target ? f - target : target - f; };

  // Fit every start to the target. The window a cut's count must stay in:
  // the tolerance, or, where no start gets that close (a small target on a
  // coarse tree), as close as the closest start got.
  std::vector<uint64_t> counts(starts.size());
  uint64_t window = UINT64_MAX;
  for (size_t i = 0; i < starts.size(); ++i) {
    // Measured first, so the fit splits and merges by where the error is.
    NodeErrors ne;
    Score sc;
    if (Status s = r.evaluate(starts[i], &counts[i]); !s.ok()) return s;
    const bool reference = options.measure_reference && i + 1 == starts.size();
    if (dist(counts[i]) > r.tol_ || reference) {
      if (Status s = r.measure(spf, stride, &sc); !s.ok()) return s;
      r.spread(&ne);
    }
    if (reference) {
      info->reference_mean = sc.mean;
      info->reference_max = sc.max;
    }
    if (dist(counts[i]) > r.tol_)
      if (Status s = r.fit(&starts[i], ne, nullptr, &counts[i]); !s.ok()) return s;
    window = std::min(window, dist(counts[i]));
  }
  window = std::max(window, r.tol_);
  Judge judge{options.reference_mean, options.reference_max};
  if (options.measure_reference) judge = Judge{info->reference_mean, info->reference_max};
  // Begin from the last start (the level equal to the uniform grid, when
  // given) unless an earlier one beats it on both measures.
  OctreeCut best;
  Score best_score;
  Kept safe, lowest;
  std::vector<float> best_bad, best_sum;
  std::vector<uint64_t> best_nodes;
  for (size_t j = starts.size(); j-- > 0;) {
    if (dist(counts[j]) > window) continue;
    uint64_t f;
    if (Status s = r.evaluate(starts[j], &f); !s.ok()) return s;
    Score sc;
    if (Status s = r.measure(spf, stride, &sc); !s.ok()) return s;
    offer(judge, starts[j], sc, &safe, &lowest);
    if (best.chosen.empty() || judge.better(sc, best_score)) {
      best = starts[j];
      best_score = sc;
      best_bad = r.bad_;
      best_sum = r.sum_;
      best_nodes = r.nodes_;
    }
  }
  info->start_mean = best_score.mean;
  info->start_max = best_score.max;

  // Rounds: split the clusters of largest measured distance (for the max)
  // or largest summed distance (for the mean), refit the count, keep a
  // Pareto gain. Each ranking tries a broad step, then narrower ones.
  OctreeCut split_set;
  split_set.chosen.resize(tree.depth + 1);
  for (uint32_t round = 0; round < options.rounds; ++round) {
    r.bad_ = best_bad;
    r.sum_ = best_sum;
    r.nodes_ = best_nodes;
    NodeErrors ne;
    r.spread(&ne);
    bool accepted = false;
    for (int ranking = 0; ranking < 2 && !accepted; ++ranking) {
      const std::vector<float>& key = ranking == 0 ? best_bad : best_sum;
      std::vector<uint32_t> order;
      for (uint32_t i = 0; i < best_nodes.size(); ++i)
        if (node_level(best_nodes[i]) < tree.depth) order.push_back(i);
      std::sort(order.begin(), order.end(),
                [&](uint32_t a, uint32_t b) { return key[a] != key[b] ? key[a] > key[b] : a < b; });
      for (size_t k = std::max<size_t>(1, order.size() / 32); k > 0 && !accepted;
           k = k > 1 ? std::max<size_t>(1, k / 8) : 0) {
        OctreeCut cand = best;
        for (uint32_t l = 0; l <= tree.depth; ++l)
          split_set.chosen[l].assign(tree.levels[l].keys.size(), 0);
        for (size_t i = 0; i < std::min(k, order.size()); ++i) {
          const uint64_t n = best_nodes[order[i]];
          r.split(&cand, n);
          split_set.chosen[node_level(n)][node_index(n)] = 1;
        }
        uint64_t f;
        if (Status s = r.fit(&cand, ne, &split_set, &f); !s.ok()) return s;
        if (dist(f) > window) continue;
        Score sc;
        if (Status s = r.measure(spf, stride, &sc); !s.ok()) return s;
        offer(judge, cand, sc, &safe, &lowest);
        if (judge.better(sc, best_score)) {
          best = cand;
          best_score = sc;
          best_bad = r.bad_;
          best_sum = r.sum_;
          best_nodes = r.nodes_;
          accepted = true;
          ++info->accepted;
        }
      }
    }
    if (!accepted) break;
  }
  if (judge.has_reference()) {
    Kept& k = safe.any ? safe : lowest;
    best = std::move(k.cut);
    best_score = k.score;
  }
  uint64_t f;
  if (Status s = r.evaluate(best, &f); !s.ok()) return s;  // leave `run` on the chosen cut
  info->mean = best_score.mean;
  info->max = best_score.max;
  info->measurements = r.measurements_;
  info->cut = std::move(best);
  return Status::success();
}

}  // namespace qc
