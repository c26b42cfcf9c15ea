#include <gtest/gtest.h>

#include <limits>

#include "adm/mesh/build.h"
#include "support/shapes.h"

namespace adm {
namespace {

using Tris = std::vector<std::array<std::uint32_t, 3>>;

// Runs build_mesh and returns the MeshInputError it throws (failing the test if none).
MeshInputError build_error(const std::vector<Vec3>& p, const Tris& t) {
  try {
    (void)build_mesh(p, t);
  } catch (const MeshInputError& e) {
    return e;
  }
  ADD_FAILURE() << "build_mesh accepted invalid input";
  return MeshInputError(MeshInputError::Element::kFace, 0, "");
}

std::vector<Vec3> points(std::size_t n) {
  std::vector<Vec3> p;
  for (std::size_t i = 0; i < n; ++i) p.emplace_back(double(i), double(i * i % 7), 0.0);
  return p;
}

TEST(BuildMesh, GridCountsFollowFromTheCellCount) {
  const int nx = 7, ny = 5;
  Mesh m = test::grid(nx, ny);
  ADM_EXPECT_VALID(m);
  EXPECT_EQ(m.n_vertices(), std::size_t((nx + 1) * (ny + 1)));
  EXPECT_EQ(m.n_faces(), std::size_t(2 * nx * ny));
  // Horizontal + vertical + one diagonal per cell.
  EXPECT_EQ(m.n_edges(), std::size_t(nx * (ny + 1) + ny * (nx + 1) + nx * ny));
  EXPECT_EQ(m.euler_characteristic(), 1);
  ASSERT_EQ(m.n_boundary_loops(), 1u);
  EXPECT_EQ(m.boundary_loops()[0].size(), std::size_t(2 * (nx + ny)));
  EXPECT_FALSE(m.is_closed());
}

TEST(BuildMesh, FacesKeepTheInputOrderOfTheirVertices) {
  const test::Soup s = test::grid_soup(3, 2);
  Mesh m = build_mesh(s.points, s.triangles);
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    const auto vs = m.vertices(Face(static_cast<std::uint32_t>(t)));
    for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(vs[k].idx(), s.triangles[t][k]);
  }
  for (Vertex v : m.vertices()) EXPECT_EQ(m.point(v), s.points[v.idx()]);
}

TEST(BuildMesh, ClosedSurfacesHaveNoBoundary) {
  Mesh t = test::torus(8, 6);
  ADM_EXPECT_VALID(t);
  EXPECT_TRUE(t.is_closed());
  EXPECT_EQ(t.euler_characteristic(), 0);
  for (Vertex v : t.vertices()) EXPECT_EQ(t.valence(v), 6u);
  Mesh o = test::octahedron();
  ADM_EXPECT_VALID(o);
  EXPECT_EQ(o.euler_characteristic(), 2);
  EXPECT_EQ(o.n_edges(), 12u);
}

TEST(BuildMesh, HolesAreBoundaryLoops) {
  Mesh m = test::disk_with_holes();
  ADM_EXPECT_VALID(m);
  EXPECT_EQ(m.n_boundary_loops(), 3u);
  EXPECT_EQ(m.euler_characteristic(), -1);  // 1 - (number of holes)
}

TEST(BuildMesh, RejectsOutOfRangeIndices) {
  const auto e = build_error(points(3), {{0, 1, 3}});
  EXPECT_EQ(e.element(), MeshInputError::Element::kFace);
  EXPECT_EQ(e.index(), 0u);
  EXPECT_NE(std::string(e.what()).find("uses vertex 3"), std::string::npos) << e.what();
}

TEST(BuildMesh, RejectsDegenerateTriangles) {
  const auto e = build_error(points(4), {{0, 1, 2}, {2, 1, 2}});
  EXPECT_EQ(e.index(), 1u);
  EXPECT_NE(std::string(e.what()).find("degenerate"), std::string::npos) << e.what();
}

TEST(BuildMesh, RejectsNonManifoldEdges) {
  // Three triangles on the edge 0-1.
  const auto e = build_error(points(5), {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}});
  EXPECT_EQ(e.index(), 2u);
  EXPECT_NE(std::string(e.what()).find("non-manifold edge"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("(0, 1)"), std::string::npos) << e.what();
}

TEST(BuildMesh, RejectsInconsistentOrientation) {
  const auto e = build_error(points(4), {{0, 1, 2}, {0, 1, 3}});
  EXPECT_EQ(e.index(), 1u);
  EXPECT_NE(std::string(e.what()).find("inconsistent orientation"), std::string::npos) << e.what();
  // A duplicated triangle is the same defect.
  EXPECT_NE(std::string(build_error(points(3), {{0, 1, 2}, {1, 2, 0}}).what()).find("orientation"), std::string::npos);
}

TEST(BuildMesh, RejectsBowTieVertices) {
  // Two triangles touching at vertex 2 only.
  const auto e = build_error(points(5), {{0, 1, 2}, {2, 3, 4}});
  EXPECT_EQ(e.element(), MeshInputError::Element::kVertex);
  EXPECT_EQ(e.index(), 2u);
  EXPECT_NE(std::string(e.what()).find("non-manifold"), std::string::npos) << e.what();
}

TEST(BuildMesh, RejectsTwoClosedFansSharingAVertex) {
  // Two octahedra glued at one vertex: no boundary anywhere, but vertex 4 has two fans.
  test::Soup s;
  const std::vector<Vec3> p{{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const Tris t{{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  s.points = p;
  s.triangles = t;
  for (const Vec3& q : p) s.points.push_back(q + Vec3(0, 0, 2));
  for (auto tri : t) {
    for (auto& v : tri) v = v == 5 ? 4 : v + 6;  // the second octahedron's bottom is vertex 4
    s.triangles.push_back(tri);
  }
  const auto e = build_error(s.points, s.triangles);
  EXPECT_EQ(e.element(), MeshInputError::Element::kVertex);
  EXPECT_EQ(e.index(), 4u);
}

TEST(BuildMesh, RejectsNonFiniteCoordinates) {
  auto p = points(3);
  p[1].y() = std::numeric_limits<double>::quiet_NaN();
  const auto e = build_error(p, {{0, 1, 2}});
  EXPECT_EQ(e.element(), MeshInputError::Element::kVertex);
  EXPECT_EQ(e.index(), 1u);
  p[1].y() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(build_error(p, {{0, 1, 2}}).index(), 1u);
}

TEST(BuildMesh, IsolatedVerticesAreReportedAndDroppedOrKept) {
  const auto p = points(5);
  const Tris t{{0, 2, 4}};
  BuildReport report;
  Mesh dropped = build_mesh(p, t, {}, &report);
  EXPECT_EQ(dropped.n_vertices(), 3u);
  EXPECT_EQ(report.isolated_vertices, (std::vector<std::uint32_t>{1, 3}));
  EXPECT_EQ(report.vertex_map[4], 2u);
  EXPECT_EQ(report.vertex_map[1], Vertex::kInvalidIndex);
  EXPECT_EQ(dropped.point(Vertex(2)), p[4]);
  ADM_EXPECT_VALID(dropped);

  BuildOptions keep;
  keep.keep_isolated_vertices = true;
  Mesh kept = build_mesh(p, t, keep, &report);
  EXPECT_EQ(kept.n_vertices(), 5u);
  EXPECT_TRUE(kept.is_isolated(Vertex(1)));
  EXPECT_FALSE(kept.is_boundary(Vertex(1)));
  EXPECT_EQ(kept.valence(Vertex(1)), 0u);
  ADM_EXPECT_VALID(kept);
}

TEST(BuildMesh, EmptyInputGivesAnEmptyMesh) {
  Mesh m = build_mesh({}, {});
  EXPECT_TRUE(m.is_empty());
  ADM_EXPECT_VALID(m);
}

// The unit square grid: (n + 1)^2 vertices, 2 n^2 counter-clockwise triangles covering area 1,
// (u,v) = (x, y), a disc (one boundary loop of 4 n edges).
TEST(UnitSquareMesh, IsTheGridItDescribes) {
  for (int n : {1, 4, 7}) {
    SCOPED_TRACE(n);
    const Mesh m = unit_square_mesh(n);
    ADM_EXPECT_VALID(m);
    EXPECT_EQ(m.vertices_size(), static_cast<std::size_t>((n + 1) * (n + 1)));
    EXPECT_EQ(m.faces_size(), static_cast<std::size_t>(2 * n * n));
    const auto uv = m.find_attribute<Vertex, Vec2>("v:uv");
    ASSERT_TRUE(uv.has_value());
    double area = 0;
    for (Face f : m.faces()) {
      const auto t = m.vertices(f);
      const Vec3 a = m.point(t[1]) - m.point(t[0]), b = m.point(t[2]) - m.point(t[0]);
      EXPECT_GT(a.cross(b).z(), 0);
      area += a.cross(b).z() / 2;
    }
    EXPECT_NEAR(area, 1.0, 1e-12);
    std::size_t boundary = 0;
    for (Vertex v : m.vertices()) {
      EXPECT_EQ((*uv)[v], m.point(v).head<2>());
      EXPECT_EQ(m.point(v).z(), 0);
      const Vec3& p = m.point(v);
      if (p.x() == 0 || p.y() == 0 || p.x() == 1 || p.y() == 1) ++boundary;
    }
    EXPECT_EQ(boundary, static_cast<std::size_t>(4 * n));
  }
  EXPECT_THROW((void)unit_square_mesh(0), InvalidInput);
  EXPECT_THROW((void)unit_square_mesh(1025), InvalidInput);
}

}  // namespace
}  // namespace adm
