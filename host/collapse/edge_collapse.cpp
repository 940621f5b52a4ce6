#include "collapse/edge_collapse.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace qc {
namespace {

// A changed triangle must keep its normal within acos(0.05) (about 87
// degrees) of the old one: <= 0 would let a triangle fold onto its
// neighbour's plane edge-on, and a zero-area result has no normal at all.
constexpr double kFlipCosine = 0.05;
// The solve's box: the edge's bounding box grown by this fraction of the edge
// length on every side, so a crease's corner slightly off the edge is found
// but an ill-conditioned sum cannot throw the vertex far away.
constexpr double kBoxMargin = 0.25;

// One candidate collapse; a < b, and b merges into a. Valid while both ends
// still carry the versions they had when it was pushed (lazy invalidation).
struct Entry {
  double cost;
  uint32_t a, b;
  uint32_t stamp_a, stamp_b;
  float p[3];
  float t;  // p projected on a -> b, in [0, 1]: the attributes' blend
};

// std heap order (a max-heap): least cost on top, ties to the lower pair. A
// type, not a function, so the heap's comparisons inline.
struct LowerPriority {
  bool operator()(const Entry& x, const Entry& y) const {
    if (x.cost != y.cost) return x.cost > y.cost;
    if (x.a != y.a) return x.a > y.a;
    return x.b > y.b;
  }
};

QuadricD quadric_sum(const QuadricD& x, const QuadricD& y) {
  QuadricD s;
  s.a00 = x.a00 + y.a00;
  s.a01 = x.a01 + y.a01;
  s.a02 = x.a02 + y.a02;
  s.a11 = x.a11 + y.a11;
  s.a12 = x.a12 + y.a12;
  s.a22 = x.a22 + y.a22;
  s.b0 = x.b0 + y.b0;
  s.b1 = x.b1 + y.b1;
  s.b2 = x.b2 + y.b2;
  s.c = x.c + y.c;
  s.w = x.w + y.w;
  return s;
}

bool quadric_finite(const QuadricD& q) {
  const double v[] = {q.a00, q.a01, q.a02, q.a11, q.a12, q.a22, q.b0, q.b1, q.b2, q.c, q.w};
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

void cross(const double u[3], const double v[3], double out[3]) {
  out[0] = u[1] * v[2] - u[2] * v[1];
  out[1] = u[2] * v[0] - u[0] * v[2];
  out[2] = u[0] * v[1] - u[1] * v[0];
}

double dot(const double u[3], const double v[3]) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; }

void triangle_normal(const double* p0, const double* p1, const double* p2, double n[3]) {
  const double e1[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
  const double e2[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
  cross(e1, e2, n);
}

// The robust solve's minimiser, directly, for a sum of full rank: where the
// least eigenvalue is at least QC_EIGEN_CUTOFF of the largest (which
// det / trace^3 >= QC_EIGEN_CUTOFF guarantees for a positive semi-definite
// matrix, as lambda_min >= det / lambda_max^2 and lambda_max <= trace), the
// pseudo-inverse drops nothing and is the inverse, so a cofactor inverse
// gives the same point up to rounding, without the eigen-decomposition
// (most candidates of a clustered mesh's collapse). The clamp walks from
// the mean toward it as solve_quadric's does. False: take solve_quadric.
bool solve_full_rank(const QuadricD& q, const double mean[3], const double lo[3],
                     const double hi[3], double out[3]) {
  if (!(q.w > 0.0)) return false;
  const double c00 = q.a11 * q.a22 - q.a12 * q.a12, c01 = q.a02 * q.a12 - q.a01 * q.a22,
               c02 = q.a01 * q.a12 - q.a02 * q.a11, c11 = q.a00 * q.a22 - q.a02 * q.a02,
               c12 = q.a01 * q.a02 - q.a00 * q.a12, c22 = q.a00 * q.a11 - q.a01 * q.a01;
  const double det = q.a00 * c00 + q.a01 * c01 + q.a02 * c02;
  const double trace = q.a00 + q.a11 + q.a22;
  if (!(trace > 0.0) || !(det >= QC_EIGEN_CUTOFF * trace * trace * trace)) return false;
  const double r[3] = {-(q.b0 + q.a00 * mean[0] + q.a01 * mean[1] + q.a02 * mean[2]),
                       -(q.b1 + q.a01 * mean[0] + q.a11 * mean[1] + q.a12 * mean[2]),
                       -(q.b2 + q.a02 * mean[0] + q.a12 * mean[1] + q.a22 * mean[2])};
  const double y[3] = {(c00 * r[0] + c01 * r[1] + c02 * r[2]) / det,
                       (c01 * r[0] + c11 * r[1] + c12 * r[2]) / det,
                       (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det};
  double t = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double target = mean[k] + y[k];
    if (target > hi[k] && y[k] > 0) t = std::min(t, (hi[k] - mean[k]) / y[k]);
    if (target < lo[k] && y[k] < 0) t = std::min(t, (lo[k] - mean[k]) / y[k]);
  }
  t = std::max(t, 0.0);
  for (int k = 0; k < 3; ++k) out[k] = std::clamp(mean[k] + t * y[k], lo[k], hi[k]);
  return true;
}

Status invalid(std::string message) {
  return Status::error(StatusCode::kInvalidArgument, "collapse_edges: " + std::move(message));
}

Status check_input(const std::vector<float>* positions, const std::vector<uint32_t>* indices,
                   const std::vector<QuadricD>& quadrics, const CollapseOptions& options,
                   const std::vector<float>* normals, const std::vector<float>* uvs,
                   const std::vector<float>* colors) {
  if (!positions || !indices) return invalid("positions and indices must not be null");
  if (positions->size() % 3 != 0)
    return invalid("positions hold " + std::to_string(positions->size()) +
                   " floats, not a multiple of 3");
  if (indices->size() % 3 != 0)
    return invalid("indices hold " + std::to_string(indices->size()) +
                   " entries, not a multiple of 3");
  const size_t n = positions->size() / 3;
  if (n >= std::numeric_limits<uint32_t>::max() ||
      indices->size() / 3 >= std::numeric_limits<uint32_t>::max())
    return invalid("more than 2^32 - 1 vertices or triangles");
  if (quadrics.size() != n)
    return invalid(std::to_string(quadrics.size()) + " vertex quadrics for " + std::to_string(n) +
                   " vertices");
  const struct {
    const std::vector<float>* v;
    size_t width;
    const char* name;
  } attributes[] = {{normals, 3, "normals"}, {uvs, 2, "uvs"}, {colors, 4, "colors"}};
  for (const auto& a : attributes)
    if (a.v && !a.v->empty() && a.v->size() != a.width * n)
      return invalid(std::string(a.name) + " hold " + std::to_string(a.v->size()) +
                     " floats, not " + std::to_string(a.width) + " per vertex (" +
                     std::to_string(a.width * n) + ")");
  if (!(options.boundary_weight >= 0) || !std::isfinite(options.boundary_weight))
    return invalid("boundary_weight must be finite and >= 0");
  if (!(options.max_error >= 0) || !std::isfinite(options.max_error))
    return invalid("max_error must be finite and >= 0");
  for (size_t i = 0; i < positions->size(); ++i)
    if (!std::isfinite((*positions)[i]))
      return invalid("vertex " + std::to_string(i / 3) + " has a non-finite coordinate");
  for (size_t v = 0; v < n; ++v)
    if (!quadric_finite(quadrics[v]))
      return invalid("vertex " + std::to_string(v) + "'s quadric is not finite");
  const uint32_t* t = indices->data();
  for (size_t i = 0; i < indices->size(); i += 3) {
    for (int k = 0; k < 3; ++k)
      if (t[i + k] >= n)
        return invalid("triangle " + std::to_string(i / 3) + " uses vertex " +
                       std::to_string(t[i + k]) + ", out of range for " + std::to_string(n) +
                       " vertices");
    if (t[i] == t[i + 1] || t[i + 1] == t[i + 2] || t[i] == t[i + 2])
      return invalid("triangle " + std::to_string(i / 3) + " repeats a vertex");
  }
  return Status::success();
}

enum class Outcome { kCollapsed, kStale, kTooMany, kRefusedLink, kRefusedFlip };

class Collapser {
 public:
  Collapser(const std::vector<float>& positions, const std::vector<uint32_t>& indices,
            std::vector<QuadricD> quadrics, const CollapseOptions& options,
            std::vector<float>* normals, std::vector<float>* uvs, std::vector<float>* colors)
      : options_(options),
        n_(uint32_t(positions.size() / 3)),
        m_(uint32_t(indices.size() / 3)),
        pos_(positions.begin(), positions.end()),
        tri_(indices),
        tri_alive_(m_, 1),
        q_(std::move(quadrics)),
        version_(n_, 0),
        refused_(n_, 0),
        done_(n_, 0),
        normals_(normals && !normals->empty() ? normals : nullptr),
        uvs_(uvs && !uvs->empty() ? uvs : nullptr),
        colors_(colors && !colors->empty() ? colors : nullptr),
        live_(m_) {
    build_refs();
  }

  void run(CollapseStats* stats) {
    if (live_ <= options_.target_triangles) return;
    add_boundary_constraints();
    push_initial_edges();
    while (live_ > options_.target_triangles && !heap_.empty()) {
      if (heap_.size() > heap_limit_) drop_stale_entries();
      std::pop_heap(heap_.begin(), heap_.end(), LowerPriority());
      const Entry e = heap_.back();
      heap_.pop_back();
      if (!valid(e)) continue;
      if (options_.max_error > 0 && e.cost > options_.max_error) break;
      switch (try_collapse(e)) {
        case Outcome::kCollapsed:
          ++stats->collapses;
          stats->max_error = std::max(stats->max_error, e.cost);
          break;
        case Outcome::kRefusedLink:
          ++stats->refused_link;
          refused_[e.a] = refused_[e.b] = 1;
          break;
        case Outcome::kRefusedFlip:
          ++stats->refused_flip;
          refused_[e.a] = refused_[e.b] = 1;
          break;
        case Outcome::kStale:
        case Outcome::kTooMany:
          break;
      }
    }
  }

  // The result, compacted: used vertices in their input order, live
  // triangles in theirs.
  void write(std::vector<float>* positions, std::vector<uint32_t>* indices) {
    std::vector<uint32_t> remap(n_, kUnused);
    for (uint32_t t = 0; t < m_; ++t)
      if (tri_alive_[t])
        for (int k = 0; k < 3; ++k) remap[tri_[3 * t + k]] = 1;  // used: numbered below
    uint32_t used = 0;
    for (uint32_t v = 0; v < n_; ++v)
      if (remap[v] != kUnused) remap[v] = used++;
    positions->resize(3 * size_t(used));
    for (uint32_t v = 0; v < n_; ++v)
      if (remap[v] != kUnused)
        for (int k = 0; k < 3; ++k) (*positions)[3 * size_t(remap[v]) + k] = float(pos_[3 * v + k]);
    compact_attribute(normals_, 3, remap, used);
    compact_attribute(uvs_, 2, remap, used);
    compact_attribute(colors_, 4, remap, used);
    indices->clear();
    indices->reserve(3 * size_t(live_));
    for (uint32_t t = 0; t < m_; ++t)
      if (tri_alive_[t])
        for (int k = 0; k < 3; ++k) indices->push_back(remap[tri_[3 * t + k]]);
  }

 private:
  static constexpr uint32_t kUnused = std::numeric_limits<uint32_t>::max();

  // Per-vertex triangle lists: a CSR built once. A collapse writes the kept
  // vertex's merged list at the end of refs_; when that would pass the
  // reserved capacity every list is compacted in place of the old ones, so
  // the loop never allocates. Dead triangles leave lazily (compact_list).
  void build_refs() {
    ref_start_.assign(n_, 0);
    ref_count_.assign(n_, 0);
    for (uint32_t i = 0; i < 3 * m_; ++i) ++ref_count_[tri_[i]];
    uint32_t s = 0;
    for (uint32_t v = 0; v < n_; ++v) {
      ref_start_[v] = s;
      s += ref_count_[v];
      ref_count_[v] = 0;
    }
    refs_.reserve(6 * size_t(m_) + 64);
    ref_limit_ = refs_.capacity();
    refs_.resize(3 * size_t(m_));
    for (uint32_t t = 0; t < m_; ++t)
      for (int k = 0; k < 3; ++k) {
        const uint32_t v = tri_[3 * t + k];
        refs_[ref_start_[v] + ref_count_[v]++] = t;
      }
    spare_.reserve(ref_limit_);
  }

  void compact_list(uint32_t v) {
    uint32_t* r = refs_.data() + ref_start_[v];
    uint32_t kept = 0;
    for (uint32_t i = 0; i < ref_count_[v]; ++i)
      if (tri_alive_[r[i]]) r[kept++] = r[i];
    ref_count_[v] = kept;
  }

  void compact_all() {
    spare_.clear();
    for (uint32_t v = 0; v < n_; ++v) {
      const uint32_t start = uint32_t(spare_.size());
      for (uint32_t i = 0; i < ref_count_[v]; ++i) {
        const uint32_t t = refs_[ref_start_[v] + i];
        if (tri_alive_[t]) spare_.push_back(t);
      }
      ref_start_[v] = start;
      ref_count_[v] = uint32_t(spare_.size()) - start;
    }
    refs_.swap(spare_);
  }

  bool has(uint32_t t, uint32_t v) const {
    return tri_[3 * t] == v || tri_[3 * t + 1] == v || tri_[3 * t + 2] == v;
  }

  // The corners of v's live triangles other than v, sorted, with
  // multiplicity: a neighbour listed once shares a border edge with v.
  void neighbours(uint32_t v, std::vector<uint32_t>* out) {
    compact_list(v);
    out->clear();
    const uint32_t* r = refs_.data() + ref_start_[v];
    for (uint32_t i = 0; i < ref_count_[v]; ++i)
      for (int k = 0; k < 3; ++k) {
        const uint32_t w = tri_[3 * r[i] + k];
        if (w != v) out->push_back(w);
      }
    std::sort(out->begin(), out->end());
  }

  static void unique_in_place(std::vector<uint32_t>* v) {
    v->erase(std::unique(v->begin(), v->end()), v->end());
  }

  static bool on_border(const std::vector<uint32_t>& sorted_ring) {
    for (size_t i = 0; i < sorted_ring.size();) {
      size_t j = i + 1;
      while (j < sorted_ring.size() && sorted_ring[j] == sorted_ring[i]) ++j;
      if (j - i == 1) return true;
      i = j;
    }
    return false;
  }

  const double* p(uint32_t v) const { return &pos_[3 * size_t(v)]; }

  // The plane through each border edge perpendicular to its triangle,
  // weighted by boundary_weight times the edge length squared, added to both
  // ends (Garland & Heckbert 1997, section 6).
  void add_boundary_constraints() {
    if (!(options_.boundary_weight > 0)) return;
    for (uint32_t a = 0; a < n_; ++a) {
      neighbours(a, &ring_a_);
      for (size_t i = 0; i < ring_a_.size(); ++i) {
        const uint32_t w = ring_a_[i];
        const bool single =
            (i == 0 || ring_a_[i - 1] != w) && (i + 1 == ring_a_.size() || ring_a_[i + 1] != w);
        if (!single || w < a) continue;
        uint32_t t = 0;
        const uint32_t* r = refs_.data() + ref_start_[a];
        for (uint32_t j = 0; j < ref_count_[a]; ++j)
          if (has(r[j], w)) t = r[j];
        double n[3];
        triangle_normal(p(tri_[3 * t]), p(tri_[3 * t + 1]), p(tri_[3 * t + 2]), n);
        const double e[3] = {p(w)[0] - p(a)[0], p(w)[1] - p(a)[1], p(w)[2] - p(a)[2]};
        double c[3];
        cross(e, n, c);
        const double len = std::sqrt(dot(c, c));
        if (!(len > 0)) continue;
        const double u[3] = {c[0] / len, c[1] / len, c[2] / len};
        const double d = -dot(u, p(a));
        const double weight = options_.boundary_weight * dot(e, e);
        QuadricD k;
        k.a00 = weight * u[0] * u[0];
        k.a01 = weight * u[0] * u[1];
        k.a02 = weight * u[0] * u[2];
        k.a11 = weight * u[1] * u[1];
        k.a12 = weight * u[1] * u[2];
        k.a22 = weight * u[2] * u[2];
        k.b0 = weight * d * u[0];
        k.b1 = weight * d * u[1];
        k.b2 = weight * d * u[2];
        k.c = weight * d * d;
        k.w = weight;
        q_[a] = quadric_sum(q_[a], k);
        q_[w] = quadric_sum(q_[w], k);
      }
    }
  }

  // The placement of least summed error among the robust solve (about the
  // midpoint, clamped to the grown edge box), the two ends and the midpoint;
  // every candidate rounded to float first, as it will be stored.
  Entry make_entry(uint32_t a, uint32_t b) const {
    const QuadricD q = quadric_sum(q_[a], q_[b]);
    const double* pa = p(a);
    const double* pb = p(b);
    const double e[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    const double len2 = dot(e, e);
    const double margin = kBoxMargin * std::sqrt(len2);
    double mid[3], lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      mid[k] = 0.5 * (pa[k] + pb[k]);
      lo[k] = std::min(pa[k], pb[k]) - margin;
      hi[k] = std::max(pa[k], pb[k]) + margin;
    }
    double solved[3];
    if (!solve_full_rank(q, mid, lo, hi, solved)) solve_quadric(q, mid, lo, hi, solved);
    const double* candidates[4] = {solved, pa, pb, mid};
    Entry best{};
    best.a = a;
    best.b = b;
    best.stamp_a = version_[a];
    best.stamp_b = version_[b];
    best.cost = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 4; ++i) {
      const double* c = candidates[i];
      const float f[3] = {float(c[0]), float(c[1]), float(c[2])};
      const double x[3] = {f[0], f[1], f[2]};
      double err = quadric_error(q, x);
      err = err >= 0 ? err : err < 0 ? 0.0 : std::numeric_limits<double>::infinity();  // NaN: inf
      if (i == 0 || err < best.cost) {
        best.cost = err;
        best.p[0] = f[0], best.p[1] = f[1], best.p[2] = f[2];
      }
    }
    double tt = 0;
    if (len2 > 0) {
      const double d[3] = {best.p[0] - pa[0], best.p[1] - pa[1], best.p[2] - pa[2]};
      tt = std::clamp(dot(d, e) / len2, 0.0, 1.0);
    }
    best.t = float(tt);
    return best;
  }

  bool valid(const Entry& e) const {
    return version_[e.a] == e.stamp_a && version_[e.b] == e.stamp_b;
  }

  // Most pushed entries go stale; a heap of them costs cache misses on every
  // pop. Rebuilt without them when it has grown to twice its size after the
  // last rebuild: linear work, paid for by the pushes since. The pop order is
  // the total order of (cost, a, b), so it does not depend on the rebuild.
  void drop_stale_entries() {
    heap_.erase(
        std::remove_if(heap_.begin(), heap_.end(), [this](const Entry& e) { return !valid(e); }),
        heap_.end());
    std::make_heap(heap_.begin(), heap_.end(), LowerPriority());
    heap_limit_ = std::max<size_t>(2 * heap_.size(), 1024);
  }

  void push_edge(uint32_t v, uint32_t w) {
    heap_.push_back(make_entry(std::min(v, w), std::max(v, w)));
    std::push_heap(heap_.begin(), heap_.end(), LowerPriority());
  }

  void push_initial_edges() {
    heap_.reserve(4 * size_t(n_) + 64);
    for (uint32_t a = 0; a < n_; ++a) {
      neighbours(a, &ring_a_);
      unique_in_place(&ring_a_);
      for (uint32_t w : ring_a_)
        if (w > a) heap_.push_back(make_entry(a, w));
    }
    std::make_heap(heap_.begin(), heap_.end(), LowerPriority());
    heap_limit_ = std::max<size_t>(2 * heap_.size(), 1024);
  }

  // Would moving `moved` (a corner of live triangle t) to np turn t's normal
  // too far or take its area away?
  bool flips(uint32_t t, uint32_t moved, const double np[3]) const {
    const double* c[3];
    const double* nc[3];
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = tri_[3 * t + k];
      c[k] = p(v);
      nc[k] = v == moved ? np : c[k];
    }
    double n0[3], n1[3];
    triangle_normal(c[0], c[1], c[2], n0);
    triangle_normal(nc[0], nc[1], nc[2], n1);
    const double l0 = dot(n0, n0);
    if (!(l0 > 0)) return false;  // degenerate already: no normal to keep
    const double l1 = dot(n1, n1);
    return !(dot(n0, n1) > kFlipCosine * std::sqrt(l0 * l1));
  }

  Outcome try_collapse(const Entry& e) {
    const uint32_t a = e.a, b = e.b;
    compact_list(a);
    compact_list(b);
    // The edge's triangles and their third corners.
    third_.clear();
    uint32_t removed = 0;
    for (uint32_t i = 0; i < ref_count_[a]; ++i) {
      const uint32_t t = refs_[ref_start_[a] + i];
      if (!has(t, b)) continue;
      ++removed;
      for (int k = 0; k < 3; ++k) {
        const uint32_t w = tri_[3 * t + k];
        if (w != a && w != b) third_.push_back(w);
      }
    }
    if (removed == 0) return Outcome::kStale;
    if (live_ - removed < options_.target_triangles) return Outcome::kTooMany;
    std::sort(third_.begin(), third_.end());
    unique_in_place(&third_);

    // Link condition. Two border vertices may join only along their border
    // edge: otherwise the borders touch at one vertex (a pinch).
    neighbours(a, &ring_a_);
    neighbours(b, &ring_b_);
    if (removed != 1 && on_border(ring_a_) && on_border(ring_b_)) return Outcome::kRefusedLink;
    unique_in_place(&ring_a_);
    unique_in_place(&ring_b_);
    common_.clear();
    std::set_intersection(ring_a_.begin(), ring_a_.end(), ring_b_.begin(), ring_b_.end(),
                          std::back_inserter(common_));
    if (common_ != third_) return Outcome::kRefusedLink;
    // No triangle of a (without b) may turn into a copy of one of b's: the
    // tetrahedron case, where the vertex links agree but the edge opposite
    // the collapse is in both links, so it would end with two copies of one
    // triangle (and the edges between them shared by four).
    if (third_.size() >= 2) {
      opposite_.clear();
      for (uint32_t i = 0; i < ref_count_[a]; ++i) {
        const uint32_t t = refs_[ref_start_[a] + i];
        if (!has(t, b)) opposite_.push_back(opposite_key(t, a));
      }
      std::sort(opposite_.begin(), opposite_.end());
      for (uint32_t i = 0; i < ref_count_[b]; ++i) {
        const uint32_t t = refs_[ref_start_[b] + i];
        if (!has(t, a) &&
            std::binary_search(opposite_.begin(), opposite_.end(), opposite_key(t, b)))
          return Outcome::kRefusedLink;
      }
    }

    const double np[3] = {e.p[0], e.p[1], e.p[2]};
    for (uint32_t v : {a, b})
      for (uint32_t i = 0; i < ref_count_[v]; ++i) {
        const uint32_t t = refs_[ref_start_[v] + i];
        if (!has(t, v == a ? b : a) && flips(t, v, np)) return Outcome::kRefusedFlip;
      }

    collapse(e, removed);
    return Outcome::kCollapsed;
  }

  uint64_t opposite_key(uint32_t t, uint32_t v) const {
    uint32_t o[2], n = 0;
    for (int k = 0; k < 3; ++k)
      if (tri_[3 * t + k] != v) o[n++] = tri_[3 * t + k];
    return (uint64_t(std::min(o[0], o[1])) << 32) | std::max(o[0], o[1]);
  }

  static void blend(std::vector<float>* attr, int width, uint32_t a, uint32_t b, float t) {
    float* x = attr->data() + size_t(width) * a;
    const float* y = attr->data() + size_t(width) * b;
    for (int k = 0; k < width; ++k) x[k] = x[k] + t * (y[k] - x[k]);
  }

  void collapse(const Entry& e, uint32_t removed) {
    const uint32_t a = e.a, b = e.b;
    for (int k = 0; k < 3; ++k) pos_[3 * size_t(a) + k] = e.p[k];
    q_[a] = quadric_sum(q_[a], q_[b]);
    if (normals_) {
      float* na = normals_->data() + 3 * size_t(a);
      const float* nb = normals_->data() + 3 * size_t(b);
      const float keep[3] = {e.t < 0.5f ? na[0] : nb[0], e.t < 0.5f ? na[1] : nb[1],
                             e.t < 0.5f ? na[2] : nb[2]};
      blend(normals_, 3, a, b, e.t);
      const float len = std::sqrt(na[0] * na[0] + na[1] * na[1] + na[2] * na[2]);
      for (int k = 0; k < 3; ++k) na[k] = len > 0 ? na[k] / len : keep[k];
    }
    if (uvs_) blend(uvs_, 2, a, b, e.t);
    if (colors_) blend(colors_, 4, a, b, e.t);

    // b's triangles: those with a die, the rest take a in b's place.
    for (uint32_t i = 0; i < ref_count_[b]; ++i) {
      const uint32_t t = refs_[ref_start_[b] + i];
      if (has(t, a)) {
        tri_alive_[t] = 0;
      } else {
        for (int k = 0; k < 3; ++k)
          if (tri_[3 * t + k] == b) tri_[3 * t + k] = a;
      }
    }
    live_ -= removed;
    ++version_[a];
    ++version_[b];

    // a's merged list at the end of refs_.
    if (refs_.size() + ref_count_[a] + ref_count_[b] > ref_limit_) compact_all();
    const uint32_t start = uint32_t(refs_.size());
    for (uint32_t v : {a, b})
      for (uint32_t i = 0; i < ref_count_[v]; ++i) {
        const uint32_t t = refs_[ref_start_[v] + i];
        if (tri_alive_[t]) refs_.push_back(t);
      }
    ref_start_[a] = start;
    ref_count_[a] = uint32_t(refs_.size()) - start;
    ref_count_[b] = 0;

    // Re-queue a's edges, and every edge of a neighbour that had one refused:
    // its surroundings changed, so it may pass now. Each edge once.
    ++round_;
    done_[a] = round_;
    refused_[a] = 0;
    neighbours(a, &ring_a_);
    unique_in_place(&ring_a_);
    retry_.clear();
    for (uint32_t w : ring_a_)
      if (refused_[w]) {
        refused_[w] = 0;
        ++version_[w];
        retry_.push_back(w);
      }
    for (uint32_t w : ring_a_) push_edge(a, w);
    for (uint32_t w : retry_) {
      done_[w] = round_;
      neighbours(w, &ring_b_);
      unique_in_place(&ring_b_);
      for (uint32_t x : ring_b_)
        if (done_[x] != round_) push_edge(w, x);
    }
  }

  void compact_attribute(std::vector<float>* attr, int width, const std::vector<uint32_t>& remap,
                         uint32_t used) {
    if (!attr) return;
    // remap is increasing over the used vertices, so in place is safe.
    for (uint32_t v = 0; v < n_; ++v)
      if (remap[v] != kUnused)
        for (int k = 0; k < width; ++k)
          (*attr)[size_t(width) * remap[v] + k] = (*attr)[size_t(width) * v + k];
    attr->resize(size_t(width) * used);
  }

  const CollapseOptions options_;
  const uint32_t n_, m_;
  std::vector<double> pos_;  // float values held in double: what is written out
  std::vector<uint32_t> tri_;
  std::vector<uint8_t> tri_alive_;
  std::vector<QuadricD> q_;
  std::vector<uint32_t> version_;
  std::vector<uint8_t> refused_;  // an edge at this vertex was refused since it last changed
  std::vector<uint32_t> done_;    // the round in which this vertex's edges were re-queued
  uint32_t round_ = 0;
  std::vector<uint32_t> ref_start_, ref_count_, refs_, spare_;
  size_t ref_limit_ = 0;
  std::vector<Entry> heap_;
  size_t heap_limit_ = 0;
  std::vector<uint32_t> ring_a_, ring_b_, third_, common_, retry_;
  std::vector<uint64_t> opposite_;
  std::vector<float>* normals_;
  std::vector<float>* uvs_;
  std::vector<float>* colors_;
  uint64_t live_;
};

}  // namespace

Status collapse_edges(std::vector<float>* positions, std::vector<uint32_t>* indices,
                      std::vector<QuadricD> vertex_quadrics, const CollapseOptions& options,
                      std::vector<float>* normals, std::vector<float>* uvs,
                      std::vector<float>* colors, CollapseStats* stats) {
  Status s = check_input(positions, indices, vertex_quadrics, options, normals, uvs, colors);
  if (!s.ok()) return s;
  CollapseStats local;
  Collapser c(*positions, *indices, std::move(vertex_quadrics), options, normals, uvs, colors);
  c.run(&local);
  c.write(positions, indices);
  if (stats) *stats = local;
  return Status::success();
}

}  // namespace qc
