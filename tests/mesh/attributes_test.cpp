#include <gtest/gtest.h>

#include <algorithm>

#include "support/shapes.h"

namespace adm {
namespace {

TEST(Attributes, AddFindRemoveByNameAndType) {
  Mesh m = test::grid(2, 2);
  auto w = m.add_attribute<Vertex, double>("v:weight", 0.5);
  EXPECT_TRUE(m.has_attribute<Vertex>("v:weight"));
  EXPECT_FALSE(m.has_attribute<Face>("v:weight"));
  for (Vertex v : m.vertices()) EXPECT_EQ(w[v], 0.5);
  EXPECT_THROW((m.add_attribute<Vertex, double>("v:weight")), InvalidInput);
  EXPECT_THROW((void)(m.find_attribute<Vertex, int>("v:weight")), InvalidInput);  // wrong type
  EXPECT_FALSE((m.find_attribute<Vertex, double>("v:missing")).has_value());
  const auto names = m.attribute_names<Vertex>();
  EXPECT_NE(std::find(names.begin(), names.end(), "v:point"), names.end());
  EXPECT_TRUE(m.remove_attribute<Vertex>("v:weight"));
  EXPECT_FALSE(m.remove_attribute<Vertex>("v:weight"));
  EXPECT_THROW(m.remove_attribute<Vertex>("v:point"), InvalidInput);
  EXPECT_EQ((m.attribute<Edge, int>("e:x", 3)[Edge(0)]), 3);
}

TEST(Attributes, FollowEdgeSplitAndWeld) {
  Mesh m = test::grid(3, 3);
  auto fv = m.add_attribute<Face, int>("f:material", -1);
  auto ev = m.add_attribute<Edge, int>("e:crease", -1);
  auto vv = m.add_attribute<Vertex, int>("v:id", -1);
  auto hv = m.add_attribute<Halfedge, int>("h:corner", -1);
  for (Face f : m.faces()) fv[f] = static_cast<int>(f.idx());
  for (Edge e : m.edges()) ev[e] = static_cast<int>(e.idx());
  for (Vertex v : m.vertices()) vv[v] = static_cast<int>(v.idx());
  for (Halfedge h : m.halfedges()) hv[h] = static_cast<int>(h.idx());
  Halfedge h;
  for (Halfedge x : m.halfedges())
    if (!m.is_boundary(edge(x))) { h = x; break; }
  const Face f = m.face(h), g = m.face(twin(h));
  const Vertex c = m.to_vertex(m.next(h)), d = m.to_vertex(m.next(twin(h)));
  const Edge e = edge(h);
  const Vertex w = m.edge_split(h);
  // Each child keeps or copies the material of the face it was split from: the children
  // through c come from f, those through d from g.
  int children = 0;
  for (Face child : m.faces(w)) {
    const auto vs = m.vertices(child);
    const bool from_f = std::find(vs.begin(), vs.end(), c) != vs.end();
    EXPECT_NE(from_f, std::find(vs.begin(), vs.end(), d) != vs.end());
    EXPECT_EQ(fv[child], static_cast<int>((from_f ? f : g).idx()));
    ++children;
  }
  EXPECT_EQ(children, 4);
  EXPECT_EQ(vv[w], -1);
  for (Halfedge out : m.halfedges_out(w)) {
    if (edge(out) == e) {
      EXPECT_EQ(ev[edge(out)], static_cast<int>(e.idx()));
    } else {
      EXPECT_EQ(ev[edge(out)], -1);
      EXPECT_EQ(hv[out], -1);
      EXPECT_EQ(hv[twin(out)], -1);
    }
  }
  m.edge_weld(w);
  for (Face x : m.faces()) EXPECT_EQ(fv[x], static_cast<int>(x.idx()));
  for (Edge x : m.edges()) EXPECT_EQ(ev[x], static_cast<int>(x.idx()));
  for (Halfedge x : m.halfedges()) EXPECT_EQ(hv[x], static_cast<int>(x.idx()));
  // A reused slot gets the default again, not the value of the element that died there.
  vv[w] = 99;  // w is deleted; its slot still holds a value
  const Vertex w2 = m.edge_split(h);
  EXPECT_EQ(w2, w);
  EXPECT_EQ(vv[w2], -1);
}

TEST(Attributes, GrowWithTheMesh) {
  Mesh m = test::grid(2, 2);
  auto a = m.add_attribute<Vertex, Vec3>("v:normal", Vec3(0, 0, 1));
  const Vertex v = m.add_vertex(Vec3(5, 5, 5));
  EXPECT_EQ(a[v], Vec3(0, 0, 1));
  EXPECT_EQ(a.vector().size(), m.vertices_size());
  EXPECT_TRUE(m.is_isolated(v));
  ADM_EXPECT_VALID(m);
}

}  // namespace
}  // namespace adm
