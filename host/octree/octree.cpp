#include "octree/octree.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/out_of_memory.h"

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

// The levels above the finest: keys (a parent's key is its child's >> 3,
// sorted, so a parent's children are consecutive) and child -> parent links.
void build_levels(Octree* tree) {
  for (int lev = int(tree->depth) - 1; lev >= 0; --lev) {
    OctreeLevel& child = tree->levels[size_t(lev) + 1];
    OctreeLevel& parent = tree->levels[size_t(lev)];
    parent.resolution = std::ldexp(tree->base, lev);
    parent.keys.clear();
    child.parent.resize(child.keys.size());
    for (size_t i = 0; i < child.keys.size(); ++i) {
      const uint64_t pk = child.keys[i] >> 3;
      if (parent.keys.empty() || parent.keys.back() != pk) parent.keys.push_back(pk);
      child.parent[i] = uint32_t(parent.keys.size() - 1);
    }
  }
}

uint64_t mix64(uint64_t x) {  // splitmix64's finaliser: a bijection with good avalanche
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ull;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace

uint32_t probabilistic_level(uint32_t vertex, uint32_t round, uint32_t depth) {
  // Consecutive rounds take consecutive levels (mod depth) from a
  // hash-chosen start, so a vertex never writes one level twice and with
  // depth rounds writes every level once.
  const uint32_t start = uint32_t(mix64(uint64_t(vertex) ^ 0x243f6a8885a308d3ull) % depth);
  return 1 + (start + round) % depth;
}

uint64_t probabilistic_slot(uint32_t level, uint64_t key, uint64_t slots) {
  // (level, key) as one integer: a sentinel bit above the key's 3 x level
  // bits (the linear-octree encoding), so cells of different levels differ.
  return mix64(((uint64_t(1) << (3 * level)) | key) ^ 0x13198a2e03707344ull) & (slots - 1);
}

namespace {

uint64_t next_pow2(uint64_t x) {
  uint64_t p = 1;
  while (p < x) p <<= 1;
  return p;
}

}  // namespace

size_t Octree::memory_bytes() const {
  size_t b = vertex_leaf.size() * sizeof(uint32_t);
  for (const auto& l : levels)
    b += l.keys.size() * (sizeof(uint64_t) + sizeof(uint32_t) + 6 * sizeof(float) + sizeof(double));
  return b;
}

Status check_probabilistic_options(uint32_t writes, uint32_t depth, uint64_t capacity) {
  if (writes < 1 || writes > depth)
    return Status::error(StatusCode::kInvalidArgument, "octree writes per vertex must be in 1.." +
                                                           std::to_string(depth) + " (the depth)");
  if (capacity == 0) return Status::success();
  if ((capacity & (capacity - 1)) != 0 || capacity > (uint64_t(1) << 31))
    return Status::error(
        StatusCode::kInvalidArgument,
        "octree capacity must be a power of two up to 2^31 slots, not " + std::to_string(capacity));
  // The table alone: a key and a quadric per slot.
  const uint64_t bytes = capacity * (sizeof(uint64_t) + sizeof(QcCellQuadric));
  if (const uint64_t memory = usable_memory_bytes(); bytes > memory)
    return Status::error(StatusCode::kOutOfMemory,
                         "octree capacity " + std::to_string(capacity) + " needs " +
                             std::to_string(bytes >> 20) + " MiB for its table, more than the " +
                             std::to_string(memory >> 20) + " MiB this process may use");
  return Status::success();
}

namespace {

Status build_octree_exact(Clusterer& clusterer, ComputeBackend& backend,
                          const SimplifyOptions& options, uint32_t depth, Octree* tree,
                          StageTimes* times, float base) {
  // The finest level: the ordinary stages at base x 2^depth cells per axis.
  // This is the only pass over the triangles.
  ClusterRun leaf;
  if (Status s = clusterer.run(std::ldexp(base, int(depth)), Need::kQuadrics, &leaf); !s.ok())
    return s;
  *tree = Octree{};
  tree->depth = depth;
  tree->base = base;
  tree->levels.resize(depth + 1);
  tree->leaf_grid = leaf.grid;
  {
    OctreeLevel& l = tree->levels[depth];
    l.resolution = std::ldexp(base, int(depth));
    l.keys = leaf.cells.keys;
    l.representatives = std::move(leaf.cells.representatives);
    l.errors = std::move(leaf.cells.errors);
  }
  tree->vertex_leaf = leaf.cells.vertex_cell;
  uint64_t peak_cells = leaf.cells.quadrics.size();

  // Coarser levels: sum children into parents. Keys are sorted, so a
  // parent's children are consecutive and its index grows with theirs.
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<QcCellQuadric> child_quadrics = std::move(leaf.cells.quadrics);
  CellTable level_cells;
  level_cells.vertex_cell = std::move(leaf.cells.vertex_cell);  // becomes vertex -> level cell
  for (int lev = int(depth) - 1; lev >= 0; --lev) {
    OctreeLevel& child = tree->levels[size_t(lev) + 1];
    OctreeLevel& parent = tree->levels[size_t(lev)];
    parent.resolution = std::ldexp(base, lev);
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
    peak_cells =
        std::max<uint64_t>(peak_cells, child_quadrics.size() + level_cells.quadrics.size());
    for (uint32_t& c : level_cells.vertex_cell)
      if (c != QC_NO_CELL) c = child.parent[c];
    backend.cells_changed(level_cells);
    // Each level is solved by the backend like any grid: same quadrics,
    // same solve, so level L is exactly the uniform grid of base x 2^L cells.
    const GridSpec g = make_grid(clusterer.bounds(), parent.resolution,
                                 clusterer.mesh().vertex_count, options.weight);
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
  tree->info.build_bytes = peak_cells * sizeof(QcCellQuadric);
  if (times) {
    *times = clusterer.times();
    times->solve_representatives +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return Status::success();
}

// DeCoro & Tatarchuk's probabilistic octree (I3D 2007, section "probabilistic
// octree"; GPU Gems 3 ch. 5), as the issue and the paper's abstract describe
// it (the search tools here reached only the abstract and title pages, so
// the details below are this build's, stated): the tree is pointer-free, a
// hash table of fixed capacity addressed by (level, cell); colliding cells
// are not resolved but share a slot, so their quadrics merge; and to bound
// the writes per vertex, each vertex writes its quadric contributions (its
// incident triangles' plane quadrics, as in the exact build) to one
// randomly chosen level instead of all of them, so each cell's quadric is
// the sum over a random sample of its vertices (scale is irrelevant: the
// minimiser and the RMS error sqrt(Q(x)/W) are ratios). The "random" level
// is a hash of the vertex index, so runs are reproducible.
//
// What is ours: `writes` > 1 writes that many distinct levels per vertex
// (all of them reproduce the exact build up to fixed-point rounding); the
// set of occupied cells per level still comes from binning the vertices
// (exact keys, as the cut needs parent links), and a cell no vertex wrote is
// known to be unsampled: it gets the mean position and an infinite error,
// so cuts refine past it instead of mistaking "no sample" for "flat" (a
// finite stand-in such as the cell's diagonal ties every unsampled cell of a
// level at one threshold, and the count then jumps across targets).
//
// Backend stages are reused: the hash slots are a CellTable whose "cells"
// are the slots and whose vertex_cell sends each vertex to the slot of its
// chosen level, so the backend's own accumulate_quadrics does the insertion,
// collisions included; each level is then gathered from the table and solved
// by the backend's solve_representatives like any grid.
Status build_octree_probabilistic(Clusterer& clusterer, ComputeBackend& backend,
                                  const SimplifyOptions& options, uint32_t depth, Octree* tree,
                                  StageTimes* times, float base) {
  const uint32_t writes = options.octree_writes;
  const uint64_t capacity = options.octree_capacity;
  if (Status s = check_probabilistic_options(writes, depth, capacity); !s.ok()) return s;
  const auto t_start = std::chrono::steady_clock::now();
  ClusterRun leaf;
  if (Status s = clusterer.run(std::ldexp(base, int(depth)), Need::kCells, &leaf); !s.ok())
    return s;
  *tree = Octree{};
  tree->depth = depth;
  tree->base = base;
  tree->levels.resize(depth + 1);
  tree->leaf_grid = leaf.grid;
  tree->levels[depth].resolution = std::ldexp(base, int(depth));
  tree->levels[depth].keys = leaf.cells.keys;
  tree->vertex_leaf = std::move(leaf.cells.vertex_cell);
  build_levels(tree);
  const std::vector<uint64_t>& leaf_keys = tree->levels[depth].keys;
  const std::vector<uint32_t>& vertex_leaf = tree->vertex_leaf;
  const size_t nv = vertex_leaf.size();

  // Which cells some vertex writes: level L is written by v in round
  // (L - 1 - start(v)) mod depth, which must be < writes. One sweep per
  // level, climbing vertex -> cell as the exact build does.
  std::vector<uint8_t> start(nv);
  for (size_t v = 0; v < nv; ++v)
    start[v] = uint8_t(probabilistic_level(uint32_t(v), 0, depth) - 1);
  std::vector<std::vector<uint8_t>> written(depth + 1);
  std::vector<uint32_t> vc(vertex_leaf);
  uint64_t written_cells = 0;
  for (uint32_t lev = depth; lev >= 1; --lev) {
    written[lev].assign(tree->levels[lev].keys.size(), 0);
    for (size_t v = 0; v < nv; ++v) {
      if (vc[v] == QC_NO_CELL) continue;
      if ((lev - 1 + depth - start[v]) % depth < writes) written[lev][vc[v]] = 1;
    }
    for (uint8_t w : written[lev]) written_cells += w;
    const std::vector<uint32_t>& parent = tree->levels[lev].parent;
    for (uint32_t& c : vc)
      if (c != QC_NO_CELL) c = parent[c];
  }
  const uint64_t slots = capacity ? capacity : next_pow2(std::max<uint64_t>(4 * written_cells, 64));
  {  // collisions: written cells whose slot another written cell shares
    std::vector<uint64_t> used;
    used.reserve(written_cells);
    for (uint32_t lev = 1; lev <= depth; ++lev)
      for (size_t c = 0; c < written[lev].size(); ++c)
        if (written[lev][c])
          used.push_back(probabilistic_slot(lev, tree->levels[lev].keys[c], slots));
    std::sort(used.begin(), used.end());
    uint64_t collided = 0;
    for (size_t i = 0; i < used.size();) {
      size_t j = i;
      while (j < used.size() && used[j] == used[i]) ++j;
      if (j - i > 1) collided += j - i;
      i = j;
    }
    tree->info.collided_cells = collided;
  }

  // The table: a CellTable of `slots` cells (keys 0..slots-1, ascending as
  // the contract asks), filled by the backend's accumulate_quadrics once per
  // round. A slot can receive a triangle three times per round, so with
  // several rounds the fixed-point scale drops ceil(log2 writes) bits to
  // keep the sums from overflowing.
  int shift_drop = 0;
  while ((1u << shift_drop) < writes) ++shift_drop;
  ClusterRun table;
  table.grid = tree->leaf_grid;
  table.grid.quadric_shift -= shift_drop;
  table.grid.params.quadric_factor = std::ldexp(1.0f, table.grid.quadric_shift);
  table.cells.keys.resize(slots);
  for (uint64_t i = 0; i < slots; ++i) table.cells.keys[i] = i;
  table.cells.vertex_cell.resize(nv);
  table.binned = true;
  for (uint32_t r = 0; r < writes; ++r) {
    for (size_t v = 0; v < nv; ++v) {
      const uint32_t l = vertex_leaf[v];
      if (l == QC_NO_CELL) {
        table.cells.vertex_cell[v] = QC_NO_CELL;
        continue;
      }
      const uint32_t lev = 1 + (start[v] + r) % depth;
      table.cells.vertex_cell[v] =
          uint32_t(probabilistic_slot(lev, leaf_keys[l] >> (3 * (depth - lev)), slots));
    }
    backend.cells_changed(table.cells);
    if (Status s = clusterer.accumulate(&table, r > 0); !s.ok()) return s;
  }
  table.cells.vertex_cell = {};
  table.cells.keys = {};

  // Every level: gather its cells' slots and solve them with the backend.
  // The root is the whole mesh: the table's total is every round's full
  // sum, so total / writes is the exact root quadric.
  const auto t_solve = std::chrono::steady_clock::now();
  CellTable lc;
  lc.vertex_cell = vertex_leaf;
  uint64_t unsampled = 0, peak_cells = 0;
  for (int lev = int(depth); lev >= 0; --lev) {
    OctreeLevel& l = tree->levels[size_t(lev)];
    const size_t n = l.keys.size();
    lc.keys = l.keys;
    lc.quadrics.assign(n, QcCellQuadric{});
    peak_cells = std::max<uint64_t>(peak_cells, n);
    if (lev == 0) {
      for (int k = 0; k < QC_QUADRIC_TERMS; ++k) {
        __int128 sum = 0;
        for (const QcCellQuadric& q : table.cells.quadrics) sum += q.q[k];
        lc.quadrics[0].q[k] = int64_t(sum / __int128(writes));
      }
    } else {
      for (size_t c = 0; c < n; ++c)
        if (written[size_t(lev)][c])
          lc.quadrics[c] =
              table.cells.quadrics[probabilistic_slot(uint32_t(lev), l.keys[c], slots)];
    }
    backend.cells_changed(lc);
    GridSpec g =
        make_grid(clusterer.bounds(), l.resolution, clusterer.mesh().vertex_count, options.weight);
    g.quadric_shift = table.grid.quadric_shift;
    g.params.quadric_factor = table.grid.params.quadric_factor;
    if (Status s =
            backend.solve_representatives(clusterer.vertices(), g, options.representative, &lc);
        !s.ok())
      return s;
    l.representatives = lc.representatives;
    l.errors = lc.errors;
    if (lev > 0) {
      // No sample: above the finest level the cut must refine (an infinite
      // error); the finest level is chosen whatever its error, so there it
      // records the bound every cell error obeys, its diagonal.
      const double unknown = lev == int(depth) ? std::sqrt(3.0) / double(l.resolution)
                                               : std::numeric_limits<double>::infinity();
      for (size_t c = 0; c < n; ++c)
        if (!written[size_t(lev)][c]) {
          l.errors[c] = unknown;
          ++unsampled;
        }
      for (uint32_t& c : lc.vertex_cell)
        if (c != QC_NO_CELL) c = l.parent[c];
    }
  }
  for (auto& l : tree->levels) fill_centres(tree->leaf_grid, &l);
  tree->info.probabilistic = true;
  tree->info.writes = writes;
  tree->info.slots = slots;
  tree->info.written_cells = written_cells;
  tree->info.unsampled_cells = unsampled;
  tree->info.build_bytes =
      slots * (sizeof(QcCellQuadric) + sizeof(uint64_t)) + peak_cells * sizeof(QcCellQuadric);
  if (times) {
    *times = clusterer.times();
    times->solve_representatives +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_solve).count();
    (void)t_start;
  }
  return Status::success();
}

}  // namespace

Status build_octree(Clusterer& clusterer, ComputeBackend& backend, const SimplifyOptions& options,
                    uint32_t depth, Octree* tree, StageTimes* times, float base) {
  StageLabel stage("building the octree");
  if (!(base >= 1.0f) || !(std::ldexp(double(base), int(depth)) <= double(QC_MAX_GRID)))
    return Status::error(
        StatusCode::kInvalidArgument,
        "octree base resolution must be at least 1 with base x 2^depth at most 2^21");
  if (options.octree_build == OctreeBuild::kProbabilistic)
    return build_octree_probabilistic(clusterer, backend, options, depth, tree, times, base);
  return build_octree_exact(clusterer, backend, options, depth, tree, times, base);
}

void octree_build_stats(const Octree& tree, SimplifyStats* stats) {
  const OctreeBuildInfo& i = tree.info;
  stats->octree.build = i.probabilistic ? "probabilistic" : "exact";
  stats->octree.build_bytes = i.build_bytes;
  stats->octree.slots = i.slots;
  stats->octree.written_cells = i.written_cells;
  stats->octree.collided_cells = i.collided_cells;
  stats->octree.unsampled_cells = i.unsampled_cells;
}

namespace {

// kCutErrorFloor x the cell's edge, times 1..2 by a hash of the cell: the
// floored cells of a level would otherwise all switch at one threshold (on
// the 10M blob, 2.12M -> 2.53M triangles at once, across a 2.5M target);
// spread, they switch a few at a time. Their order carries no geometric
// preference (their quadric error is zero), so a fixed pseudo-random one is
// as good as any and keeps cuts reproducible on every backend.
double floor_error(const OctreeLevel& l, size_t c) {
  const double spread =
      1.0 + double(mix64(l.keys[c] ^ (uint64_t(l.resolution) << 40)) >> 11) * 0x1p-53;
  return kCutErrorFloor / double(l.resolution) * spread;
}

}  // namespace

void threshold_cut(const Octree& tree, const CutPolicy& policy, double diagonal, double extent,
                   OctreeCut* cut) {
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
  // the threshold (the finest level always chooses). covered[c]: c or an
  // ancestor is chosen.
  const uint32_t depth = tree.depth;
  cut->chosen.assign(depth + 1, {});
  std::vector<uint8_t> covered_prev, covered;
  for (uint32_t lev = 0; lev <= depth; ++lev) {
    const OctreeLevel& l = tree.levels[lev];
    const size_t n = l.keys.size();
    std::vector<uint8_t>& chosen = cut->chosen[lev];
    chosen.assign(n, 0);
    covered.assign(n, 0);
    for (size_t c = 0; c < n; ++c) {
      if (lev > 0 && covered_prev[l.parent[c]]) {
        covered[c] = 1;
        continue;
      }
      // A zero threshold means "no error allowed": the finest level, even
      // where a flat region's coarse cells measure exactly zero.
      const double t = threshold(l, c);
      if (lev == depth || (t > 0.0 && std::max(l.errors[c], floor_error(l, c)) <= t))
        chosen[c] = covered[c] = 1;
    }
    covered_prev.swap(covered);
  }
}

void level_cut(const Octree& tree, uint32_t level, OctreeCut* cut) {
  cut->chosen.assign(tree.depth + 1, {});
  for (uint32_t lev = 0; lev <= tree.depth; ++lev)
    cut->chosen[lev].assign(tree.levels[lev].keys.size(), lev == level ? 1 : 0);
}

void cut_clusters(const Octree& tree, const OctreeCut& cut, CellTable* clusters,
                  uint32_t* levels_used_min, uint32_t* levels_used_max,
                  std::vector<uint64_t>* cluster_nodes) {
  // owner[c] names the chosen cell covering c as (level, index), top-down.
  const uint32_t depth = tree.depth;
  std::vector<uint8_t> owner_level_prev, owner_level;
  std::vector<uint32_t> owner_index_prev, owner_index;
  for (uint32_t lev = 0; lev <= depth; ++lev) {
    const OctreeLevel& l = tree.levels[lev];
    const size_t n = l.keys.size();
    owner_level.assign(n, 0xff);
    owner_index.assign(n, 0);
    for (size_t c = 0; c < n; ++c) {
      if (lev > 0 && owner_level_prev[l.parent[c]] != 0xff) {
        owner_level[c] = owner_level_prev[l.parent[c]];
        owner_index[c] = owner_index_prev[l.parent[c]];
      } else if (cut.chosen[lev][c]) {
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
  if (cluster_nodes) cluster_nodes->clear();
  uint32_t lo = depth, hi = 0;
  for (size_t i = 0; i < nleaf; ++i) {
    const uint8_t lev = owner_level_prev[i];
    const uint32_t idx = owner_index_prev[i];
    const bool same = i > 0 && owner_level_prev[i - 1] == lev && owner_index_prev[i - 1] == idx;
    if (!same) {
      const OctreeLevel& l = tree.levels[lev];
      if (cluster_nodes) cluster_nodes->push_back(uint64_t(lev) << 32 | idx);
      clusters->keys.push_back(l.keys[idx] << (3 * (depth - lev)));
      for (int a = 0; a < 3; ++a)
        clusters->representatives.push_back(l.representatives[3 * idx + a]);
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

void cut_octree(const Octree& tree, const CutPolicy& policy, double diagonal, double extent,
                CellTable* clusters, uint32_t* levels_used_min, uint32_t* levels_used_max) {
  OctreeCut cut;
  threshold_cut(tree, policy, diagonal, extent, &cut);
  cut_clusters(tree, cut, clusters, levels_used_min, levels_used_max);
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
    cells->vertex_cell[v] =
        tree.vertex_leaf[v] == QC_NO_CELL ? QC_NO_CELL : up[tree.vertex_leaf[v]];
}

}  // namespace qc
