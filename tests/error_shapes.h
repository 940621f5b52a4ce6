// Analytic meshes for the error and picture tests: planes, squares,
// icospheres. Header-only so each test executable takes what it needs.
#pragma once

#include <quadcell/quadcell.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <utility>

namespace qc::test {

// The rectangle [x0, x1] x [y0, y1] at height z, as an n x n grid of
// quads, two triangles each, counter-clockwise seen from +z.
inline Mesh grid_plane(int n, double z, double x0 = 0, double x1 = 1, double y0 = 0,
                       double y1 = 1) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      m.positions.push_back(float(x0 + (x1 - x0) * i / n));
      m.positions.push_back(float(y0 + (y1 - y0) * j / n));
      m.positions.push_back(float(z));
    }
  auto at = [n](int i, int j) { return uint32_t(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.indices.insert(m.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.indices.insert(m.indices.end(), {at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return m;
}

// Appends b to a (indices shifted).
inline void append(Mesh* a, const Mesh& b) {
  const uint32_t base = uint32_t(a->vertex_count());
  a->positions.insert(a->positions.end(), b.positions.begin(), b.positions.end());
  for (uint32_t i : b.indices) a->indices.push_back(base + i);
}

// An icosahedron subdivided `level` times, every vertex on the sphere of
// `radius` about the origin: 20 * 4^level triangles, outward winding.
inline Mesh icosphere(int level, double radius = 1.0) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<std::array<double, 3>> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                          {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                          {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<uint32_t, 3>> f = {
      {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  auto unit = [](std::array<double, 3> p) {
    const double l = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    return std::array<double, 3>{p[0] / l, p[1] / l, p[2] / l};
  };
  for (auto& p : v) p = unit(p);
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back(unit({v[a][0] + v[b][0], v[a][1] + v[b][1], v[a][2] + v[b][2]}));
      return mid[key] = uint32_t(v.size() - 1);
    };
    std::vector<std::array<uint32_t, 3>> g;
    for (const auto& tri : f) {
      const uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
                     c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = std::move(g);
  }
  Mesh m;
  for (const auto& p : v)
    for (int k = 0; k < 3; ++k) m.positions.push_back(float(p[size_t(k)] * radius));
  for (const auto& tri : f) m.indices.insert(m.indices.end(), tri.begin(), tri.end());
  return m;
}

}  // namespace qc::test
