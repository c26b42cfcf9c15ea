// The benchmark workload's input: an n x n-cell grid of the unit square in the z = 0 plane,
// each cell cut by one diagonal, the diagonal's direction alternating like a checkerboard.
// (n + 1)^2 vertices, 2 n^2 counter-clockwise triangles; 224 cells give 100,352 faces.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace adm::bench {

struct Grid {
  std::vector<std::array<double, 3>> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

inline Grid make_grid(int n) {
  Grid g;
  const auto vid = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  g.points.reserve(static_cast<std::size_t>(n + 1) * static_cast<std::size_t>(n + 1));
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      g.points.push_back({double(i) / n, double(j) / n, 0.0});
  g.triangles.reserve(2 * static_cast<std::size_t>(n) * static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const std::uint32_t a = vid(i, j), b = vid(i + 1, j), c = vid(i + 1, j + 1), d = vid(i, j + 1);
      if ((i + j) % 2 == 0) {  // diagonal a-c
        g.triangles.push_back({a, b, c});
        g.triangles.push_back({a, c, d});
      } else {                 // diagonal b-d
        g.triangles.push_back({a, b, d});
        g.triangles.push_back({b, c, d});
      }
    }
  }
  return g;
}

constexpr int kGridCells = 224;

}  // namespace adm::bench
