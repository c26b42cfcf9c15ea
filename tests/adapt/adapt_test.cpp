// Adaptive deformable surfaces: the three strategies and re-adaptation [GVV §5.2], checked
// against what each criterion promises, with independent measurements of the result.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "adm/adapt/criteria.h"
#include "adm/field/falloff_field.h"
#include "support/shapes.h"

namespace adm {
namespace {

/// A gently curved sheet over the unit square with a narrow bump whose height is parameter
/// "bump": smooth, with detail in one place, so adaptive strategies have something to find.
/// With `sheet` false the rest surface is a tilted plane: all the detail is in the bump.
std::shared_ptr<const Model> bump_model(bool sheet = true) {
  auto m = std::make_shared<Model>();
  const std::size_t k = m->add_parameter({"bump", 0.5, 0, 1, "height of the bump"});
  const auto rest = m->add_constant(analytic_field([sheet](const Vec2& uv) {
    const double z = sheet ? 0.1 * std::sin(2 * uv.x()) * std::cos(1.5 * uv.y()) : 0.05 * (uv.x() + uv.y());
    return Vec3(uv.x(), uv.y(), z);
  }));
  m->add_vector(rest, k, analytic_field([](const Vec2& uv) {
    const double du = uv.x() - 0.4, dv = uv.y() - 0.55;
    return Vec3(0, 0, 0.3 * std::exp(-(du * du + dv * dv) / 0.01));
  }));
  return m;
}

Mesh base() { return test::grid(4, 4); }

double angle(const Vec3& a, const Vec3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

Vec3 normal(const Mesh& m, Face f) {
  const auto v = m.vertices(f);
  return (m.point(v[1]) - m.point(v[0])).cross(m.point(v[2]) - m.point(v[0])).normalized();
}

/// The surface-to-triangle distance over face f measured independently of the criterion's
/// rule: 2,000 uniformly random points (for the average) and a 24 x 24 lattice (for the max).
TriangleError dense_error(const AdaptiveModel& am, Face f, std::mt19937& rng, int n_random = 2000) {
  const Mesh& m = am.mesh();
  const auto v = m.vertices(f);
  const Hierarchy& h = am.hierarchy();
  auto err = [&](double a, double b) {
    const double c = 1 - a - b;
    const Vec2 uv = c * h.uv(v[0]) + a * h.uv(v[1]) + b * h.uv(v[2]);
    return (am.surface().model().eval(am.surface().parameters(), uv) -
            (c * m.point(v[0]) + a * m.point(v[1]) + b * m.point(v[2])))
        .norm();
  };
  TriangleError t;
  std::uniform_real_distribution<double> u01(0, 1);
  for (int i = 0; i < n_random; ++i) {
    double a = u01(rng), b = u01(rng);
    if (a + b > 1) {
      a = 1 - a;
      b = 1 - b;
    }
    t.average += err(a, b) / n_random;
  }
  constexpr int n = 24;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) t.maximum = std::max(t.maximum, err(double(i) / n, double(j) / n));
  return t;
}

TEST(Uniform, RefinesTheRbmtBaseToExactlyTwoToTheDepthTimesItsFaces) {
  for (Level d = 0; d <= 5; ++d) {
    AdaptiveModel am(bump_model(), base(), uniform_criterion(d));
    const AdaptiveStats s = am.adapt();
    ASSERT_NO_THROW(am.adaptive_mesh().validate());
    const std::size_t f0 = am.adaptive_mesh().conversion().faces_out;
    EXPECT_EQ(am.mesh().n_faces(), f0 << d) << "depth " << d;
    for (Face f : am.mesh().faces()) EXPECT_EQ(am.hierarchy().level(f), d);
    // Euler for a disk: V - E + F = 1.
    EXPECT_EQ(std::ptrdiff_t(am.mesh().n_vertices()) - std::ptrdiff_t(am.mesh().n_edges()) +
                  std::ptrdiff_t(am.mesh().n_faces()),
              1);
    EXPECT_EQ(s.adapt.stop, AdaptStop::kConverged);
    const AdaptiveStats again = am.adapt();
    EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u) << "a second adapt() changes nothing";
  }
}

TEST(Normals, EveryInteriorEdgeIsWithinTheAngleUnlessAFaceIsAtTheMaximumLevel) {
  NormalsOptions o;
  o.ridge_angle = 0.15;
  o.boundary_angle = 0.15;
  AdaptOptions a;
  a.max_level = 9;
  AdaptiveModel am(bump_model(), base(), normals_criterion(o), a);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  const Mesh& m = am.mesh();
  std::size_t checked = 0;
  for (Edge e : m.edges()) {
    if (m.is_boundary(e)) continue;
    const Face f = m.face(halfedge(e, 0)), g = m.face(halfedge(e, 1));
    if (am.hierarchy().level(f) == a.max_level || am.hierarchy().level(g) == a.max_level) continue;
    EXPECT_LE(angle(normal(m, f), normal(m, g)), o.ridge_angle) << e;
    ++checked;
  }
  EXPECT_GT(checked, m.n_edges() / 2);
  EXPECT_GT(m.n_faces(), 4 * am.adaptive_mesh().conversion().faces_out);
}

TEST(Contour, IndependentDenseSamplingFindsEveryFaceWithinTheThresholds) {
  ContourOptions o;
  o.avg_error = 5e-4;
  o.max_error = 2e-3;
  AdaptOptions a;
  a.max_level = 16;
  AdaptiveModel am(bump_model(), base(), contour_criterion(o), a);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  // The rule integrates errors that are affine over a sub-triangle exactly and samples the
  // max on a lattice of spacing 1/4; on the smooth error bubbles of small triangles the dense
  // measurement may exceed it by a few percent. Allow 10 %.
  constexpr double kTolerance = 1.10;
  const double d = am.surface().diagonal();
  std::mt19937 rng(3);
  for (Face f : am.mesh().faces()) {
    if (am.hierarchy().level(f) == a.max_level) continue;
    const TriangleError t = dense_error(am, f, rng);
    EXPECT_LE(t.average, kTolerance * o.avg_error * d) << f;
    EXPECT_LE(t.maximum, kTolerance * o.max_error * d) << f;
  }
}

TEST(Strategies, ContourNeedsFewerFacesThanNormalsAndNormalsFewerThanUniformForTheSameError) {
  // A plane with a smooth bump. The same visual error for all three: the largest distance
  // between the surface and the mesh, measured densely, at most 0.2 % of the diagonal. Each
  // strategy gets the coarsest setting from a ladder that reaches it.
  constexpr double kTarget = 2e-3;
  auto worst = [](const AdaptiveModel& am) {
    std::mt19937 rng(1);
    double w = 0;
    for (Face f : am.mesh().faces()) w = std::max(w, dense_error(am, f, rng, 0).maximum);
    return w / am.surface().diagonal();
  };
  std::size_t uniform = 0, normals = 0, contour = 0;
  for (Level d = 1; d <= 12 && uniform == 0; ++d) {
    AdaptiveModel am(bump_model(false), base(), uniform_criterion(d));
    am.adapt();
    if (worst(am) <= kTarget) uniform = am.mesh().n_faces();
  }
  for (double theta = 0.5; theta > 0.01 && normals == 0; theta *= 0.8) {
    AdaptiveModel am(bump_model(false), base(), normals_criterion({theta, theta, 0.2}));
    am.adapt();
    if (worst(am) <= kTarget) normals = am.mesh().n_faces();
  }
  {
    ContourOptions o;
    o.avg_error = 0;
    o.max_error = kTarget / 1.10;  // the dense measurement's allowance above
    AdaptiveModel am(bump_model(false), base(), contour_criterion(o));
    am.adapt();
    ASSERT_LE(worst(am), kTarget);
    contour = am.mesh().n_faces();
  }
  ASSERT_GT(uniform, 0u);
  ASSERT_GT(normals, 0u);
  EXPECT_LT(contour, normals);
  EXPECT_LT(normals, uniform);
  std::printf("faces for %.1e of the diagonal: uniform %zu, normals %zu, contour %zu\n", kTarget, uniform, normals,
              contour);
}

TEST(Readapt, AnimatingTheParametersKeepsTheCriterionAndComesBackStable) {
  ContourOptions o;
  o.avg_error = 4e-4;
  o.max_error = 0;
  AdaptOptions a;
  a.max_level = 16;
  AdaptiveModel am(bump_model(), base(), contour_criterion(o), a);
  am.adapt();
  const double d = am.surface().diagonal();
  auto check = [&](double bump) {
    for (Face f : am.mesh().faces()) {
      if (am.hierarchy().level(f) == a.max_level) continue;
      const auto v = am.mesh().vertices(f);
      const TriangleError t = triangle_error(am.surface(), {am.hierarchy().uv(v[0]), am.hierarchy().uv(v[1]), am.hierarchy().uv(v[2])},
                                             {am.mesh().point(v[0]), am.mesh().point(v[1]), am.mesh().point(v[2])}, 2);
      ASSERT_LT(t.average, o.avg_error * d) << "bump " << bump << ", " << f;
    }
  };
  std::vector<std::size_t> up;
  for (int i = 0; i <= 10; ++i) {
    const double q = i / 10.0;
    const AdaptiveStats s = am.set_parameters(std::vector<double>{q});
    ASSERT_NO_THROW(am.adaptive_mesh().validate());
    check(q);
    up.push_back(am.mesh().n_faces());
    EXPECT_GT(s.field_evaluations, 0u);
  }
  EXPECT_GT(up.back(), up.front()) << "a taller bump needs more faces";
  for (int i = 9; i >= 0; --i) {
    am.set_parameters(std::vector<double>{i / 10.0});
    check(i / 10.0);
  }
  // Adapting incrementally to q1 and from scratch at q1 give face counts within 10 %, going
  // up (refinement) and coming back down (where the hysteresis keeps some faces).
  auto scratch = [&](double q) {
    AdaptiveModel fresh(bump_model(), base(), contour_criterion(o), a, {q});
    fresh.adapt();
    return double(fresh.mesh().n_faces());
  };
  for (double q1 : {0.9, 0.2, 0.0}) {
    am.set_parameters(std::vector<double>{q1});
    const double ratio = double(am.mesh().n_faces()) / scratch(q1);
    EXPECT_GT(ratio, 0.9) << "q1 = " << q1;
    EXPECT_LT(ratio, 1.1) << "q1 = " << q1;
  }
  // At a fixed q, adapting again changes nothing, however often.
  const std::size_t faces = am.mesh().n_faces();
  for (int i = 0; i < 3; ++i) {
    const AdaptiveStats s = am.adapt();
    EXPECT_EQ(s.adapt.splits, 0u);
    EXPECT_EQ(s.adapt.welds, 0u);
  }
  am.set_parameters(std::vector<double>{0.0});  // the same q again: re-evaluation, no change
  EXPECT_EQ(am.mesh().n_faces(), faces);
}

TEST(Readapt, RunsAreDeterministic) {
  auto run = [] {
    AdaptiveModel am(bump_model(), base(), normals_criterion({0.2, 0.2, 0.5}));
    std::vector<std::size_t> counts;
    for (double q : {0.0, 0.7, 0.3, 1.0}) counts.push_back(am.set_parameters(std::vector<double>{q}).adapt.splits);
    counts.push_back(am.mesh().n_faces());
    return counts;
  };
  EXPECT_EQ(run(), run());
}

TEST(Criteria, BadOptionsAreRejected) {
  EXPECT_THROW(uniform_criterion(-1), InvalidInput);
  EXPECT_THROW(normals_criterion({0, 0.3, 0.5}), InvalidInput);
  EXPECT_THROW(normals_criterion({0.3, 4.0, 0.5}), InvalidInput);
  EXPECT_THROW(normals_criterion({0.3, 0.3, 1.0}), InvalidInput);
  EXPECT_THROW(contour_criterion({0, 0, 0.5, 2}), InvalidInput);
  EXPECT_THROW(contour_criterion({-1, 0, 0.5, 2}), InvalidInput);
  EXPECT_THROW(contour_criterion({1e-3, std::nan(""), 0.5, 2}), InvalidInput);
  EXPECT_THROW(contour_criterion({1e-3, 0, 0.5, 0}), InvalidInput);
  AdaptiveModel am(bump_model(), base(), uniform_criterion(1));
  EXPECT_THROW(am.set_parameters(std::vector<double>{2.0}), InvalidInput);  // outside [0, 1]
  EXPECT_THROW(am.set_parameters(std::vector<double>{0.1, 0.2}), InvalidInput);
  Mesh no_uv = base();
  no_uv.remove_attribute<Vertex>("v:uv");
  EXPECT_THROW(AdaptiveModel(bump_model(), std::move(no_uv), uniform_criterion(1)), InvalidInput);
}

}  // namespace
}  // namespace adm

namespace adm {
namespace {

TEST(Readapt, EveryVertexIsWhereTheSampledModelPutsItsUvWhateverThePath) {
  // Vertices keep their field samples: after any sequence of q, splits and welds, each vertex
  // is bit for bit where a fresh SampledModel puts its (u,v) at the current q.
  AdaptiveModel am(bump_model(), base(), normals_criterion({0.12, 0.12, 0.1}));
  for (double q : {0.2, 0.9, 0.0, 0.6}) am.set_parameters(std::vector<double>{q});
  const Mesh& m = am.mesh();
  std::vector<Vec2> uv;
  for (Vertex v : m.vertices()) uv.push_back(am.hierarchy().uv(v));
  const SampledModel fresh(am.surface().model(), uv);
  std::vector<Vec3> p(uv.size());
  fresh.eval(am.surface().parameters(), p);
  std::size_t i = 0;
  for (Vertex v : m.vertices()) {
    ASSERT_EQ(m.point(v), p[i]) << v;
    // and within the float bound of the double reference
    EXPECT_LT((m.point(v) - am.surface().model().eval(am.surface().parameters(), uv[i])).norm(), 1e-6);
    ++i;
  }
}

}  // namespace
}  // namespace adm

namespace adm {
namespace {

/// A surface and its adaptive mesh held directly, so a test can ask the criterion itself.
struct Live {
  DeformableSurface surface;
  AdaptiveMesh mesh;
  Live(std::unique_ptr<Criterion> c, const AdaptOptions& a = {}) : surface(bump_model(), base(), std::move(c)), mesh(surface, a) {}
  void move_to(double q) {
    surface.set_parameters(std::vector<double>{q});
    mesh.resample();
    mesh.adapt(1, 1);
  }
};

TEST(Contour, CachedErrorsAreFreshSamplesBitForBitAndDirectEvaluationWithinTheFloatBound) {
  // After many new q, splits and welds, the errors a criterion keeps (samples taken when each
  // triangle was first ranked, re-evaluated at every q) equal those of a criterion that
  // samples everything now, exactly, and Model::eval's (triangle_error) within float rounding.
  ContourOptions o;
  o.avg_error = 4e-4;
  o.max_error = 2e-3;
  Live live(contour_criterion(o));
  const Hierarchy& h = live.mesh.hierarchy();
  const Mesh& m = h.mesh();
  const double d = live.surface.diagonal();
  // |S_sampled - S| <= gamma_4 (|V_0| + |q| |V_1|) < 1e-6 here; errors inherit it.
  constexpr double kFloat = 1e-6;
  std::size_t checked_edges = 0, checked_welds = 0;
  for (double q : {0.3, 0.9, 0.1, 0.6, 0.6, 1.0, 0.0, 0.45}) {
    live.move_to(q);
    ASSERT_NO_THROW(live.mesh.validate());
    Criterion& cached = live.surface.criterion();
    const auto fresh = contour_criterion(o);
    for (Edge e : m.edges()) {
      if (!h.is_subdivision_edge(e)) continue;
      const double r = cached.refine_rank(live.surface, h, e);
      ASSERT_EQ(r, fresh->refine_rank(live.surface, h, e)) << "q " << q << ", " << e;
      double direct = 0;
      for (unsigned i = 0; i < 2; ++i) {
        const Halfedge he = halfedge(e, i);
        if (m.is_boundary(he) || m.halfedge(m.face(he)) != he) continue;
        const auto v = m.vertices(m.face(he));
        const TriangleError t = triangle_error(live.surface, {h.uv(v[0]), h.uv(v[1]), h.uv(v[2])},
                                               {m.point(v[0]), m.point(v[1]), m.point(v[2])}, o.quadrature_level);
        direct = std::max({direct, t.average / (o.avg_error * d), t.maximum / (o.max_error * d)});
      }
      EXPECT_NEAR(r, direct, kFloat / (o.avg_error * d)) << "q " << q << ", " << e;
      ++checked_edges;
    }
    for (Vertex w : m.vertices()) {
      if (!h.is_weldable(w)) continue;
      const double r = cached.simplify_rank(live.surface, h, w);
      ASSERT_EQ(r, fresh->simplify_rank(live.surface, h, w)) << "q " << q << ", " << w;
      ++checked_welds;
    }
  }
  EXPECT_GT(checked_edges, 1000u);
  EXPECT_GT(checked_welds, 100u);
}

TEST(Normals, CachedNormalsGiveTheRanksOfAFreshCriterionAfterManyChanges) {
  const NormalsOptions o{0.12, 0.12, 0.1};
  Live live(normals_criterion(o));
  const Hierarchy& h = live.mesh.hierarchy();
  const Mesh& m = h.mesh();
  for (double q : {0.3, 0.9, 0.1, 1.0, 0.0, 0.7}) {
    live.move_to(q);
    const auto fresh = normals_criterion(o);
    for (Edge e : m.edges())
      if (h.is_subdivision_edge(e)) {
        ASSERT_EQ(live.surface.criterion().refine_rank(live.surface, h, e), fresh->refine_rank(live.surface, h, e)) << e;
      }
    for (Vertex w : m.vertices())
      if (h.is_weldable(w)) {
        ASSERT_EQ(live.surface.criterion().simplify_rank(live.surface, h, w), fresh->simplify_rank(live.surface, h, w)) << w;
      }
  }
  // After a renumbering (every vertex index may now hold another vertex) too.
  live.mesh.reset_to_base();
  live.move_to(0.8);
  const auto fresh = normals_criterion(o);
  for (Edge e : m.edges())
    if (h.is_subdivision_edge(e)) {
      ASSERT_EQ(live.surface.criterion().refine_rank(live.surface, h, e), fresh->refine_rank(live.surface, h, e)) << e;
    }
}

TEST(Contour, OneAndTwoThreadsGiveTheSameMeshes) {
  auto run = [](int threads) {
    ContourOptions o;
    o.avg_error = 3e-4;
    o.threads = threads;
    AdaptiveModel am(bump_model(), base(), contour_criterion(o));
    std::vector<double> trace;
    for (double q : {0.0, 0.7, 0.3, 1.0, 0.5}) {
      const AdaptiveStats s = am.set_parameters(std::vector<double>{q});
      trace.push_back(double(s.adapt.splits));
      trace.push_back(double(s.adapt.welds));
      for (Vertex v : am.mesh().vertices()) {
        trace.push_back(am.hierarchy().uv(v).x());
        trace.push_back(am.hierarchy().uv(v).y());
      }
    }
    return trace;
  };
  EXPECT_EQ(run(1), run(2));
}

TEST(Contour, AResetToBaseDropsNoCacheItStillNeedsAndKeepsNoneItDoesNot) {
  // reset_to_base() renumbers every vertex and face: cached triangles must not be mistaken
  // for the ones now at their indices.
  ContourOptions o;
  o.avg_error = 4e-4;
  Live live(contour_criterion(o));
  live.move_to(0.9);
  const std::size_t faces = live.mesh.mesh().n_faces();
  live.mesh.reset_to_base();
  live.move_to(0.2);
  live.move_to(0.9);
  ASSERT_NO_THROW(live.mesh.validate());
  const Hierarchy& h = live.mesh.hierarchy();
  const auto fresh = contour_criterion(o);
  for (Edge e : h.mesh().edges())
    if (h.is_subdivision_edge(e)) {
      ASSERT_EQ(live.surface.criterion().refine_rank(live.surface, h, e), fresh->refine_rank(live.surface, h, e)) << e;
    }
  EXPECT_NEAR(double(h.mesh().n_faces()), double(faces), 0.1 * double(faces));
}

}  // namespace
}  // namespace adm

namespace adm {
namespace {

/// A sheet with three local muscles (falloff fields, whose supports the contour criterion
/// knows) and one global term.
std::shared_ptr<const Model> muscles_model() {
  auto m = std::make_shared<Model>();
  auto n = m->add_constant(analytic_field([](const Vec2& uv) {
    return Vec3(uv.x(), uv.y(), 0.05 * std::sin(2 * uv.x()) * std::cos(1.5 * uv.y()));
  }));
  const auto muscle = [&](const char* name, Vec2 c, double r) {
    const std::size_t k = m->add_parameter({name, 0, 0, 1, ""});
    n = m->add_vector(n, k, std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {c}}, r,
                                                            Vec3(0, 0, 0.15)));
  };
  muscle("a", Vec2(0.25, 0.3), 0.18);
  muscle("b", Vec2(0.7, 0.7), 0.15);
  muscle("c", Vec2(0.75, 0.2), 0.12);
  const std::size_t g = m->add_parameter({"global", 0, -1, 1, ""});
  n = m->add_vector(n, g, analytic_field([](const Vec2& uv) { return Vec3(0, 0, 0.02 * uv.x() * uv.y()); }));
  return m;
}

/// Appends a re-adaptation's outcome to `trace`: its splits and welds, and every vertex's
/// (u,v) and position, so two runs compare equal exactly when they made the same meshes.
void record(const AdaptiveModel& am, const AdaptiveStats& s, std::vector<double>& trace) {
  trace.push_back(double(s.adapt.splits));
  trace.push_back(double(s.adapt.welds));
  for (Vertex v : am.mesh().vertices()) {
    trace.push_back(am.hierarchy().uv(v).x());
    trace.push_back(am.hierarchy().uv(v).y());
    for (int c = 0; c < 3; ++c) trace.push_back(am.mesh().point(v)[c]);
  }
}

TEST(Contour, SkippingTrianglesOutsideTheChangedSupportsGivesTheMeshesOfFullReevaluation) {
  const auto run = [](bool skip, std::vector<std::size_t>* evaluations) {
    ContourOptions o;
    o.avg_error = 2e-4;
    o.skip_unchanged = skip;
    AdaptOptions a;
    a.max_level = 9;
    AdaptiveModel am(muscles_model(), base(), contour_criterion(o), a);
    am.adapt();
    std::vector<double> trace;
    std::vector<double> q(4, 0.0);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> d(0.0, 1.0);
    for (int frame = 0; frame < 24; ++frame) {
      if (frame < 12) q[std::size_t(frame % 3)] = d(rng);  // one muscle at a time
      else if (frame < 20)
        for (std::size_t k = 0; k < 3; ++k) q[k] = std::clamp(q[k] + 0.1 * (d(rng) - 0.5), 0.0, 1.0);  // all of them
      else q[3] = d(rng) - 0.5;  // the global term: everything is re-evaluated
      const AdaptiveStats s = am.set_parameters(q);
      if (evaluations) evaluations->push_back(s.field_evaluations);
      record(am, s, trace);
    }
    return trace;
  };
  std::vector<std::size_t> skipped, full;
  EXPECT_EQ(run(true, &skipped), run(false, &full));
  // One local muscle moving re-evaluates less than everything.
  ASSERT_EQ(skipped.size(), full.size());
  std::size_t fewer = 0;
  for (std::size_t i = 0; i < 12; ++i) fewer += skipped[i] < full[i] ? 1u : 0u;
  EXPECT_GE(fewer, 10u);
}

TEST(Contour, WithoutAMaximumThresholdOnlyTheCentroidsAreSampledForTheSameMeshes) {
  // τ_max off: ê is read by no test, so only the rule's centroids are sampled (16 of 28 at
  // k = 2), and ē is the same bits. Against a τ_max so large that ê never decides (its ratio
  // is below float's smallest key), which samples all 28: the same meshes through an
  // adaptation and re-adaptations, with fewer evaluations.
  const auto run = [](double max_error, std::vector<std::size_t>& evaluations) {
    ContourOptions o;
    o.avg_error = 2e-4;
    o.max_error = max_error;
    AdaptOptions a;
    a.max_level = 9;
    AdaptiveModel am(muscles_model(), base(), contour_criterion(o), a);
    evaluations.push_back(am.adapt().field_evaluations);
    std::vector<double> trace;
    std::vector<double> q(4, 0.0);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> d(0.0, 1.0);
    for (int frame = 0; frame < 16; ++frame) {
      for (std::size_t k = 0; k < 3; ++k) q[k] = std::clamp(q[k] + 0.3 * (d(rng) - 0.5), 0.0, 1.0);
      const AdaptiveStats s = am.set_parameters(q);
      evaluations.push_back(s.field_evaluations);
      record(am, s, trace);
    }
    return trace;
  };
  std::vector<std::size_t> centroids, all;
  const std::vector<double> with_centroids = run(0, centroids);
  EXPECT_EQ(with_centroids, run(1e300, all));
  ASSERT_EQ(centroids.size(), all.size());
  std::size_t total_centroids = 0, total_all = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    EXPECT_LT(centroids[i], all[i]) << "step " << i;
    total_centroids += centroids[i];
    total_all += all[i];
  }
  // 16 / 28 of the triangles' evaluations; the vertices' are the same in both.
  EXPECT_LT(double(total_centroids), 0.7 * double(total_all));
}

}  // namespace
}  // namespace adm
