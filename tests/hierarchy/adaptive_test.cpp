#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "adm/hierarchy/adaptive_mesh.h"
#include "support/shapes.h"

namespace adm {
namespace {

// A height field over the unit square with a sharp bump; the refinement rank of an edge is
// its midpoint error, the simplification rank of a vertex how little its removal costs.
class BumpSurface : public Surface {
 public:
  explicit BumpSurface(int cells = 8) : cells_(cells) {}
  double centre_u = 0.35;
  RankScope scope = RankScope::kEdge;  // the rank reads the endpoints only; wider is allowed
  RankScope rank_scope() const override { return scope; }

  double height(const Vec2& uv) const {
    const double du = uv.x() - centre_u, dv = uv.y() - 0.6;
    return 0.2 * std::exp(-(du * du + dv * dv) / 0.004);
  }
  Mesh base_mesh() override {
    Mesh m = test::grid(cells_, cells_);
    for (Vertex v : m.vertices()) m.point(v) = sample(v, (*m.find_attribute<Vertex, Vec2>("v:uv"))[v]);
    return m;  // listed from the first corner: not RBMT, so the AdaptiveMesh converts it
  }
  Vec3 sample(Vertex, const Vec2& uv) override { return {uv.x(), uv.y(), height(uv)}; }
  double refine_rank(const Hierarchy& h, Edge e) override {
    const auto [a, b] = h.mesh().vertices(e);
    const Vec2 mid = 0.5 * (h.uv(a) + h.uv(b));
    return std::abs(height(mid) - 0.5 * (h.mesh().point(a).z() + h.mesh().point(b).z()));
  }
  double simplify_rank(const Hierarchy& h, Vertex w) override {
    // Weld when the vertex is close to the midpoint of its parents: rank = -error.
    std::vector<Vertex> ring(h.mesh().vertices(w).begin(), h.mesh().vertices(w).end());
    const Vec3 mid = 0.5 * (h.mesh().point(ring[0]) + h.mesh().point(ring[2]));
    return -(h.mesh().point(w) - mid).norm();
  }

 private:
  int cells_;
};

TEST(AdaptiveMesh, RefinesUntilEveryFrontEdgePassesOrIsTooDeep) {
  BumpSurface s;
  AdaptOptions o;
  o.max_level = 10;
  AdaptiveMesh am(s, o);
  EXPECT_GT(am.conversion().faces_out, am.conversion().faces_in);
  const double tau = 1e-3;
  const AdaptStats st = am.adapt_refine(tau);
  ASSERT_NO_THROW(am.validate());
  EXPECT_EQ(st.stop, AdaptStop::kConverged);
  EXPECT_GT(st.splits, 50u);
  EXPECT_GE(st.splits, st.refinements);
  for (Edge e : am.mesh().edges()) {
    if (!am.hierarchy().is_subdivision_edge(e)) continue;
    const double r = s.refine_rank(am.hierarchy(), e);
    if (r >= tau) {
      // Only allowed when the split would exceed max_level.
      Level l = 0;
      for (unsigned i = 0; i < 2; ++i)
        if (!am.mesh().is_boundary(halfedge(e, i))) l = std::max(l, am.hierarchy().level(am.mesh().face(halfedge(e, i))));
      EXPECT_EQ(l, o.max_level) << e << " rank " << r;
    }
  }
  // Adapting again at the same threshold changes nothing.
  const auto faces = am.mesh().n_faces();
  const AdaptStats again = am.adapt(tau, -1e-12);
  EXPECT_EQ(am.mesh().n_faces(), faces);
  EXPECT_EQ(again.splits, 0u);
}

TEST(AdaptiveMesh, InvalidateReRanksTheSameMembersAndRecoversFromARankThatThrew) {
  // invalidate() re-ranks RF and SF in place (their members depend on the mesh only): the
  // result must be what a rebuild gives — and after a rank threw half-way, it must rebuild.
  class Throwing final : public BumpSurface {
   public:
    bool fail = false;
    double refine_rank(const Hierarchy& h, Edge e) override {
      if (fail) throw std::runtime_error("rank failed");
      return BumpSurface::refine_rank(h, e);
    }
  };
  Throwing s;
  AdaptiveMesh am(s);
  am.adapt(2e-3, -1e-4);
  ASSERT_NO_THROW(am.validate());
  for (const double u : {0.45, 0.55, 0.4}) {
    s.centre_u = u;
    am.resample();  // re-samples, then invalidate()
    ASSERT_NO_THROW(am.validate());
    const AdaptStats st = am.adapt(2e-3, -1e-4);
    ASSERT_NO_THROW(am.validate());
    EXPECT_GT(st.splits + st.welds, 0u);
  }
  s.fail = true;
  EXPECT_THROW(am.invalidate(), std::runtime_error);
  EXPECT_THROW(am.validate(), TopologyError);  // RF lost its members
  s.fail = false;
  am.invalidate();  // rebuilt from the mesh: every member is back
  ASSERT_NO_THROW(am.validate());
  const auto faces = am.mesh().n_faces();
  const AdaptStats st = am.adapt(2e-3, -1e-4);
  EXPECT_EQ(st.splits, 0u);  // nothing to do at the same position
  EXPECT_EQ(am.mesh().n_faces(), faces);
}

// The refinement rank of an edge is the largest centroid error of the faces that have it as
// subdivision edge: a rank of scope kFaces, which a split changes for edges already queued.
class FaceErrorSurface : public BumpSurface {
 public:
  RankScope scope = RankScope::kFaces;
  RankScope rank_scope() const override { return scope; }
  double refine_rank(const Hierarchy& h, Edge e) override {
    double r = 0;
    for (unsigned i = 0; i < 2; ++i) {
      const Halfedge he = halfedge(e, i);
      if (h.mesh().is_boundary(he) || h.mesh().halfedge(h.mesh().face(he)) != he) continue;
      Vec2 c = Vec2::Zero();
      double z = 0;
      for (Vertex v : h.mesh().vertices(h.mesh().face(he))) {
        c += h.uv(v) / 3;
        z += h.mesh().point(v).z() / 3;
      }
      r = std::max(r, std::abs(height(c) - z));
    }
    return r;
  }
};

TEST(AdaptiveMesh, ARankThatReadsFacesIsKeptFreshBySplits) {
  for (RankScope scope : {RankScope::kFaces, RankScope::kAdjacentFaces, RankScope::kVertexNeighbourhood}) {
    FaceErrorSurface s;
    s.scope = scope;
    AdaptOptions o;
    o.max_level = 12;
    AdaptiveMesh am(s, o);
    const double tau = 2e-4;
    EXPECT_EQ(am.adapt_refine(tau).stop, AdaptStop::kConverged);
    ASSERT_NO_THROW(am.validate());
    for (Face f : am.mesh().faces()) {
      const Edge e = edge(am.mesh().halfedge(f));
      if (s.refine_rank(am.hierarchy(), e) >= tau) {
        EXPECT_EQ(am.hierarchy().level(f), o.max_level) << f;
      }
    }
  }
}

TEST(AdaptiveMesh, AWiderRankScopeGivesTheSameMeshForALocalRank) {
  // Re-ranking more than needed costs evaluations, never a different result.
  std::vector<std::size_t> faces;
  for (RankScope scope : {RankScope::kEdge, RankScope::kFaces, RankScope::kAdjacentFaces, RankScope::kVertexNeighbourhood}) {
    BumpSurface s;
    s.scope = scope;
    AdaptiveMesh am(s);
    am.adapt_refine(1e-3);
    s.centre_u = 0.6;
    am.resample();
    am.adapt(1e-3, -1e-4);
    ASSERT_NO_THROW(am.validate());
    faces.push_back(am.mesh().n_faces());
  }
  for (std::size_t i = 1; i < faces.size(); ++i) EXPECT_EQ(faces[0], faces[i]);
}

TEST(AdaptiveMesh, TheFaceBudgetStopsRefinementAndSaysSo) {
  BumpSurface s;
  AdaptOptions o;
  o.max_faces = 600;
  AdaptiveMesh am(s, o);
  const AdaptStats st = am.adapt_refine(1e-6);
  EXPECT_EQ(st.stop, AdaptStop::kFaceBudget);
  EXPECT_EQ(st.stop_reason(), "max_faces");
  EXPECT_LE(am.mesh().n_faces(), o.max_faces);
  EXPECT_GT(am.mesh().n_faces() + 8, o.max_faces);  // and it did use the budget
  EXPECT_NO_THROW(am.validate());
  // Every budget: a refinement whose forced splits would overshoot is undone.
  for (std::size_t budget = 300; budget <= 1400; budget += 37) {  // the base has 256 faces
    o.max_faces = budget;
    AdaptiveMesh b(s, o);
    const AdaptStats bs = b.adapt_refine(1e-6);
    EXPECT_LE(b.mesh().n_faces(), budget);
    EXPECT_EQ(bs.stop, AdaptStop::kFaceBudget);
    EXPECT_NO_THROW(b.validate());
    // Each split that stayed added 1 (boundary) or 2 faces; the undone ones are not counted.
    EXPECT_LE(b.mesh().n_faces(), b.conversion().faces_out + 2 * bs.splits);
    EXPECT_GE(b.mesh().n_faces(), b.conversion().faces_out + bs.splits);
  }
}

TEST(AdaptiveMesh, TheMaximumLevelIsReported) {
  BumpSurface s;
  AdaptOptions o;
  o.max_level = 3;
  AdaptiveMesh am(s, o);
  const AdaptStats st = am.adapt_refine(1e-9);
  EXPECT_TRUE(st.max_level_reached);
  EXPECT_EQ(st.stop_reason(), "max_level");
  EXPECT_LE(am.hierarchy().max_level(), 3);
  EXPECT_NO_THROW(am.validate());
}

TEST(AdaptiveMesh, SimplificationUndoesRefinementWhenTheSurfaceMoves) {
  BumpSurface s;
  AdaptiveMesh am(s);
  am.adapt_refine(1e-3);
  const auto base_faces = am.conversion().faces_out;
  const auto refined = am.mesh().n_faces();
  // Move the bump away: re-sample, re-rank, simplify what became flat, refine the new place.
  s.centre_u = 0.75;
  am.resample();
  const AdaptStats st = am.adapt(1e-3, -1e-4);
  ASSERT_NO_THROW(am.validate());
  EXPECT_GT(st.welds, 0u);
  EXPECT_GT(st.splits, 0u);
  // The same detail at another place needs about as many faces.
  EXPECT_NEAR(double(am.mesh().n_faces()), double(refined), 0.35 * double(refined));
  // Welding everything with an accept-all rank goes back to the base.
  am.adapt_simplify(-1e300);
  EXPECT_EQ(am.mesh().n_faces(), base_faces);
  EXPECT_NO_THROW(am.validate());
  // So does reset_to_base, from any state, leaving no garbage behind.
  am.adapt_refine(1e-4);
  ASSERT_GT(am.mesh().n_faces(), base_faces);
  EXPECT_GT(am.reset_to_base(), 0u);
  EXPECT_EQ(am.mesh().n_faces(), base_faces);
  EXPECT_FALSE(am.mesh().has_garbage());
  EXPECT_EQ(am.hierarchy().max_level(), 0);
  EXPECT_NO_THROW(am.validate());
}

TEST(AdaptiveMesh, RunsAreDeterministic) {
  BumpSurface s1, s2;
  AdaptiveMesh a(s1), b(s2);
  a.adapt_refine(5e-4);
  b.adapt_refine(5e-4);
  EXPECT_EQ(test::snapshot(a.mesh()), test::snapshot(b.mesh()));
}

TEST(AdaptiveMesh, OptionsAreChecked) {
  BumpSurface s;
  AdaptOptions o;
  o.max_level = kMaxLevel + 1;
  EXPECT_THROW(AdaptiveMesh(s, o), InvalidInput);
}

}  // namespace
}  // namespace adm
