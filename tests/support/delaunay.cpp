#include "delaunay.h"

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <cmath>
#include <numbers>
#include <random>

#include "adm/mesh/build.h"

namespace adm::test {

Mesh random_delaunay_disk(int n, unsigned seed, bool holes) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Vb = CGAL::Triangulation_vertex_base_with_info_2<std::uint32_t, K>;
  using Tds = CGAL::Triangulation_data_structure_2<Vb>;
  using DT = CGAL::Delaunay_triangulation_2<K, Tds>;
  std::mt19937 rng(seed);
  const auto unit = [&] { return static_cast<double>(rng()) / 4294967296.0; };
  std::vector<std::pair<K::Point_2, std::uint32_t>> pts;
  std::vector<Vec3> points;
  const auto add = [&](double x, double y) {
    pts.emplace_back(K::Point_2(x, y), static_cast<std::uint32_t>(points.size()));
    points.emplace_back(x, y, 0.0);
  };
  for (int i = 0; i < 24; ++i) {
    const double a = 2 * std::numbers::pi * i / 24;
    add(0.5 + 0.5 * std::cos(a), 0.5 + 0.5 * std::sin(a));
  }
  while (static_cast<int>(points.size()) < n) {
    const double x = unit(), y = unit();
    if ((x - 0.5) * (x - 0.5) + (y - 0.5) * (y - 0.5) < 0.22) add(x, y);
  }
  DT dt(pts.begin(), pts.end());
  std::vector<std::array<std::uint32_t, 3>> tris;
  for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) {
    const auto c = CGAL::centroid(f->vertex(0)->point(), f->vertex(1)->point(), f->vertex(2)->point());
    if (holes) {
      const double d1 = (c.x() - 0.3) * (c.x() - 0.3) + (c.y() - 0.5) * (c.y() - 0.5);
      const double d2 = (c.x() - 0.7) * (c.x() - 0.7) + (c.y() - 0.55) * (c.y() - 0.55);
      if (d1 < 0.012 || d2 < 0.008) continue;
    }
    tris.push_back({f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()});
  }
  Mesh m = build_mesh(points, tris);  // drops vertices left inside the holes
  auto uv = m.add_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
  return m;
}

}  // namespace adm::test
