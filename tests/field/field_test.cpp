#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>

#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/field/mesh_field.h"
#include "adm/field/vector_field.h"
#include "adm/io/mesh_io.h"
#include "support/shapes.h"

namespace adm {
namespace {

Vec3 smooth(const Vec2& p) { return {std::sin(3 * p.x()) * std::cos(2 * p.y()), std::exp(p.x() - p.y()), p.x() * p.y()}; }

std::shared_ptr<const GridField> grid_of(Vec3 (*f)(const Vec2&), int n, Interpolation interp) {
  return GridField::bake(*analytic_field(f), n, n, interp);
}

double max_error(const VectorField& field, Vec3 (*f)(const Vec2&)) {
  double e = 0;
  for (int i = 0; i <= 60; ++i)
    for (int j = 0; j <= 60; ++j) {
      const Vec2 p(j / 60.0 * 0.997 + 0.001 * (i % 3), i / 60.0 * 0.999);
      e = std::max(e, (field.eval(p) - f(p)).cwiseAbs().maxCoeff());
    }
  return e;
}

TEST(Fields, ConstantAnalyticSumAndScale) {
  const auto c = constant_field(Vec3(1, 2, 3));
  const auto a = analytic_field([](const Vec2& p) { return Vec3(p.x(), p.y(), 0); });
  const auto s = sum_field({c, scaled_field(a, 2)});
  EXPECT_EQ(s->eval(Vec2(0.25, 0.5)), Vec3(1.5, 3, 3));
  EXPECT_EQ(c->kind(), "constant");
  EXPECT_THROW((void)c->eval(Vec2(std::nan(""), 0)), InvalidInput);
  EXPECT_THROW((void)constant_field(Vec3(1, INFINITY, 0)), InvalidInput);
  const auto bad = analytic_field([](const Vec2& p) { return Vec3(p.x() > 0.25 ? INFINITY : 0.0, 0, 0); }, "bad");
  EXPECT_THROW((void)bad->eval(Vec2(0.5, 0.5)), InvalidInput);
  EXPECT_THROW((void)sum_field({}), InvalidInput);
}

TEST(GridField, ReproducesItsSamplesAndLowDegreePolynomials) {
  const auto bilinear = [](const Vec2& p) { return Vec3(1 + 2 * p.x() - p.y() + 3 * p.x() * p.y(), p.x(), -p.y()); };
  const auto quadratic = [](const Vec2& p) {
    return Vec3(p.x() * p.x() - 2 * p.y() * p.y() + p.x() * p.y(), 3 * p.x() * p.x() * p.y() * p.y(), 1.0);
  };
  const auto g1 = GridField::bake(*analytic_field(bilinear), 5, 7, Interpolation::kBilinear);
  const auto g3 = GridField::bake(*analytic_field(quadratic), 6, 5, Interpolation::kBicubic);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 7; ++j) EXPECT_EQ(g1->eval(Vec2(j / 6.0, i / 4.0)), g1->sample(i, j));
  for (int k = 0; k < 200; ++k) {
    const Vec2 p((k % 20) / 19.0, (k / 20) / 9.0);
    EXPECT_LT((g1->eval(p) - bilinear(p)).norm(), 1e-12) << p.transpose();
    // Catmull-Rom with quadratic extrapolation reproduces polynomials of degree <= 2 per axis.
    EXPECT_LT((g3->eval(p) - quadratic(p)).norm(), 1e-12) << p.transpose();
  }
  // Clamped outside the unit square.
  EXPECT_EQ(g1->eval(Vec2(-1, 2)), g1->eval(Vec2(0, 1)));
}

TEST(GridField, ConvergesAtTheTheoreticalOrders) {
  // The slope of log(error) against log(spacing), fitted over five grid sizes.
  for (const auto interp : {Interpolation::kBilinear, Interpolation::kBicubic}) {
    const double expected = interp == Interpolation::kBilinear ? 2 : 3;
    std::vector<double> x, y;
    for (int n : {9, 17, 33, 65, 129}) {
      x.push_back(std::log(1.0 / (n - 1)));
      y.push_back(std::log(max_error(*grid_of(smooth, n, interp), smooth)));
    }
    const double mx = std::accumulate(x.begin(), x.end(), 0.0) / double(x.size());
    const double my = std::accumulate(y.begin(), y.end(), 0.0) / double(y.size());
    double sxy = 0, sxx = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      sxy += (x[i] - mx) * (y[i] - my);
      sxx += (x[i] - mx) * (x[i] - mx);
    }
    EXPECT_NEAR(sxy / sxx, expected, 0.25) << (interp == Interpolation::kBilinear ? "bilinear" : "bicubic");
  }
}

TEST(GridField, TheMaskStopsEvaluationWhereThereIsNoData) {
  std::vector<Vec3> s(9 * 9, Vec3::Ones());
  std::vector<std::uint8_t> mask(s.size(), 1);
  mask[4 * 9 + 4] = 0;  // the centre sample
  s[4 * 9 + 4] = Vec3::Constant(std::nan(""));  // masked samples may hold anything
  for (const auto interp : {Interpolation::kBilinear, Interpolation::kBicubic}) {
    const GridField g(9, 9, s, interp, mask);
    EXPECT_FALSE(g.is_valid(Vec2(0.5, 0.5)));
    EXPECT_THROW((void)g.eval(Vec2(0.49, 0.51)), InvalidInput);
    EXPECT_TRUE(g.is_valid(Vec2(0.05, 0.05)));
    EXPECT_LT((g.eval(Vec2(0.05, 0.95)) - Vec3::Ones()).norm(), 1e-14);
  }
  EXPECT_THROW(GridField(9, 9, s, Interpolation::kBicubic), InvalidInput);  // NaN sample, no mask
  EXPECT_THROW(GridField(1, 9, std::vector<Vec3>(9), Interpolation::kBicubic), InvalidInput);
  EXPECT_THROW(GridField(3, 3, std::vector<Vec3>(8), Interpolation::kBicubic), InvalidInput);
}

struct TriangleList {
  std::vector<Vec2> uv;
  std::vector<std::array<std::uint32_t, 3>> tris;
  std::vector<Vec3> values;
};

TriangleList from_mesh(const Mesh& m) {
  TriangleList t;
  const auto uv = *m.find_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : m.vertices()) {
    t.uv.push_back(uv[v]);
    t.values.push_back(m.point(v));
  }
  for (Face f : m.faces()) {
    const auto vs = m.vertices(f);
    t.tris.push_back({vs[0].idx(), vs[1].idx(), vs[2].idx()});
  }
  return t;
}

TEST(MeshUVField, ReproducesTheFaceExactlyAtItsVertices) {
  const Mesh face = io::read_mesh(std::string(ADM_DATA_DIR) + "/face/canonical_face_468.obj");
  const TriangleList t = from_mesh(face);
  const MeshUVField field(t.uv, t.tris, t.values);
  for (std::size_t v = 0; v < t.uv.size(); ++v) ASSERT_EQ(field.eval(t.uv[v]), t.values[v]) << "vertex " << v;
  // Resolution independence: one point alone or in any batch gives the same value.
  std::vector<Vec2> batch;
  std::mt19937 rng(3);
  for (int i = 0; i < 500; ++i) {
    const std::size_t f = rng() % t.tris.size();
    const double a = double(rng() % 1000) / 1000.0, b = double(rng() % 1000) / 1000.0 * (1 - a);
    const auto& tr = t.tris[f];
    batch.push_back((1 - a - b) * t.uv[tr[0]] + a * t.uv[tr[1]] + b * t.uv[tr[2]]);
  }
  std::vector<Vec3> out(batch.size());
  field.eval_batch(batch, out);
  for (std::size_t i = 0; i < batch.size(); ++i) EXPECT_EQ(out[i], field.eval(batch[i]));
  EXPECT_THROW((void)field.eval(Vec2(0.001, 0.001)), InvalidInput);  // outside the face's coverage
}

TEST(MeshUVField, InterpolatesLinearlyAndHandlesTheOutsideByPolicy) {
  Mesh g = test::grid(4, 3);
  TriangleList t = from_mesh(g);
  for (std::size_t v = 0; v < t.uv.size(); ++v) t.values[v] = Vec3(2 * t.uv[v].x() - t.uv[v].y(), 1, t.uv[v].y());
  const MeshUVField f(t.uv, t.tris, t.values);
  for (int k = 0; k < 100; ++k) {
    const Vec2 p((k % 10) / 9.0, (k / 10) / 9.0);
    EXPECT_LT((f.eval(p) - Vec3(2 * p.x() - p.y(), 1, p.y())).norm(), 1e-14);
  }
  EXPECT_THROW((void)f.eval(Vec2(1.01, 0.5)), InvalidInput);
  MeshFieldOptions near;
  near.outside = MeshFieldOptions::Outside::kNearest;
  near.margin = 0.05;
  const MeshUVField n(t.uv, t.tris, t.values, near);
  EXPECT_LT((n.eval(Vec2(1.03, 0.5)) - Vec3(2 - 0.5, 1, 0.5)).norm(), 1e-12);
  EXPECT_THROW((void)n.eval(Vec2(1.2, 0.5)), InvalidInput);
  auto flipped = t;
  std::swap(flipped.tris[0][1], flipped.tris[0][2]);
  EXPECT_THROW(MeshUVField(flipped.uv, flipped.tris, flipped.values), InvalidInput);
  auto out_of_range = t;
  out_of_range.tris[2][0] = 999;
  EXPECT_THROW(MeshUVField(out_of_range.uv, out_of_range.tris, out_of_range.values), InvalidInput);
}

TEST(MeshUVField, BakesIntoAGridFieldWithAMaskOutsideTheCoverage) {
  const Mesh face = io::read_mesh(std::string(ADM_DATA_DIR) + "/face/canonical_face_468.obj");
  const TriangleList t = from_mesh(face);
  const MeshUVField field(t.uv, t.tris, t.values);
  const auto img = GridField::bake(field, 64, 64, Interpolation::kBilinear);
  EXPECT_FALSE(img->mask().empty());
  EXPECT_FALSE(img->sample_valid(0, 0));  // a corner of the unit square is outside the face
  EXPECT_TRUE(img->sample_valid(32, 32));
  EXPECT_LT((img->eval(Vec2(0.5, 0.5)) - field.eval(Vec2(0.5, 0.5))).norm(), 0.5);  // cm, coarse image
}

TEST(FalloffField, WeightsAreOneInsideZeroOutsideAndMonotoneBetween) {
  const FalloffRegion square{FalloffRegion::Kind::kPolygon, {{0.4, 0.4}, {0.6, 0.4}, {0.6, 0.6}, {0.4, 0.6}}};
  const FalloffRegion line{FalloffRegion::Kind::kPolyline, {{0.2, 0.2}, {0.8, 0.3}}};
  const FalloffRegion points{FalloffRegion::Kind::kPoints, {{0.5, 0.5}, {0.1, 0.9}}};
  for (const FalloffRegion& r : {square, line, points}) {
    const FalloffField f(r, 0.15, Vec3(0, 0, 2));
    EXPECT_EQ(f.weight(r.points[0]), 1.0);
    std::mt19937 rng(1);
    for (int k = 0; k < 200; ++k) {
      // Along a ray away from a region point, the weight never increases.
      const double ang = double(rng() % 6283) / 1000.0;
      const Vec2 dir(std::cos(ang), std::sin(ang));
      double prev = 2;
      for (int s = 0; s <= 60; ++s) {
        const Vec2 p = r.points[0] + (s / 200.0) * dir;
        const double w = f.weight(p);
        EXPECT_GE(w, 0);
        EXPECT_LE(w, 1);
        if (f.distance(p) >= 0.15) {
          EXPECT_EQ(w, 0.0);
          EXPECT_EQ(f.eval(p), Vec3::Zero());
        }
        if (r.kind != FalloffRegion::Kind::kPolyline) {
          EXPECT_LE(w, prev + 1e-15);
        }
        prev = w;
      }
    }
  }
  EXPECT_EQ(FalloffField(square, 0.1, Vec3(1, 0, 0)).weight(Vec2(0.5, 0.5)), 1.0);  // inside the polygon
  // The profile is C1 at both ends (its derivative vanishes there) and symmetric about 1/2.
  const double h = 1e-4;
  EXPECT_NEAR((falloff_profile(h) - falloff_profile(0)) / h, 0, 1e-6);
  EXPECT_NEAR((falloff_profile(1) - falloff_profile(1 - h)) / h, 0, 1e-6);
  EXPECT_NEAR(falloff_profile(0.3) + falloff_profile(0.7), 1, 1e-15);
  EXPECT_THROW(FalloffField(FalloffRegion{FalloffRegion::Kind::kPolygon, {{0, 0}, {1, 0}}}, 0.1, Vec3::Zero()), InvalidInput);
  EXPECT_THROW(FalloffField(points, 0, Vec3::Zero()), InvalidInput);
  // A direction field.
  const FalloffField g(points, 0.2, analytic_field([](const Vec2& p) { return Vec3(p.x(), 0, 0); }));
  EXPECT_EQ(g.eval(Vec2(0.5, 0.5)), Vec3(0.5, 0, 0));
}

TEST(FalloffField, ScaleMeasuresDistancesPerAxis) {
  const FalloffRegion point{FalloffRegion::Kind::kPoints, {{0.5, 0.5}}};
  const FalloffField f(point, 3.0, Vec3(0, 1, 0), FalloffOptions{Vec2(15.8, 20.8), {}});
  // 1.2 units away along u and along v, in the scaled metric.
  EXPECT_NEAR(f.distance(Vec2(0.5 + 1.2 / 15.8, 0.5)), 1.2, 1e-12);
  EXPECT_NEAR(f.distance(Vec2(0.5, 0.5 - 1.2 / 20.8)), 1.2, 1e-12);
  EXPECT_NEAR(f.weight(Vec2(0.5 + 1.2 / 15.8, 0.5)), falloff_profile(0.4), 1e-12);
  EXPECT_EQ(f.weight(Vec2(0.5, 0.5 + 3.0 / 20.8 + 1e-9)), 0.0);
  EXPECT_THROW(FalloffField(point, 1, Vec3::Zero(), FalloffOptions{Vec2(0, 1), {}}), InvalidInput);
  EXPECT_THROW(FalloffField(point, 1, Vec3::Zero(), FalloffOptions{Vec2(1, std::nan("")), {}}), InvalidInput);
}

TEST(FalloffField, TheWeightIsTheProfileOfTheDistanceEverywhere) {
  // weight() skips the distance where it cannot matter (outside the support box, or straight
  // farther than the radius); it must still equal profile(distance / radius) bit for bit.
  const FalloffRegion lip{FalloffRegion::Kind::kPolyline, {{0.35, 0.42}, {0.5, 0.40}, {0.65, 0.42}}};
  const FalloffRegion jaw{FalloffRegion::Kind::kPolygon, {{0.3, 0.1}, {0.7, 0.1}, {0.65, 0.38}, {0.35, 0.38}}};
  const FalloffOptions opts{Vec2(15.8, 20.8), {{{0.3, 0.39}, {0.5, 0.395}, {0.7, 0.39}}}};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coord(-0.2, 1.2);
  for (const auto& region : {lip, jaw})
    for (const double radius : {0.5, 2.0, 6.0}) {
      const FalloffField f(region, radius, Vec3(0, 1, 0), opts);
      std::size_t inside = 0;
      for (int k = 0; k < 20000; ++k) {
        const Vec2 p(coord(rng), coord(rng));
        const double w = f.weight(p);
        ASSERT_EQ(w, falloff_profile(f.distance(p) / radius)) << p.transpose();
        inside += w > 0;
      }
      EXPECT_GT(inside, 100u);  // the support was sampled, not only its outside
    }
}

TEST(FalloffField, BarriersMakePathsGoAroundTheirEnds) {
  // The region: a square below the wall y = 0.5 (x in [0.3, 0.7]); a point just above the wall
  // reaches it around one of the wall's ends.
  const FalloffRegion below{FalloffRegion::Kind::kPolygon, {{0.4, 0.3}, {0.6, 0.3}, {0.6, 0.49}, {0.4, 0.49}}};
  const std::vector<Vec2> wall{{0.3, 0.5}, {0.5, 0.5}, {0.7, 0.5}};
  const FalloffField f(below, 0.5, Vec3(0, -1, 0), FalloffOptions{Vec2(1, 1), {wall}});
  const FalloffField open(below, 0.5, Vec3(0, -1, 0));
  // Below the wall, or beside it, nothing changes.
  for (const Vec2& p : {Vec2(0.5, 0.4), Vec2(0.5, 0.45), Vec2(0.9, 0.5), Vec2(0.2, 0.45), Vec2(0.5, 0.1)})
    EXPECT_EQ(f.distance(p), open.distance(p)) << p.transpose();
  // Above the wall: around the nearer end, then straight to the region.
  const Vec2 p(0.45, 0.51);
  const Vec2 e(0.3, 0.5), q(0.4, 0.49);
  EXPECT_NEAR(f.distance(p), (p - e).norm() + (e - q).norm(), 1e-12);
  EXPECT_NEAR(open.distance(p), 0.02, 1e-12);
  EXPECT_LT(f.weight(p), open.weight(p));
  // Symmetric wall, symmetric region: the mirror point sees the mirror end.
  EXPECT_NEAR(f.distance(Vec2(0.55, 0.51)), f.distance(p), 1e-12);
  // Going around an end is continuous: just inside and just past the end, the same distance.
  const Vec2 in(0.3 + 1e-9, 0.6), out(0.3 - 1e-9, 0.6);
  EXPECT_NEAR(f.distance(in), f.distance(out), 1e-8);
  // Errors name the barrier.
  try {
    (void)FalloffField(below, 0.5, Vec3::Zero(), FalloffOptions{Vec2(1, 1), {wall, {{0.1, 0.1}}}});
    FAIL() << "a one-point barrier was accepted";
  } catch (const InvalidInput& err) {
    EXPECT_NE(std::string(err.what()).find("barrier 1"), std::string::npos) << err.what();
  }
}

TEST(FalloffField, APolylineBarrierHasNoGapAtItsJoints) {
  // The wall of BarriersMakePathsGoAroundTheirEnds, two segments meeting at (0.5, 0.5), right
  // above the middle of the region's flat top: the points straight above the joint, whose way
  // to the region goes through it, are walled off like their neighbours.
  const FalloffRegion below{FalloffRegion::Kind::kPolygon, {{0.4, 0.3}, {0.6, 0.3}, {0.6, 0.49}, {0.4, 0.49}}};
  const std::vector<Vec2> wall{{0.3, 0.5}, {0.5, 0.5}, {0.7, 0.5}};
  const FalloffField f(below, 0.5, Vec3(0, -1, 0), FalloffOptions{Vec2(1, 1), {wall}});
  for (const double y : {0.51, 0.55, 0.7}) {
    const Vec2 p(0.5, y);
    // Around an end: at least the way to the nearer end and from it to the region.
    const double around = (p - Vec2(0.3, 0.5)).norm() + (Vec2(0.3, 0.5) - Vec2(0.4, 0.49)).norm();
    EXPECT_NEAR(f.distance(p), around, 1e-12) << p.transpose();
    EXPECT_NEAR(f.distance(p), f.distance(Vec2(0.5 + 1e-9, y)), 1e-8) << p.transpose();
  }
  // The same with a wall that bends at the joint (a path crossing it there is walled off), and
  // one that only touches the path at its joint (a V opening away from it: not walled off).
  const FalloffRegion point{FalloffRegion::Kind::kPoints, {{0.8, 0.5}}};
  const FalloffField bent(point, 1, Vec3(1, 0, 0), FalloffOptions{Vec2(1, 1), {{{0.45, 0.3}, {0.5, 0.5}, {0.6, 0.6}}}});
  const FalloffField touching(point, 1, Vec3(1, 0, 0),
                              FalloffOptions{Vec2(1, 1), {{{0.4, 0.6}, {0.5, 0.5}, {0.6, 0.6}}}});
  const Vec2 p(0.2, 0.5);  // its straight way to (0.8, 0.5) goes through (0.5, 0.5)
  EXPECT_GT(bent.distance(p), 0.6 + 1e-3);
  EXPECT_NEAR(touching.distance(p), 0.6, 1e-12);
}

}  // namespace
}  // namespace adm
