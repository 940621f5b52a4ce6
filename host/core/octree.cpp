#include "core/octree.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace qc {
namespace {

void add_quadric(QcCellQuadric& dst, const QcCellQuadric& src) {
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) dst.q[k] += src.q[k];
}

void fill_centres(const GridSpec& leaf, OctreeLevel* level) {
  const size_t n = level->keys.size();
  level->centres.resize(3 * n);
  const double cell = leaf.extent / double(level->resolution);
  for (size_t c = 0; c < n; ++c) {
    uint32_t xyz[3];
    morton_decode(level->keys[c], xyz);
    for (int a = 0; a < 3; ++a)
      level->centres[3 * c + a] = float(double(leaf.params.origin[a]) + (xyz[a] + 0.5) * cell);
  }
}

}  // namespace

size_t Octree::memory_bytes() const {
  size_t b = vertex_leaf.size() * sizeof(uint32_t);
  for (const auto& l : levels)
    b += l.keys.size() * (sizeof(uint64_t) + sizeof(uint32_t) + 6 * sizeof(float) + sizeof(double));
  return b;
}

Status build_octree(Clusterer& clusterer, ComputeBackend& backend, const SimplifyOptions& options,
                    uint32_t depth, Octree* tree, StageTimes* times) {
  // The finest level: the ordinary stages at 2^depth cells per axis. This
  // is the only pass over the triangles.
  ClusterRun leaf;
  if (Status s = clusterer.run(float(uint32_t(1) << depth), Need::kQuadrics, &leaf); !s.ok())
    return s;
  *tree = Octree{};
  tree->depth = depth;
  tree->levels.resize(depth + 1);
  tree->leaf_grid = leaf.grid;
  {
    OctreeLevel& l = tree->levels[depth];
    l.resolution = float(uint32_t(1) << depth);
    l.keys = leaf.cells.keys;
    l.representatives = std::move(leaf.cells.representatives);
    l.errors = std::move(leaf.cells.errors);
  }
  tree->vertex_leaf = leaf.cells.vertex_cell;

  // Coarser levels: sum children into parents. Keys are sorted, so a
  // parent's children are consecutive and its index grows with theirs.
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<QcCellQuadric> child_quadrics = std::move(leaf.cells.quadrics);
  CellTable level_cells;
  level_cells.vertex_cell = std::move(leaf.cells.vertex_cell);  // becomes vertex -> level cell
  for (int lev = int(depth) - 1; lev >= 0; --lev) {
    OctreeLevel& child = tree->levels[size_t(lev) + 1];
    OctreeLevel& parent = tree->levels[size_t(lev)];
    parent.resolution = float(uint32_t(1) << lev);
    level_cells.keys.clear();
    level_cells.quadrics.clear();
    child.parent.resize(child.keys.size());
    for (size_t i = 0; i < child.keys.size(); ++i) {
      const uint64_t pk = child.keys[i] >> 3;
      if (level_cells.keys.empty() || level_cells.keys.back() != pk) {
        level_cells.keys.push_back(pk);
        level_cells.quadrics.push_back(QcCellQuadric{});
      }
      child.parent[i] = uint32_t(level_cells.keys.size() - 1);
      add_quadric(level_cells.quadrics.back(), child_quadrics[i]);
    }
    for (uint32_t& c : level_cells.vertex_cell)
      if (c != QC_NO_CELL) c = child.parent[c];
    backend.cells_changed(level_cells);
    // Each level is solved by the backend like any grid: same quadrics,
    // same solve, so level L is exactly the uniform grid of 2^L cells.
    const GridSpec g = make_grid(clusterer.bounds(), parent.resolution, clusterer.mesh().vertex_count,
                                 options.weight);
    if (Status s = backend.solve_representatives(clusterer.vertices(), g, options.representative,
                                                 &level_cells);
        !s.ok())
      return s;
    parent.keys = level_cells.keys;
    parent.representatives = level_cells.representatives;
    parent.errors = level_cells.errors;
    child_quadrics.swap(level_cells.quadrics);
  }
  for (auto& l : tree->levels) fill_centres(tree->leaf_grid, &l);
  if (times) {
    *times = clusterer.times();
    times->solve_representatives +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return Status::success();
}

void cut_octree(const Octree& tree, const CutPolicy& policy, double diagonal, double extent,
                CellTable* clusters, uint32_t* levels_used_min, uint32_t* levels_used_max) {
  // Thresholds are compared in normalised units (longest extent = 1).
  const double base = extent > 0 ? policy.error * diagonal / extent : 0.0;
  auto threshold = [&](const OctreeLevel& l, size_t c) {
    if (!policy.has_focus) return base;
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double d = double(l.centres[3 * c + a]) - policy.focus[a];
      d2 += d * d;
    }
    // DeCoro & Tatarchuk warp the cluster map around the viewer; here the
    // threshold scales with distance instead: E at falloff x diagonal,
    // finer nearer (down to E/8), coarser farther.
    return base * std::max(std::sqrt(d2) / (policy.falloff * diagonal), 0.125);
  };

  // Top-down: a cell is chosen when no ancestor was and its error is within
  // the threshold (the finest level always chooses). owner[c] names the
  // chosen cell covering c as (level, index).
  const uint32_t depth = tree.depth;
  std::vector<uint8_t> owner_level_prev, owner_level;
  std::vector<uint32_t> owner_index_prev, owner_index;
  for (uint32_t lev = 0; lev <= depth; ++lev) {
    const OctreeLevel& l = tree.levels[lev];
    const size_t n = l.keys.size();
    owner_level.assign(n, 0xff);
    owner_index.assign(n, 0);
    const std::vector<uint32_t>* parent_of = lev > 0 ? &tree.levels[lev].parent : nullptr;
    // levels[lev].parent maps lev -> lev-1 (filled for every level but the root)
    for (size_t c = 0; c < n; ++c) {
      if (lev > 0) {
        const uint32_t p = (*parent_of)[c];
        if (owner_level_prev[p] != 0xff) {
          owner_level[c] = owner_level_prev[p];
          owner_index[c] = owner_index_prev[p];
          continue;
        }
      }
      // A zero threshold means "no error allowed": the finest level, even
      // where a flat region's coarse cells measure exactly zero.
      const double t = threshold(l, c);
      if (lev == depth || (t > 0.0 && l.errors[c] <= t)) {
        owner_level[c] = uint8_t(lev);
        owner_index[c] = uint32_t(c);
      }
    }
    owner_level_prev.swap(owner_level);
    owner_index_prev.swap(owner_index);
  }
  // Now *_prev hold the finest level. Chosen cells cover contiguous runs of
  // leaves in Morton order, so numbering clusters in leaf order numbers them
  // in Morton order of the chosen cells.
  const size_t nleaf = owner_level_prev.size();
  std::vector<uint32_t> leaf_cluster(nleaf);
  clusters->keys.clear();
  clusters->representatives.clear();
  clusters->errors.clear();
  uint32_t lo = depth, hi = 0;
  for (size_t i = 0; i < nleaf; ++i) {
    const uint8_t lev = owner_level_prev[i];
    const uint32_t idx = owner_index_prev[i];
    const bool same = i > 0 && owner_level_prev[i - 1] == lev && owner_index_prev[i - 1] == idx;
    if (!same) {
      const OctreeLevel& l = tree.levels[lev];
      clusters->keys.push_back(l.keys[idx] << (3 * (depth - lev)));
      for (int a = 0; a < 3; ++a) clusters->representatives.push_back(l.representatives[3 * idx + a]);
      clusters->errors.push_back(l.errors[idx]);
      lo = std::min<uint32_t>(lo, lev);
      hi = std::max<uint32_t>(hi, lev);
    }
    leaf_cluster[i] = uint32_t(clusters->keys.size() - 1);
  }
  clusters->vertex_cell.resize(tree.vertex_leaf.size());
  for (size_t v = 0; v < tree.vertex_leaf.size(); ++v) {
    const uint32_t leaf = tree.vertex_leaf[v];
    clusters->vertex_cell[v] = leaf == QC_NO_CELL ? QC_NO_CELL : leaf_cluster[leaf];
  }
  if (levels_used_min) *levels_used_min = lo;
  if (levels_used_max) *levels_used_max = hi;
}

void level_cells(const Octree& tree, uint32_t level, CellTable* cells) {
  const OctreeLevel& l = tree.levels[level];
  cells->keys = l.keys;
  cells->representatives = l.representatives;
  cells->errors = l.errors;
  // leaf -> level, through the parent links
  std::vector<uint32_t> up(tree.levels[tree.depth].keys.size());
  for (size_t i = 0; i < up.size(); ++i) up[i] = uint32_t(i);
  for (uint32_t lev = tree.depth; lev > level; --lev)
    for (uint32_t& c : up) c = tree.levels[lev].parent[c];
  cells->vertex_cell.resize(tree.vertex_leaf.size());
  for (size_t v = 0; v < tree.vertex_leaf.size(); ++v)
    cells->vertex_cell[v] = tree.vertex_leaf[v] == QC_NO_CELL ? QC_NO_CELL : up[tree.vertex_leaf[v]];
}

}  // namespace qc
