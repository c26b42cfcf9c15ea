// Batched evaluation (VectorField::eval_batch, Model::eval_batch): the same values as one
// point at a time. The stated bound is zero — bit-identical — since the batch performs eval()'s
// operations in eval()'s order with no fused multiply-adds; any kernel that reorders or drops
// a term (e.g. a wrong stencil row, a wrong weight, a support box too small) fails these.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <span>
#include <vector>

#include "adm/core/error.h"
#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/field/model.h"
#include "adm/field/sampled_model.h"
#include "support/small_batches.h"

namespace adm {
namespace {

std::vector<Vec3> random_samples(int h, int w, std::mt19937& rng) {
  std::uniform_real_distribution<double> d(-2, 2);
  std::vector<Vec3> s(static_cast<std::size_t>(h * w));
  for (Vec3& p : s) p = Vec3(d(rng), d(rng), d(rng));
  return s;
}

/// Points all over the square, on its edges and corners, on the grid's nodes and outside.
std::vector<Vec2> points(std::mt19937& rng, int h, int w, std::size_t n) {
  std::uniform_real_distribution<double> d(-0.1, 1.1);
  std::vector<Vec2> uv;
  for (std::size_t i = 0; i < n; ++i) uv.emplace_back(d(rng), d(rng));
  for (double x : {0.0, 1.0, 0.5})
    for (double y : {0.0, 1.0, 0.5}) uv.emplace_back(x, y);
  for (int i = 0; i < h; i += 3)
    for (int j = 0; j < w; j += 2) uv.emplace_back(double(j) / (w - 1), double(i) / (h - 1));
  return uv;
}

TEST(BatchEval, GridFieldBatchIsEvalBitForBit) {
  std::mt19937 rng(7);
  for (const auto interp : {Interpolation::kBicubic, Interpolation::kBilinear})
    for (const auto& [h, w] : {std::pair{2, 2}, std::pair{3, 5}, std::pair{17, 23}}) {
      const GridField g(h, w, random_samples(h, w, rng), interp);
      const std::vector<Vec2> uv = points(rng, h, w, 500);
      std::vector<Vec3> out(uv.size());
      g.eval_batch(uv, out);
      for (std::size_t i = 0; i < uv.size(); ++i) ASSERT_TRUE(test::same_bits(out[i], g.eval(uv[i]))) << h << "x" << w << " at " << uv[i].transpose();
    }
}

TEST(BatchEval, GridFieldBatchReproducesTheSamplesAtTheNodes) {
  // The grid's contract, checked through the batch path independently of eval().
  std::mt19937 rng(3);
  const int h = 12, w = 9;
  const GridField g(h, w, random_samples(h, w, rng));
  std::vector<Vec2> uv;
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j) uv.emplace_back(double(j) / (w - 1), double(i) / (h - 1));
  std::vector<Vec3> out(uv.size());
  g.eval_batch(uv, out);
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j) {
      const Vec3& v = out[static_cast<std::size_t>(i * w + j)];
      EXPECT_LT((v - g.sample(i, j)).norm(), 1e-14 * (1 + g.sample(i, j).norm())) << i << ", " << j;
    }
}

TEST(BatchEval, GridFieldBatchThrowsWhereEvalThrows) {
  std::mt19937 rng(5);
  const int h = 10, w = 10;
  std::vector<std::uint8_t> mask(100, 1);
  mask[55] = 0;
  const GridField g(h, w, random_samples(h, w, rng), Interpolation::kBicubic, mask);
  std::vector<Vec2> ok{{0.1, 0.1}, {0.9, 0.15}};
  std::vector<Vec3> out(ok.size());
  g.eval_batch(ok, out);
  for (std::size_t i = 0; i < ok.size(); ++i) EXPECT_TRUE(test::same_bits(out[i], g.eval(ok[i])));
  std::vector<Vec2> bad{{0.1, 0.1}, {5.0 / 9, 5.0 / 9}};
  EXPECT_THROW(g.eval_batch(bad, out), InvalidInput);
  bad[1] = Vec2(std::numeric_limits<double>::quiet_NaN(), 0.5);
  EXPECT_THROW(g.eval_batch(bad, out), InvalidInput);
}

TEST(BatchEval, MaskedGridBatchesOfEverySizeAreEvalBitForBitAndThrowAtABadPoint) {
  // The AVX2 batch takes the points four at a time (their cells and weights in the lanes of a
  // vector) and the last size % 4 one by one, each either by its stencil or by eval(): every
  // size from 1 to 13 at several offsets, points inside, on the border and beside the mask's
  // holes, and a bad point (a masked stencil, a NaN, an infinity) at every place in the batch.
  std::mt19937 rng(11);
  constexpr int h = 14, w = 12;
  const auto at = [](int i, int j) { return static_cast<std::size_t>(i * w + j); };
  std::vector<Vec3> s = random_samples(h, w, rng);
  std::vector<std::uint8_t> mask(s.size(), 1);
  mask[at(5, 4)] = mask[at(9, 8)] = mask[at(0, 11)] = 0;
  s[at(5, 4)] = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());  // masked samples may hold anything
  const GridField g(h, w, s, Interpolation::kBicubic, mask);
  std::vector<Vec2> good;
  for (const Vec2& p : points(rng, h, w, 600))
    if (g.is_valid(p)) good.push_back(p);
  ASSERT_GT(good.size(), 400U);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const std::vector<Vec2> bad{{4.0 / (w - 1), 5.0 / (h - 1)}, {nan, 0.5}, {0.5, nan}, {inf, 0.5}, {0.5, -inf}};
  for (const Vec2& p : bad) ASSERT_FALSE(g.is_valid(p));
  for (std::size_t n = 1; n <= 13; ++n)
    for (std::size_t offset = 0; offset + n <= good.size(); offset += 37) {
      std::vector<Vec2> uv(good.begin() + static_cast<std::ptrdiff_t>(offset),
                           good.begin() + static_cast<std::ptrdiff_t>(offset + n));
      std::vector<Vec3> out(n);
      g.eval_batch(uv, out);
      for (std::size_t k = 0; k < n; ++k) ASSERT_TRUE(test::same_bits(out[k], g.eval(uv[k]))) << "point " << k << " of " << n;
      if (offset % 3 != 0) continue;
      for (std::size_t k = 0; k < n; ++k)
        for (const Vec2& p : bad) {
          std::vector<Vec2> with_bad = uv;
          with_bad[k] = p;
          EXPECT_THROW(g.eval_batch(with_bad, out), InvalidInput) << "point " << k << " of " << n << " at " << p.transpose();
        }
    }
  const std::span<const Vec2> uv(good.data(), good.size() - good.size() % 4 - 1);  // 3 past a multiple of 4
  std::vector<Vec3> out(uv.size());
  g.eval_batch(uv, out);
  for (std::size_t k = 0; k < uv.size(); ++k) ASSERT_TRUE(test::same_bits(out[k], g.eval(uv[k]))) << "point " << k << " of " << uv.size();
}

TEST(BatchEval, BoundsOfIsTheBoundingBoxAndNamesANonFinitePoint) {
  const std::vector<Vec2> uv{{0.3, 0.9}, {-0.0, 0.2}, {0.7, -1.5}, {0.1, 0.4}};
  const UVBounds b = bounds_of(uv);
  EXPECT_EQ(b.lo, Vec2(-0.0, -1.5));
  EXPECT_EQ(b.hi, Vec2(0.7, 0.9));
  for (const Vec2& p : uv) EXPECT_TRUE((p.array() >= b.lo.array()).all() && (p.array() <= b.hi.array()).all());
  std::vector<Vec2> bad = uv;
  bad[2].y() = std::numeric_limits<double>::quiet_NaN();
  try {
    (void)bounds_of(bad);
    ADD_FAILURE() << "no throw";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("point 2 "), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)bounds_of(std::span<const Vec2>()), InvalidInput);
}

std::shared_ptr<const FalloffField> jaw_like() {
  // A polygon with a barrier and a per-axis metric: every path of weight().
  const FalloffRegion region{FalloffRegion::Kind::kPolygon, {{0.4, 0.2}, {0.6, 0.2}, {0.55, 0.35}, {0.45, 0.35}}};
  return std::make_shared<FalloffField>(region, 0.15, Vec3(0.3, -1, 0.2),
                                        FalloffOptions{Vec2(1.5, 2.0), {{{0.35, 0.4}, {0.5, 0.38}, {0.65, 0.4}}}});
}

TEST(BatchEval, FalloffBatchIsEvalBitForBitAndZeroOutsideItsSupport) {
  const auto field = jaw_like();
  const FalloffField& f = *field;
  std::mt19937 rng(11);
  // Batches inside, straddling and outside the support box, its own edges and its corners.
  const Vec2 lo = f.support_lo(), hi = f.support_hi();
  for (const auto& [a, b] : {std::pair{Vec2(0, 0), Vec2(1, 1)}, std::pair{lo, hi}, std::pair{Vec2(0.8, 0.8), Vec2(1, 1)},
                             std::pair{Vec2(0, 0), Vec2(lo.x(), 1)}, std::pair{Vec2(hi.x(), 0), Vec2(1, 1)},
                             // inside the box, beyond the radius (its corners): the distance bound
                             std::pair{lo, Vec2(lo + Vec2(0.01, 0.01))}, std::pair{Vec2(hi - Vec2(0.01, 0.01)), hi}}) {
    std::vector<Vec2> uv;
    for (int i = 0; i < 300; ++i) {
      std::uniform_real_distribution<double> x(a.x(), b.x()), y(a.y(), b.y());
      uv.emplace_back(x(rng), y(rng));
    }
    uv.push_back(a);
    uv.push_back(b);
    std::vector<Vec3> out(uv.size());
    f.eval_batch(uv, out);
    for (std::size_t i = 0; i < uv.size(); ++i) ASSERT_TRUE(test::same_bits(out[i], f.eval(uv[i]))) << uv[i].transpose();
  }
  // The support box's contract: zero outside it, by eval() itself.
  for (int i = 0; i < 2000; ++i) {
    std::uniform_real_distribution<double> d(-0.2, 1.2);
    const Vec2 p(d(rng), d(rng));
    if (p.x() <= lo.x() || p.y() <= lo.y() || p.x() >= hi.x() || p.y() >= hi.y()) {
      ASSERT_EQ(f.eval(p), Vec3::Zero());
    }
  }
  std::vector<Vec2> bad{{0.5, 0.3}, {std::numeric_limits<double>::infinity(), 0.2}};
  std::vector<Vec3> out(2);
  EXPECT_THROW(f.eval_batch(bad, out), InvalidInput);
}

TEST(BatchEval, FalloffSmallBatchesAreEvalBitForBitOnEveryRegionKind) {
  // The batch culls the region's elements, the polygon's edges and the walls that cannot
  // matter in the batch's box (falloff_field.cpp): small batches everywhere, and batches on
  // the geometry itself, where culling is most delicate.
  const auto jaw = jaw_like();
  std::vector<Vec2> features = jaw->region().points;
  for (const auto& wall : jaw->options().barriers) features.insert(features.end(), wall.begin(), wall.end());
  test::expect_small_batches_match(*jaw, 21, 4000, features);
  // A polyline (a brow), in a stretched metric, with a wall across it.
  const FalloffRegion brow{FalloffRegion::Kind::kPolyline, {{0.2, 0.7}, {0.35, 0.78}, {0.5, 0.8}, {0.65, 0.78}, {0.8, 0.7}}};
  const FalloffField polyline(brow, 0.12, Vec3(0, 1, 0.2), FalloffOptions{Vec2(1, 1.3), {{{0.5, 0.6}, {0.5, 0.95}}}});
  features = brow.points;
  features.push_back({0.5, 0.6});
  features.push_back({0.5, 0.95});
  test::expect_small_batches_match(polyline, 22, 4000, features);
  // Points; and a concave polygon (an L) with a direction field and no wall.
  const FalloffRegion dots{FalloffRegion::Kind::kPoints, {{0.3, 0.3}, {0.7, 0.35}, {0.5, 0.5}}};
  const FalloffField points(dots, 0.2, Vec3(0.1, 0.2, 0.3));
  test::expect_small_batches_match(points, 23, 3000, dots.points);
  // A radius so small that d / radius overflows everywhere but on the points: the same values
  // (the four-lane loop computes the profile of lanes that eval() returns early for, from
  // min(d, radius), so that they raise no overflow under a caller's floating-point traps).
  const FalloffField needle(dots, 1e-300, Vec3(1, 0, 0));
  test::expect_small_batches_match(needle, 25, 200, dots.points);
  const FalloffRegion ell{FalloffRegion::Kind::kPolygon, {{0.2, 0.2}, {0.8, 0.2}, {0.8, 0.4}, {0.4, 0.4}, {0.4, 0.8}, {0.2, 0.8}}};
  const FalloffField concave(ell, 0.1, std::make_shared<ConstantField>(Vec3(1, -2, 0.5)), FalloffOptions{Vec2(2, 1), {}});
  test::expect_small_batches_match(concave, 24, 4000, ell.points);
}

/// A face-like model: a bicubic rest grid, local muscles (falloffs), a linear combination, a
/// jaw (weighted rotation) and a head pose.
Model face_like(std::mt19937& rng) {
  Model m;
  const int h = 33, w = 29;
  std::vector<Vec3> rest(static_cast<std::size_t>(h * w));
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j) {
      const double u = double(j) / (w - 1), v = double(i) / (h - 1);
      rest[static_cast<std::size_t>(i * w + j)] = Vec3(u, v, 0.2 * std::sin(3 * u) * std::cos(2 * v));
    }
  auto n = m.add_constant(std::make_shared<GridField>(h, w, std::move(rest)));
  const auto muscle = [](Vec2 c, double r, Vec3 d) {
    return std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {c}}, r, d);
  };
  n = m.add_vector(n, m.add_parameter({"a", 0, -1, 1, ""}), muscle({0.2, 0.7}, 0.15, {0, 0, 1}));
  n = m.add_vector(n, m.add_parameter({"b", 0, -1, 1, ""}), muscle({0.8, 0.7}, 0.15, {0, 1, 0}));
  n = m.add_linear_combination(n, {m.add_parameter({"c", 0, -1, 1, ""}), m.add_parameter({"d", 0, -1, 1, ""})},
                               {std::make_shared<GridField>(5, 7, random_samples(5, 7, rng)),
                                muscle({0.5, 0.9}, 0.1, {1, 0, 0})});
  n = m.add_weighted_rotation(n, m.add_parameter({"jaw", 0, 0, 1, ""}), jaw_like(),
                              Vec3(0.5, 0.5, -1), Vec3(1, 0, 0));
  std::array<std::size_t, 3> r{}, t{};
  for (std::size_t i = 0; i < 3; ++i) {
    r[i] = m.add_parameter({"r" + std::to_string(i), 0, -1, 1, ""});
    t[i] = m.add_parameter({"t" + std::to_string(i), 0, -1, 1, ""});
  }
  m.add_rigid_transform(n, r, t);
  return m;
}

TEST(BatchEval, ModelBatchIsEvalBitForBit) {
  std::mt19937 rng(13);
  const Model m = face_like(rng);
  std::uniform_real_distribution<double> d(0, 1), dq(-0.9, 0.9);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<double> q(m.parameters().size());
    for (std::size_t k = 0; k < q.size(); ++k) q[k] = m.parameters()[k].min == 0 ? std::abs(dq(rng)) : dq(rng);
    // Whole-square batches and small local ones (inside or outside a muscle's support).
    std::vector<std::vector<Vec2>> batches(3);
    for (int i = 0; i < 400; ++i) batches[0].emplace_back(d(rng), d(rng));
    for (int i = 0; i < 56; ++i) batches[1].emplace_back(0.2 + 0.05 * d(rng), 0.7 + 0.05 * d(rng));
    for (int i = 0; i < 28; ++i) batches[2].emplace_back(0.05 * d(rng), 0.05 * d(rng));
    for (const auto& uv : batches) {
      std::vector<Vec3> out(uv.size());
      m.eval_batch(q, uv, out);
      for (std::size_t i = 0; i < uv.size(); ++i) ASSERT_TRUE(test::same_bits(out[i], m.eval(q, uv[i]))) << uv[i].transpose();
    }
  }
  std::vector<Vec3> out(1);
  EXPECT_THROW(m.eval_batch(std::vector<double>(m.parameters().size(), 5.0), std::vector<Vec2>{{0.5, 0.5}}, out),
               InvalidInput);
}

TEST(BatchEval, ModelBatchKeepsTheSignOfZeroWhereAFalloffIsCulled) {
  // A falloff that culls a whole batch adds q_k (+0): -0 + (+0) is +0 when q_k >= 0, and
  // -0 + (-0) stays -0 when q_k < 0. The batch must give eval()'s bits, signs of zero too.
  // Two culled terms in a row, either sign each: only a +0 term turns the -0 into +0.
  for (const double qa : {0.5, 0.0, -0.5})
    for (const double qb : {0.25, -0.25}) {
      Model m;
      auto n = m.add_constant(constant_field(Vec3(-0.0, 1, -0.0)));
      const auto far = std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {{0.9, 0.9}}},
                                                      0.05, Vec3(1, 1, 1));
      n = m.add_vector(n, m.add_parameter({"a", 0, -1, 1, ""}), far);
      n = m.add_vector(n, m.add_parameter({"b", 0, -1, 1, ""}), far);
      std::vector<Vec2> uv;
      for (int i = 0; i < 40; ++i) uv.emplace_back(0.1 + 0.001 * i, 0.2);
      std::vector<Vec3> out(uv.size());
      const std::vector<double> q{qa, qb};
      m.eval_batch(q, uv, out);
      for (std::size_t i = 0; i < uv.size(); ++i) {
        ASSERT_TRUE(test::same_bits(out[i], m.eval(q, uv[i]))) << "q = " << qa << ", " << qb << ": " << out[i].transpose();
      }
      EXPECT_EQ(std::signbit(out[0].x()), qa < 0 && qb < 0) << qa << ", " << qb;
    }
}

TEST(BatchEval, ModelBatchOfABranchingModelIsEvalBitForBit) {
  // Nodes read twice and side branches no node reads (made, as eval() makes them, then
  // dropped): the batch's buffers are shared and reused, never overwritten while read.
  std::mt19937 rng(19);
  Model m;
  const auto n0 = m.add_constant(std::make_shared<GridField>(6, 8, random_samples(6, 8, rng)));
  const auto field = [&] { return std::make_shared<GridField>(5, 5, random_samples(5, 5, rng)); };
  const auto n1 = m.add_vector(n0, m.add_parameter({"a", 0.4, -1, 1, ""}), field());
  (void)m.add_vector(n1, m.add_parameter({"b", -0.3, -1, 1, ""}), field());  // read by none
  const auto n3 = m.add_weighted_rotation(n1, m.add_parameter({"c", 0.7, -1, 1, ""}), field(), Vec3(0.5, 0.5, 0),
                                          Vec3(0, 0, 1));
  (void)m.add_linear_combination(n0, {m.add_parameter({"d", 0.2, -1, 1, ""})}, {field()});  // n0's last reader
  std::array<std::size_t, 3> r{}, t{};
  for (std::size_t i = 0; i < 3; ++i) {
    r[i] = m.add_parameter({"r" + std::to_string(i), 0.1 * double(i + 1), -1, 1, ""});
    t[i] = m.add_parameter({"t" + std::to_string(i), -0.2, -1, 1, ""});
  }
  const auto out_node = m.add_rigid_transform(n3, r, t);
  (void)m.add_vector(out_node, m.add_parameter({"e", 0.5, -1, 1, ""}), field());  // after the output
  m.set_output(out_node);
  std::uniform_real_distribution<double> d(0, 1);
  std::vector<Vec2> uv;
  for (int i = 0; i < 150; ++i) uv.emplace_back(d(rng), d(rng));  // three chunks, the last one cut
  std::vector<Vec3> out(uv.size());
  const std::vector<double> q = m.defaults();
  m.eval_batch(q, uv, out);
  for (std::size_t i = 0; i < uv.size(); ++i) ASSERT_TRUE(test::same_bits(out[i], m.eval(q, uv[i]))) << uv[i].transpose();
  // A non-finite point in the second chunk is named by its index in the batch.
  uv[100].x() = std::numeric_limits<double>::infinity();
  try {
    m.eval_batch(q, uv, out);
    ADD_FAILURE() << "no throw";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("point 100 "), std::string::npos) << e.what();
  }
}

TEST(BatchEval, SampledModelBatchInsertIsPointByPointInsert) {
  std::mt19937 rng(17);
  const Model m = face_like(rng);
  std::uniform_real_distribution<double> d(0, 1);
  std::vector<Vec2> uv;
  for (int i = 0; i < 300; ++i) uv.emplace_back(d(rng), d(rng));
  SampledModel batch(m, uv, {1});
  SampledModel single(m, {1});
  for (std::size_t i = 0; i < uv.size(); ++i) single.insert(static_cast<SampledModel::Slot>(i), uv[i]);
  std::vector<double> q(m.parameters().size(), 0.3);
  std::vector<Vec3> a(uv.size()), b(uv.size());
  batch.eval(q, a);
  single.eval(q, b);
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace adm
