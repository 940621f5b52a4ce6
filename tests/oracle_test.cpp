// Independent oracles for the CPU reference stages. Each check recomputes a
// stage's result from first principles, from the documented contracts
// (layout.h, quadric.h, backend.h), without calling the helpers the stage
// uses: cell keys by a direct floor and a bit-by-bit Morton pack, quadrics
// and their minimisers in double with Eigen, duplicates with a std::set, and
// survivors by brute force. The CPU reference is the oracle the device
// backends are held to, so it needs one of its own.
#include <gtest/gtest.h>
#include <quadcell/quadcell.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "backends/registry.h"
#include "core/grid.h"
#include "core/layout.h"
#include "cpu/stages.h"
#include "pipeline/backend.h"
#include "test_meshes.h"
#include "test_support.h"

namespace qc::test {
namespace {

using Tri = std::array<uint32_t, 3>;
using Vec3 = Eigen::Vector3d;
constexpr double kFloatEps = 1.0 / (1 << 24);  // unit roundoff of float
constexpr double kCutoff = 1e-3;   // docs/design.md / quadric.h: singular values dropped below this
constexpr double kRoundings = 16;  // the float roundings a quadric term takes, with room

// ------------------------------------------------------------------ grid and keys

// The grid as layout.h documents it, built from the referenced vertices'
// box: scale is 1 / the longest extent, dims are the cells each axis needs
// at `resolution` cells along the longest one.
struct OracleGrid {
  QcGridParams p{};
  float box_min[3] = {0, 0, 0}, box_max[3] = {0, 0, 0};
  double box_hi[3] = {0, 0, 0};  // the box's top corner, normalised
};

std::vector<char> referenced_vertices(const Mesh& m) {
  std::vector<char> used(m.vertex_count(), 0);
  for (uint32_t i : m.indices) used[i] = 1;
  return used;
}

OracleGrid oracle_grid(const Mesh& m, float resolution) {
  OracleGrid g;
  const std::vector<char> used = referenced_vertices(m);
  bool any = false;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    if (!used[v]) continue;
    for (int a = 0; a < 3; ++a) {
      const float x = m.positions[3 * v + a];
      g.box_min[a] = any ? std::min(g.box_min[a], x) : x;
      g.box_max[a] = any ? std::max(g.box_max[a], x) : x;
    }
    any = true;
  }
  double extent = 0;
  for (int a = 0; a < 3; ++a)
    extent = std::max(extent, double(g.box_max[a]) - double(g.box_min[a]));
  if (extent <= 0) extent = 1;
  for (int a = 0; a < 3; ++a) g.p.origin[a] = g.box_min[a];
  g.p.scale = float(1.0 / extent);
  g.p.resolution = resolution;
  for (int a = 0; a < 3; ++a) {
    const double cells =
        std::ceil((double(g.box_max[a]) - double(g.box_min[a])) / extent * resolution);
    g.p.dims[a] = uint32_t(std::max(1.0, std::min(cells, std::ceil(double(resolution)))));
    g.box_hi[a] = (double(g.box_max[a]) - double(g.box_min[a])) * double(g.p.scale);
  }
  return g;
}

// The grid the stages get, read back into the oracle's form: only origin,
// scale, resolution and dims are taken from it.
OracleGrid oracle_grid_of(const Mesh& m, const GridSpec& spec) {
  OracleGrid g = oracle_grid(m, spec.params.resolution);
  g.p = spec.params;
  for (int a = 0; a < 3; ++a)
    g.box_hi[a] = (double(g.box_max[a]) - double(g.box_min[a])) * double(g.p.scale);
  return g;
}

// Morton layout (grid.h): bit i of x goes to bit 3i, of y to 3i+1, of z to 3i+2.
uint64_t pack_key(uint32_t x, uint32_t y, uint32_t z) {
  uint64_t key = 0;
  for (int i = 0; i < QC_MORTON_BITS; ++i) {
    key |= uint64_t((x >> i) & 1u) << (3 * i);
    key |= uint64_t((y >> i) & 1u) << (3 * i + 1);
    key |= uint64_t((z >> i) & 1u) << (3 * i + 2);
  }
  return key;
}

std::array<uint32_t, 3> unpack_key(uint64_t key) {
  std::array<uint32_t, 3> c = {0, 0, 0};
  for (int i = 0; i < QC_MORTON_BITS; ++i)
    for (int a = 0; a < 3; ++a) c[a] |= uint32_t((key >> (3 * i + a)) & 1u) << i;
  return c;
}

// u = (p - origin) * scale in float, as layout.h specifies and every backend computes it.
std::array<float, 3> normalised(const QcGridParams& g, const float* p) {
  std::array<float, 3> u;
  for (int a = 0; a < 3; ++a) u[a] = (p[a] - g.origin[a]) * g.scale;
  return u;
}

Vec3 normalised_d(const QcGridParams& g, const float* p) {
  const std::array<float, 3> u = normalised(g, p);
  return Vec3(u[0], u[1], u[2]);
}

// Cell coordinate = min(floor(u * resolution), dims - 1), u * resolution in float.
std::array<uint32_t, 3> cell_of(const QcGridParams& g, const float* p) {
  const std::array<float, 3> u = normalised(g, p);
  std::array<uint32_t, 3> c;
  for (int a = 0; a < 3; ++a) {
    const float scaled = u[a] * g.resolution;
    const double f = std::floor(double(scaled));
    c[a] = f <= 0 ? 0u : uint32_t(std::min(f, double(g.dims[a] - 1)));
  }
  return c;
}

struct Binning {
  std::vector<uint64_t> keys;         // occupied cells, ascending
  std::vector<uint32_t> vertex_cell;  // per vertex: index into keys, or QC_NO_CELL
};

Binning oracle_bin(const Mesh& m, const QcGridParams& g) {
  const std::vector<char> used = referenced_vertices(m);
  std::vector<uint64_t> vkey(m.vertex_count(), QC_NO_KEY);
  std::set<uint64_t> occupied;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    if (!used[v]) continue;
    const std::array<uint32_t, 3> c = cell_of(g, &m.positions[3 * v]);
    vkey[v] = pack_key(c[0], c[1], c[2]);
    occupied.insert(vkey[v]);
  }
  Binning b;
  b.keys.assign(occupied.begin(), occupied.end());
  b.vertex_cell.assign(m.vertex_count(), QC_NO_CELL);
  for (size_t v = 0; v < m.vertex_count(); ++v)
    if (vkey[v] != QC_NO_KEY)
      b.vertex_cell[v] =
          uint32_t(std::lower_bound(b.keys.begin(), b.keys.end(), vkey[v]) - b.keys.begin());
  return b;
}

// The reference's stages 1-3 on `grid`, one thread.
struct Reference {
  GridSpec grid;
  CellTable cells;
};

Reference run_reference(const Mesh& m, float resolution, Weight weight, Representative mode) {
  Reference r;
  const MeshBounds bounds = compute_bounds(m, weight);
  r.grid = make_grid(bounds, resolution, m.vertex_count(), weight);
  cpu::bin_vertices(m, bounds.referenced.data(), r.grid, &r.cells);
  r.cells.quadrics.assign(r.cells.cell_count(), QcCellQuadric{});
  cpu::accumulate_quadrics(m, 0, m.triangle_count(), r.grid, &r.cells);
  cpu::solve_representatives(m, r.grid, mode, &r.cells);
  return r;
}

void expect_binning(const Mesh& m, const OracleGrid& g, const CellTable& cells,
                    const std::string& what) {
  const Binning b = oracle_bin(m, g.p);
  ASSERT_EQ(cells.keys, b.keys) << what;
  ASSERT_EQ(cells.vertex_cell.size(), m.vertex_count()) << what;
  size_t wrong = 0;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    if (cells.vertex_cell[v] != b.vertex_cell[v] && ++wrong <= 5)
      ADD_FAILURE() << what << ": vertex " << v << " in cell " << cells.vertex_cell[v]
                    << ", oracle " << b.vertex_cell[v];
  }
  EXPECT_EQ(wrong, 0u) << what;
  // The float formula puts each vertex in the cell its exact position lies
  // in, up to float rounding: u carries <= 2 roundings, u * res one more.
  const double res = g.p.resolution, slack = 3 * kFloatEps * (1 + res);
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    if (b.vertex_cell[v] == QC_NO_CELL) continue;
    const std::array<uint32_t, 3> c = unpack_key(b.keys[b.vertex_cell[v]]);
    for (int a = 0; a < 3; ++a) {
      const double s = (double(m.positions[3 * v + a]) - g.p.origin[a]) * double(g.p.scale) * res;
      EXPECT_GE(s, c[a] - slack) << what << " vertex " << v;
      if (c[a] + 1 < g.p.dims[a]) {
        EXPECT_LE(s, c[a] + 1 + slack) << what << " vertex " << v;
      }
    }
  }
}

// ------------------------------------------------------------------ quadrics

// A cell's quadric in double (normalised coordinates), with an a-priori
// bound on how far the reference's float-per-triangle, fixed-point sum may
// lie from it in any term.
struct CellQuadric {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Vec3 b = Vec3::Zero();
  double c = 0, w = 0;
  double bound = 0;
  double rounding = 0;  // the sum of rho (oracle_quadrics) over the cell's planes
  double error(const Vec3& x) const { return x.dot(a * x) + 2 * b.dot(x) + c; }
};

double weight_of(double area, Weight weight) {
  return weight == Weight::kArea ? area : std::sqrt(area);
}

// Every triangle's plane quadric (weight area or sqrt(area), normalised
// units) added once per corner to the corner's cell, so a triangle with all
// three corners in one cell counts three times there (docs/design.md).
std::vector<CellQuadric> oracle_quadrics(const Mesh& m, const QcGridParams& g, const Binning& bin,
                                         Weight weight, int quadric_shift) {
  std::vector<CellQuadric> q(bin.keys.size());
  const double fixed_unit = std::ldexp(1.0, -quadric_shift);
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    const uint32_t* tri = &m.indices[3 * t];
    const Vec3 u0 = normalised_d(g, &m.positions[3 * size_t(tri[0])]);
    const Vec3 u1 = normalised_d(g, &m.positions[3 * size_t(tri[1])]);
    const Vec3 u2 = normalised_d(g, &m.positions[3 * size_t(tri[2])]);
    const Vec3 e1 = u1 - u0, e2 = u2 - u0;
    const Vec3 n = e1.cross(e2);
    const double len = n.norm();
    // The reference's float triangle_quadric starts from the same float u;
    // each of its terms takes about ten roundings, each within eps of the
    // term's scale w, after the normal's direction, from a cross product,
    // is within eps |e1||e2| / len (1 / sin of the corner angle) of this
    // one. So its terms lie within kRoundings rho of these, with rho as
    // below; where that leaves the normal's direction meaningless, they lie
    // anywhere within 3 w (|n| = 1, d^2 <= 3), with w itself that uncertain.
    const double w = len > 0 ? weight_of(0.5 * len, weight) : 0.0;
    const double spread = e1.norm() * e2.norm();
    double rho;
    if (kRoundings * kFloatEps * spread >= 0.5 * len) {
      rho = 3 * (w + weight_of(0.5 * (len + kRoundings * kFloatEps * spread), weight)) / kRoundings;
    } else {
      rho = w * kFloatEps * (1 + spread / len);
    }
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    Vec3 b = Vec3::Zero();
    double c = 0, d = 0;
    if (len > 0) {
      const Vec3 nn = n / len;
      d = -nn.dot(u0);
      a = w * nn * nn.transpose();
      b = w * d * nn;
      c = w * d * d;
    }
    for (int k = 0; k < 3; ++k) {
      CellQuadric& cq = q[bin.vertex_cell[tri[k]]];
      cq.a += a;
      cq.b += b;
      cq.c += c;
      cq.w += w;
      cq.rounding += rho;
      cq.bound += kRoundings * rho + fixed_unit;  // and the truncation to fixed point, per add
    }
  }
  return q;
}

void expect_quadrics(const std::vector<CellQuadric>& oracle, const CellTable& cells, int shift,
                     const std::string& what) {
  ASSERT_EQ(cells.quadrics.size(), oracle.size()) << what;
  const double unit = std::ldexp(1.0, -shift);
  size_t wrong = 0;
  for (size_t cell = 0; cell < oracle.size(); ++cell) {
    const CellQuadric& o = oracle[cell];
    const double expect[QC_QUADRIC_TERMS] = {o.a(0, 0), o.a(0, 1), o.a(0, 2), o.a(1, 1),
                                             o.a(1, 2), o.a(2, 2), o.b[0],    o.b[1],
                                             o.b[2],    o.c,       o.w};
    for (int k = 0; k < QC_QUADRIC_TERMS; ++k) {
      const double got = double(cells.quadrics[cell].q[k]) * unit;
      if (std::fabs(got - expect[k]) > o.bound && ++wrong <= 5)
        ADD_FAILURE() << what << ": cell " << cell << " term " << k << ": " << got << ", oracle "
                      << expect[k] << " (bound " << o.bound << ")";
    }
  }
  EXPECT_EQ(wrong, 0u) << what;
}

// The reference's own fixed-point quadrics in double, for the check of the
// solve alone: the only uncertainty left is the two solvers' double
// rounding, far below 1e-12 of the weight even through the cutoff's 1e3.
std::vector<CellQuadric> reference_quadrics(const CellTable& cells, int shift) {
  std::vector<CellQuadric> out(cells.cell_count());
  const double unit = std::ldexp(1.0, -shift);
  for (size_t c = 0; c < out.size(); ++c) {
    const int64_t* f = cells.quadrics[c].q;
    CellQuadric& q = out[c];
    q.a << f[QC_Q_A00], f[QC_Q_A01], f[QC_Q_A02], f[QC_Q_A01], f[QC_Q_A11], f[QC_Q_A12],
        f[QC_Q_A02], f[QC_Q_A12], f[QC_Q_A22];
    q.a *= unit;
    q.b = Vec3(double(f[QC_Q_B0]), double(f[QC_Q_B1]), double(f[QC_Q_B2])) * unit;
    q.c = double(f[QC_Q_C]) * unit;
    q.w = double(f[QC_Q_W]) * unit;
    q.bound = 1e-12 * std::fabs(q.w);
  }
  return out;
}

// The mean of each cell's vertices, normalised (from the float u, as the
// reference averages) and in model units (from the input floats).
struct CellMeans {
  std::vector<Vec3> normalised, model;
  std::vector<std::vector<uint32_t>> members;  // vertex ids, ascending
};

CellMeans oracle_means(const Mesh& m, const QcGridParams& g, const Binning& bin) {
  CellMeans r;
  const size_t nc = bin.keys.size();
  r.normalised.assign(nc, Vec3::Zero());
  r.model.assign(nc, Vec3::Zero());
  r.members.resize(nc);
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const uint32_t c = bin.vertex_cell[v];
    if (c == QC_NO_CELL) continue;
    r.normalised[c] += normalised_d(g, &m.positions[3 * v]);
    r.model[c] += Vec3(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]);
    r.members[c].push_back(uint32_t(v));
  }
  for (size_t c = 0; c < nc; ++c) {
    r.normalised[c] /= double(r.members[c].size());
    r.model[c] /= double(r.members[c].size());
  }
  return r;
}

// The cell's box in normalised units, cut to the mesh's box.
void cell_box(const OracleGrid& g, uint64_t key, Vec3* lo, Vec3* hi) {
  const std::array<uint32_t, 3> c = unpack_key(key);
  for (int a = 0; a < 3; ++a) {
    (*lo)[a] = std::min(double(c[a]) / g.p.resolution, g.box_hi[a]);
    (*hi)[a] = std::min(double(c[a] + 1) / g.p.resolution, g.box_hi[a]);
  }
}

// Choices the oracle cannot make for the reference, because float rounding
// decides them: whether an eigenvalue within `margin` of the cutoff is kept
// (bit i of `keep`: the i-th such eigenvalue), and, where the mean lies on
// or beyond a face of the box while the step's component across that face
// is within rounding of 0, whether that face stops the walk at once (bit a
// of `stop`: axis a) or does not stop it at all.
struct Ambiguity {
  double margin = 0;
  unsigned keep = 0, stop = 0;
};

struct Minimiser {
  Vec3 x;
  double sensitivity = 0;  // first-order bound on the effect of the reference's rounding
  int borderline = 0;      // eigenvalues within the margin of the cutoff
  unsigned faces = 0;      // axes whose face decision is left to rounding
};

// The pseudo-inverse minimiser about `mean`, keeping the eigen directions
// whose eigenvalue is at least kCutoff of the largest, then the point where
// the segment from the mean to it leaves the cell box.
Minimiser oracle_minimiser(const CellQuadric& q, const Vec3& mean, const Vec3& lo, const Vec3& hi,
                           const Ambiguity& choice) {
  Minimiser r;
  r.x = mean;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(q.a);
  const Vec3 lambda = es.eigenvalues();
  const double lmax = lambda.maxCoeff();
  if (!(lmax > 0) || !(q.w > 0)) return r;
  const Vec3 rhs = -(q.b + q.a * mean);
  Vec3 y = Vec3::Zero();
  bool kept[3];
  double lkept = INFINITY;
  for (int i = 0; i < 3; ++i) {
    kept[i] = lambda[i] >= kCutoff * lmax;
    if (std::fabs(lambda[i] - kCutoff * lmax) <= choice.margin)
      kept[i] = (choice.keep >> r.borderline++) & 1u;
    if (!kept[i]) continue;
    lkept = std::min(lkept, lambda[i]);
    const Vec3 v = es.eigenvectors().col(i);
    y += v * (v.dot(rhs) / lambda[i]);
  }
  double gap = lkept;  // between the kept and the dropped eigenvalues
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (kept[i] && !kept[j]) gap = std::min(gap, lambda[i] - lambda[j]);
  // The reference's matrix lies within 3 bound of this one (Frobenius),
  // its right-hand side within sqrt(3) bound + 3 bound |mean|; to first
  // order that moves y by these over the least kept eigenvalue, and turns
  // the kept directions by the matrix change over the gap to the dropped ones.
  const double da = 3 * q.bound;
  const double drhs = std::sqrt(3.0) * q.bound + da * mean.norm();
  const double dy = (drhs + da * y.norm()) / lkept + da / gap * y.norm();
  // Slab clipping of the ray mean + t y, t in [0, 1].
  double t_exit = 1.0;
  int exit_axis = -1;
  for (int a = 0; a < 3; ++a) {
    const bool on_face = mean[a] >= hi[a] || mean[a] <= lo[a];
    if (on_face && std::fabs(y[a]) <= dy) {
      r.faces |= 1u << a;
      if ((choice.stop >> a) & 1u) t_exit = 0, exit_axis = a;
      continue;
    }
    double t = INFINITY;
    if (y[a] > 0 && mean[a] + y[a] > hi[a]) t = (hi[a] - mean[a]) / y[a];
    if (y[a] < 0 && mean[a] + y[a] < lo[a]) t = (lo[a] - mean[a]) / y[a];
    if (t < t_exit) t_exit = t, exit_axis = a;
  }
  t_exit = std::max(t_exit, 0.0);
  r.x = mean + t_exit * y;
  for (int a = 0; a < 3; ++a) r.x[a] = std::min(std::max(r.x[a], lo[a]), hi[a]);
  // Stopped at a face, the point slides along it as y turns: the other axes
  // move by up to |y| / |y_exit| times the change of y.
  const double slide = exit_axis >= 0 && y[exit_axis] != 0 ? y.norm() / std::fabs(y[exit_axis]) : 0;
  r.sensitivity = dy * (1 + slide);
  return r;
}

// A representative (model units, float) in normalised units, with the
// rounding of the model-unit float it was stored as.
Vec3 to_normalised(const OracleGrid& g, const float* p, double* rounding) {
  Vec3 u;
  *rounding = 0;
  for (int a = 0; a < 3; ++a) {
    u[a] = (double(p[a]) - double(g.p.origin[a])) * double(g.p.scale);
    const double ulp = std::nextafter(std::fabs(p[a]), INFINITY) - std::fabs(p[a]);
    *rounding = std::max(*rounding, ulp * double(g.p.scale));
  }
  return u;
}

struct SolveReport {
  size_t cells = 0, borderline = 0, faces = 0, sensitive = 0;
  std::vector<double> tolerances;  // per cell, in cells
  double worst = 0;                // largest difference / tolerance
};

// Checks `reps` (3 floats per oracle cell; only cells with check[c]) as
// kQuadric representatives of the quadrics `q`. Tolerance per axis: 1e-5 of
// a cell for the two solvers' differences, the rounding of the stored
// float, and the first-order effect of q's uncertainty (CellQuadric::bound)
// on the minimiser. On the quadrics from the triangles that last term is
// what the reference's float per-triangle maths may legitimately do: small
// where the cell is well conditioned, up to the whole cell where the least
// kept eigenvalue is near the cutoff and the step is clamped. On the
// reference's own quadrics it vanishes and the check is 1e-5 of a cell.
SolveReport expect_quadric_representatives(const OracleGrid& g, const Binning& bin,
                                           const std::vector<CellQuadric>& q,
                                           const CellMeans& means, const std::vector<float>& reps,
                                           const std::vector<char>& check,
                                           const std::string& what) {
  SolveReport report;
  const double h = 1.0 / g.p.resolution;
  size_t wrong = 0;
  for (size_t c = 0; c < bin.keys.size(); ++c) {
    if (!check[c]) continue;
    ++report.cells;
    Vec3 lo, hi;
    cell_box(g, bin.keys[c], &lo, &hi);
    // Eigenvalues of the reference's matrix lie within its Frobenius
    // distance (<= 3 bound) of the oracle's: nearer the cutoff than that,
    // either rank is legitimate, and the reference must match one choice.
    Ambiguity choice;
    choice.margin = 3 * q[c].bound * (1 + kCutoff);
    const Minimiser m = oracle_minimiser(q[c], means.normalised[c], lo, hi, choice);
    report.borderline += m.borderline > 0;
    report.faces += m.faces != 0;
    double rounding;
    const Vec3 got = to_normalised(g, &reps[3 * c], &rounding);
    const double tol = 1e-5 * h + 2 * rounding + m.sensitivity;
    report.sensitive += m.sensitivity > 1e-5 * h;
    report.tolerances.push_back(tol / h);
    double d = (got - m.x).cwiseAbs().maxCoeff();
    for (choice.keep = 0; choice.keep < (1u << m.borderline); ++choice.keep)
      for (choice.stop = 0; choice.stop < 8; ++choice.stop) {
        if ((choice.stop & ~m.faces) != 0) continue;
        d = std::min(d, (got - oracle_minimiser(q[c], means.normalised[c], lo, hi, choice).x)
                            .cwiseAbs()
                            .maxCoeff());
      }
    report.worst = std::max(report.worst, d / tol);
    if (d > tol && ++wrong <= 5)
      ADD_FAILURE() << what << ": cell " << c << " key " << bin.keys[c] << " representative ("
                    << got.transpose() << "), oracle (" << m.x.transpose() << "), off by " << d / h
                    << " cells, tolerance " << tol / h << (m.borderline ? " (borderline rank)" : "")
                    << (m.faces ? " (mean on a face)" : "");
  }
  EXPECT_EQ(wrong, 0u) << what;
  return report;
}

void expect_mean_representatives(const OracleGrid& g, const CellMeans& means,
                                 const std::vector<float>& reps, const std::string& what) {
  size_t wrong = 0;
  const double extent = 1.0 / double(g.p.scale);
  for (size_t c = 0; c < means.model.size(); ++c)
    for (int a = 0; a < 3; ++a) {
      // The reference averages float-normalised positions and stores a
      // float: a few roundings of the extent and of the value.
      const double tol = 4 * kFloatEps * (extent + std::fabs(means.model[c][a]));
      if (std::fabs(reps[3 * c + a] - means.model[c][a]) > tol && ++wrong <= 5)
        ADD_FAILURE() << what << ": cell " << c << " axis " << a << ": " << reps[3 * c + a]
                      << ", oracle mean " << means.model[c][a];
    }
  EXPECT_EQ(wrong, 0u) << what;
}

// kVertex: the cell's input vertex of least quadric error. The reference's
// errors come from its own quadric, within 16 bound of the oracle's at any
// point of the unit cube (the monomials of A, b and c there sum to at most
// 16), so a vertex is an acceptable pick when its oracle error is within
// twice that of the least. (Exact ties, lowest index first, are checked on
// the hand-built plane, where every error is exactly 0.)
void expect_vertex_representatives(const Mesh& m, const OracleGrid& g,
                                   const std::vector<CellQuadric>& q, const CellMeans& means,
                                   const std::vector<float>& reps, const std::string& what) {
  size_t wrong = 0;
  for (size_t c = 0; c < q.size(); ++c) {
    const std::vector<uint32_t>& members = means.members[c];
    const float* got = &reps[3 * c];
    double best = INFINITY;
    for (uint32_t v : members)
      best = std::min(best, q[c].error(normalised_d(g.p, &m.positions[3 * v])));
    const double tol = 32 * q[c].bound + 1e-14 * q[c].w;
    // The lowest index among the acceptable vertices at the representative's position.
    uint32_t pick = QC_NO_CELL;
    for (uint32_t v : members) {
      const float* p = &m.positions[3 * size_t(v)];
      if (p[0] == got[0] && p[1] == got[1] && p[2] == got[2]) {
        pick = v;
        break;
      }
    }
    if (pick == QC_NO_CELL) {
      if (++wrong <= 5)
        ADD_FAILURE() << what << ": cell " << c << " representative is none of its vertices";
      continue;
    }
    const double e = q[c].error(normalised_d(g.p, &m.positions[3 * size_t(pick)]));
    if (e > best + tol && ++wrong <= 5)
      ADD_FAILURE() << what << ": cell " << c << " picked vertex " << pick << " error " << e
                    << ", least " << best << " (tolerance " << tol << ")";
  }
  EXPECT_EQ(wrong, 0u) << what;
}

// ------------------------------------------------------------------ survival and dedupe

// Cell triples of the triangles whose corners lie in three distinct cells, in input order.
std::vector<uint32_t> oracle_survivors(const Mesh& m, const Binning& bin, uint64_t* dropped) {
  std::vector<uint32_t> out;
  *dropped = 0;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    const uint32_t a = bin.vertex_cell[m.indices[3 * t]], b = bin.vertex_cell[m.indices[3 * t + 1]],
                   c = bin.vertex_cell[m.indices[3 * t + 2]];
    if (a == b || b == c || a == c) {
      ++*dropped;
      continue;
    }
    out.insert(out.end(), {a, b, c});
  }
  return out;
}

// Rotated so the smallest index comes first: rotation keeps the winding.
Tri rotate_min_first(Tri t) {
  std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
  return t;
}

// backend.h's contract: a triangle equal to a kept one (up to rotation) is
// a duplicate; with drop_opposite, one whose reversed winding was kept is
// dropped as an opposite (checked first). Kept triangles stay in input
// order with their input corner order; output vertices are the used cells,
// ascending.
CompactMesh oracle_dedupe(const std::vector<uint32_t>& cells, size_t cell_count,
                          bool drop_opposite) {
  CompactMesh out;
  std::set<Tri> kept;
  std::vector<Tri> survivors;
  for (size_t t = 0; t + 2 < cells.size(); t += 3) {
    const Tri tri = {cells[t], cells[t + 1], cells[t + 2]};
    const Tri canon = rotate_min_first(tri);
    const Tri reversed = rotate_min_first({tri[2], tri[1], tri[0]});
    if (drop_opposite && kept.count(reversed)) {
      ++out.dropped_opposite;
    } else if (!kept.insert(canon).second) {
      ++out.dropped_duplicate;
    } else {
      survivors.push_back(tri);
    }
  }
  std::set<uint32_t> used;
  for (const Tri& t : survivors) used.insert(t.begin(), t.end());
  std::map<uint32_t, uint32_t> renumber;
  for (uint32_t c : used) {
    EXPECT_LT(c, cell_count);
    renumber[c] = uint32_t(out.vertex_cells.size());
    out.vertex_cells.push_back(c);
  }
  for (const Tri& t : survivors)
    for (uint32_t c : t) out.indices.push_back(renumber[c]);
  return out;
}

void expect_dedupe(const std::vector<uint32_t>& cells, size_t cell_count, bool drop_opposite,
                   const std::string& what) {
  TriangleCells in;
  in.cells = cells;
  CompactMesh got;
  cpu::dedupe_compact(in, cell_count, drop_opposite, &got);
  const CompactMesh want = oracle_dedupe(cells, cell_count, drop_opposite);
  EXPECT_EQ(got.indices, want.indices) << what;
  EXPECT_EQ(got.vertex_cells, want.vertex_cells) << what;
  EXPECT_EQ(got.dropped_duplicate, want.dropped_duplicate) << what;
  EXPECT_EQ(got.dropped_opposite, want.dropped_opposite) << what;
}

// ------------------------------------------------------------------ meshes

// The cube [0, n]^3, each face an n x n grid of unit squares (faces not
// welded), wound outward.
Mesh subdivided_cube(int n) {
  Mesh m;
  const float s = float(n);
  struct Face {
    float origin[3];
    int u_axis, v_axis;  // u x v points outward
  };
  const Face faces[6] = {{{0, 0, 0}, 1, 0}, {{0, 0, s}, 0, 1}, {{0, 0, 0}, 0, 2},
                         {{0, s, 0}, 2, 0}, {{0, 0, 0}, 2, 1}, {{s, 0, 0}, 1, 2}};
  for (const Face& f : faces) {
    const uint32_t base = uint32_t(m.vertex_count());
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        float p[3] = {f.origin[0], f.origin[1], f.origin[2]};
        p[f.u_axis] += float(i);
        p[f.v_axis] += float(j);
        m.positions.insert(m.positions.end(), {p[0], p[1], p[2]});
      }
    auto id = [&](int i, int j) { return base + uint32_t(j * (n + 1) + i); };
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j), id(i + 1, j + 1)});
        m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j + 1), id(i, j + 1)});
      }
  }
  return m;
}

struct RealMesh {
  const char* file;
  std::vector<float> grids;
};

const std::vector<RealMesh>& real_meshes() {
  static const std::vector<RealMesh> list = {{"cgal_fandisk.off", {3, 16, 50, 200}},
                                             {"cgal_cow.off", {4, 20, 64, 300}},
                                             {"mujoco_mug.obj", {5, 24, 80}},
                                             {"cgal_pig.stl", {6, 33, 128}}};
  return list;
}

const Mesh& cached_mesh(const std::string& file) {
  static std::map<std::string, Mesh> cache;
  auto it = cache.find(file);
  if (it == cache.end()) it = cache.emplace(file, load(repo_data(file))).first;
  return it->second;
}

// ------------------------------------------------------------------ 1. cell keys

TEST(OracleKeys, PackFollowsTheMortonLayout) {
  EXPECT_EQ(pack_key(1, 0, 0), 1u);
  EXPECT_EQ(pack_key(0, 1, 0), 2u);
  EXPECT_EQ(pack_key(0, 0, 1), 4u);
  EXPECT_EQ(pack_key(3, 0, 0), 9u);   // bits 0 and 3
  EXPECT_EQ(pack_key(0, 0, 2), 32u);  // bit 5
  EXPECT_EQ(pack_key(QC_MAX_GRID - 1, QC_MAX_GRID - 1, QC_MAX_GRID - 1), (uint64_t(1) << 63) - 1);
  const std::array<uint32_t, 3> c = unpack_key(pack_key(12345, 2097151, 7));
  EXPECT_EQ(c, (std::array<uint32_t, 3>{12345, 2097151, 7}));
}

TEST(OracleKeys, HandWorkedPlane) {
  // plane_grid(4): vertices at integer x, y in [0, 4], z = 0. Extent 4, two
  // cells along x and y, one along z: x in {0, 1} is cell 0, {2, 3, 4} cell
  // 1 (4 is the box's top face, clamped into the last cell).
  const Mesh m = plane_grid(4);
  const Reference r = run_reference(m, 2, Weight::kArea, Representative::kQuadric);
  EXPECT_EQ(r.grid.params.dims[0], 2u);
  EXPECT_EQ(r.grid.params.dims[1], 2u);
  EXPECT_EQ(r.grid.params.dims[2], 1u);
  EXPECT_EQ(r.cells.keys, (std::vector<uint64_t>{0, 1, 2, 3}));
  for (int y = 0; y <= 4; ++y)
    for (int x = 0; x <= 4; ++x) {
      const uint64_t key = uint64_t(x >= 2) | uint64_t(y >= 2) << 1;
      EXPECT_EQ(r.cells.keys[r.cells.vertex_cell[size_t(y * 5 + x)]], key) << x << "," << y;
    }
  expect_binning(m, oracle_grid_of(m, r.grid), r.cells, "plane");
}

TEST(OracleKeys, UnreferencedVerticesHaveNoCellAndDoNotStretchTheGrid) {
  Mesh m = plane_grid(3);
  m.positions.insert(m.positions.end(), {100, 100, 100});  // used by no triangle
  const Reference r = run_reference(m, 3, Weight::kArea, Representative::kQuadric);
  EXPECT_EQ(r.cells.vertex_cell.back(), QC_NO_CELL);
  EXPECT_EQ(r.cells.keys.size(), 9u);  // 3 x 3 cells of the 3 x 3 plane
  expect_binning(m, oracle_grid_of(m, r.grid), r.cells, "plane + stray vertex");
}

TEST(OracleKeys, RealMeshesAtSeveralGrids) {
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    std::vector<float> grids = rm.grids;
    grids.insert(grids.end(), {1.0f, 7.5f, 1000.0f, float(QC_MAX_GRID)});
    for (float res : grids) {
      const Reference r = run_reference(m, res, Weight::kArea, Representative::kMean);
      expect_binning(m, oracle_grid_of(m, r.grid), r.cells,
                     std::string(rm.file) + " grid " + std::to_string(res));
    }
  }
}

TEST(OracleKeys, TheOraclesGridIsTheOneSimplifyUses) {
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    for (float res : rm.grids) {
      const Reference r = run_reference(m, res, Weight::kArea, Representative::kMean);
      const OracleGrid g = oracle_grid(m, res);
      for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(r.grid.params.origin[a], g.p.origin[a]) << rm.file;
        EXPECT_EQ(r.grid.params.dims[a], g.p.dims[a]) << rm.file;
      }
      EXPECT_EQ(r.grid.params.scale, g.p.scale) << rm.file;
      EXPECT_EQ(r.grid.params.resolution, g.p.resolution) << rm.file;
    }
  }
}

// ------------------------------------------------------------------ 2. quadrics and
// representatives

TEST(OracleQuadrics, HandWorkedPlaneRepresentatives) {
  // plane_grid(4) at grid 2 (see HandWorkedPlane). The cells hold
  // x, y in {0, 1} or {2, 3, 4}: means 0.5 and 3 per axis.
  const Mesh m = plane_grid(4);
  const float mean[2] = {0.5f, 3.0f};
  // Every plane is z = 0: the quadric has rank 1 and its minimiser is the
  // mean moved along z to z = 0, i.e. the mean itself.
  for (Representative mode : {Representative::kQuadric, Representative::kMean}) {
    const Reference r = run_reference(m, 2, Weight::kArea, mode);
    for (uint64_t key = 0; key < 4; ++key) {
      const float* p = &r.cells.representatives[3 * key];
      EXPECT_FLOAT_EQ(p[0], mean[key & 1]) << key;
      EXPECT_FLOAT_EQ(p[1], mean[key >> 1]) << key;
      EXPECT_FLOAT_EQ(p[2], 0.0f) << key;
    }
  }
  // Every vertex has error 0 exactly: the tie goes to the cell's lowest
  // index, its corner nearest the origin: (0,0), (2,0), (0,2), (2,2).
  const Reference r = run_reference(m, 2, Weight::kSqrtArea, Representative::kVertex);
  const float corner[2] = {0, 2};
  for (uint64_t key = 0; key < 4; ++key) {
    const float* p = &r.cells.representatives[3 * key];
    EXPECT_EQ(p[0], corner[key & 1]) << key;
    EXPECT_EQ(p[1], corner[key >> 1]) << key;
    EXPECT_EQ(p[2], 0.0f) << key;
  }
  // Cell 0's area quadric, counted per corner in cell 0 (x, y <= 1): square
  // (0,0) gives 3 + 3 corners, squares (1,0) and (0,1) 1 + 2 each, square
  // (1,1) 1 + 1: 14 corners of triangles of area 1/32 (normalised), all on
  // z = 0, so a22 = w = 14/32 and every other term is 0.
  const Reference ra = run_reference(m, 2, Weight::kArea, Representative::kQuadric);
  const double unit = std::ldexp(1.0, -ra.grid.quadric_shift);
  for (int k = 0; k < QC_QUADRIC_TERMS; ++k) {
    const double want = k == QC_Q_A22 || k == QC_Q_W ? 14.0 / 32 : 0.0;
    EXPECT_NEAR(double(ra.cells.quadrics[0].q[k]) * unit, want, 1e-9) << "term " << k;
  }
  const Binning bin = oracle_bin(m, ra.grid.params);
  const std::vector<CellQuadric> q =
      oracle_quadrics(m, ra.grid.params, bin, Weight::kArea, ra.grid.quadric_shift);
  EXPECT_NEAR(q[0].w, 14.0 / 32, 1e-12);
  EXPECT_NEAR(q[0].a(2, 2), 14.0 / 32, 1e-12);
}

TEST(OracleQuadrics, HandWorkedCubeCorners) {
  // A cube of side 4 with 4 x 4 squares per face, at grid 2: each octant
  // cell holds parts of three orthogonal faces, whose planes meet at the
  // cube's corner, inside the cell: the minimiser is the corner exactly.
  const Mesh m = subdivided_cube(4);
  for (Weight weight : {Weight::kArea, Weight::kSqrtArea}) {
    const Reference r = run_reference(m, 2, weight, Representative::kQuadric);
    ASSERT_EQ(r.cells.cell_count(), 8u);
    for (uint64_t key = 0; key < 8; ++key) {
      EXPECT_EQ(r.cells.keys[key], key);
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(r.cells.representatives[3 * key + a], 4.0 * ((key >> a) & 1), 1e-5) << key;
    }
  }
}

// Three small triangles inside the unit cell [0, 1)^3 of a grid of unit
// cells over [0, 4]^3, on the planes y = 1.1 - 0.4 x, z = 1.1 - 0.4 x and
// z = y + 0.6 - 0.4 x, which meet only at X = (1.5, 0.5, 0.5), beyond the
// cell's face x = 1; `mirror` reflects them to x -> 4 - x, into the cell
// [3, 4) with X beyond its lower face x = 3. A far triangle spans the box.
Mesh three_planes_off_the_cell() {
  std::vector<float> p = {0.5f, 0.9f, 0.5f, 0.6f, 0.86f, 0.5f,  0.5f, 0.9f, 0.6f,
                          0.5f, 0.5f, 0.9f, 0.6f, 0.5f,  0.86f, 0.5f, 0.6f, 0.9f,
                          0.5f, 0.3f, 0.7f, 0.5f, 0.4f,  0.8f,  0.6f, 0.3f, 0.66f};
  const size_t n = p.size();
  for (size_t i = 0; i < n; i += 3) p.insert(p.end(), {4.0f - p[i], p[i + 1], p[i + 2]});
  p.insert(p.end(), {0, 4, 0, 4, 0, 4, 4, 4, 0});
  std::vector<uint32_t> idx;
  for (uint32_t t = 0; t < 7; ++t) idx.insert(idx.end(), {3 * t, 3 * t + 1, 3 * t + 2});
  return make_mesh(p, idx);
}

TEST(OracleQuadrics, HandWorkedClampToTheCell) {
  // The cell's mean M is (4.8, 5.26, 6.42) / 9; the segment from M to X
  // leaves the cell at x = 1, at t = (1 - M.x) / (X.x - M.x) = 14/29:
  // y = (5.26 - 14/29 * 0.76) / 9, z = (6.42 - 14/29 * 1.92) / 9. The
  // mirrored cell leaves at x = 3 with the same y and z.
  const Mesh m = three_planes_off_the_cell();
  const double y = (5.26 - 14.0 / 29 * 0.76) / 9, z = (6.42 - 14.0 / 29 * 1.92) / 9;
  for (Weight weight : {Weight::kArea, Weight::kSqrtArea}) {
    const Reference r = run_reference(m, 4, weight, Representative::kQuadric);
    // Cells by key: (0,0,0) = 0 and (3,0,0) = 9 come first.
    ASSERT_EQ(r.cells.keys[0], 0u);
    ASSERT_EQ(r.cells.keys[1], 9u);
    const float* p = r.cells.representatives.data();
    EXPECT_NEAR(p[0], 1.0, 1e-5);
    EXPECT_NEAR(p[1], y, 1e-5);
    EXPECT_NEAR(p[2], z, 1e-5);
    EXPECT_NEAR(p[3], 3.0, 1e-5);
    EXPECT_NEAR(p[4], y, 1e-5);
    EXPECT_NEAR(p[5], z, 1e-5);
    const OracleGrid g = oracle_grid_of(m, r.grid);
    const Binning bin = oracle_bin(m, g.p);
    const std::vector<CellQuadric> q = oracle_quadrics(m, g.p, bin, weight, r.grid.quadric_shift);
    expect_quadric_representatives(g, bin, q, oracle_means(m, g.p, bin), r.cells.representatives,
                                   std::vector<char>(bin.keys.size(), 1), "three planes");
  }
}

TEST(OracleQuadrics, RealMeshesBothWeightsAllModes) {
  SolveReport total;
  double own_worst = 0;
  size_t own_ambiguous = 0;
  std::vector<double> tolerances;
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    for (float res : rm.grids)
      for (Weight weight : {Weight::kArea, Weight::kSqrtArea}) {
        const std::string what = std::string(rm.file) + " grid " + std::to_string(int(res)) +
                                 (weight == Weight::kArea ? " area" : " sqrt-area");
        const Reference r = run_reference(m, res, weight, Representative::kQuadric);
        const OracleGrid g = oracle_grid_of(m, r.grid);
        const Binning bin = oracle_bin(m, g.p);
        ASSERT_EQ(bin.keys, r.cells.keys) << what;
        const std::vector<CellQuadric> q =
            oracle_quadrics(m, g.p, bin, weight, r.grid.quadric_shift);
        expect_quadrics(q, r.cells, r.grid.quadric_shift, what);
        const CellMeans means = oracle_means(m, g.p, bin);
        const std::vector<char> all(bin.keys.size(), 1);
        // The solve alone, on the reference's own quadrics: within 1e-5 of a cell.
        const SolveReport own = expect_quadric_representatives(
            g, bin, reference_quadrics(r.cells, r.grid.quadric_shift), means,
            r.cells.representatives, all, what + " (own quadrics)");
        // The whole chain, on the quadrics from the triangles: within what
        // the reference's float rounding can move the minimiser.
        const SolveReport s =
            expect_quadric_representatives(g, bin, q, means, r.cells.representatives, all, what);
        own_worst = std::max(own_worst, own.worst);
        own_ambiguous += own.borderline + own.faces;
        tolerances.insert(tolerances.end(), s.tolerances.begin(), s.tolerances.end());
        total.cells += s.cells;
        total.borderline += s.borderline;
        total.faces += s.faces;
        total.sensitive += s.sensitive;
        total.worst = std::max(total.worst, s.worst);

        CellTable cells = r.cells;
        cpu::solve_representatives(m, r.grid, Representative::kMean, &cells);
        expect_mean_representatives(g, means, cells.representatives, what + " mean");
        cpu::solve_representatives(m, r.grid, Representative::kVertex, &cells);
        expect_vertex_representatives(m, g, q, means, cells.representatives, what + " vertex");
      }
  }
  // The alternatives rounding leaves open are exceptions, not the rule.
  EXPECT_LT(total.borderline * 100, total.cells);
  EXPECT_LT(own_ambiguous * 20, total.cells);
  ASSERT_FALSE(tolerances.empty());
  std::sort(tolerances.begin(), tolerances.end());
  std::printf(
      "quadric representatives: %zu cells. Own quadrics: worst %.3g of the 1e-5 cell tolerance, "
      "%zu ambiguous. From the triangles: %zu near the rank cutoff, %zu with the mean on a face, "
      "tolerance median %.2g, 99%% %.2g, max %.2g cells; worst %.3g of tolerance\n",
      total.cells, own_worst, own_ambiguous, total.borderline, total.faces,
      tolerances[tolerances.size() / 2], tolerances[tolerances.size() * 99 / 100],
      tolerances.back(), total.worst);
}

// ------------------------------------------------------------------ 3. dedupe

TEST(OracleDedupe, HandWorked) {
  // (0,1,2) kept; (1,2,0) its rotation; (2,1,0) its reverse; (3,4,6) kept
  // (cell 5 unused, so 6 becomes output vertex 5); (0,2,1) the reverse again.
  const std::vector<uint32_t> cells = {0, 1, 2, 1, 2, 0, 2, 1, 0, 3, 4, 6, 0, 2, 1};
  TriangleCells in;
  in.cells = cells;
  CompactMesh out;
  cpu::dedupe_compact(in, 8, false, &out);
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{0, 1, 2, 2, 1, 0, 3, 4, 5}));
  EXPECT_EQ(out.vertex_cells, (std::vector<uint32_t>{0, 1, 2, 3, 4, 6}));
  EXPECT_EQ(out.dropped_duplicate, 2u);
  EXPECT_EQ(out.dropped_opposite, 0u);
  cpu::dedupe_compact(in, 8, true, &out);
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(out.vertex_cells, (std::vector<uint32_t>{0, 1, 2, 3, 4, 6}));
  EXPECT_EQ(out.dropped_duplicate, 1u);
  EXPECT_EQ(out.dropped_opposite, 2u);
  // The oracle agrees with the hand-worked buffers.
  expect_dedupe(cells, 8, false, "hand");
  expect_dedupe(cells, 8, true, "hand");
}

TEST(OracleDedupe, OppositeFirstThenDuplicate) {
  // With drop_opposite the reverse of a kept triangle is dropped even when
  // it repeats: (2,1,0) twice are both opposites, never duplicates.
  const std::vector<uint32_t> cells = {0, 1, 2, 2, 1, 0, 1, 0, 2, 0, 1, 2};
  TriangleCells in;
  in.cells = cells;
  CompactMesh out;
  cpu::dedupe_compact(in, 3, true, &out);
  EXPECT_EQ(out.indices, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(out.dropped_opposite, 2u);
  EXPECT_EQ(out.dropped_duplicate, 1u);
  expect_dedupe(cells, 3, true, "opposite first");
}

// Random distinct-corner triples over `cell_count` cells, each a rotation
// or reversal of a few base triangles drawn with repeats.
std::vector<uint32_t> random_triples(size_t count, uint32_t cell_count, size_t bases,
                                     uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<uint32_t> cell(0, cell_count - 1);
  std::vector<Tri> base(bases);
  for (Tri& t : base) {
    do t = {cell(rng), cell(rng), cell(rng)};
    while (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]);
  }
  std::uniform_int_distribution<size_t> pick(0, bases - 1);
  std::uniform_int_distribution<int> variant(0, 5);
  std::vector<uint32_t> out;
  for (size_t i = 0; i < count; ++i) {
    Tri t = base[pick(rng)];
    const int k = variant(rng);
    if (k >= 3) std::swap(t[1], t[2]);  // the opposite winding
    std::rotate(t.begin(), t.begin() + k % 3, t.end());
    out.insert(out.end(), t.begin(), t.end());
  }
  return out;
}

TEST(OracleDedupe, ManyDuplicatesAndOppositeWindings) {
  for (bool opp : {false, true}) {
    expect_dedupe(random_triples(2000, 6, 30, 1), 6, opp, "6 cells");
    expect_dedupe(random_triples(5000, 50, 400, 2), 64, opp, "50 cells");
  }
}

TEST(OracleDedupe, LargeTablesWithCollisions) {
  // Tens of thousands of distinct triangles fill the table to its load
  // factor: many probes leave their home slot, so a duplicate is only found
  // by following the probe chain.
  for (bool opp : {false, true}) {
    expect_dedupe(random_triples(200000, 3000, 60000, 3), 3000, opp, "60k bases");
    expect_dedupe(random_triples(100000, 40, 9000, 4), 40, opp, "dense 40 cells");
  }
}

// ------------------------------------------------------------------ 4. survival

TEST(OracleSurvival, HandWorkedPlaneAndBackFace) {
  // plane_grid(4) at grid 2: only the square (1,1)-(2,2) spans all four
  // cells, and both its triangles touch three: 2 survive.
  Mesh m = plane_grid(4);
  SimplifyOptions o;
  o.grid = 2;
  o.threads = 1;
  Mesh out;
  SimplifyStats s;
  ASSERT_TRUE(simplify(m, o, &out, &s).ok());
  EXPECT_EQ(out.triangle_count(), 2u);
  EXPECT_EQ(s.dropped_degenerate, 30u);
  // The same sheet with its back faces: 4 triangles, or 2 with drop_opposite.
  const size_t nt = m.triangle_count();
  for (size_t t = 0; t < nt; ++t)
    m.indices.insert(m.indices.end(),
                     {m.indices[3 * t], m.indices[3 * t + 2], m.indices[3 * t + 1]});
  ASSERT_TRUE(simplify(m, o, &out, &s).ok());
  EXPECT_EQ(out.triangle_count(), 4u);
  o.drop_opposite = true;
  ASSERT_TRUE(simplify(m, o, &out, &s).ok());
  EXPECT_EQ(out.triangle_count(), 2u);
  EXPECT_EQ(s.dropped_opposite, 2u);
}

TEST(OracleSurvival, HandWorkedCube) {
  // subdivided_cube(4) at grid 2: on each face only the centre square's two
  // triangles touch three quadrants, so the result is the 8-corner cube:
  // 12 triangles, two per face, wound outward, over the corners.
  const Mesh m = subdivided_cube(4);
  SimplifyOptions o;
  o.grid = 2;
  o.threads = 1;
  Mesh out;
  SimplifyStats s;
  ASSERT_TRUE(simplify(m, o, &out, &s).ok());
  ASSERT_EQ(out.vertex_count(), 8u);
  ASSERT_EQ(out.triangle_count(), 12u);
  // Output vertices follow cell order, so vertex i is corner (i&1, i>>1&1, i>>2&1) * 4.
  for (uint32_t v = 0; v < 8; ++v)
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(out.positions[3 * v + a], 4.0 * ((v >> a) & 1), 1e-5);
  std::map<std::pair<int, int>, int> per_face;  // (axis, side) -> triangles
  for (size_t t = 0; t < 12; ++t) {
    const uint32_t* tri = &out.indices[3 * t];
    // The axis the three corners share, and its side.
    int axis = -1, side = 0;
    for (int a = 0; a < 3; ++a) {
      const uint32_t bits = ((tri[0] >> a) & 1) + ((tri[1] >> a) & 1) + ((tri[2] >> a) & 1);
      if (bits == 0 || bits == 3) {
        axis = a;
        side = bits == 3 ? 1 : -1;
      }
    }
    ASSERT_GE(axis, 0) << "triangle " << t << " is on no face";
    ++per_face[{axis, side}];
    const Vec3 p0(out.positions[3 * tri[0]], out.positions[3 * tri[0] + 1],
                  out.positions[3 * tri[0] + 2]);
    const Vec3 p1(out.positions[3 * tri[1]], out.positions[3 * tri[1] + 1],
                  out.positions[3 * tri[1] + 2]);
    const Vec3 p2(out.positions[3 * tri[2]], out.positions[3 * tri[2] + 1],
                  out.positions[3 * tri[2] + 2]);
    EXPECT_GT((p1 - p0).cross(p2 - p0)[axis] * side, 0) << "triangle " << t << " wound inward";
  }
  EXPECT_EQ(per_face.size(), 6u);
  for (const auto& [face, count] : per_face)
    EXPECT_EQ(count, 2) << face.first << "," << face.second;
}

TEST(OracleSurvival, RemapFilterOnRealMeshes) {
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    for (float res : rm.grids) {
      const std::string what = std::string(rm.file) + " grid " + std::to_string(int(res));
      const Reference r = run_reference(m, res, Weight::kArea, Representative::kMean);
      const Binning bin = oracle_bin(m, r.grid.params);
      uint64_t dropped = 0;
      const std::vector<uint32_t> want = oracle_survivors(m, bin, &dropped);
      TriangleCells got;
      cpu::remap_filter_triangles(m, 0, m.triangle_count(), r.cells, &got);
      EXPECT_EQ(got.cells, want) << what;
      EXPECT_EQ(got.dropped_degenerate, dropped) << what;
      // The reference's survivors through dedupe_compact, against the set.
      for (bool opp : {false, true}) expect_dedupe(got.cells, r.cells.cell_count(), opp, what);
    }
  }
}

// The grid search's count (cpu::count_output_triangles) is what the
// oracle's survival then dedupe leave, on every key width (grids of more
// than 2^32 cells take 64-bit indices), both dedupe rules, fractional
// resolutions and several thread counts; and what the stages leave too.
TEST(OracleSurvival, CountOutputTrianglesIsTheOraclesCount) {
  cpu::CountScratch scratch;
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    std::vector<float> grids = rm.grids;
    grids.insert(grids.end(), {1.0f, 2.5f, 7.3f, 41.7f, 5000.0f, float(QC_MAX_GRID)});
    const MeshBounds bounds = compute_bounds(m, Weight::kArea);
    for (float res : grids) {
      const GridSpec grid = make_grid(bounds, res, m.vertex_count(), Weight::kArea);
      const Binning bin = oracle_bin(m, grid.params);
      uint64_t degenerate = 0;
      const std::vector<uint32_t> survivors = oracle_survivors(m, bin, &degenerate);
      const Reference r = run_reference(m, res, Weight::kArea, Representative::kMean);
      TriangleCells cells;
      cpu::remap_filter_triangles(m, 0, m.triangle_count(), r.cells, &cells);
      for (bool opp : {false, true}) {
        const uint64_t want = oracle_dedupe(survivors, bin.keys.size(), opp).indices.size() / 3;
        CompactMesh staged;
        cpu::dedupe_compact(cells, r.cells.cell_count(), opp, &staged);
        const std::string what =
            std::string(rm.file) + " grid " + std::to_string(res) + (opp ? " drop_opposite" : "");
        EXPECT_EQ(staged.indices.size() / 3, want) << what;
        for (unsigned threads : {1u, 2u, 3u})
          EXPECT_EQ(cpu::count_output_triangles(m, grid, opp, &scratch, threads), want)
              << what << ", " << threads << " threads";
      }
    }
  }
}

// The CPU backend hands a counted grid's cell indices to bin_vertices and
// its survivors to remap_filter_triangles (chunked or not): the stages'
// results must be those of a backend that counted nothing, or counted
// another grid.
TEST(OracleSurvival, StagesAfterACountAreTheStagesResult) {
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    const MeshBounds bounds = compute_bounds(m, Weight::kArea);
    for (float res : {3.0f, 17.4f, 64.0f, 400.0f})
      for (unsigned threads : {1u, 2u})
        for (size_t chunk : {size_t(1000), m.triangle_count()}) {
          const std::string what = std::string(rm.file) + " grid " + std::to_string(res) + ", " +
                                   std::to_string(threads) + " threads, chunks of " +
                                   std::to_string(chunk);
          const GridSpec grid = make_grid(bounds, res, m.vertex_count(), Weight::kArea);
          const GridSpec other = make_grid(bounds, res * 1.5f, m.vertex_count(), Weight::kArea);
          auto stages = [&](const GridSpec* counted, CellTable* cells, TriangleCells* tris) {
            std::unique_ptr<ComputeBackend> b = make_cpu_backend(threads);
            uint64_t n = 0;
            if (counted) ASSERT_TRUE(b->count_output_triangles(m, *counted, false, &n).ok());
            ASSERT_TRUE(b->bin_vertices(m, bounds.referenced.data(), grid, cells).ok());
            TriangleRanges ranges(m, 0, m.triangle_count(), chunk);
            ASSERT_TRUE(b->remap_filter_triangles(ranges, *cells, tris).ok());
          };
          CellTable want, got, got_other;
          TriangleCells want_t, got_t, got_other_t;
          stages(nullptr, &want, &want_t);
          stages(&grid, &got, &got_t);
          stages(&other, &got_other, &got_other_t);
          for (const auto& [cells, tris] :
               {std::pair{&got, &got_t}, std::pair{&got_other, &got_other_t}}) {
            EXPECT_EQ(cells->vertex_cell, want.vertex_cell) << what;
            EXPECT_EQ(cells->keys, want.keys) << what;
            EXPECT_EQ(tris->cells, want_t.cells) << what;
            EXPECT_EQ(tris->dropped_degenerate, want_t.dropped_degenerate) << what;
          }
        }
  }
}

TEST(OracleSurvival, SimplifyEndToEnd) {
  for (const RealMesh& rm : real_meshes()) {
    const Mesh& m = cached_mesh(rm.file);
    for (float res : rm.grids)
      for (Weight weight : {Weight::kArea, Weight::kSqrtArea})
        for (bool opp : {false, true}) {
          const std::string what = std::string(rm.file) + " grid " + std::to_string(int(res)) +
                                   (weight == Weight::kArea ? " area" : " sqrt") +
                                   (opp ? " drop_opposite" : "");
          SimplifyOptions o;
          o.grid = uint32_t(res);
          o.weight = weight;
          o.drop_opposite = opp;
          o.keep_attributes = false;
          o.threads = 1;
          Mesh out;
          SimplifyStats s;
          ASSERT_TRUE(simplify(m, o, &out, &s).ok()) << what;
          // Everything below is the oracle's, from the grid on.
          const OracleGrid g = oracle_grid(m, float(o.grid));
          const Binning bin = oracle_bin(m, g.p);
          uint64_t degenerate = 0;
          const std::vector<uint32_t> survivors = oracle_survivors(m, bin, &degenerate);
          const CompactMesh want = oracle_dedupe(survivors, bin.keys.size(), opp);
          EXPECT_EQ(s.occupied_cells, bin.keys.size()) << what;
          EXPECT_EQ(s.dropped_degenerate, degenerate) << what;
          EXPECT_EQ(s.dropped_duplicate, want.dropped_duplicate) << what;
          EXPECT_EQ(s.dropped_opposite, want.dropped_opposite) << what;
          EXPECT_EQ(s.output_triangles, want.indices.size() / 3) << what;
          EXPECT_EQ(out.indices, want.indices) << what;
          ASSERT_EQ(out.vertex_count(), want.vertex_cells.size()) << what;
          // Output vertex i is cell vertex_cells[i]: its position against the solve oracle.
          std::vector<float> reps(3 * bin.keys.size(), 0.0f);
          std::vector<char> check(bin.keys.size(), 0);
          for (size_t i = 0; i < want.vertex_cells.size(); ++i) {
            check[want.vertex_cells[i]] = 1;
            for (int a = 0; a < 3; ++a)
              reps[3 * want.vertex_cells[i] + a] = out.positions[3 * i + a];
          }
          const MeshBounds bounds = compute_bounds(m, weight);
          const int shift = make_grid(bounds, res, m.vertex_count(), weight).quadric_shift;
          const std::vector<CellQuadric> q = oracle_quadrics(m, g.p, bin, weight, shift);
          expect_quadric_representatives(g, bin, q, oracle_means(m, g.p, bin), reps, check, what);
        }
  }
}

}  // namespace
}  // namespace qc::test
