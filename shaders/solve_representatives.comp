// Stage 3 (mirrors host/backends/cpu/solve_representatives.cpp and host/core/quadric_math.h
// qc_quadric_from_fixed / qc_quadric_error / qc_symmetric_eigen3 / qc_solve_quadric,
// which GLSL cannot include: a copy with the same constants from layout.h):
// double precision (shaderFloat64) in the reference's operation order, every
// result `precise`; min/max/clamp written as the std:: ternaries.
//  PASS 0 position_sums: per vertex, its normalised position in fixed point
//    added to its cell (atomicAdd int64: exact in any order); each
//    invocation sums a run of vertices locally while they share a cell.
//    buf: 0 positions, 2 vertex cell, 3 cell sums (i64 x 4); count =
//    vertices; element = run of vertices.
//  PASS 1 solve_cells (quadric and mean modes): per cell, mean, quadric,
//    robust clamped solve, representative and RMS error.
//    buf: 1 representatives (f32 x 3), 3 cell sums, 4 cell quadrics, 5 keys,
//    6 errors (f64); arg = QC_SOLVE_QUADRIC or QC_SOLVE_MEAN; count = cells.
//  PASS 2 vertex_min_error: per vertex, atomicMin of its error's order-preserving
//    bit pattern into its cell. buf: 0 positions, 2 vertex cell, 4 quadrics,
//    5 best key (u64 per cell, all ones); count = vertices.
//  PASS 3 vertex_pick: per vertex whose error is its cell's least, atomicMin
//    of its index (ties go to the lowest index, as in the reference).
//    buf: as PASS 2, and 6 best vertex (u32 per cell, all ones).
//  PASS 4 vertex_write: per cell, the chosen vertex's position and error.
//    buf: 0 positions, 1 representatives, 3 errors (f64), 4 quadrics,
//    5 best key, 6 best vertex; count = cells.
#version 460
#extension GL_GOOGLE_include_directive : require
#extension GL_ARB_gpu_shader_int64 : require
#include "common.glsl"

layout(constant_id = 0) const int PASS = 0;

struct QuadricD {
  double a00, a01, a02, a11, a12, a22, b0, b1, b2, c, w;
};

QuadricD quadric_from_fixed(I64s q, uint cell) {
  precise double s = 1.0lf / double(pc.grid.quadric_factor);  // 2^-shift, exact
  const uint o = cell * uint(QC_QUADRIC_TERMS);
  precise QuadricD d;
  d.a00 = double(q.v[o + QC_Q_A00]) * s;
  d.a01 = double(q.v[o + QC_Q_A01]) * s;
  d.a02 = double(q.v[o + QC_Q_A02]) * s;
  d.a11 = double(q.v[o + QC_Q_A11]) * s;
  d.a12 = double(q.v[o + QC_Q_A12]) * s;
  d.a22 = double(q.v[o + QC_Q_A22]) * s;
  d.b0 = double(q.v[o + QC_Q_B0]) * s;
  d.b1 = double(q.v[o + QC_Q_B1]) * s;
  d.b2 = double(q.v[o + QC_Q_B2]) * s;
  d.c = double(q.v[o + QC_Q_C]) * s;
  d.w = double(q.v[o + QC_Q_W]) * s;
  return d;
}

double quadric_error(QuadricD q, double x0, double x1, double x2) {
  precise double ax0 = q.a00 * x0 + q.a01 * x1 + q.a02 * x2;
  precise double ax1 = q.a01 * x0 + q.a11 * x1 + q.a12 * x2;
  precise double ax2 = q.a02 * x0 + q.a12 * x1 + q.a22 * x2;
  precise double xax = x0 * ax0 + x1 * ax1 + x2 * ax2;
  precise double bx = q.b0 * x0 + q.b1 * x1 + q.b2 * x2;
  precise double e = xax + 2.0lf * bx + q.c;
  return e;
}

// std::min / std::max / std::clamp exactly (GLSL's leave NaN and signed
// zeros open).
double std_min(double a, double b) { return b < a ? b : a; }
double std_max(double a, double b) { return a < b ? b : a; }
double std_clamp(double v, double lo, double hi) { return v < lo ? lo : (hi < v ? hi : v); }
float std_clampf(float v, float lo, float hi) { return v < lo ? lo : (hi < v ? hi : v); }

// Cyclic Jacobi, as qc_symmetric_eigen3: QC_JACOBI_SWEEPS at most, same
// early exit.
void symmetric_eigen3(double a_in[3][3], out double l[3], out double vout[3][3]) {
  precise double a[3][3];
  precise double v[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      a[i][j] = a_in[i][j];
      v[i][j] = i == j ? 1.0lf : 0.0lf;
    }
  for (int sweep = 0; sweep < QC_JACOBI_SWEEPS; ++sweep) {
    precise double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    precise double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
    precise double diag_tol = diag * QC_JACOBI_OFF_REL;
    if (off <= QC_JACOBI_OFF_ABS || off <= diag_tol) break;
    for (int p = 0; p < 2; ++p) {
      for (int r = p + 1; r < 3; ++r) {
        const double apr = a[p][r];
        if (apr == 0.0lf) continue;
        precise double theta = (a[r][r] - a[p][p]) / (2.0lf * apr);
        precise double t = (theta >= 0.0lf ? 1.0lf : -1.0lf) / (abs(theta) + sqrt(theta * theta + 1.0lf));
        precise double c = 1.0lf / sqrt(t * t + 1.0lf);
        precise double s = t * c;
        for (int k = 0; k < 3; ++k) {  // A <- J^T A J
          precise double akp = a[k][p], akr = a[k][r];
          a[k][p] = c * akp - s * akr;
          a[k][r] = s * akp + c * akr;
        }
        for (int k = 0; k < 3; ++k) {
          precise double apk = a[p][k], ark = a[r][k];
          a[p][k] = c * apk - s * ark;
          a[r][k] = s * apk + c * ark;
        }
        for (int k = 0; k < 3; ++k) {
          precise double vkp = v[k][p], vkr = v[k][r];
          v[k][p] = c * vkp - s * vkr;
          v[k][r] = s * vkp + c * vkr;
        }
      }
    }
  }
  for (int i = 0; i < 3; ++i) l[i] = a[i][i];
  vout = v;
}

// qc_solve_quadric: the pseudo-inverse solve about the mean, clamped to the
// cell along the segment from the mean.
void solve_quadric(QuadricD q, double mean[3], double lo[3], double hi[3], out double x[3]) {
  x = mean;
  double a[3][3] = double[3][3](double[3](q.a00, q.a01, q.a02), double[3](q.a01, q.a11, q.a12),
                                double[3](q.a02, q.a12, q.a22));
  double l[3];
  double v[3][3];
  symmetric_eigen3(a, l, v);
  // std::max({l0, l1, l2}): the first largest.
  double lmax = l[0];
  if (lmax < l[1]) lmax = l[1];
  if (lmax < l[2]) lmax = l[2];
  if (!(lmax > 0.0lf) || !(q.w > 0.0lf)) return;
  precise double r[3];
  r[0] = -(q.b0 + a[0][0] * mean[0] + a[0][1] * mean[1] + a[0][2] * mean[2]);
  r[1] = -(q.b1 + a[1][0] * mean[0] + a[1][1] * mean[1] + a[1][2] * mean[2]);
  r[2] = -(q.b2 + a[2][0] * mean[0] + a[2][1] * mean[1] + a[2][2] * mean[2]);
  precise double y[3] = double[3](0.0lf, 0.0lf, 0.0lf);
  precise double cutoff = QC_EIGEN_CUTOFF * lmax;
  for (int i = 0; i < 3; ++i) {
    if (l[i] < cutoff) continue;  // a free direction: stay at the mean
    precise double proj = (v[0][i] * r[0] + v[1][i] * r[1] + v[2][i] * r[2]) / l[i];
    y[0] += v[0][i] * proj;
    y[1] += v[1][i] * proj;
    y[2] += v[2][i] * proj;
  }
  precise double t = 1.0lf;
  for (int k = 0; k < 3; ++k) {
    precise double target = mean[k] + y[k];
    if (target > hi[k] && y[k] > 0.0lf) {
      precise double tk = (hi[k] - mean[k]) / y[k];
      t = std_min(t, tk);
    }
    if (target < lo[k] && y[k] < 0.0lf) {
      precise double tk = (lo[k] - mean[k]) / y[k];
      t = std_min(t, tk);
    }
  }
  t = std_max(t, 0.0lf);
  for (int k = 0; k < 3; ++k) {
    precise double xk = mean[k] + t * y[k];
    x[k] = std_clamp(xk, lo[k], hi[k]);
  }
}

// Normalised position of vertex v, as doubles.
void vertex_position(F32s pos, uint v, out double x[3]) {
  float u[3];
  qc_normalize_position(pos, v, u);
  x[0] = double(u[0]);
  x[1] = double(u[1]);
  x[2] = double(u[2]);
}

// An order-preserving uint64 image of a double (total order; +0 for -0 so
// that equal errors tie as in the reference's `<`).
uint64_t order_bits(double e) {
  if (e == 0.0lf) e = 0.0lf;
  const uint64_t b = doubleBitsToUint64(e);
  return (b >> 63) != 0ul ? ~b : (b | 0x8000000000000000ul);
}
double from_order_bits(uint64_t k) {
  return uint64BitsToDouble((k >> 63) != 0ul ? (k & 0x7ffffffffffffffful) : ~k);
}

// Model units from normalised ones, clamped to the mesh box.
void write_representative(F32s reps, uint c, double x[3]) {
  precise double inv_scale = 1.0lf / double(pc.grid.scale);
  for (int a = 0; a < 3; ++a) {
    precise double m = double(pc.grid.origin[a]) + x[a] * inv_scale;
    const float p = float(m);
    reps.v[3u * c + uint(a)] = std_clampf(p, pc.grid.origin[a], pc.box_max[a]);
  }
}

void main() {
  const uint e = qc_element();
  if (e >= pc.count) return;
  F32s pos = F32s(pc.buf[QC_BUF_POSITIONS]);

  if (PASS == 0) {
    // A run of QC_RUN vertices per invocation, summed locally while
    // they stay in one cell and flushed (4 atomics) when the cell changes:
    // atomics are what is slow on lavapipe, and consecutive vertices mostly
    // share a cell.
    const uint first = e * QC_RUN;
    const uint last = min(first + QC_RUN, pc.count);
    U32s vcell = U32s(pc.buf[QC_BUF_SOLVE_VERTEX_CELL]);
    I64s sums = I64s(pc.buf[QC_BUF_SOLVE_SUMS]);
    uint cur = QC_NO_CELL;
    int64_t acc[4] = int64_t[4](0l, 0l, 0l, 0l);
    for (uint v = first; v < last; ++v) {
      const uint c = vcell.v[v];
      if (c == QC_NO_CELL) continue;
      if (c != cur) {
        if (cur != QC_NO_CELL)
          for (int a = 0; a < 4; ++a) atomicAdd(sums.v[4u * cur + uint(a)], acc[a]);
        cur = c;
        for (int a = 0; a < 4; ++a) acc[a] = 0l;
      }
      float u[3];
      qc_normalize_position(pos, v, u);
      for (int a = 0; a < 3; ++a) {
        precise float s = u[a] * pc.grid.position_factor;
        acc[a] += int64_t(s);
      }
      acc[3] += 1l;
    }
    if (cur != QC_NO_CELL)
      for (int a = 0; a < 4; ++a) atomicAdd(sums.v[4u * cur + uint(a)], acc[a]);
  } else if (PASS == 1) {
    const uint c = e;
    I64s sums = I64s(pc.buf[QC_BUF_SOLVE_SUMS]);
    precise double pos_unit = 1.0lf / double(pc.grid.position_factor);  // 2^-shift, exact
    precise double n = double(sums.v[4u * c + 3u]);
    precise double mean[3];
    for (int a = 0; a < 3; ++a) mean[a] = double(sums.v[4u * c + uint(a)]) * pos_unit / n;
    const QuadricD q = quadric_from_fixed(I64s(pc.buf[QC_BUF_SOLVE_QUADRICS]), c);
    double x[3] = mean;
    if (pc.arg == uint(QC_SOLVE_QUADRIC)) {
      // cell_box: the cell cut to the mesh's box, normalised.
      const uint64_t key = U64s(pc.buf[QC_BUF_SOLVE_KEYS]).v[c];
      const uint cc[3] = uint[3](qc_morton_compact(key), qc_morton_compact(key >> 1), qc_morton_compact(key >> 2));
      precise double res = double(pc.grid.resolution);
      double lo[3], hi[3];
      for (int a = 0; a < 3; ++a) {
        precise double box_hi = (double(pc.box_max[a]) - double(pc.grid.origin[a])) * double(pc.grid.scale);
        precise double l0 = double(cc[a]) / res;
        precise double h0 = double(cc[a] + 1u) / res;
        lo[a] = std_min(l0, box_hi);
        hi[a] = std_min(h0, box_hi);
      }
      solve_quadric(q, mean, lo, hi, x);
    }
    write_representative(F32s(pc.buf[QC_BUF_SOLVE_REPRESENTATIVES]), c, x);
    double err = 0.0lf;
    if (q.w > 0.0lf) {
      const double qe = quadric_error(q, x[0], x[1], x[2]);
      precise double ratio = qe / q.w;
      err = qe > 0.0lf ? sqrt(ratio) : 0.0lf;
    }
    F64s(pc.buf[QC_BUF_SOLVE_ERRORS]).v[c] = err;
  } else if (PASS == 2 || PASS == 3) {
    const uint c = U32s(pc.buf[QC_BUF_SOLVE_VERTEX_CELL]).v[e];
    if (c == QC_NO_CELL) return;
    double x[3];
    vertex_position(pos, e, x);
    const uint64_t k = order_bits(quadric_error(quadric_from_fixed(I64s(pc.buf[QC_BUF_SOLVE_QUADRICS]), c), x[0], x[1], x[2]));
    if (PASS == 2)
      atomicMin(U64s(pc.buf[QC_BUF_SOLVE_BEST_KEY]).v[c], k);
    else if (U64s(pc.buf[QC_BUF_SOLVE_BEST_KEY]).v[c] == k)
      atomicMin(U32s(pc.buf[QC_BUF_SOLVE_BEST_VERTEX]).v[c], e);
  } else {
    const uint c = e;
    const uint v = U32s(pc.buf[QC_BUF_SOLVE_BEST_VERTEX]).v[c];
    F32s reps = F32s(pc.buf[QC_BUF_SOLVE_REPRESENTATIVES]);
    const vec3 p = qc_position(pos, v);
    reps.v[3u * c] = p.x;
    reps.v[3u * c + 1u] = p.y;
    reps.v[3u * c + 2u] = p.z;
    const QuadricD q = quadric_from_fixed(I64s(pc.buf[QC_BUF_SOLVE_QUADRICS]), c);
    const double best = from_order_bits(U64s(pc.buf[QC_BUF_SOLVE_BEST_KEY]).v[c]);
    precise double ratio = best / q.w;
    F64s(pc.buf[QC_BUF_SOLVE_VERTEX_ERRORS]).v[c] = q.w > 0.0lf && best > 0.0lf ? sqrt(ratio) : 0.0lf;
  }
}
