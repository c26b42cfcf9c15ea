#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "adm/hierarchy/adaptive_mesh.h"
#include "adm/hierarchy/hierarchy.h"
#include "adm/hierarchy/rbmt.h"
#include "support/delaunay.h"
#include "support/shapes.h"

namespace adm {
namespace {

// The grid with each face starting on its cell diagonal: already a 4-8 base.
Mesh grid48(int nx, int ny) {
  Mesh m = test::grid(nx, ny);
  for (Face f : m.faces())
    for (Halfedge h : m.halfedges(f)) {
      const Vec3 d = m.point(m.to_vertex(h)) - m.point(m.from_vertex(h));
      if (d.x() != 0 && d.y() != 0) { m.set_halfedge(f, h); break; }
    }
  return m;
}

// Positions from (u,v): a smooth height field, so welds and re-splits reproduce them exactly.
class HeightSampler : public Sampler {
 public:
  Vec3 sample(Vertex, const Vec2& uv) override { return {uv.x(), uv.y(), 0.3 * std::sin(3 * uv.x()) * std::cos(2 * uv.y())}; }
};

long long boundary_edges(const Mesh& m) {
  long long n = 0;
  for (Edge e : m.edges()) n += m.is_boundary(e);
  return n;
}

double signed_volume(const Mesh& m) {
  double v = 0;
  for (Face f : m.faces()) {
    const auto vs = m.vertices(f);
    v += m.point(vs[0]).dot(m.point(vs[1]).cross(m.point(vs[2])));
  }
  return v / 6;
}

Mesh cube() {
  const std::vector<Vec3> p{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const std::vector<std::array<std::uint32_t, 3>> t{{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                                    {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  return build_mesh(p, t);
}

TEST(Hierarchy, TheAlternatingGridIsAFourEightBase) {
  Hierarchy h(grid48(6, 4));
  ASSERT_NO_THROW(h.validate_hierarchy());
  EXPECT_EQ(h.max_level(), 0);
  EXPECT_THROW(Hierarchy(test::grid(3, 3)), InvalidInput);  // faces not listed from their diagonal
}

TEST(Hierarchy, UniformRefinementDoublesTheFacesPerLevel) {
  for (int depth = 0; depth <= 6; ++depth) {
    Hierarchy h(grid48(4, 3));
    const auto f0 = h.mesh().n_faces();
    refine_uniform(h, depth);
    ASSERT_NO_THROW(h.validate_hierarchy());
    EXPECT_EQ(h.mesh().n_faces(), f0 << depth) << "depth " << depth;
    EXPECT_EQ(h.max_level(), depth);
    // V = chi + (F + boundary edges) / 2 for a triangle mesh.
    const long long chi = h.mesh().euler_characteristic();
    EXPECT_EQ(static_cast<long long>(h.mesh().n_vertices()),
              chi + (static_cast<long long>(h.mesh().n_faces()) + boundary_edges(h.mesh())) / 2);
    EXPECT_EQ(chi, 1);
  }
}

struct Shape {
  const char* name;
  Mesh (*make)();
};

const Shape kShapes[] = {
    {"grid", [] { return test::grid(7, 5); }},
    {"disk_with_holes", [] { return test::disk_with_holes(); }},
    {"torus", [] { return test::torus(8, 6); }},
    {"octahedron", [] { return test::octahedron(); }},
    {"cube", [] { return cube(); }},
    {"delaunay_disk", [] { return test::random_delaunay_disk(113, 1, false); }},
    {"delaunay_disk_holes", [] { return test::random_delaunay_disk(150, 2, true); }},
};

class Conversion : public ::testing::TestWithParam<int> {};

TEST_P(Conversion, BothMethodsGiveAValidHierarchyWithTheCountIdentities) {
  const Shape& shape = kShapes[GetParam()];
  std::size_t faces[2] = {0, 0};
  for (const RbmtMethod method : {RbmtMethod::kGreedy, RbmtMethod::kMatching}) {
    Mesh in = shape.make();
    const double volume = signed_volume(in);
    RbmtReport r;
    RbmtOptions o;
    o.method = method;
    Mesh out = to_rbmt(in, o, &r);
    ASSERT_TRUE(is_rbmt(out)) << shape.name;
    ASSERT_NO_THROW(out.validate());
    if (r.already_rbmt) {  // listed from its blocks' diagonals already (the octahedron is)
      EXPECT_EQ(test::snapshot(out), test::snapshot(in));
      faces[method == RbmtMethod::kMatching] = r.faces_out;
      continue;
    }
    EXPECT_EQ(r.faces_in, in.n_faces());
    EXPECT_EQ(2 * r.interior_splits + r.boundary_splits + r.face_splits, r.faces_in) << shape.name;
    EXPECT_EQ(r.faces_out, 4 * r.interior_splits + 2 * r.boundary_splits + 3 * r.face_splits);
    EXPECT_EQ(r.vertices_out, r.vertices_in + r.interior_splits + r.boundary_splits + r.face_splits);
    EXPECT_EQ(out.n_faces(), r.faces_out);
    EXPECT_GE(r.faces_out, 2 * r.faces_in);
    EXPECT_EQ(out.euler_characteristic(), in.euler_characteristic());
    // Splitting at midpoints and centroids keeps every point on its triangle's plane, and
    // orientation is kept: the signed volume does not change.
    EXPECT_NEAR(signed_volume(out), volume, 1e-12 * (1 + std::abs(volume)));
    if (out.has_attribute<Vertex>("v:uv")) {
      EXPECT_NO_THROW(check_uv_orientation(out));
    }
    Hierarchy h(std::move(out));
    EXPECT_NO_THROW(h.validate_hierarchy()) << shape.name;
    faces[method == RbmtMethod::kMatching] = r.faces_out;
  }
  EXPECT_LE(faces[1], faces[0]) << shape.name << ": matching made more faces than greedy";
}

INSTANTIATE_TEST_SUITE_P(Shapes, Conversion, ::testing::Range(0, 7),
                         [](const ::testing::TestParamInfo<int>& p) { return std::string(kShapes[p.param].name); });

TEST(ConversionStats, MatchingReachesTwiceTheFacesOnRandomDelaunayDisks) {
  double greedy = 0, matching = 0, faces = 0;
  for (unsigned seed = 10; seed < 20; ++seed) {
    const Mesh in = test::random_delaunay_disk(113, seed, seed % 2 == 1);
    RbmtReport g, m;
    RbmtOptions o;
    o.method = RbmtMethod::kGreedy;
    (void)to_rbmt(in, o, &g);
    o.method = RbmtMethod::kMatching;
    (void)to_rbmt(in, o, &m);
    EXPECT_LE(m.face_splits, 1u);
    EXPECT_LE(m.faces_out, g.faces_out);
    greedy += double(g.faces_out);
    matching += double(m.faces_out);
    faces += double(in.n_faces());
  }
  // The spec's reference model: greedy F'/F ~ 2.06-2.13, optimal matching 2.000.
  EXPECT_GT(greedy / faces, 2.02);
  EXPECT_LT(matching / faces, 2.01);
}

TEST(ConversionStats, AlreadyRbmtMeshesAreKept) {
  RbmtReport r;
  const Mesh out = to_rbmt(grid48(3, 3), {}, &r);
  EXPECT_TRUE(r.already_rbmt);
  EXPECT_EQ(out.n_faces(), 18u);
}

TEST(ConversionStats, LargeMeshesUseTheCardinalityMatchingQuickly) {
  Mesh in = test::grid(120, 100);  // 24,000 faces, listed so that they are not RBMT
  RbmtReport r;
  const Mesh out = to_rbmt(in, {}, &r);
  EXPECT_TRUE(is_rbmt(out));
  EXPECT_EQ(r.algorithm.find("maximum matching"), 0u) << r.algorithm;
  EXPECT_LE(double(r.faces_out) / double(r.faces_in), 2.01);
}

TEST(Degenerate, ZeroAreaAndFlippedUVTrianglesAreRejectedBeforeAnyChange) {
  Mesh m = test::grid(2, 2);
  auto uv = *m.find_attribute<Vertex, Vec2>("v:uv");
  const Vec2 keep = uv[Vertex(4)];
  uv[Vertex(4)] = uv[Vertex(3)];  // the centre onto the left middle: zero area
  const auto before = test::snapshot(m);
  try {
    (void)to_rbmt(m);
    ADD_FAILURE() << "accepted a zero-area (u,v) triangle";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("zero (u,v) area"), std::string::npos) << e.what();
  }
  EXPECT_EQ(test::snapshot(m), before);
  uv[Vertex(4)] = keep + Vec2(3, 0);  // far right: some triangles flip
  EXPECT_THROW((void)to_rbmt(m), InvalidInput);
}

class RandomRefinement : public ::testing::TestWithParam<int> {
 protected:
  Mesh base() const {
    switch (GetParam()) {
      case 0: return grid48(6, 5);
      case 1: return to_rbmt(test::disk_with_holes());
      case 2: return to_rbmt(test::random_delaunay_disk(80, 5, true));
      default: return to_rbmt(test::torus(6, 5));
    }
  }
};

TEST_P(RandomRefinement, RefiningThenSimplifyingEverythingRestoresTheBaseExactly) {
  HeightSampler sampler;
  Hierarchy h(base());
  const bool uv = h.has_uv();
  h.set_sampler(uv ? &sampler : nullptr);
  const test::Snapshot snap = test::snapshot(h.mesh());
  std::mt19937 rng(7u + static_cast<unsigned>(GetParam()));
  std::size_t forced = 0;
  for (int i = 0; i < 1500; ++i) {
    const Halfedge x(static_cast<std::uint32_t>(rng() % h.mesh().halfedges_size()));
    if (h.mesh().is_deleted(x) || h.level(edge(x)) > 9) continue;
    const std::size_t before = h.splits();
    h.refine(x);
    forced += h.splits() - before - 1;
    if (i % 50 == 0) {
      ASSERT_NO_THROW(h.validate_hierarchy()) << "after refinement " << i;
    }
  }
  ASSERT_NO_THROW(h.validate_hierarchy());
  EXPECT_GT(forced, 100u);
  // Valence bounds of a restricted 4-8 mesh (adaptive-mesh.md §7.6).
  for (Vertex v : h.mesh().vertices()) {
    if (h.is_base(v)) continue;
    const std::size_t k = h.mesh().valence(v);
    if (h.mesh().is_boundary(v)) {
      EXPECT_GE(k, 3u);
      EXPECT_LE(k, 5u);
    } else {
      EXPECT_GE(k, 4u);
      EXPECT_LE(k, 8u);
    }
  }
  // Simplify everything, in random order (forced welds included).
  for (;;) {
    std::vector<Vertex> fine;
    for (Vertex v : h.mesh().vertices())
      if (!h.is_base(v)) fine.push_back(v);
    if (fine.empty()) break;
    const Vertex w = fine[rng() % fine.size()];
    h.simplify(w);
  }
  ASSERT_NO_THROW(h.validate_hierarchy());
  const test::Snapshot back = test::snapshot(h.mesh());
  ASSERT_EQ(snap, back) << test::first_difference(snap, back);
}

TEST_P(RandomRefinement, MixedRefineAndSimplifyKeepEveryInvariant) {
  Hierarchy h(base());
  std::mt19937 rng(11u + static_cast<unsigned>(GetParam()));
  for (int i = 0; i < 1000; ++i) {
    if (rng() % 3 != 0) {
      const Halfedge x(static_cast<std::uint32_t>(rng() % h.mesh().halfedges_size()));
      if (!h.mesh().is_deleted(x) && h.level(edge(x)) < 8) h.refine(x);
    } else {
      const Vertex v(static_cast<std::uint32_t>(rng() % h.mesh().vertices_size()));
      if (h.mesh().is_live(v) && !h.is_base(v)) {
        if (rng() % 2) h.simplify(v);
        else if (h.is_weldable(v)) h.weld(v);
      }
    }
    ASSERT_NO_THROW(h.validate_hierarchy()) << "operation " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Bases, RandomRefinement, ::testing::Values(0, 1, 2, 3));

}  // namespace
}  // namespace adm
