// Synthetic test meshes: a bumpy closed blob extracted from a sampled signed
// distance field, the way a scan volume becomes a mesh.
//
// The shape. f(p) = |p| - 1 + sum_i A_i sin(k_i . p + phi_i), with the terms
// drawn from `seed` (splitmix64, no libc rand). The slopes are capped so that
// sum_i A_i |k_i| = kSlope < 1: along every ray from the origin df/dr >=
// 1 - kSlope > 0, so the zero set is star-shaped, one closed sphere-like
// sheet between radii 1 -/+ sum_i A_i, and |grad f| <= 1 + kSlope bounds how
// fast f can change (the Lipschitz bound used to skip empty space).
//
// The extraction is marching tetrahedra on a regular lattice (each cube cut
// into the six Kuhn tetrahedra around its main diagonal, the same cut in
// every cube). It is chosen over surface nets / marching cubes because the
// zero set of a piecewise-linear field on a simplicial lattice is always a
// closed 2-manifold: there are no ambiguous faces, so no sign pattern can
// produce a non-manifold edge or a pinched vertex, at any resolution. Every
// vertex lies on a lattice edge and is shared by all triangles around it.
//
// Cost follows the surface, not the volume: the lattice is split into
// 16^3-cube blocks (grouped into 8^3-block macro blocks), and a block whose
// |f| at its centre exceeds the Lipschitz bound times its radius cannot hold
// a sign change and is never sampled. The remaining blocks are processed in
// two passes over a block list sorted in slab order (z, then y, then x):
//   1. count: sample the block, record its own crossed lattice edges (one
//      output vertex each) and count its triangles;
//   2. emit: with every block's vertex and triangle offsets known (a prefix
//      sum in block order), sample again and write positions and indices
//      straight into the output, looking up the vertices owned by the seven
//      +x/+y/+z neighbour blocks in their pass-1 edge lists.
// Blocks are handed to threads dynamically, but each block writes only its
// own, precomputed slots, and a lattice point's value is a function of its
// global index alone (per-axis tables of complex exponentials, a fixed
// operation order, -ffp-contract=off), so the bytes are the same for any
// thread count. Memory beyond the output: 2 bytes per vertex (the pass-1 edge
// lists) and the per-thread block scratch.
//
// The lattice spacing is a continuous parameter found from the target:
// triangles grow as 1/h^2, so a few count-only passes (at a pilot size for
// large targets, then once at the final size) land within a few percent.
#include <quadcell/quadcell.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <new>
#include <string>
#include <thread>
#include <vector>

namespace qc {
namespace detail {
// Same as generate_mesh, with an explicit thread count (0 = the hardware's).
// The output does not depend on `threads`; the tests check that.
Status generate_mesh_threads(const GenerateOptions& options, unsigned threads, Mesh* mesh);
}  // namespace detail

namespace {

constexpr int kBlock = 16;        // cubes per block edge
constexpr int kExt = kBlock + 1;  // lattice points per block edge
constexpr int kMacro = 8;         // blocks per macro-block edge
constexpr int kTerms = 8;         // sine terms in the displacement
constexpr double kRadius = 1.0;   // base sphere
constexpr double kSlope = 0.6;    // sum_i A_i |k_i|; < 1 keeps the blob star-shaped
constexpr double kMinT = 0.02;    // crossings kept this far (in edge lengths) from
                                  // lattice points, so no triangle collapses in float
constexpr uint64_t kMinTarget = 100;
constexpr uint64_t kMaxTarget = uint64_t(1) << 31;
constexpr uint64_t kPilotTarget = 200000;  // calibration size for large targets

struct Cplx {
  double re, im;
};

// ------------------------------------------------------------------ the shape

uint64_t splitmix64(uint64_t& s) {
  uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
double uniform01(uint64_t& s) { return double(splitmix64(s) >> 11) * 0x1.0p-53; }

struct Shape {
  double amp[kTerms];
  double k[kTerms][3];
  double phase[kTerms];
  double sum_amp = 0.0;    // bounds |displacement|
  double lipschitz = 0.0;  // bounds |grad f|
};

Shape make_shape(uint32_t seed) {
  constexpr double kPi = 3.14159265358979323846;
  Shape s;
  uint64_t state = 0x5EEDC0DE00000000ull ^ (uint64_t(seed) * 0xD1B54A32D192ED03ull);
  double weights[kTerms], freqs[kTerms], slope = 0.0;
  for (int i = 0; i < kTerms; ++i) {
    // Low frequencies: 2 .. 7 waves per radian, a few large bumps and some ripples.
    freqs[i] = (2.0 + 5.0 * i / (kTerms - 1)) * (0.85 + 0.3 * uniform01(state));
    weights[i] = (0.5 + uniform01(state)) / (freqs[i] * freqs[i]);
    const double z = 2.0 * uniform01(state) - 1.0, a = 2.0 * kPi * uniform01(state);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    s.k[i][0] = freqs[i] * r * std::cos(a);
    s.k[i][1] = freqs[i] * r * std::sin(a);
    s.k[i][2] = freqs[i] * z;
    s.phase[i] = 2.0 * kPi * uniform01(state);
    slope += weights[i] * freqs[i];
  }
  for (int i = 0; i < kTerms; ++i) {
    s.amp[i] = kSlope * weights[i] / slope;
    s.sum_amp += s.amp[i];
  }
  s.lipschitz = 1.0 + kSlope;
  return s;
}

// f at an arbitrary point, for block culling only (which keeps a margin, so it
// need not match the lattice evaluation bit for bit).
double shape_value(const Shape& s, double x, double y, double z) {
  double d = 0.0;
  for (int i = 0; i < kTerms; ++i)
    d += s.amp[i] * std::sin(s.k[i][0] * x + s.k[i][1] * y + s.k[i][2] * z + s.phase[i]);
  return std::sqrt(x * x + y * y + z * z) - kRadius + d;
}

// ------------------------------------------------------------------ the lattice

struct Lattice {
  double h = 0.0;                // spacing
  int blocks = 0;                // blocks per axis (the lattice is a cube)
  int points = 0;                // lattice points per axis: blocks * kBlock + 1
  std::vector<double> coord[3];  // per axis and index: lo + h * (i + shift)
  // Per term t and axis index i: exp(j * k_t,axis * coord[i]); x also carries
  // the amplitude and phase. Index [t * points + i].
  std::vector<Cplx> ex, ey, ez;
};

// Where the lattice sits: its spacing, and a shift of its origin in spacings
// ([0, 1)); the shift only matters for small targets, whose counts jump with
// how a coarse lattice happens to cut the blob.
struct Placement {
  double h = 0.0;
  double shift[3] = {0.0, 0.0, 0.0};
};

Lattice make_lattice(const Shape& s, Placement place) {
  Lattice l;
  const double h = place.h;
  l.h = h;
  // The surface lies within radius 1 + sum_amp; two spacings of margin (after
  // the shift) keep every boundary lattice point strictly outside.
  const double half = kRadius + s.sum_amp + 3.0 * h;
  l.blocks = std::max(1, int(std::ceil(2.0 * half / (h * kBlock))));
  l.points = l.blocks * kBlock + 1;
  const double lo = -0.5 * h * (l.blocks * kBlock);
  for (int a = 0; a < 3; ++a) {
    l.coord[a].resize(l.points);
    for (int i = 0; i < l.points; ++i) l.coord[a][i] = lo + h * (i + place.shift[a]);
  }
  l.ex.resize(size_t(kTerms) * l.points);
  l.ey.resize(size_t(kTerms) * l.points);
  l.ez.resize(size_t(kTerms) * l.points);
  for (int t = 0; t < kTerms; ++t) {
    for (int i = 0; i < l.points; ++i) {
      const double x = l.coord[0][i], y = l.coord[1][i], z = l.coord[2][i];
      const double ax = s.k[t][0] * x + s.phase[t];
      l.ex[size_t(t) * l.points + i] = {s.amp[t] * std::cos(ax), s.amp[t] * std::sin(ax)};
      l.ey[size_t(t) * l.points + i] = {std::cos(s.k[t][1] * y), std::sin(s.k[t][1] * y)};
      l.ez[size_t(t) * l.points + i] = {std::cos(s.k[t][2] * z), std::sin(s.k[t][2] * z)};
    }
  }
  return l;
}

// f at the kExt^3 lattice points of block (bx, by, bz): v[(z * kExt + y) * kExt + x].
// The value of a lattice point depends only on its global indices.
void sample_block(const Lattice& l, int bx, int by, int bz, double* v) {
  const int x0 = bx * kBlock, y0 = by * kBlock, z0 = bz * kBlock;
  const size_t n = size_t(l.points);
  for (int z = 0; z < kExt; ++z) {
    const int iz = z0 + z;
    const double cz = l.coord[2][iz];
    for (int y = 0; y < kExt; ++y) {
      const int iy = y0 + y;
      const double cy = l.coord[1][iy];
      const double yz2 = cy * cy + cz * cz;
      double* row = v + (size_t(z) * kExt + y) * kExt;
      for (int x = 0; x < kExt; ++x) {
        const double cx = l.coord[0][x0 + x];
        row[x] = std::sqrt(cx * cx + yz2) - kRadius;
      }
      for (int t = 0; t < kTerms; ++t) {
        const Cplx a = l.ey[t * n + iy], b = l.ez[t * n + iz];
        const Cplx yz = {a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re};
        const Cplx* e = &l.ex[t * n + x0];
        // Im(A e^{j(kx x + phi)} * e^{j(ky y + kz z)}) = A sin(k . p + phi).
        for (int x = 0; x < kExt; ++x) row[x] += e[x].re * yz.im + e[x].im * yz.re;
      }
    }
  }
}

// ------------------------------------------------------------------ tetrahedra

// A triangle corner is a lattice edge named by the cube corner it starts at
// (bit 0 = +x, bit 1 = +y, bit 2 = +z) and its direction (same bits, 1..7).
// Every Kuhn tetrahedron edge runs from a corner to a corner with more bits
// set, so this names each lattice edge once.
struct TetCase {
  uint8_t triangles = 0;
  uint8_t corner[2][3] = {};  // (start << 3) | direction
};

struct TetTable {
  TetCase cases[6][16];  // [Kuhn tetrahedron][inside mask over its 4 vertices]
  uint8_t vertex[6][4];  // cube corner of each tetrahedron vertex
};

int permutation_parity(const int* p, int n) {
  int inversions = 0;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) inversions += p[i] > p[j];
  return inversions & 1;
}

TetTable make_tet_table() {
  TetTable table{};
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int p = 0; p < 6; ++p) {
    const int a = perms[p][0], b = perms[p][1];
    const uint8_t v[4] = {0, uint8_t(1 << a), uint8_t((1 << a) | (1 << b)), 7};
    for (int i = 0; i < 4; ++i) table.vertex[p][i] = v[i];
    // det(e_a, e_a + e_b, e_a + e_b + e_c) = sign of the axis permutation.
    const bool negative = permutation_parity(perms[p], 3) != 0;
    auto edge = [&](int i, int j) {
      const int lo = std::min(i, j), hi = std::max(i, j);  // v[lo] is a subset of v[hi]
      return uint8_t((v[lo] << 3) | (v[hi] ^ v[lo]));
    };
    for (int mask = 0; mask < 16; ++mask) {
      TetCase& c = table.cases[p][mask];
      const int inside = __builtin_popcount(mask);
      if (inside == 0 || inside == 4) continue;
      // Order the vertices as an even permutation (i, j, k, l) of (0, 1, 2, 3)
      // with the minority side first; for a positively oriented tetrahedron the
      // triangle (e_ij, e_ik, e_il) then faces away from i, and the quad
      // (e_ik, e_il, e_jl, e_jk) faces from {i, j} towards {k, l}.
      int order[4], n = 0;
      const bool single_outside = inside == 3;
      for (int i = 0; i < 4; ++i)
        if (((mask >> i) & 1) != single_outside) order[n++] = i;
      for (int i = 0; i < 4; ++i)
        if (((mask >> i) & 1) == single_outside) order[n++] = i;
      if (permutation_parity(order, 4)) std::swap(order[2], order[3]);
      const int i = order[0], j = order[1], k = order[2], l = order[3];
      if (inside == 1 || inside == 3) {
        c.triangles = 1;
        c.corner[0][0] = edge(i, j);
        c.corner[0][1] = edge(i, k);
        c.corner[0][2] = edge(i, l);
        // The outward normal points from inside (f < 0) to outside: away from
        // a lone inside vertex, towards a lone outside one.
        if (single_outside) std::swap(c.corner[0][1], c.corner[0][2]);
      } else {
        const uint8_t q[4] = {edge(i, k), edge(i, l), edge(j, l), edge(j, k)};
        c.triangles = 2;
        c.corner[0][0] = q[0], c.corner[0][1] = q[1], c.corner[0][2] = q[2];
        c.corner[1][0] = q[0], c.corner[1][1] = q[2], c.corner[1][2] = q[3];
      }
      if (negative)
        for (int t = 0; t < c.triangles; ++t) std::swap(c.corner[t][1], c.corner[t][2]);
    }
  }
  return table;
}

const TetTable& tet_table() {
  static const TetTable table = make_tet_table();
  return table;
}

// ------------------------------------------------------------------ blocks

inline int point_index(int x, int y, int z) { return (z * kExt + y) * kExt + x; }

// Inside-mask of each cube's 8 corners from the block's point signs.
inline uint8_t cube_mask(const uint8_t* inside, int x, int y, int z) {
  uint8_t m = 0;
  for (int c = 0; c < 8; ++c)
    m |= uint8_t(inside[point_index(x + (c & 1), y + ((c >> 1) & 1), z + (c >> 2))] << c);
  return m;
}

inline uint8_t tet_mask(const TetTable& t, int tet, uint8_t cube) {
  return uint8_t(((cube >> t.vertex[tet][0]) & 1) | (((cube >> t.vertex[tet][1]) & 1) << 1) |
                 (((cube >> t.vertex[tet][2]) & 1) << 2) | (((cube >> t.vertex[tet][3]) & 1) << 3));
}

// A block's own lattice edges start at its own points, [0, kBlock)^3, and are
// keyed ((z * kBlock + y) * kBlock + x) * 8 + direction (15 bits).
inline uint16_t own_key(int x, int y, int z, int dir) {
  return uint16_t((((z * kBlock + y) * kBlock + x) << 3) | dir);
}

struct BlockList {
  std::vector<uint64_t> ids;  // (bz * blocks + by) * blocks + bx, ascending
  int blocks = 0;
  void coords(size_t b, int* bx, int* by, int* bz) const {
    const uint64_t id = ids[b];
    *bx = int(id % blocks);
    *by = int((id / blocks) % blocks);
    *bz = int(id / (uint64_t(blocks) * blocks));
  }
  // Index of block (bx, by, bz) in the list, or SIZE_MAX when it was culled.
  size_t find(int bx, int by, int bz) const {
    if (bx >= blocks || by >= blocks || bz >= blocks) return SIZE_MAX;
    const uint64_t id = (uint64_t(bz) * blocks + by) * blocks + bx;
    const auto it = std::lower_bound(ids.begin(), ids.end(), id);
    return it != ids.end() && *it == id ? size_t(it - ids.begin()) : SIZE_MAX;
  }
};

// Blocks that may hold a sign change. Sequential and cheap: one value per
// macro block plus one per block in the macro blocks that survive.
BlockList active_blocks(const Shape& s, const Lattice& l) {
  BlockList list;
  list.blocks = l.blocks;
  const double h = l.h;
  const double lo[3] = {l.coord[0][0], l.coord[1][0], l.coord[2][0]};
  // Rounding in the lattice values is ~1e-15; the margin dwarfs it.
  auto may_cross = [&](double cx, double cy, double cz, double radius) {
    return std::fabs(shape_value(s, cx, cy, cz)) <= s.lipschitz * radius * (1.0 + 1e-9) + 1e-9;
  };
  const int macros = (l.blocks + kMacro - 1) / kMacro;
  const double macro_radius = std::sqrt(3.0) * 0.5 * kMacro * kBlock * h;
  const double block_radius = std::sqrt(3.0) * 0.5 * kBlock * h;
  for (int mz = 0; mz < macros; ++mz)
    for (int my = 0; my < macros; ++my)
      for (int mx = 0; mx < macros; ++mx) {
        const double half = 0.5 * kMacro * kBlock;
        if (!may_cross(lo[0] + h * (mx * kMacro * kBlock + half),
                       lo[1] + h * (my * kMacro * kBlock + half),
                       lo[2] + h * (mz * kMacro * kBlock + half), macro_radius))
          continue;
        for (int bz = mz * kMacro; bz < std::min(l.blocks, (mz + 1) * kMacro); ++bz)
          for (int by = my * kMacro; by < std::min(l.blocks, (my + 1) * kMacro); ++by)
            for (int bx = mx * kMacro; bx < std::min(l.blocks, (mx + 1) * kMacro); ++bx) {
              const double c = 0.5 * kBlock;
              if (may_cross(lo[0] + h * (bx * kBlock + c), lo[1] + h * (by * kBlock + c),
                            lo[2] + h * (bz * kBlock + c), block_radius))
                list.ids.push_back((uint64_t(bz) * l.blocks + by) * l.blocks + bx);
            }
      }
  std::sort(list.ids.begin(), list.ids.end());
  return list;
}

struct Scratch {
  std::vector<double> values = std::vector<double>(size_t(kExt) * kExt * kExt);
  std::vector<uint8_t> inside = std::vector<uint8_t>(size_t(kExt) * kExt * kExt);
  // pass 2: vertex id of each lattice edge starting in the block's kExt^3
  // points, valid where stamp == the current block's stamp.
  std::vector<uint32_t> vertex_id;
  std::vector<uint32_t> stamp;
};

void sample_signs(const Lattice& l, int bx, int by, int bz, Scratch* s) {
  sample_block(l, bx, by, bz, s->values.data());
  for (size_t i = 0; i < s->values.size(); ++i) s->inside[i] = s->values[i] < 0.0;
}

// Pass 1 for one block: its own crossed edges (when `keys` is not null) and
// its triangle count.
uint64_t count_block(const Lattice& l, int bx, int by, int bz, Scratch* s,
                     std::vector<uint16_t>* keys) {
  const TetTable& table = tet_table();
  sample_signs(l, bx, by, bz, s);
  const uint8_t* in = s->inside.data();
  uint64_t triangles = 0;
  for (int z = 0; z < kBlock; ++z)
    for (int y = 0; y < kBlock; ++y)
      for (int x = 0; x < kBlock; ++x) {
        const uint8_t cube = cube_mask(in, x, y, z);
        if (cube == 0 || cube == 0xFF) continue;
        if (keys)
          for (int dir = 1; dir < 8; ++dir)
            if (((cube >> dir) & 1) != (cube & 1)) keys->push_back(own_key(x, y, z, dir));
        for (int tet = 0; tet < 6; ++tet)
          triangles += table.cases[tet][tet_mask(table, tet, cube)].triangles;
      }
  return triangles;
}

struct Layout {
  std::vector<std::vector<uint16_t>> keys;  // per block: own crossed edges, ascending
  std::vector<uint64_t> first_vertex;       // per block, and the total at the end
  std::vector<uint64_t> first_triangle;     // per block, and the total at the end
};

inline int ext_key(int x, int y, int z, int dir) { return (point_index(x, y, z) << 3) | dir; }

// Pass 2 for one block. Returns false if a crossed edge had no vertex, which
// would mean the passes disagree (a bug, reported rather than written).
bool emit_block(const Lattice& l, const BlockList& list, const Layout& layout, size_t b,
                uint32_t stamp, Scratch* s, float* positions, uint32_t* indices) {
  const TetTable& table = tet_table();
  int bx, by, bz;
  list.coords(b, &bx, &by, &bz);
  sample_signs(l, bx, by, bz, s);
  const double* v = s->values.data();
  const uint8_t* in = s->inside.data();
  uint32_t* ids = s->vertex_id.data();
  uint32_t* stamps = s->stamp.data();

  // Own vertices, in key order.
  uint64_t vid = layout.first_vertex[b];
  const int x0 = bx * kBlock, y0 = by * kBlock, z0 = bz * kBlock;
  for (const uint16_t key : layout.keys[b]) {
    const int dir = key & 7, p = key >> 3;
    const int x = p % kBlock, y = (p / kBlock) % kBlock, z = p / (kBlock * kBlock);
    const int dx = dir & 1, dy = (dir >> 1) & 1, dz = dir >> 2;
    const double f0 = v[point_index(x, y, z)], f1 = v[point_index(x + dx, y + dy, z + dz)];
    const double t = std::clamp(f0 / (f0 - f1), kMinT, 1.0 - kMinT);
    float* out = positions + 3 * vid;
    const double* cx = l.coord[0].data() + x0 + x;
    const double* cy = l.coord[1].data() + y0 + y;
    const double* cz = l.coord[2].data() + z0 + z;
    out[0] = float(cx[0] + t * (cx[dx] - cx[0]));
    out[1] = float(cy[0] + t * (cy[dy] - cy[0]));
    out[2] = float(cz[0] + t * (cz[dz] - cz[0]));
    const int k = ext_key(x, y, z, dir);
    ids[k] = uint32_t(vid++);
    stamps[k] = stamp;
  }
  // Vertices on the +x/+y/+z faces, edges and corner belong to neighbours.
  for (int n = 1; n < 8; ++n) {
    const int nx = n & 1, ny = (n >> 1) & 1, nz = n >> 2;
    const size_t nb = list.find(bx + nx, by + ny, bz + nz);
    if (nb == SIZE_MAX) continue;
    uint64_t nvid = layout.first_vertex[nb];
    for (const uint16_t key : layout.keys[nb]) {
      const int p = key >> 3;
      const int x = p % kBlock, y = (p / kBlock) % kBlock, z = p / (kBlock * kBlock);
      if (nz && z > 0) break;  // keys are z-major: the z = 0 layer is a prefix
      if ((!nx || x == 0) && (!ny || y == 0) && (!nz || z == 0)) {
        const int k = ext_key(x + nx * kBlock, y + ny * kBlock, z + nz * kBlock, key & 7);
        ids[k] = uint32_t(nvid);
        stamps[k] = stamp;
      }
      ++nvid;
    }
  }
  // Triangles, cube by cube.
  uint32_t* out = indices + 3 * layout.first_triangle[b];
  bool ok = true;
  for (int z = 0; z < kBlock; ++z)
    for (int y = 0; y < kBlock; ++y)
      for (int x = 0; x < kBlock; ++x) {
        const uint8_t cube = cube_mask(in, x, y, z);
        if (cube == 0 || cube == 0xFF) continue;
        for (int tet = 0; tet < 6; ++tet) {
          const TetCase& c = table.cases[tet][tet_mask(table, tet, cube)];
          for (int t = 0; t < c.triangles; ++t)
            for (int i = 0; i < 3; ++i) {
              const int start = c.corner[t][i] >> 3, dir = c.corner[t][i] & 7;
              const int k = ext_key(x + (start & 1), y + ((start >> 1) & 1), z + (start >> 2), dir);
              ok &= stamps[k] == stamp;
              *out++ = ids[k];
            }
        }
      }
  return ok;
}

enum class RunResult { kOk, kFailed, kOutOfMemory };

// Runs body(i, scratch) for i in [0, n) on `threads` threads, handing out
// small chunks so a busy core does not hold up the rest. Stops early when a
// call returns false (kFailed) or throws (kOutOfMemory: the bodies only
// allocate).
template <class Body>
RunResult parallel_blocks(size_t n, unsigned threads, Body&& body) {
  std::atomic<size_t> next{0};
  std::atomic<bool> ok{true}, threw{false};
  auto worker = [&]() {
    try {
      Scratch scratch;
      constexpr size_t kChunk = 8;
      for (;;) {
        const size_t first = next.fetch_add(kChunk);
        if (first >= n || !ok.load(std::memory_order_relaxed)) break;
        for (size_t i = first; i < std::min(n, first + kChunk); ++i)
          if (!body(i, &scratch)) ok = false;
      }
    } catch (...) {
      threw = true;
      ok = false;
    }
  };
  threads = unsigned(std::max<size_t>(1, std::min<size_t>(threads, (n + 7) / 8)));
  std::vector<std::thread> pool;
  try {
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(worker);
  } catch (...) {
    ok = false;  // could not start a thread: finish with those we have
  }
  worker();
  for (auto& t : pool) t.join();
  return threw ? RunResult::kOutOfMemory : ok ? RunResult::kOk : RunResult::kFailed;
}

uint64_t count_triangles(const Shape& s, Placement place, unsigned threads) {
  const Lattice l = make_lattice(s, place);
  const BlockList list = active_blocks(s, l);
  std::vector<uint64_t> counts(list.ids.size());
  if (parallel_blocks(list.ids.size(), threads, [&](size_t b, Scratch* scratch) {
        int bx, by, bz;
        list.coords(b, &bx, &by, &bz);
        counts[b] = count_block(l, bx, by, bz, scratch, nullptr);
        return true;
      }) != RunResult::kOk)
    throw std::bad_alloc();
  uint64_t total = 0;
  for (uint64_t c : counts) total += c;
  return total;
}

double relative_miss(uint64_t count, uint64_t target) {
  return std::fabs(double(count) / double(target) - 1.0);
}

// The placement whose triangle count is closest to `target`: a few
// Newton-like steps on count ~ C / h^2, then, for small targets that a coarse
// lattice cannot hit that way, a scan over nearby spacings and shifts.
Placement placement_for(const Shape& s, uint64_t target, unsigned threads, double tolerance,
                        uint64_t* best_count) {
  // About 17.4 triangles per (1/h)^2 for these blobs (measured); a first guess only.
  Placement place;
  place.h = std::sqrt(17.4 / double(target));
  Placement best = place;
  double best_miss = 1e300;
  *best_count = 0;
  auto consider = [&](Placement p) {
    const uint64_t count = count_triangles(s, p, threads);
    const double miss = count ? relative_miss(count, target) : 1e300;
    if (miss < best_miss) best_miss = miss, best = p, *best_count = count;
    return count;
  };
  for (int iter = 0; iter < 8 && best_miss > tolerance; ++iter) {
    const uint64_t count = consider(place);
    // Coarse lattices are jumpy: damp later steps so the search settles.
    const double step = count ? std::sqrt(double(count) / double(target)) : 0.5;
    place.h *= iter < 4 ? step : std::sqrt(step);
  }
  if (best_miss > tolerance && target <= 20000) {
    const Placement centre = best;
    for (int i = 0; i <= 60 && best_miss > tolerance; ++i)
      for (int j = 0; j < 16 && best_miss > tolerance; ++j) {
        // Spacings alternating about the centre, shifts from a 3-D
        // low-discrepancy sequence.
        Placement p;
        p.h = centre.h * std::pow(1.01, (i & 1) ? (i + 1) / 2 : -i / 2);
        p.shift[0] = std::fmod(j * 0.7548776662466927, 1.0);
        p.shift[1] = std::fmod(j * 0.5698402909980532, 1.0);
        p.shift[2] = std::fmod(j * 0.4301597090019468, 1.0);
        consider(p);
      }
  }
  return best;
}

Status generate(const GenerateOptions& options, unsigned threads, Mesh* mesh) {
  if (!mesh) return Status::error(StatusCode::kInvalidArgument, "generate_mesh: mesh is null");
  if (options.target_triangles < kMinTarget || options.target_triangles > kMaxTarget)
    return Status::error(StatusCode::kInvalidArgument,
                         "generate_mesh: target_triangles must be in [100, 2^31], got " +
                             std::to_string(options.target_triangles));
  if (threads == 0) threads = std::max(1u, std::min(64u, std::thread::hardware_concurrency()));
  // Threads cost more than they save on small meshes.
  if (options.target_triangles < 50000) threads = 1;

  const Shape shape = make_shape(options.seed);
  const uint64_t target = options.target_triangles;
  Placement place;
  uint64_t count = 0;
  if (target <= kPilotTarget) {
    place = placement_for(shape, target, threads, 0.02, &count);
  } else {
    // Calibrate C = count * h^2 on a pilot, then scale; the final count pass
    // below confirms (and corrects once more if needed).
    const Placement pilot = placement_for(shape, kPilotTarget, threads, 0.005, &count);
    place.h = pilot.h * std::sqrt(double(count) / double(target));
  }

  for (int attempt = 0;; ++attempt) {
    const Lattice l = make_lattice(shape, place);
    const BlockList list = active_blocks(shape, l);
    const size_t nblocks = list.ids.size();
    Layout layout;
    layout.keys.resize(nblocks);
    layout.first_vertex.assign(nblocks + 1, 0);
    layout.first_triangle.assign(nblocks + 1, 0);
    std::vector<uint64_t> tri_counts(nblocks);
    if (parallel_blocks(nblocks, threads, [&](size_t b, Scratch* s) {
          int bx, by, bz;
          list.coords(b, &bx, &by, &bz);
          tri_counts[b] = count_block(l, bx, by, bz, s, &layout.keys[b]);
          layout.keys[b].shrink_to_fit();
          return true;
        }) != RunResult::kOk)
      throw std::bad_alloc();
    for (size_t b = 0; b < nblocks; ++b) {
      layout.first_vertex[b + 1] = layout.first_vertex[b] + layout.keys[b].size();
      layout.first_triangle[b + 1] = layout.first_triangle[b] + tri_counts[b];
    }
    const uint64_t vertices = layout.first_vertex[nblocks];
    const uint64_t triangles = layout.first_triangle[nblocks];
    // Large targets extrapolate from the pilot; correct if that missed.
    if (target > kPilotTarget && attempt < 2 && triangles &&
        relative_miss(triangles, target) > 0.04) {
      place.h *= std::sqrt(double(triangles) / double(target));
      continue;
    }
    if (vertices > UINT32_MAX)
      return Status::error(StatusCode::kInvalidArgument,
                           "generate_mesh: too many vertices for 32-bit indices");

    *mesh = Mesh();
    mesh->positions.resize(3 * vertices);
    mesh->indices.resize(3 * triangles);
    const RunResult run = parallel_blocks(nblocks, threads, [&](size_t b, Scratch* s) {
      if (s->vertex_id.empty()) {
        s->vertex_id.assign(size_t(kExt) * kExt * kExt * 8, 0);
        s->stamp.assign(size_t(kExt) * kExt * kExt * 8, 0);
      }
      // Stamps only need to differ between the blocks one scratch handles.
      return emit_block(l, list, layout, b, uint32_t(b + 1), s, mesh->positions.data(),
                        mesh->indices.data());
    });
    if (run == RunResult::kOutOfMemory) throw std::bad_alloc();
    if (run == RunResult::kFailed) {
      // The two passes disagree: a bug, reported rather than returned as a mesh.
      *mesh = Mesh();
      return Status::error(StatusCode::kBackendError,
                           "generate_mesh: internal error: a crossed lattice edge had no vertex");
    }
    return Status::success();
  }
}

}  // namespace

Status detail::generate_mesh_threads(const GenerateOptions& options, unsigned threads, Mesh* mesh) {
  try {
    return generate(options, threads, mesh);
  } catch (const std::bad_alloc&) {
    if (mesh) *mesh = Mesh();
    return Status::error(StatusCode::kOutOfMemory, "generate_mesh: out of memory for " +
                                                       std::to_string(options.target_triangles) +
                                                       " triangles");
  }
}

Status generate_mesh(const GenerateOptions& options, Mesh* mesh) {
  return detail::generate_mesh_threads(options, 0, mesh);
}

}  // namespace qc
