#include <gtest/gtest.h>

#include <set>

#include "support/shapes.h"

namespace adm {
namespace {

class QueriesOnShapes : public ::testing::TestWithParam<int> {
 protected:
  Mesh make() const {
    switch (GetParam()) {
      case 0: return test::grid(5, 4);
      case 1: return test::disk_with_holes();
      case 2: return test::torus(7, 5);
      default: return test::octahedron();
    }
  }
};

TEST_P(QueriesOnShapes, NextAndPrevAreInverse) {
  const Mesh m = make();
  for (Halfedge h : m.halfedges()) {
    EXPECT_EQ(m.prev(m.next(h)), h);
    EXPECT_EQ(m.next(m.prev(h)), h);
    EXPECT_EQ(m.from_vertex(m.next(h)), m.to_vertex(h));
    EXPECT_EQ(twin(twin(h)), h);
    EXPECT_EQ(m.from_vertex(h), m.to_vertex(twin(h)));
    if (!m.is_boundary(h)) {
      EXPECT_EQ(m.next(m.next(m.next(h))), h);
    }
  }
}

TEST_P(QueriesOnShapes, StarsCoverEveryIncidentElementOnce) {
  const Mesh m = make();
  std::vector<std::size_t> out(m.vertices_size(), 0);
  for (Halfedge h : m.halfedges()) ++out[m.from_vertex(h).idx()];
  std::vector<std::size_t> faces_at(m.vertices_size(), 0);
  for (Face f : m.faces())
    for (Vertex v : m.vertices(f)) ++faces_at[v.idx()];
  for (Vertex v : m.vertices()) {
    std::set<Halfedge> seen;
    for (Halfedge h : m.halfedges_out(v)) {
      EXPECT_EQ(m.from_vertex(h), v);
      EXPECT_TRUE(seen.insert(h).second);
    }
    EXPECT_EQ(seen.size(), out[v.idx()]);
    EXPECT_EQ(m.valence(v), out[v.idx()]);
    std::size_t n_in = 0, n_f = 0, n_v = 0;
    for (Halfedge h : m.halfedges_in(v)) { EXPECT_EQ(m.to_vertex(h), v); ++n_in; }
    for (Face f : m.faces(v)) { EXPECT_TRUE(f.is_valid()); ++n_f; }
    for (Vertex w : m.vertices(v)) { EXPECT_NE(w, v); ++n_v; }
    EXPECT_EQ(n_in, out[v.idx()]);
    EXPECT_EQ(n_v, out[v.idx()]);
    EXPECT_EQ(n_f, faces_at[v.idx()]);
    // A boundary vertex of degree d has d - 1 faces, an interior one d.
    EXPECT_EQ(n_f + (m.is_boundary(v) ? 1 : 0), m.valence(v));
    if (m.is_boundary(v)) {
      EXPECT_TRUE(m.is_boundary(m.halfedge(v)));
    }
  }
}

TEST_P(QueriesOnShapes, BoundaryLoopsPartitionTheBoundaryHalfedges) {
  const Mesh m = make();
  std::size_t total = 0, boundary = 0;
  for (const auto& loop : m.boundary_loops()) {
    for (std::size_t i = 0; i < loop.size(); ++i) {
      EXPECT_TRUE(m.is_boundary(loop[i]));
      EXPECT_EQ(m.next(loop[i]), loop[(i + 1) % loop.size()]);
      EXPECT_TRUE(m.is_boundary(m.from_vertex(loop[i])));
    }
    total += loop.size();
  }
  for (Halfedge h : m.halfedges()) boundary += m.is_boundary(h);
  EXPECT_EQ(total, boundary);
  for (Edge e : m.edges()) {
    EXPECT_EQ(m.is_boundary(e), m.is_boundary(halfedge(e, 0)) || m.is_boundary(halfedge(e, 1)));
    const auto [a, b] = m.vertices(e);
    EXPECT_EQ(m.vertex(e, 0), a);
    EXPECT_EQ(m.vertex(e, 1), b);
    EXPECT_EQ(m.find_edge(a, b), e);
    EXPECT_EQ(m.find_halfedge(a, b), halfedge(e, 0));
    EXPECT_EQ(m.find_halfedge(b, a), halfedge(e, 1));
  }
}

TEST_P(QueriesOnShapes, FaceVerticesFollowItsHalfedges) {
  const Mesh m = make();
  for (Face f : m.faces()) {
    const auto hs = m.halfedges(f);
    const auto vs = m.vertices(f);
    EXPECT_EQ(m.halfedge(f), hs[0]);
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(m.face(hs[k]), f);
      EXPECT_EQ(m.from_vertex(hs[k]), vs[k]);
      EXPECT_EQ(m.next(hs[k]), hs[(k + 1) % 3]);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, QueriesOnShapes, ::testing::Values(0, 1, 2, 3));

TEST(Queries, GridCornersAndSides) {
  const Mesh m = test::grid(4, 4);
  // With an even cell count every corner lies on its cell diagonal: valence 3.
  EXPECT_EQ(m.valence(Vertex(0)), 3u);
  EXPECT_EQ(m.valence(Vertex(4)), 3u);
  EXPECT_EQ(test::grid(5, 4).valence(Vertex(5)), 2u);  // corner (5,0) is off its diagonal
  EXPECT_TRUE(m.is_boundary(Vertex(0)));
  EXPECT_FALSE(m.is_boundary(Vertex(6)));
  EXPECT_FALSE(m.find_halfedge(Vertex(0), Vertex(24)).is_valid());
}

TEST(Queries, HandlesPrintOrderAndHash) {
  std::ostringstream os;
  os << Vertex(3) << " " << Face() << " " << Halfedge(9);
  EXPECT_EQ(os.str(), "v3 f<invalid> h9");
  EXPECT_LT(Edge(1), Edge(2));
  EXPECT_EQ(twin(Halfedge(6)), Halfedge(7));
  EXPECT_EQ(edge(Halfedge(7)), Edge(3));
  EXPECT_EQ(std::hash<Face>{}(Face(5)), std::hash<std::uint32_t>{}(5));
}

}  // namespace
}  // namespace adm
