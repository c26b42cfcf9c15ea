// View-dependent adaptation, the fixed budget and the combination of criteria (issue 17),
// checked against what each promises with measurements independent of the criteria: the
// true surface sampled densely and projected by the test's own pinhole.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>

#include "adm/adapt/criteria.h"
#include "adm/adapt/view_criterion.h"
#include "adm/vision/camera.h"
#include "support/restored_faces.h"
#include "support/shapes.h"

namespace adm {
namespace {

constexpr double kPi = std::numbers::pi;

/// The unit direction of longitude (u - 0.5) 1.6 π and latitude (v - 0.5) 0.8 π: most of a
/// sphere, so every view has front faces, back faces and a silhouette. (u,v)-counter-
/// clockwise faces have outward normals.
Vec3 direction(const Vec2& uv) {
  const double lon = (uv.x() - 0.5) * 1.6 * kPi, lat = (uv.y() - 0.5) * 0.8 * kPi;
  return {std::cos(lat) * std::sin(lon), std::sin(lat), std::cos(lat) * std::cos(lon)};
}

/// The sphere of radius 1 with a bump along the normal whose height is parameter "bump".
std::shared_ptr<const Model> sphere_model() {
  auto m = std::make_shared<Model>();
  const std::size_t k = m->add_parameter({"bump", 0.0, 0, 1, "height of the bump"});
  const auto rest = m->add_constant(analytic_field([](const Vec2& uv) { return direction(uv); }));
  m->add_vector(rest, k, analytic_field([](const Vec2& uv) {
    const double du = uv.x() - 0.45, dv = uv.y() - 0.55;
    return Vec3(0.3 * std::exp(-(du * du + dv * dv) / 0.01) * direction(uv));
  }));
  return m;
}

Mesh base() { return test::grid(4, 4); }

/// A camera at `eye` looking at `target` (world +y roughly up), with the given vertical field
/// of view over a width x height viewport.
ViewCamera look_at(const Vec3& eye, const Vec3& target, double fov_degrees, int width = 160, int height = 120) {
  const Vec3 z = (eye - target).normalized();  // the camera looks down -z
  Vec3 up(0, 1, 0);
  if (std::abs(z.dot(up)) > 0.95) up = Vec3(1, 0, 0);
  const Vec3 x = up.cross(z).normalized(), y = z.cross(x);
  ViewCamera c;
  c.rotation.row(0) = x;
  c.rotation.row(1) = y;
  c.rotation.row(2) = z;
  c.translation = -(c.rotation * eye);
  c.width = width;
  c.height = height;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  c.focal = 0.5 * height / std::tan(0.5 * fov_degrees * kPi / 180);
  return c;
}

ViewCamera random_camera(std::mt19937& rng) {
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u01(0, 1);
  Vec3 d(g(rng), g(rng), g(rng));
  d.normalize();
  if (d.z() < -0.3) d.z() = -d.z();  // mostly from the side the surface covers
  const Vec3 target(0.6 * (u01(rng) - 0.5), 0.6 * (u01(rng) - 0.5), 0.6 * (u01(rng) - 0.5));
  return look_at(target + (2.4 + 2.5 * u01(rng)) * d.normalized(), target, 35 + 30 * u01(rng));
}

// ---- the test's own pinhole: the conventions of vision/camera.h, written out ----------------

Vec3 cam(const ViewCamera& c, const Vec3& p) { return c.rotation * p + c.translation; }
Vec2 pixel(const ViewCamera& c, const Vec3& X) {
  const double w = -X.z();
  return {c.cx + c.focal * X.x() / w, c.cy - c.focal * X.y() / w};
}
bool in_frustum(const ViewCamera& c, const Vec3& X) {
  if (-X.z() < c.near) return false;
  const Vec2 px = pixel(c, X);
  return px.x() >= 0 && px.x() <= c.width && px.y() >= 0 && px.y() <= c.height;
}
/// Which of the frustum's sides a camera-space point is beyond (bit i: side i), from its
/// pixel and depth: 1 near, 2 left, 4 right, 8 top, 16 bottom.
unsigned beyond(const ViewCamera& c, const Vec3& X) {
  const double w = -X.z();
  unsigned b = 0;
  if (w < c.near) b |= 1;
  // x < 0 <=> cx w + f X_x < 0, written with the depth's sign so points behind count too.
  if (c.cx * w + c.focal * X.x() < 0) b |= 2;
  if ((c.width - c.cx) * w - c.focal * X.x() < 0) b |= 4;
  if (c.cy * w - c.focal * X.y() < 0) b |= 8;
  if ((c.height - c.cy) * w + c.focal * X.y() < 0) b |= 16;
  return b;
}

struct DenseView {
  bool visible = false;    ///< a sample in the frustum where the true surface faces the camera
  bool outside = false;    ///< every sample beyond one and the same side of the frustum
  double pixels = 0;       ///< largest projected distance between the surface and the triangle
};

/// The true surface S over the (u,v) triangle of f against f's flat triangle, at the lattice
/// of n x n sub-triangles and their centroids; normals of S by central differences.
DenseView dense_view(const AdaptiveModel& am, const ViewCamera& c, const std::array<Vertex, 3>& v, int n = 8) {
  const Mesh& m = am.mesh();
  const Hierarchy& h = am.hierarchy();
  const Model& model = am.surface().model();
  const auto q = am.surface().parameters();
  const Vec3 centre = -(c.rotation.transpose() * c.translation);
  DenseView out;
  unsigned all_beyond = 31;
  auto visit = [&](double a, double b) {
    const double w0 = 1 - a - b;
    const Vec2 uv = w0 * h.uv(v[0]) + a * h.uv(v[1]) + b * h.uv(v[2]);
    const Vec3 S = model.eval(q, uv);
    const Vec3 P = w0 * m.point(v[0]) + a * m.point(v[1]) + b * m.point(v[2]);
    const Vec3 X = cam(c, S);
    all_beyond &= beyond(c, X);
    if (!out.visible && in_frustum(c, X)) {
      constexpr double d = 1e-5;
      const Vec3 su = model.eval(q, uv + Vec2(d, 0)) - model.eval(q, uv - Vec2(d, 0));
      const Vec3 sv = model.eval(q, uv + Vec2(0, d)) - model.eval(q, uv - Vec2(0, d));
      if (su.cross(sv).dot(centre - S) > 0) out.visible = true;
    }
    const Vec3 Y = cam(c, P);
    if (-X.z() > c.near && -Y.z() > c.near) out.pixels = std::max(out.pixels, (pixel(c, X) - pixel(c, Y)).norm());
  };
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      visit(double(i) / n, double(j) / n);
      if (i + j < n) visit((i + 1.0 / 3) / n, (j + 1.0 / 3) / n);
      if (i + j < n - 1) visit((i + 2.0 / 3) / n, (j + 2.0 / 3) / n);
    }
  out.outside = all_beyond != 0;
  return out;
}

/// The faces the weld of w restores (support/restored_faces.h).
std::vector<std::array<Vertex, 3>> coarse_faces(const Mesh& m, Vertex w) { return test::restored_faces(m, w); }

/// The number of weldable vertices whose restored faces face well away from `eye` (every
/// corner and dense sample's normal on the rest sphere more than 45 degrees beyond edge-on):
/// the criterion welds those.
std::size_t weldable_facing_away(const AdaptiveModel& am, const Vec3& eye) {
  const Mesh& m = am.mesh();
  const Hierarchy& h = am.hierarchy();
  const double away = -std::sin(kPi / 4);
  std::size_t n = 0;
  for (Vertex w : m.vertices()) {
    if (!h.is_weldable(w)) continue;
    bool all_away = true;
    for (const auto& t : coarse_faces(m, w))
      for (int i = 0; i <= 8 && all_away; ++i)
        for (int j = 0; i + j <= 8 && all_away; ++j) {
          const double b1 = i / 8.0, b2 = j / 8.0, b0 = 1 - b1 - b2;
          const Vec2 uv = b0 * h.uv(t[0]) + b1 * h.uv(t[1]) + b2 * h.uv(t[2]);
          all_away = direction(uv).dot((eye - direction(uv)).normalized()) < away;
        }
    n += all_away;
  }
  return n;
}

Vec2 centroid(const AdaptiveModel& am, Face f) {
  const auto v = am.mesh().vertices(f);
  return (am.hierarchy().uv(v[0]) + am.hierarchy().uv(v[1]) + am.hierarchy().uv(v[2])) / 3;
}

TEST(View, ForRandomCamerasEveryVisibleFaceIsWithinThePixelBoundUnlessAtTheMaximumLevel) {
  ViewOptions o;
  o.pixels = 1.0;
  AdaptOptions a;
  a.max_level = 14;
  std::mt19937 rng(17);
  AdaptiveModel am(sphere_model(), base(), view_criterion(random_camera(rng), o), a);
  am.adapt();
  std::size_t visible = 0, at_max = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const ViewCamera c = random_camera(rng);
    am.set_view(c);  // incremental: from the previous camera's mesh
    if (trial % 20 == 0) { ASSERT_NO_THROW(am.adaptive_mesh().validate()); }
    const Mesh& m = am.mesh();
    for (Face f : m.faces()) {
      const DenseView d = dense_view(am, c, m.vertices(f));
      if (!d.visible) continue;
      if (am.hierarchy().level(f) >= a.max_level) {
        ++at_max;
        continue;
      }
      ++visible;
      // The criterion's samples are a 4 x 4 lattice and its centroids; the dense check's
      // 8 x 8 finds maxima between them, a few percent higher on faces this small.
      ASSERT_LE(d.pixels, 1.1 * o.pixels) << "camera " << trial << ", face " << f << " at level "
                                          << am.hierarchy().level(f);
    }
  }
  EXPECT_GT(visible, 100u * 50);  // the check saw something every time
  EXPECT_LT(at_max, visible / 100);
}

TEST(View, AfterNewParametersAndCamerasTheKeptSamplesGiveAFreshCriterionsRanks) {
  // Samples kept across q changes, camera moves, splits and welds must give the ranks of a
  // criterion that samples everything anew, bit for bit (both read S from float samples of
  // the same fields at the same points); and every visible face meets the bound at each q.
  AdaptOptions a;
  a.max_level = 14;
  const ViewCamera c0 = look_at(Vec3(0, 0, 3), Vec3(0, 0, 0), 45);
  auto owned = view_criterion(c0, {});
  Criterion* kept = owned.get();
  AdaptiveModel am(sphere_model(), base(), std::move(owned), a);
  am.adapt();
  for (int frame = 0; frame < 8; ++frame) {
    am.set_parameters(std::vector<double>{frame % 2 == 0 ? 1.0 : 0.3});
    const ViewCamera c = look_at(Vec3(0.3 * std::sin(frame), 0.1, 2.6), Vec3(0, 0, 0), 45);
    am.set_view(c);
    for (Face f : am.mesh().faces()) {
      if (am.hierarchy().level(f) >= a.max_level) continue;
      const DenseView d = dense_view(am, c, am.mesh().vertices(f));
      if (d.visible) { ASSERT_LE(d.pixels, 1.1) << "frame " << frame << ", face " << f; }
    }
    const auto fresh = view_criterion(c, {});
    const Hierarchy& h = am.hierarchy();
    for (Edge e : am.mesh().edges())
      if (h.is_subdivision_edge(e)) {
        ASSERT_EQ(kept->refine_rank(am.surface(), h, e), fresh->refine_rank(am.surface(), h, e)) << e;
      }
    for (Vertex w : am.mesh().vertices())
      if (h.is_weldable(w)) {
        ASSERT_EQ(kept->simplify_rank(am.surface(), h, w), fresh->simplify_rank(am.surface(), h, w)) << w;
      }
  }
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
}

TEST(View, NoFaceOutsideTheFrustumIsAboveTheBaseUnlessTheRestrictionHoldsIt) {
  AdaptOptions a;
  a.max_level = 14;
  std::mt19937 rng(5);
  AdaptiveModel am(sphere_model(), base(), view_criterion(random_camera(rng), {}), a);
  am.adapt();
  std::size_t outside_faces = 0;
  for (int trial = 0; trial < 30; ++trial) {
    // Close and off-centre, so much of the surface is out of view.
    const ViewCamera c = look_at(Vec3(0.3 * trial / 30.0, 0.2, 1.6), Vec3(0.5, 0.1, 0.6), 40);
    am.set_view(c);
    const Mesh& m = am.mesh();
    const Hierarchy& h = am.hierarchy();
    for (Face f : m.faces())
      if (dense_view(am, c, m.vertices(f)).outside) ++outside_faces;
    // A weldable vertex whose restored faces lie wholly outside would have been welded: the
    // non-base faces left outside are held by finer visible neighbours (the restriction).
    for (Vertex w : m.vertices()) {
      if (!h.is_weldable(w)) continue;
      bool all_outside = true;
      for (const auto& t : coarse_faces(m, w)) all_outside = all_outside && dense_view(am, c, t, 6).outside;
      EXPECT_FALSE(all_outside) << "camera " << trial << ": weldable " << w << " (level " << h.level(w)
                                << ") has its whole star outside the frustum";
    }
  }
  EXPECT_GT(outside_faces, 0u);
  // A camera that sees nothing of the surface: the base exactly.
  am.set_view(look_at(Vec3(0, 0, -30), Vec3(0, 0, -40), 40));
  EXPECT_EQ(am.mesh().n_faces(), am.adaptive_mesh().base_faces());
  for (Face f : am.mesh().faces()) EXPECT_EQ(am.hierarchy().level(f), 0);
}

TEST(View, BackFacingRegionsAreCoarsenedAndTheSilhouetteRefined) {
  AdaptOptions a;
  a.max_level = 14;
  const Vec3 eye(0.3, 0.2, 4);
  const ViewCamera c = look_at(eye, Vec3(0, 0, 0), 45, 320, 240);
  AdaptiveModel am(sphere_model(), base(), view_criterion(c, {}), a);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  const Mesh& m = am.mesh();
  const Hierarchy& h = am.hierarchy();
  // The cosine between the rest sphere's normal (q = 0) at a vertex and its view direction.
  auto facing = [&](Vertex x) { return direction(h.uv(x)).dot((eye - m.point(x)).normalized()); };
  // A weldable vertex whose restored faces face well away would have been welded.
  EXPECT_EQ(weldable_facing_away(am, eye), 0u);
  // The silhouette, where the whole error shows, is finer than the faces seen head-on, whose
  // error runs mostly along the line of sight.
  Level silhouette = 0, head_on = 0;
  for (Face f : m.faces()) {
    bool edge_on = false, frontal = true;
    for (Vertex x : m.vertices(f)) {
      edge_on = edge_on || std::abs(facing(x)) < 0.05;
      frontal = frontal && facing(x) > 0.95;
    }
    if (edge_on) silhouette = std::max(silhouette, h.level(f));
    if (frontal) head_on = std::max(head_on, h.level(f));
  }
  EXPECT_GT(silhouette, head_on + 1);
}

TEST(View, ASmallCameraMoveCostsLittle) {
  AdaptOptions a;
  a.max_level = 14;
  const ViewCamera c0 = look_at(Vec3(0.5, 0.3, 3), Vec3(0, 0, 0), 45, 320, 240);
  const ViewCamera c1 = look_at(Vec3(0.51, 0.3, 3), Vec3(0, 0, 0), 45, 320, 240);
  AdaptiveModel am(sphere_model(), base(), view_criterion(c0, {}), a);
  am.adapt();
  // The weld candidates are ranked (their restored faces sampled) when first needed: here.
  const AdaptiveStats warm = am.set_view(c0);
  EXPECT_EQ(warm.adapt.splits + warm.adapt.welds, 0u) << "the same camera changes nothing";
  const std::size_t faces = am.mesh().n_faces();
  const AdaptiveStats moved = am.set_view(c1);
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  EXPECT_LT(moved.adapt.splits + moved.adapt.welds, faces / 10);
  // Re-ranking re-projects the kept samples: the model is evaluated only for the new
  // vertices and the triangles the changes made (31 samples each), a small share of what
  // sampling every face anew would cost.
  EXPECT_LT(moved.field_evaluations, faces * 31 / 10);
  const AdaptiveStats same = am.set_view(c1);
  EXPECT_EQ(same.adapt.splits + same.adapt.welds, 0u) << "the same camera again changes nothing";
  EXPECT_EQ(am.set_view(c1).field_evaluations, 0u) << "once every candidate is ranked, nothing is sampled";
}

TEST(Budget, HoldsNWithinTwoThroughACameraAndParameterPath) {
  AdaptOptions a;
  a.max_level = 16;
  ViewOptions o;
  o.quadrature_level = 1;  // the count is the point here, not the error
  for (std::size_t n : {150u, 501u}) {
    AdaptiveModel am(sphere_model(), base(), view_criterion(look_at(Vec3(0, 0, 3), Vec3(0, 0, 0), 45), o), a);
    am.set_budget(n);
    am.adapt();
    for (int frame = 0; frame < 200; ++frame) {
      const double t = frame / 200.0;
      const double angle = 2 * kPi * t;
      const double bump = 0.5 - 0.5 * std::cos(3 * angle);
      am.set_parameters(std::vector<double>{bump});
      const Vec3 eye = (2.2 + std::sin(angle)) * Vec3(std::sin(angle), 0.3 * std::cos(2 * angle), std::cos(angle));
      am.set_view(look_at(eye, Vec3(0.2 * std::sin(5 * angle), 0, 0), 40));
      const std::size_t f = am.mesh().n_faces();
      ASSERT_LE(f, n + 2) << "frame " << frame;
      ASSERT_GE(f + 2, n) << "frame " << frame;
      if (frame % 50 == 0) { ASSERT_NO_THROW(am.adaptive_mesh().validate()); }
    }
  }
}

TEST(Budget, SpendsTheFacesWhereTheRankIsHighest) {
  // With the budget below what the pixel bound needs, the worst visible error is larger than
  // the bound but no face outside the view is refined while one inside could be.
  AdaptOptions a;
  a.max_level = 16;
  const ViewCamera c = look_at(Vec3(0, 0, 3), Vec3(0, 0, 0), 45, 320, 240);
  AdaptiveModel free_model(sphere_model(), base(), view_criterion(c, {}), a);
  free_model.adapt();
  const std::size_t needed = free_model.mesh().n_faces();
  AdaptiveModel am(sphere_model(), base(), view_criterion(c, {}), a);
  const std::size_t n = needed / 2;
  am.set_budget(n);
  const AdaptiveStats s = am.adapt();
  EXPECT_LE(am.mesh().n_faces(), n);
  EXPECT_GE(am.mesh().n_faces() + 1, n);
  EXPECT_EQ(s.adapt.stop, AdaptStop::kConverged);
  // Again: nothing to do.
  const AdaptiveStats again = am.adapt();
  EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u);
  // No detail is spent on the back: what is left there is held by the restriction.
  EXPECT_EQ(weldable_facing_away(am, Vec3(0, 0, 3)), 0u);
}

TEST(Budget, AnyCriterionsRankServesAsThePriority) {
  // The contour criterion (view-independent) as the priority: the count is held while q
  // moves, and with the same q a second call changes nothing.
  ContourOptions co;
  co.avg_error = 1e-4;
  co.quadrature_level = 1;
  AdaptiveModel am(sphere_model(), base(), contour_criterion(co));
  const std::size_t n = 400;
  am.set_budget(n);
  for (int frame = 0; frame <= 20; ++frame) {
    am.set_parameters(std::vector<double>{frame / 20.0});
    ASSERT_LE(am.mesh().n_faces(), n);
    ASSERT_GE(am.mesh().n_faces() + 1, n);
  }
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  const AdaptiveStats again = am.adapt();
  EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u);
  // The faces went where the error is: the bump (at full height now) is finer than the rest.
  Level bump = 0, far = kMaxLevel;
  for (Face f : am.mesh().faces()) {
    const Vec2 c = centroid(am, f);
    if ((c - Vec2(0.45, 0.55)).norm() < 0.1) bump = std::max(bump, am.hierarchy().level(f));
    if ((c - Vec2(0.45, 0.55)).norm() > 0.4) far = std::min(far, am.hierarchy().level(f));
  }
  EXPECT_GT(bump, far + 1);
}

// ---- combination ---------------------------------------------------------------------------

/// A test criterion: faces whose (u,v) centroid is in a region want level `depth`, others
/// level 0. Refine a face below its target; weld a vertex whose restored faces all have
/// targets at or below their level. Shared targets let the test change what it asks.
class RegionCriterion final : public Criterion {
 public:
  RegionCriterion(std::shared_ptr<std::function<bool(const Vec2&)>> region, Level depth)
      : region_(std::move(region)), depth_(depth) {}
  std::string name() const override { return "region"; }
  RankScope rank_scope() const override { return RankScope::kFaces; }
  double refine_rank(const DeformableSurface&, const Hierarchy& h, Edge e) override {
    // The split's vertex gets 1 + the finer level beside e (I7): refine while that is within
    // the target of a face with e as subdivision edge (as the uniform criterion does).
    const Mesh& m = h.mesh();
    Level beside = 0, want = 0;
    for (unsigned i = 0; i < 2; ++i) {
      const Halfedge x = halfedge(e, i);
      if (m.is_boundary(x)) continue;
      beside = std::max(beside, h.level(m.face(x)));
      if (m.halfedge(m.face(x)) == x) want = std::max(want, target(h, m.vertices(m.face(x))));
    }
    return beside < want ? 1 : 0;
  }
  double simplify_rank(const DeformableSurface&, const Hierarchy& h, Vertex w) override {
    for (const auto& t : coarse_faces(h.mesh(), w))
      if (h.level(w) - 1 < target(h, t)) return 0;
    return 1;
  }

 private:
  Level target(const Hierarchy& h, const std::array<Vertex, 3>& v) const {
    return (*region_)((h.uv(v[0]) + h.uv(v[1]) + h.uv(v[2])) / 3) ? depth_ : 0;
  }
  std::shared_ptr<std::function<bool(const Vec2&)>> region_;
  Level depth_;
};

TEST(Combined, RefinesTheUnionAndWeldsOnlyTheIntersection) {
  auto left = std::make_shared<std::function<bool(const Vec2&)>>([](const Vec2&) { return true; });
  auto bottom = std::make_shared<std::function<bool(const Vec2&)>>([](const Vec2&) { return true; });
  std::vector<std::unique_ptr<Criterion>> parts;
  parts.push_back(std::make_unique<RegionCriterion>(left, 5));
  parts.push_back(std::make_unique<RegionCriterion>(bottom, 5));
  auto combined = combined_criterion(std::move(parts));
  EXPECT_EQ(combined->name(), "region+region");
  EXPECT_EQ(combined->rank_scope(), RankScope::kFaces);
  EXPECT_FALSE(combined->is_view_dependent());
  AdaptiveModel am(sphere_model(), base(), std::move(combined));
  am.adapt();  // both ask for level 5 everywhere
  const std::size_t f0 = am.adaptive_mesh().base_faces();
  EXPECT_EQ(am.mesh().n_faces(), f0 << 5);
  // Now the first asks for the left half only and the second for the bottom half only:
  // a weld needs both, so only the top-right quadrant (where neither asks) coarsens.
  *left = [](const Vec2& uv) { return uv.x() < 0.5; };
  *bottom = [](const Vec2& uv) { return uv.y() < 0.5; };
  const AdaptiveStats s = am.set_parameters(std::vector<double>{0.0});  // re-rank, adapt
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  EXPECT_GT(s.adapt.welds, 0u);
  EXPECT_EQ(s.adapt.splits, 0u) << "nothing welded had to be refined again";
  std::size_t coarse_top_right = 0;
  for (Face f : am.mesh().faces()) {
    const Vec2 c = centroid(am, f);
    if (c.x() < 0.5 || c.y() < 0.5) { EXPECT_EQ(am.hierarchy().level(f), 5) << "union face " << f << " welded"; }
    if (c.x() > 0.75 && c.y() > 0.75) {
      EXPECT_LT(am.hierarchy().level(f), 5);
      ++coarse_top_right;
    }
  }
  EXPECT_GT(coarse_top_right, 0u);
  // From the base, the union is refined: every face whose centroid is in either region.
  std::vector<std::unique_ptr<Criterion>> again;
  again.push_back(std::make_unique<RegionCriterion>(left, 5));
  again.push_back(std::make_unique<RegionCriterion>(bottom, 5));
  AdaptiveModel fresh(sphere_model(), base(), combined_criterion(std::move(again)));
  fresh.adapt();
  for (Face f : fresh.mesh().faces()) {
    const Vec2 c = centroid(fresh, f);
    if (c.x() < 0.5 || c.y() < 0.5) { EXPECT_EQ(fresh.hierarchy().level(f), 5) << f; }
    if (c.x() > 0.75 && c.y() > 0.75) { EXPECT_LT(fresh.hierarchy().level(f), 5) << f; }
  }
  EXPECT_EQ(fresh.mesh().n_faces(), am.mesh().n_faces());
}

TEST(Combined, ViewAndContourRefineWhatEitherAsks) {
  AdaptOptions a;
  a.max_level = 14;
  const ViewCamera c = look_at(Vec3(0, 0, 3), Vec3(0, 0, 0), 45);
  ContourOptions co;
  co.max_error = 2e-3;
  co.avg_error = 0;
  std::vector<std::unique_ptr<Criterion>> parts;
  parts.push_back(view_criterion(c, {}));
  parts.push_back(contour_criterion(co));
  auto combined = combined_criterion(std::move(parts));
  EXPECT_TRUE(combined->is_view_dependent());
  AdaptiveModel both(sphere_model(), base(), std::move(combined), a);
  both.adapt();
  AdaptiveModel view(sphere_model(), base(), view_criterion(c, {}), a);
  view.adapt();
  AdaptiveModel contour(sphere_model(), base(), contour_criterion(co), a);
  contour.adapt();
  EXPECT_GE(both.mesh().n_faces(), std::max(view.mesh().n_faces(), contour.mesh().n_faces()));
  // Every face of the combination passes both tests (dense, independent check for the view).
  for (Face f : both.mesh().faces()) {
    if (both.hierarchy().level(f) >= a.max_level) continue;
    const DenseView d = dense_view(both, c, both.mesh().vertices(f));
    if (d.visible) { EXPECT_LE(d.pixels, 1.1); }
  }
  both.set_view(look_at(Vec3(3, 0, 0), Vec3(0, 0, 0), 45));
  ASSERT_NO_THROW(both.adaptive_mesh().validate());
}

// ---- bad input -----------------------------------------------------------------------------

TEST(View, BadInputIsRejected) {
  const ViewCamera good = look_at(Vec3(0, 0, 3), Vec3(0, 0, 0), 45);
  auto bad = [&](auto change) {
    ViewCamera c = good;
    change(c);
    return c;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.focal = 0; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.focal = -100; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.width = 0; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.height = 0; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([nan](ViewCamera& c) { c.translation.x() = nan; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([nan](ViewCamera& c) { c.rotation(1, 2) = nan; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.rotation *= 2; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.rotation.row(0) *= -1; })); }, InvalidInput);
  EXPECT_THROW({ (void)view_criterion(bad([](ViewCamera& c) { c.near = 0; })); }, InvalidInput);
  for (double tau : {0.0, -1.0, nan}) {
    ViewOptions o;
    o.pixels = tau;
    EXPECT_THROW({ (void)view_criterion(good, o); }, InvalidInput) << tau;
  }
  ViewOptions o;
  o.silhouette_margin = 2;
  EXPECT_THROW({ (void)view_criterion(good, o); }, InvalidInput);
  o = {};
  o.quadrature_level = 0;
  EXPECT_THROW({ (void)view_criterion(good, o); }, InvalidInput);

  AdaptiveModel am(sphere_model(), base(), view_criterion(good, {}));
  am.adapt();
  const std::size_t faces = am.mesh().n_faces();
  EXPECT_THROW({ am.set_view(bad([](ViewCamera& c) { c.focal = 0; })); }, InvalidInput);
  EXPECT_THROW({ am.set_view(bad([nan](ViewCamera& c) { c.translation.z() = nan; })); }, InvalidInput);
  EXPECT_EQ(am.mesh().n_faces(), faces) << "a rejected camera changes nothing";
  EXPECT_THROW({ am.set_budget(am.adaptive_mesh().base_faces() - 1); }, InvalidInput);
  EXPECT_NO_THROW({ am.set_budget(am.adaptive_mesh().base_faces()); });
  EXPECT_NO_THROW({ am.set_budget(0); });
  AdaptiveModel other(sphere_model(), base(), uniform_criterion(2));
  EXPECT_THROW({ (void)other.set_view(good); }, InvalidInput) << "uniform does not depend on the view";
  EXPECT_THROW({ (void)combined_criterion({}); }, InvalidInput);
}

TEST(View, TheVisionCameraConvertsWithTheSameProjection) {
  vision::Camera c;
  c.focal = 500;
  c.cx = 320;
  c.cy = 240;
  c.width = 640;
  c.height = 480;
  vision::Pose pose;
  pose.rotation = Eigen::AngleAxisd(0.3, Vec3(0.2, 1, 0.1).normalized()).toRotationMatrix();
  pose.translation = Vec3(1, -2, -40);
  const ViewCamera v = vision::to_view_camera(c, pose);
  EXPECT_NO_THROW(check_view_camera(v));
  for (const Vec3& p : {Vec3(0, 0, 0), Vec3(3, 4, 5), Vec3(-7, 2, 1)})
    EXPECT_LT((vision::project(c, pose, p) - v.pixel(v.to_camera(p))).norm(), 1e-9);
}

}  // namespace
}  // namespace adm
