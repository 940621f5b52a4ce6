// Small meshes built in code, shared by the test files.
#pragma once

#include <quadcell/quadcell.h>

#include <cmath>
#include <vector>

namespace qc::test {

inline Mesh make_mesh(std::vector<float> positions, std::vector<uint32_t> indices) {
  Mesh m;
  m.positions = std::move(positions);
  m.indices = std::move(indices);
  return m;
}

// A regular n x n grid of unit-spaced vertices in the plane z = 0, two
// triangles per square, counter-clockwise seen from +z.
inline Mesh plane_grid(int n) {
  Mesh m;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) m.positions.insert(m.positions.end(), {float(x), float(y), 0.0f});
  auto id = [n](int x, int y) { return uint32_t(y * (n + 1) + x); };
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      m.indices.insert(m.indices.end(), {id(x, y), id(x + 1, y), id(x + 1, y + 1)});
      m.indices.insert(m.indices.end(), {id(x, y), id(x + 1, y + 1), id(x, y + 1)});
    }
  return m;
}

// A closed latitude/longitude sphere with radius 1 + amplitude sin(f_theta th)
// cos(f_phi ph), y scaled by y_scale; poles are single vertices.
struct Bumps {
  double amplitude = 0.1;
  int f_theta = 5, f_phi = 3;
  double y_scale = 1.0;
};

inline Mesh uv_sphere(int n_lat, int n_lon, Bumps b = {}) {
  Mesh m;
  m.positions.insert(m.positions.end(), {0, 0, 1});
  for (int i = 1; i < n_lat; ++i)
    for (int j = 0; j < n_lon; ++j) {
      const double th = M_PI * i / n_lat, ph = 2 * M_PI * j / n_lon;
      const double r = 1.0 + b.amplitude * std::sin(b.f_theta * th) * std::cos(b.f_phi * ph);
      m.positions.insert(m.positions.end(), {float(r * std::sin(th) * std::cos(ph)),
                                             float(b.y_scale * r * std::sin(th) * std::sin(ph)),
                                             float(r * std::cos(th))});
    }
  m.positions.insert(m.positions.end(), {0, 0, -1});
  const uint32_t south = uint32_t(m.vertex_count() - 1);
  auto id = [&](int i, int j) { return uint32_t(1 + (i - 1) * n_lon + (j % n_lon)); };
  for (int j = 0; j < n_lon; ++j) m.indices.insert(m.indices.end(), {0, id(1, j), id(1, j + 1)});
  for (int i = 1; i < n_lat - 1; ++i)
    for (int j = 0; j < n_lon; ++j) {
      m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  for (int j = 0; j < n_lon; ++j)
    m.indices.insert(m.indices.end(), {south, id(n_lat - 1, j + 1), id(n_lat - 1, j)});
  return m;
}

}  // namespace qc::test
