#include <gtest/gtest.h>

#include <set>

#include "support/shapes.h"

namespace adm {
namespace {

// A halfedge a->b of an interior edge (both of its faces exist).
Halfedge interior_halfedge(const Mesh& m) {
  for (Halfedge h : m.halfedges())
    if (!m.is_boundary(edge(h))) return h;
  ADD_FAILURE() << "no interior edge";
  return {};
}

Halfedge boundary_halfedge_with_face(const Mesh& m) {
  for (Halfedge h : m.halfedges())
    if (m.is_boundary(twin(h))) return h;
  return {};
}

TEST(EdgeSplit, InteriorSplitMakesFourFacesAroundANewVertex) {
  Mesh m = test::grid(4, 4);
  const Halfedge h = interior_halfedge(m);
  const Vertex a = m.from_vertex(h), b = m.to_vertex(h);
  const Vertex c = m.to_vertex(m.next(h)), d = m.to_vertex(m.next(twin(h)));
  const Face f = m.face(h), g = m.face(twin(h));
  const auto nv = m.n_vertices(), ne = m.n_edges(), nf = m.n_faces();
  const Vec3 p(0.25, 0.5, 1.0);
  ASSERT_TRUE(m.can_edge_split(edge(h)));
  const Vertex w = m.edge_split(h, p);
  ADM_ASSERT_VALID(m);
  EXPECT_EQ(m.n_vertices(), nv + 1);
  EXPECT_EQ(m.n_edges(), ne + 3);
  EXPECT_EQ(m.n_faces(), nf + 2);
  EXPECT_EQ(m.point(w), p);
  EXPECT_EQ(m.valence(w), 4u);
  // Contract: h is reused as a->w, halfedge(w) = w->a, w's neighbours in star order a, c, b, d.
  EXPECT_EQ(m.from_vertex(h), a);
  EXPECT_EQ(m.to_vertex(h), w);
  EXPECT_EQ(m.halfedge(w), twin(h));
  std::vector<Vertex> ring;
  for (Halfedge in : m.halfedges_in(w)) ring.push_back(m.from_vertex(in));
  EXPECT_EQ(ring, (std::vector<Vertex>{a, c, b, d}));
  // f and g are reused as (b, c, w) and (a, d, w); every child starts with its outer edge.
  EXPECT_EQ(m.vertices(f), (std::array<Vertex, 3>{b, c, w}));
  EXPECT_EQ(m.vertices(g), (std::array<Vertex, 3>{a, d, w}));
  for (Face child : m.faces(w)) {
    const Halfedge first = m.halfedge(child);
    EXPECT_NE(m.from_vertex(first), w);
    EXPECT_NE(m.to_vertex(first), w);
  }
  EXPECT_FALSE(m.find_edge(a, b).is_valid());
}

TEST(EdgeSplit, BoundarySplitMakesTwoFaces) {
  Mesh m = test::grid(3, 3);
  const Halfedge h = boundary_halfedge_with_face(m);
  const Vertex a = m.from_vertex(h), b = m.to_vertex(h);
  const auto nv = m.n_vertices(), ne = m.n_edges(), nf = m.n_faces();
  const std::size_t loop = m.boundary_loops()[0].size();
  // Splitting from the boundary side works from the side that has a face.
  const Vertex w = m.edge_split(twin(h));
  ADM_ASSERT_VALID(m);
  EXPECT_EQ(m.n_vertices(), nv + 1);
  EXPECT_EQ(m.n_edges(), ne + 2);
  EXPECT_EQ(m.n_faces(), nf + 1);
  EXPECT_TRUE(m.is_boundary(w));
  EXPECT_TRUE(m.is_boundary(m.halfedge(w)));
  EXPECT_EQ(m.valence(w), 3u);
  EXPECT_EQ(m.to_vertex(m.halfedge(w)), a);
  EXPECT_EQ(m.boundary_loops()[0].size(), loop + 1);
  EXPECT_EQ(m.point(w), 0.5 * (m.point(a) + m.point(b)));
  EXPECT_TRUE(m.find_edge(w, b).is_valid());
}

TEST(EdgeSplit, DefaultPositionIsTheMidpoint) {
  Mesh m = test::grid(2, 2);
  const Halfedge h = interior_halfedge(m);
  const Vec3 mid = 0.5 * (m.point(m.from_vertex(h)) + m.point(m.to_vertex(h)));
  EXPECT_EQ(m.point(m.edge_split(h)), mid);
}

TEST(EdgeSplit, DeletedEdgesCannotBeSplit) {
  Mesh m = test::grid(2, 2);
  const Halfedge h = interior_halfedge(m);
  const Vertex w = m.edge_split(h);
  const std::size_t ne = m.edges_size();
  m.edge_weld(w);
  // The welded vertex's three spoke edges are deleted; one of them is the last slot.
  EXPECT_FALSE(m.can_edge_split(Edge(static_cast<std::uint32_t>(ne - 1))));
  EXPECT_THROW(m.edge_split(Edge(static_cast<std::uint32_t>(ne - 1)), Vec3::Zero()), InvalidInput);
  EXPECT_FALSE(m.can_edge_split(Edge(static_cast<std::uint32_t>(ne + 10))));
}

class InverseOnShapes : public ::testing::TestWithParam<int> {
 protected:
  Mesh make() const {
    Mesh m;
    switch (GetParam()) {
      case 0: m = test::grid(4, 3); break;
      case 1: m = test::disk_with_holes(); break;
      case 2: m = test::torus(6, 5); break;
      default: m = test::octahedron(); break;
    }
    test::add_tags(m);
    return m;
  }
};

// The 4-8 hierarchy's case: the split edge is the first halfedge of its faces.
void make_first_of_its_faces(Mesh& m, Halfedge h) {
  if (!m.is_boundary(h)) m.set_halfedge(m.face(h), h);
  if (!m.is_boundary(twin(h))) m.set_halfedge(m.face(twin(h)), twin(h));
}

TEST_P(InverseOnShapes, EdgeWeldUndoesEdgeSplitExactlyForEveryEdge) {
  Mesh m = make();
  for (Edge e : std::vector<Edge>(m.edges().begin(), m.edges().end())) {
    for (unsigned side = 0; side < 2; ++side) {
      const Halfedge h = halfedge(e, side);
      make_first_of_its_faces(m, h);
      const test::Snapshot before = test::snapshot(m);
      const Vertex w = m.edge_split(h);
      ASSERT_TRUE(m.can_edge_weld(w)) << e;
      const Halfedge back = m.edge_weld(w);
      ADM_ASSERT_VALID(m);
      EXPECT_EQ(edge(back), e);
      const test::Snapshot after = test::snapshot(m);
      ASSERT_EQ(before, after) << e << " side " << side << ": " << test::first_difference(before, after);
    }
  }
}

TEST_P(InverseOnShapes, SplitWeldSplitReusesTheSameSlots) {
  Mesh m = make();
  const Halfedge h = *m.halfedges().begin();
  make_first_of_its_faces(m, h);
  const Vertex w1 = m.edge_split(h);
  const test::Snapshot once = test::snapshot(m);
  m.edge_weld(w1);
  const Vertex w2 = m.edge_split(h);
  EXPECT_EQ(w1, w2);
  EXPECT_EQ(once, test::snapshot(m)) << test::first_difference(once, test::snapshot(m));
}

TEST_P(InverseOnShapes, FaceWeldUndoesFaceSplitExactlyForEveryFace) {
  Mesh m = make();
  for (Face f : std::vector<Face>(m.faces().begin(), m.faces().end())) {
    const test::Snapshot before = test::snapshot(m);
    const auto vs = m.vertices(f);
    const Vertex c = m.face_split(f);
    ADM_ASSERT_VALID(m);
    EXPECT_EQ(m.valence(c), 3u);
    EXPECT_EQ(m.point(c), (m.point(vs[0]) + m.point(vs[1]) + m.point(vs[2])) / 3.0);
    ASSERT_TRUE(m.can_face_weld(c));
    EXPECT_EQ(m.face_weld(c), f);
    ADM_ASSERT_VALID(m);
    const test::Snapshot after = test::snapshot(m);
    ASSERT_EQ(before, after) << f << ": " << test::first_difference(before, after);
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, InverseOnShapes, ::testing::Values(0, 1, 2, 3));

TEST(FaceSplit, ChildrenKeepTheOldEdgesFirst) {
  Mesh m = test::grid(2, 2);
  const Face f(3);
  const auto hs = m.halfedges(f);
  const auto vs = m.vertices(f);
  const Vertex c = m.face_split(f, Vec3(9, 9, 9));
  ADM_ASSERT_VALID(m);
  EXPECT_EQ(m.n_faces(), 10u);
  EXPECT_EQ(m.to_vertex(m.halfedge(c)), vs[0]);
  std::set<Halfedge> firsts;
  for (Face child : m.faces(c)) firsts.insert(m.halfedge(child));
  EXPECT_EQ(firsts, (std::set<Halfedge>{hs[0], hs[1], hs[2]}));
  EXPECT_EQ(m.halfedge(f), hs[0]);
}

TEST(Weld, RefusesVerticesThatAreNotSplitVertices) {
  Mesh m = test::grid(4, 4);
  // Interior grid vertices have valence 4 or 8, boundary ones 2..5.
  for (Vertex v : m.vertices()) {
    const bool weldable_shape = m.is_boundary(v) ? m.valence(v) == 3 : m.valence(v) == 4;
    if (!weldable_shape) {
      EXPECT_FALSE(m.can_edge_weld(v)) << v;
      EXPECT_THROW(m.edge_weld(v), InvalidInput);
    }
  }
  EXPECT_FALSE(m.can_face_weld(Vertex(0)));
  EXPECT_THROW(m.face_weld(Vertex(0)), InvalidInput);
  // Welding a valence-4 grid vertex is legal: it joins two of its neighbours.
  Mesh copy = m;
  bool welded = false;
  for (Vertex v : copy.vertices()) {
    if (!copy.is_boundary(v) && copy.valence(v) == 4 && copy.can_edge_weld(v)) {
      copy.edge_weld(v);
      ADM_EXPECT_VALID(copy);
      welded = true;
      break;
    }
  }
  EXPECT_TRUE(welded) << "the grid has interior vertices of valence 4";
}

TEST(Weld, RefusesATetrahedronVertex) {
  const std::vector<Vec3> p{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const std::vector<std::array<std::uint32_t, 3>> t{{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {2, 0, 3}};
  Mesh m = build_mesh(p, t);
  ADM_ASSERT_VALID(m);
  for (Vertex v : m.vertices()) {
    EXPECT_EQ(m.valence(v), 3u);
    EXPECT_FALSE(m.can_face_weld(v)) << v;  // would leave two faces on the same three vertices
  }
}

TEST(Weld, RefusesAWeldThatWouldDuplicateAnEdge) {
  // Welding an octahedron vertex joins two of its opposite neighbours; afterwards a
  // valence-4 vertex whose would-be edge now exists must be refused.
  Mesh m = test::octahedron();
  ASSERT_TRUE(m.can_edge_weld(Vertex(4)));
  m.edge_weld(Vertex(4));
  ADM_ASSERT_VALID(m);
  EXPECT_EQ(m.n_faces(), 6u);
  int refused = 0;
  for (Vertex v : m.vertices()) {
    if (m.valence(v) != 4) continue;
    const Vertex a = m.to_vertex(m.halfedge(v));
    std::vector<Vertex> ring(m.vertices(v).begin(), m.vertices(v).end());
    const bool joined = m.find_edge(a, ring[2]).is_valid();
    EXPECT_EQ(m.can_edge_weld(v), !joined) << v;
    refused += joined;
  }
  EXPECT_GT(refused, 0);
}

TEST(GarbageCollection, CompactsAndKeepsAttributes) {
  Mesh m = test::grid(4, 4);
  test::add_tags(m);
  std::vector<Vertex> made;
  for (Edge e : std::vector<Edge>(m.edges().begin(), m.edges().end()))
    if (!m.is_boundary(e)) made.push_back(m.edge_split(e));
  // Weld every other new vertex that is still weldable.
  for (std::size_t i = made.size(); i-- > 0;)
    if (i % 2 == 0 && m.can_edge_weld(made[i])) m.edge_weld(made[i]);
  ADM_ASSERT_VALID(m);
  ASSERT_TRUE(m.has_garbage());
  const Mesh before = m;
  const auto maps = m.garbage_collection();
  ADM_ASSERT_VALID(m);
  EXPECT_FALSE(m.has_garbage());
  EXPECT_EQ(m.n_vertices(), before.n_vertices());
  EXPECT_EQ(m.vertices_size(), m.n_vertices());
  EXPECT_EQ(m.faces_size(), m.n_faces());
  auto tag_b = *before.find_attribute<Face, int>("f:tag");
  auto tag_a = *m.find_attribute<Face, int>("f:tag");
  for (Face f : before.faces()) {
    const Face g(maps.faces[f.idx()]);
    ASSERT_TRUE(g.is_valid());
    EXPECT_EQ(tag_a[g], tag_b[f]);
    const auto vb = before.vertices(f);
    const auto va = m.vertices(g);
    for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(va[k].idx(), maps.vertices[vb[k].idx()]);
  }
  for (Vertex v : before.vertices()) EXPECT_EQ(m.point(Vertex(maps.vertices[v.idx()])), before.point(v));
  for (Halfedge h : before.halfedges()) {
    const Halfedge k = maps.halfedge(h);
    EXPECT_EQ(m.to_vertex(k).idx(), maps.vertices[before.to_vertex(h).idx()]);
    EXPECT_EQ(maps.halfedge(before.next(h)), m.next(k));
  }
}

TEST(Mesh, CopyIsDeepAndMoveKeepsAttributes) {
  Mesh m = test::grid(2, 2);
  auto tag = m.add_attribute<Vertex, int>("v:tag", 7);
  Mesh copy = m;
  tag[Vertex(0)] = 1;
  EXPECT_EQ((*copy.find_attribute<Vertex, int>("v:tag"))[Vertex(0)], 7);
  copy.edge_split(*copy.edges().begin());
  EXPECT_EQ(m.n_vertices(), 9u);
  Mesh moved = std::move(m);
  EXPECT_EQ(tag[Vertex(0)], 1);  // the view follows the moved attribute
  EXPECT_EQ((*moved.find_attribute<Vertex, int>("v:tag"))[Vertex(0)], 1);
  ADM_EXPECT_VALID(moved);
}

TEST(Mesh, ReserveAndMemory) {
  Mesh m = test::grid(8, 8);
  const std::size_t before = m.memory_bytes();
  m.reserve(1000, 3000, 2000);
  EXPECT_GT(m.memory_bytes(), before);
  m.shrink_to_fit();
  EXPECT_EQ(m.memory_bytes(), before);
  ADM_EXPECT_VALID(m);
}

}  // namespace
}  // namespace adm
