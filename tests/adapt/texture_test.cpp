// The texture-driven criterion (issue 17): the gradient-energy pyramid and its queries against
// the test's own brute-force sums (the specification of texture_criterion.h written out), and
// the criterion's promises checked on the meshes it makes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <string>

#include "adm/adapt/criteria.h"
#include "adm/adapt/texture_criterion.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_data.h"
#include "adm/field/vector_field.h"
#include "adm/render/image.h"
#include "support/restored_faces.h"
#include "support/shapes.h"

namespace adm {
namespace {

// ---- the specification, written out --------------------------------------------------------

/// A grey image: v[y w + x], row 0 at the top.
struct Gray {
  int w = 0, h = 0;
  std::vector<float> v;
  [[nodiscard]] double at(int x, int y) const {
    x = std::clamp(x, 0, w - 1);
    y = std::clamp(y, 0, h - 1);
    return v[std::size_t(y) * std::size_t(w) + std::size_t(x)];
  }
};

/// e = g_x² + g_y², central differences with the edge clamped.
std::vector<double> energy_of(const Gray& g) {
  std::vector<double> e(g.v.size());
  for (int y = 0; y < g.h; ++y)
    for (int x = 0; x < g.w; ++x) {
      const double gx = (g.at(x + 1, y) - g.at(x - 1, y)) / 2, gy = (g.at(x, y + 1) - g.at(x, y - 1)) / 2;
      e[std::size_t(y) * std::size_t(g.w) + std::size_t(x)] = gx * gx + gy * gy;
    }
  return e;
}

Gray noise(int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  Gray g{w, h, std::vector<float>(std::size_t(w) * std::size_t(h))};
  for (float& x : g.v) x = u(rng);
  return g;
}

/// Black with a white disc of radius r texels centred at (u,v) c.
Gray dot(int w, int h, const Vec2& c, double r) {
  Gray g{w, h, std::vector<float>(std::size_t(w) * std::size_t(h), 0.0f)};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Vec2 p(x + 0.5, y + 0.5), q(c.x() * w, (1 - c.y()) * h);
      if ((p - q).norm() <= r) g.v[std::size_t(y) * std::size_t(w) + std::size_t(x)] = 1;
    }
  return g;
}

std::shared_ptr<const TexturePyramid> pyramid_of(const Gray& g) {
  return std::make_shared<const TexturePyramid>(TexturePyramid::from_gray(g.v, g.w, g.h));
}

Vec2 to_texels(const Gray& g, const Vec2& uv) { return {uv.x() * g.w, (1 - uv.y()) * g.h}; }

/// Closed point-in-triangle by barycentric signs (ties have probability 0 for the random
/// triangles these tests use).
bool in_triangle(const std::array<Vec2, 3>& t, const Vec2& p) {
  auto cr = [](const Vec2& a, const Vec2& b, const Vec2& c) { return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x(); };
  const double d0 = cr(t[0], t[1], p), d1 = cr(t[1], t[2], p), d2 = cr(t[2], t[0], p);
  return (d0 >= 0 && d1 >= 0 && d2 >= 0) || (d0 <= 0 && d1 <= 0 && d2 <= 0);
}

double segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 d = b - a;
  const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * d)).norm();
}
/// Distance from p to the triangle's boundary, signed: negative inside.
double signed_distance(const std::array<Vec2, 3>& t, const Vec2& p) {
  const double d = std::min({segment_distance(p, t[0], t[1]), segment_distance(p, t[1], t[2]), segment_distance(p, t[2], t[0])});
  return in_triangle(t, p) ? -d : d;
}

/// Level-l texel sums of e over [i 2^l, min((i+1) 2^l, W)) x ..., centres at the clipped
/// blocks' middles, summed over the centres in the (texel-space) triangle t.
double brute_level_sum(const Gray& g, const std::vector<double>& e, int l, const std::array<Vec2, 3>& t) {
  const int s = 1 << l;
  double sum = 0;
  for (int j = 0; j * s < g.h; ++j)
    for (int i = 0; i * s < g.w; ++i) {
      const int x1 = std::min((i + 1) * s, g.w), y1 = std::min((j + 1) * s, g.h);
      const Vec2 c((i * s + x1) / 2.0, (j * s + y1) / 2.0);
      if (!in_triangle(t, c)) continue;
      for (int y = j * s; y < y1; ++y)
        for (int x = i * s; x < x1; ++x) sum += e[std::size_t(y) * std::size_t(g.w) + std::size_t(x)];
    }
  return sum;
}

std::array<Vec2, 3> random_triangle(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-0.1, 1.1), d(-1, 1);
  const Vec2 c(u(rng), u(rng));
  return {c + scale * Vec2(d(rng), d(rng)), c + scale * Vec2(d(rng), d(rng)), c + scale * Vec2(d(rng), d(rng))};
}

std::array<Vec2, 3> texel_triangle(const Gray& g, const std::array<Vec2, 3>& uv) {
  return {to_texels(g, uv[0]), to_texels(g, uv[1]), to_texels(g, uv[2])};
}

double texel_area(const std::array<Vec2, 3>& t) {
  return std::abs((t[1] - t[0]).x() * (t[2] - t[0]).y() - (t[1] - t[0]).y() * (t[2] - t[0]).x()) / 2;
}

// ---- the pyramid ---------------------------------------------------------------------------

TEST(Pyramid, EveryLevelHoldsTheBlockSumsAndTheSameTotal) {
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {1, 7}, {13, 5}, {64, 64}, {100, 37}, {257, 129}}) {
    const Gray g = noise(w, h, std::uint32_t(w * 1000 + h));
    const std::vector<double> e = energy_of(g);
    const double total = std::accumulate(e.begin(), e.end(), 0.0);
    const TexturePyramid p = TexturePyramid::from_gray(g.v, w, h);
    EXPECT_EQ(p.levels(), 1 + int(std::ceil(std::log2(double(std::max(w, h))))));
    EXPECT_EQ(p.level_width(p.levels() - 1), 1);
    EXPECT_EQ(p.level_height(p.levels() - 1), 1);
    for (int l = 0; l < p.levels(); ++l) {
      const int s = 1 << l;
      EXPECT_EQ(p.level_width(l), (w + s - 1) / s) << w << " x " << h << " level " << l;
      EXPECT_EQ(p.level_height(l), (h + s - 1) / s) << w << " x " << h << " level " << l;
      double sum = 0;
      for (int j = 0; j < p.level_height(l); ++j)
        for (int i = 0; i < p.level_width(l); ++i) {
          double block = 0;
          for (int y = j * s; y < std::min((j + 1) * s, h); ++y)
            for (int x = i * s; x < std::min((i + 1) * s, w); ++x) block += e[std::size_t(y * w + x)];
          ASSERT_NEAR(p.texel(l, i, j), block, 1e-6 * block + 1e-12) << w << " x " << h << " level " << l;
          sum += p.texel(l, i, j);
        }
      EXPECT_NEAR(sum, total, 1e-6 * total) << w << " x " << h << " level " << l;
    }
    EXPECT_NEAR(p.total(), total, 1e-6 * total);
    // Memory: floats, about 4/3 of the image's texels.
    EXPECT_LE(p.memory_bytes(), std::size_t(4 * (4.0 / 3 * w * h + 2 * (w + h) + p.levels())));
  }
}

TEST(Pyramid, IntensityIsRec709LumaOfTheRgb) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  const int w = 9, h = 6;
  std::vector<std::uint8_t> rgba(std::size_t(4 * w * h));
  for (auto& b : rgba) b = static_cast<std::uint8_t>(byte(rng));
  for (std::size_t i = 3; i < rgba.size(); i += 4) rgba[i] = 255;
  Gray g{w, h, std::vector<float>(std::size_t(w * h))};
  for (std::size_t i = 0; i < g.v.size(); ++i)
    g.v[i] = float((0.2126 * rgba[4 * i] + 0.7152 * rgba[4 * i + 1] + 0.0722 * rgba[4 * i + 2]) / 255);
  const std::vector<double> e = energy_of(g);
  const TexturePyramid p = TexturePyramid::from_rgba(rgba, w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_NEAR(p.texel(0, x, y), e[std::size_t(y * w + x)], 1e-6);
  // Alpha does not count, unless it is 0 (outside: below).
  for (std::size_t i = 3; i < rgba.size(); i += 4) rgba[i] = static_cast<std::uint8_t>(1 + byte(rng) % 255);
  EXPECT_NEAR(TexturePyramid::from_rgba(rgba, w, h).total(), p.total(), 1e-9);
}

TEST(Pyramid, ARampHasItsSlopeSquaredInsideAndAQuarterOfItAtTheBorder) {
  // I = g x: the central difference is g inside; at the clamped border columns it is g / 2.
  const int w = 40, h = 10;
  const double slope = 0.02;
  Gray g{w, h, std::vector<float>(std::size_t(w * h))};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g.v[std::size_t(y * w + x)] = float(slope * x);
  const TexturePyramid p = TexturePyramid::from_gray(g.v, w, h);
  for (int y = 0; y < h; ++y) {
    EXPECT_NEAR(p.texel(0, 0, y), slope * slope / 4, 1e-9);
    EXPECT_NEAR(p.texel(0, w - 1, y), slope * slope / 4, 1e-9);
    for (int x = 1; x + 1 < w; ++x) EXPECT_NEAR(p.texel(0, x, y), slope * slope, 1e-9);
  }
}

TEST(Pyramid, OutsideTexelsHaveNoEnergyAndAreNoNeighbours) {
  // Constant 0.6 inside, random outside: inside, every difference reads the texel itself where
  // the neighbour is outside, so the energy is 0 everywhere. The same for alpha 0.
  const int w = 20, h = 12;
  Gray g = noise(w, h, 9);
  std::vector<std::uint8_t> inside(std::size_t(w * h));
  std::vector<std::uint8_t> rgba(std::size_t(4 * w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = std::size_t(y * w + x);
      const bool in = (x - 9.5) * (x - 9.5) + (y - 5.5) * (y - 5.5) < 30;
      inside[i] = in ? 1 : 0;
      if (in) g.v[i] = 0.6f;
      const auto byte = static_cast<std::uint8_t>(g.v[i] * 255);
      rgba[4 * i] = rgba[4 * i + 1] = rgba[4 * i + 2] = byte;
      rgba[4 * i + 3] = in ? 255 : 0;
    }
  EXPECT_GT(TexturePyramid::from_gray(g.v, w, h).total(), 0.1) << "without the mask the outside counts";
  EXPECT_EQ(TexturePyramid::from_gray(g.v, w, h, inside).total(), 0);
  EXPECT_EQ(TexturePyramid::from_rgba(rgba, w, h).total(), 0) << "alpha 0 is outside";
  // A ramp inside: the texels next to the outside get the one-sided, halved difference, as at
  // the image's border.
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g.v[std::size_t(y * w + x)] = float(0.01 * x);
  std::fill(inside.begin(), inside.end(), std::uint8_t{1});
  for (int y = 0; y < h; ++y) inside[std::size_t(y * w + 10)] = 0;  // column 10 outside
  const TexturePyramid p = TexturePyramid::from_gray(g.v, w, h, inside);
  for (int y = 0; y < h; ++y) {
    EXPECT_EQ(p.texel(0, 10, y), 0);
    EXPECT_NEAR(p.texel(0, 9, y), 0.01 * 0.01 / 4, 1e-9);
    EXPECT_NEAR(p.texel(0, 11, y), 0.01 * 0.01 / 4, 1e-9);
    EXPECT_NEAR(p.texel(0, 5, y), 0.01 * 0.01, 1e-9);
  }
}

TEST(Pyramid, TheDomainMaskHoldsTheTexelCentresInTheFaces) {
  // An 8 x 8 grid over the unit square without the cells (2, 2) and (5, 5), on a 64 x 64
  // texture: each hole is 8 x 8 texels, whose centres are all strictly inside it (v up: cell
  // (i, j) is image rows 64 - 8 (j + 1) .. 64 - 8 j).
  Mesh m = test::disk_with_holes();
  auto uv = m.add_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : m.vertices()) uv[v] = Vec2(m.point(v).x() / 8, m.point(v).y() / 8);
  const std::vector<std::uint8_t> mask = texture_domain_mask(m, 64, 64);
  ASSERT_EQ(mask.size(), 64u * 64u);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const int i = x / 8, j = (63 - y) / 8;
      const bool hole = (i == 2 && j == 2) || (i == 5 && j == 5);
      ASSERT_EQ(mask[std::size_t(y * 64 + x)], hole ? 0 : 1) << x << ", " << y;
    }
  // The whole square: every texel, at any size.
  const std::vector<std::uint8_t> all = texture_domain_mask(test::grid(4, 4), 10, 3);
  EXPECT_EQ(std::accumulate(all.begin(), all.end(), 0), 30);
  EXPECT_THROW({ (void)texture_domain_mask(test::grid(2, 2), 0, 3); }, InvalidInput);
  Mesh bare = test::grid(2, 2);
  bare.remove_attribute<Vertex>("v:uv");
  EXPECT_THROW({ (void)texture_domain_mask(bare, 4, 4); }, InvalidInput);
}

// ---- queries ---------------------------------------------------------------------------------

TEST(Query, LevelSumsAreTheExactSumsOfTheTexelsWhoseCentresAreInside) {
  const Gray g = noise(300, 201, 7);
  const std::vector<double> e = energy_of(g);
  const TexturePyramid p = TexturePyramid::from_gray(g.v, g.w, g.h);
  std::mt19937 rng(11);
  for (int trial = 0; trial < 60; ++trial) {
    const auto uv = random_triangle(rng, trial % 3 == 0 ? 0.02 : trial % 3 == 1 ? 0.1 : 0.5);
    const auto t = texel_triangle(g, uv);
    for (int l = 0; l < p.levels(); ++l) {
      const double want = brute_level_sum(g, e, l, t);
      ASSERT_NEAR(p.level_energy(uv, l), want, 1e-5 * want + 1e-9) << "trial " << trial << " level " << l;
    }
  }
}

TEST(Query, EnergyReadsABoundedLevelAndStaysWithinItsBandOfTheLevelZeroSum) {
  const Gray g = noise(257, 190, 5);
  const std::vector<double> e = energy_of(g);
  const TexturePyramid p = TexturePyramid::from_gray(g.v, g.w, g.h);
  std::mt19937 rng(13);
  int coarse = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const double scale = std::pow(10.0, -2.5 + 2.5 * (trial % 50) / 50.0);
    const auto uv = random_triangle(rng, scale);
    const auto t = texel_triangle(g, uv);
    if (texel_area(t) < 4) continue;  // the small-triangle rule: tested below
    const int l = p.query_level(uv);
    ASSERT_GE(l, 0);
    coarse += l > 0;
    // The level: the smallest whose texels in the (clipped) box are within the bound.
    auto box_texels = [&](int level) {
      const Vec2 lo = t[0].cwiseMin(t[1]).cwiseMin(t[2]), hi = t[0].cwiseMax(t[1]).cwiseMax(t[2]);
      const double bw = std::clamp(hi.x(), 0.0, double(g.w)) - std::clamp(lo.x(), 0.0, double(g.w));
      const double bh = std::clamp(hi.y(), 0.0, double(g.h)) - std::clamp(lo.y(), 0.0, double(g.h));
      return (bw / (1 << level) + 2) * (bh / (1 << level) + 2);
    };
    if (l < p.levels() - 1) { EXPECT_LE(box_texels(l), double(TexturePyramid::kQueryTexels)) << trial; }
    if (l > 0) { EXPECT_GT(box_texels(l - 1), double(TexturePyramid::kQueryTexels)) << trial; }
    const double got = p.energy(uv);
    EXPECT_EQ(got, p.level_energy(uv, l));
    // Every level-0 texel counted is within d of the triangle; every one inside by more than
    // d is counted.
    const double d = ((1 << l) - 1) / std::sqrt(2.0);
    double lower = 0, upper = 0;
    for (int y = 0; y < g.h; ++y)
      for (int x = 0; x < g.w; ++x) {
        const double sd = signed_distance(t, Vec2(x + 0.5, y + 0.5));
        const double ex = e[std::size_t(y * g.w + x)];
        if (sd <= d + 1e-9) upper += ex;
        if (sd < -d - 1e-9) lower += ex;
      }
    EXPECT_LE(got, upper * (1 + 1e-5) + 1e-9) << "trial " << trial << " level " << l;
    EXPECT_GE(got, lower * (1 - 1e-5) - 1e-9) << "trial " << trial << " level " << l;
  }
  EXPECT_GT(coarse, 50) << "the large triangles read coarser levels";
}

TEST(Query, TrianglesSmallerThanATexelGetTheirShareOfTheDensity) {
  // On a ramp the density is g² away from the border columns: E = g² a for any small triangle
  // there, however it sits against the texel centres.
  const int w = 64, h = 64;
  const double slope = 0.03;
  Gray g{w, h, std::vector<float>(std::size_t(w * h))};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g.v[std::size_t(y * w + x)] = float(slope * y);
  const TexturePyramid p = TexturePyramid::from_gray(g.v, w, h);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(0.1, 0.9);
  for (int trial = 0; trial < 200; ++trial) {
    const double scale = std::pow(10.0, -4.0 + 2.0 * (trial % 20) / 20.0);  // 0.006 .. 0.6 texels
    const Vec2 c(u(rng), u(rng));
    std::uniform_real_distribution<double> d(-scale, scale);
    const std::array<Vec2, 3> uv{c + Vec2(d(rng), d(rng)), c + Vec2(d(rng), d(rng)), c + Vec2(d(rng), d(rng))};
    const double a = texel_area(texel_triangle(g, uv));
    ASSERT_LT(a, 4);
    EXPECT_EQ(p.query_level(uv), -1);
    EXPECT_NEAR(p.energy(uv), slope * slope * a, 1e-5 * slope * slope * a + 1e-15) << trial;  // floats
  }
  // A tiny triangle next to a bright dot (which holds no texel centre) still sees its energy;
  // one far from it sees none.
  // (The dot lights texel (32, 32) only; central differences put its energy on the 4 texels
  // beside it.)
  const Gray dg = dot(64, 64, Vec2(32.5 / 64, 1 - 32.5 / 64), 0.6);
  ASSERT_EQ(std::accumulate(dg.v.begin(), dg.v.end(), 0.0f), 1.0f);
  const TexturePyramid dp = TexturePyramid::from_gray(dg.v, 64, 64);
  const Vec2 near_dot(33.2 / 64, 1 - 32.3 / 64), far_dot(0.2, 0.2);
  const double eps = 0.2 / 64;
  auto tiny = [&](const Vec2& c) { return std::array<Vec2, 3>{c, c + Vec2(eps, 0), c + Vec2(0, eps)}; };
  EXPECT_GT(dp.energy(tiny(near_dot)), 0);
  EXPECT_EQ(dp.energy(tiny(far_dot)), 0);
  EXPECT_EQ(dp.energy({Vec2(0.3, 0.3), Vec2(0.4, 0.4), Vec2(0.5, 0.5)}), 0) << "degenerate";
}

TEST(Query, APartitionOfTheImageAtOneLevelSumsToTheTotal) {
  // The top-left rule: texel centres on shared edges and vertices count once. A 21 x 21 grid
  // of squares cut by diagonals on a 64 x 64 texture: the corners are off the texel grid, but
  // the diagonals of the squares (i, i) lie on x + y = 64 in texels, through texel centres, and
  // in floating point their corners are not exact.
  const Gray g = noise(64, 64, 21);
  const TexturePyramid p = TexturePyramid::from_gray(g.v, 64, 64);
  for (int l : {0, 1, 2}) {
    double sum = 0;
    const int n = 21;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const Vec2 a(double(i) / n, double(j) / n), b(double(i + 1) / n, double(j) / n), c(double(i + 1) / n, double(j + 1) / n),
            d(double(i) / n, double(j + 1) / n);
        sum += p.level_energy({a, b, c}, l) + p.level_energy({a, c, d}, l);
      }
    double total = 0;
    for (int y = 0; y < p.level_height(l); ++y)
      for (int x = 0; x < p.level_width(l); ++x) total += p.texel(l, x, y);
    EXPECT_NEAR(sum, total, 1e-6 * total) << "level " << l;
  }
}

// ---- the criterion -------------------------------------------------------------------------

/// The plane z = lift (a parameter, which the texture criterion must ignore) over (u,v).
std::shared_ptr<const Model> plane_model() {
  auto m = std::make_shared<Model>();
  const std::size_t k = m->add_parameter({"lift", 0.0, 0, 1, "height of the plane"});
  const auto rest = m->add_constant(analytic_field([](const Vec2& uv) { return Vec3(uv.x(), uv.y(), 0); }));
  m->add_vector(rest, k, analytic_field([](const Vec2&) { return Vec3(0, 0, 1); }));
  return m;
}

Mesh base() { return test::grid(4, 4); }

std::array<Vec2, 3> uv_of(const AdaptiveModel& am, const std::array<Vertex, 3>& v) {
  return {am.hierarchy().uv(v[0]), am.hierarchy().uv(v[1]), am.hierarchy().uv(v[2])};
}

/// The faces the weld of w restores (support/restored_faces.h).
std::vector<std::array<Vertex, 3>> coarse_faces(const Mesh& m, Vertex w) { return test::restored_faces(m, w); }

/// Distance in (u,v) from p to the triangle (0 inside).
double uv_distance(const std::array<Vec2, 3>& t, const Vec2& p) { return std::max(0.0, signed_distance(t, p)); }

TEST(Criterion, AConstantImageRefinesNothing) {
  const Gray g{32, 32, std::vector<float>(32 * 32, 0.4f)};
  TextureOptions o;
  o.threshold = 1e-6;
  AdaptiveModel am(plane_model(), base(), texture_criterion(pyramid_of(g), o));
  am.adapt();
  EXPECT_EQ(am.mesh().n_faces(), am.adaptive_mesh().base_faces());
  for (Face f : am.mesh().faces()) EXPECT_EQ(am.hierarchy().level(f), 0);
}

TEST(Criterion, AfterAdaptEveryFaceIsWithinTheThresholdUnlessAtTheMaximumLevel) {
  const Gray g = noise(128, 128, 1);
  // Blur the noise a little so the image has structure at several scales.
  Gray b = g;
  for (int y = 0; y < g.h; ++y)
    for (int x = 0; x < g.w; ++x) {
      double s = 0;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) s += g.at(x + dx, y + dy);
      b.v[std::size_t(y * g.w + x)] = float(s / 25 * (x < 64 ? 1.0 : 0.2));  // the right half fainter
    }
  const auto pyramid = pyramid_of(b);
  TextureOptions o;
  o.threshold = 0.05;
  AdaptOptions a;
  a.max_level = 12;
  AdaptiveModel am(plane_model(), base(), texture_criterion(pyramid, o), a);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  std::size_t checked = 0;
  Level left = 0, right = kMaxLevel;
  for (Face f : am.mesh().faces()) {
    const auto uv = uv_of(am, am.mesh().vertices(f));
    const Vec2 c = (uv[0] + uv[1] + uv[2]) / 3;
    if (c.x() < 0.45) left = std::max(left, am.hierarchy().level(f));
    if (c.x() > 0.55) right = std::min(right, am.hierarchy().level(f));
    if (am.hierarchy().level(f) >= a.max_level) continue;
    ++checked;
    ASSERT_LT(std::sqrt(pyramid->energy(uv)), o.threshold) << "face " << f << " at level " << am.hierarchy().level(f);
  }
  EXPECT_GT(checked, am.mesh().n_faces() / 2);
  EXPECT_GT(am.mesh().n_faces(), 4 * am.adaptive_mesh().base_faces());
  EXPECT_GT(left, right) << "the stronger half is finer";
  // The ranks do not depend on q, and a second call changes nothing.
  const AdaptiveStats again = am.adapt();
  EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u);
  const AdaptiveStats moved = am.set_parameters(std::vector<double>{0.7});
  EXPECT_EQ(moved.adapt.splits + moved.adapt.welds, 0u);
}

TEST(Criterion, ASharpDotRefinesOnlyTheFacesNearIt) {
  const Vec2 centre(0.31, 0.62);
  const double radius = 3;  // texels
  const Gray g = dot(256, 256, centre, radius);
  const auto pyramid = pyramid_of(g);
  TextureOptions o;
  o.threshold = 0.3;
  AdaptOptions a;
  a.max_level = 14;
  AdaptiveModel am(plane_model(), base(), texture_criterion(pyramid, o), a);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  const Mesh& m = am.mesh();
  const Hierarchy& h = am.hierarchy();
  // The dot's energy lies within radius + 1.5 texels of its centre (central differences reach
  // one texel beyond the disc; texel centres are half a texel from their corners).
  const double reach = (radius + 1.5) / 256;
  Level near_min = kMaxLevel, far_max = 0;
  for (Face f : m.faces()) {
    const auto uv = uv_of(am, m.vertices(f));
    const double dist = uv_distance(uv, centre);
    if (dist <= reach) near_min = std::min(near_min, h.level(f));
    if (dist > 0.2) far_max = std::max(far_max, h.level(f));
  }
  EXPECT_GT(near_min, far_max + 2) << "faces over the dot are finer than faces far from it";
  // A weldable vertex whose restored faces see no energy (each farther from the dot than the
  // band its query reads) would have been welded.
  for (Vertex w : m.vertices()) {
    if (!h.is_weldable(w)) continue;
    bool all_clear = true;
    for (const auto& t : coarse_faces(m, w)) {
      const auto uv = uv_of(am, t);
      const int l = pyramid->query_level(uv);
      const double band = (l < 0 ? 1.0 : ((1 << l) - 1) / std::sqrt(2.0) + 1) / 256;
      all_clear = all_clear && uv_distance(uv, centre) > reach + band;
    }
    EXPECT_FALSE(all_clear) << "weldable " << w << " at level " << h.level(w) << " is far from the dot";
  }
  const AdaptiveStats again = am.adapt();
  EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u);
}

/// Asks for `depth` everywhere while on; off, it refines nothing and allows every weld.
class Switch final : public Criterion {
 public:
  Switch(std::shared_ptr<bool> on, Level depth) : on_(std::move(on)), depth_(depth) {}
  std::string name() const override { return "switch"; }
  RankScope rank_scope() const override { return RankScope::kFaces; }
  double refine_rank(const DeformableSurface&, const Hierarchy& h, Edge e) override {
    if (!*on_) return 0;
    Level l = 0;
    for (unsigned i = 0; i < 2; ++i)
      if (const Halfedge x = halfedge(e, i); !h.mesh().is_boundary(x)) l = std::max(l, h.level(h.mesh().face(x)));
    return l < depth_ ? 1 : 0;
  }
  double simplify_rank(const DeformableSurface&, const Hierarchy& h, Vertex w) override {
    return *on_ && h.level(w) <= depth_ ? 0 : std::numeric_limits<double>::infinity();
  }

 private:
  std::shared_ptr<bool> on_;
  Level depth_;
};

TEST(Criterion, WeldsKeepTheHysteresisMargin) {
  // Refined uniformly by another criterion, then released: the texture criterion welds exactly
  // the vertices whose restored faces have √E <= (1 - h) τ, so faces with √E in ((1 - h) τ, τ)
  // stay finer than a mesh adapted from the base would be.
  Gray g{128, 128, std::vector<float>(128 * 128)};
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) g.v[std::size_t(y * 128 + x)] = float(0.5 + 0.5 * std::sin(x / 9.0) * std::cos(y / 13.0));
  const auto pyramid = pyramid_of(g);
  TextureOptions o;
  o.threshold = 0.3;
  o.hysteresis = 0.5;
  auto on = std::make_shared<bool>(true);
  std::vector<std::unique_ptr<Criterion>> parts;
  parts.push_back(texture_criterion(pyramid, o));
  parts.push_back(std::make_unique<Switch>(on, 6));
  AdaptiveModel am(plane_model(), base(), combined_criterion(std::move(parts)));
  am.adapt();
  EXPECT_EQ(am.mesh().n_faces(), am.adaptive_mesh().base_faces() << 6);
  *on = false;
  const AdaptiveStats s = am.set_parameters(std::vector<double>{0.0});  // re-rank, adapt
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  EXPECT_GT(s.adapt.welds, 0u);
  const Mesh& m = am.mesh();
  for (Vertex w : m.vertices()) {
    if (!am.hierarchy().is_weldable(w)) continue;
    double worst = 0;
    for (const auto& t : coarse_faces(m, w)) worst = std::max(worst, std::sqrt(pyramid->energy(uv_of(am, t))));
    EXPECT_GT(worst, (1 - o.hysteresis) * o.threshold) << "weldable " << w << " passes the margin";
  }
  AdaptiveModel fresh(plane_model(), base(), texture_criterion(pyramid, o));
  fresh.adapt();
  EXPECT_GT(m.n_faces(), fresh.mesh().n_faces()) << "the margin keeps faces a fresh adaptation does not make";
  const AdaptiveStats again = am.adapt();
  EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u);
}

/// The plane with a bump of height `bump` (a parameter) at (0.7, 0.3): detail for the contour
/// criterion away from the texture's dot.
std::shared_ptr<const Model> bump_model() {
  auto m = std::make_shared<Model>();
  const std::size_t k = m->add_parameter({"bump", 1.0, 0, 1, "height of the bump"});
  const auto rest = m->add_constant(analytic_field([](const Vec2& uv) { return Vec3(uv.x(), uv.y(), 0); }));
  m->add_vector(rest, k, analytic_field([](const Vec2& uv) {
    const double du = uv.x() - 0.7, dv = uv.y() - 0.3;
    return Vec3(0, 0, 0.2 * std::exp(-(du * du + dv * dv) / 0.005));
  }));
  return m;
}

TEST(Criterion, CombinedWithContourRefinesTheUnion) {
  const Vec2 centre(0.3, 0.7);
  const auto pyramid = pyramid_of(dot(256, 256, centre, 3));
  TextureOptions o;
  o.threshold = 0.3;
  ContourOptions co;
  co.avg_error = 2e-3;
  co.quadrature_level = 1;
  AdaptOptions a;
  a.max_level = 14;
  std::vector<std::unique_ptr<Criterion>> parts;
  parts.push_back(texture_criterion(pyramid, o));
  parts.push_back(contour_criterion(co));
  auto combined = combined_criterion(std::move(parts));
  EXPECT_EQ(combined->name(), "texture+contour");
  AdaptiveModel both(bump_model(), base(), std::move(combined), a);
  both.adapt();
  ASSERT_NO_THROW(both.adaptive_mesh().validate());
  AdaptiveModel texture(bump_model(), base(), texture_criterion(pyramid, o), a);
  texture.adapt();
  AdaptiveModel contour(bump_model(), base(), contour_criterion(co), a);
  contour.adapt();
  EXPECT_GE(both.mesh().n_faces(), std::max(texture.mesh().n_faces(), contour.mesh().n_faces()));
  // Every face passes both tests; the dot and the bump are both refined.
  Level at_dot = kMaxLevel, at_bump = kMaxLevel, far = 0;
  for (Face f : both.mesh().faces()) {
    const auto v = both.mesh().vertices(f);
    const auto uv = uv_of(both, v);
    const Level l = both.hierarchy().level(f);
    if (uv_distance(uv, centre) == 0) at_dot = std::min(at_dot, l);
    if (uv_distance(uv, Vec2(0.7, 0.3)) == 0) at_bump = std::min(at_bump, l);
    if (uv_distance(uv, centre) > 0.25 && uv_distance(uv, Vec2(0.7, 0.3)) > 0.35) far = std::max(far, l);
    if (l >= a.max_level) continue;
    EXPECT_LT(std::sqrt(pyramid->energy(uv)), o.threshold) << f;
    const TriangleError err =
        triangle_error(both.surface(), uv, {both.mesh().point(v[0]), both.mesh().point(v[1]), both.mesh().point(v[2])}, 1);
    EXPECT_LT(err.average, 1.01 * co.avg_error * both.surface().diagonal()) << f;  // float samples vs double eval
  }
  EXPECT_GT(at_dot, far);
  EXPECT_GT(at_bump, far);
}

TEST(Budget, TheTextureRankPutsTheFacesOnTheDetail) {
  const Vec2 centre(0.62, 0.4);
  const auto pyramid = pyramid_of(dot(256, 256, centre, 4));
  AdaptOptions a;
  a.max_level = 16;
  AdaptiveModel am(plane_model(), base(), texture_criterion(pyramid, {}), a);
  const std::size_t n = 300;
  am.set_budget(n);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  EXPECT_LE(am.mesh().n_faces(), n);
  EXPECT_GE(am.mesh().n_faces() + 1, n);
  Level at_dot = kMaxLevel, far = 0;
  for (Face f : am.mesh().faces()) {
    const auto uv = uv_of(am, am.mesh().vertices(f));
    if (uv_distance(uv, centre) == 0) at_dot = std::min(at_dot, am.hierarchy().level(f));
    if (uv_distance(uv, centre) > 0.3) far = std::max(far, am.hierarchy().level(f));
  }
  EXPECT_GT(at_dot, far + 2);
  const AdaptiveStats again = am.adapt();
  EXPECT_EQ(again.adapt.splits + again.adapt.welds, 0u);
}

TEST(Budget, TheCachedRanksAreAFreshCriterionsThroughSplitsAndWelds) {
  // The criterion caches √E per face and weld candidate by their (u,v) corners: after budgets
  // that split, weld and split again (face and vertex indices reused), its ranks are those of a
  // criterion that has seen nothing, bit for bit.
  const auto pyramid = pyramid_of(dot(128, 128, Vec2(0.4, 0.55), 5));
  auto owned = texture_criterion(pyramid, {});
  Criterion* kept = owned.get();
  AdaptiveModel am(plane_model(), base(), std::move(owned));
  for (std::size_t n : {400u, 120u, 700u, 90u, 333u}) {
    am.set_budget(n);
    am.adapt();
    ASSERT_NO_THROW(am.adaptive_mesh().validate());
    const auto fresh = texture_criterion(pyramid, {});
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
}

// ---- the face's texture --------------------------------------------------------------------

TEST(Face, EyesBrowsAndLipsGetFinerFacesThanTheCheeks) {
  const face::FaceData data = face::load_face_data(ADM_DATA_DIR "/face");
  const render::Image img = render::read_png(data.identity("astronaut").texture);
  const auto pyramid =
      std::make_shared<const TexturePyramid>(TexturePyramid::from_rgba(img.rgba, img.width, img.height));

  // A uniform base over the texture's unit square (the plane model is defined everywhere), so
  // that every difference in size is the criterion's doing — the face's own base mesh is
  // already finer at the features.
  TextureOptions o;
  o.threshold = 0.3;
  AdaptOptions a;
  a.max_level = 12;
  AdaptiveModel am(plane_model(), test::grid(8, 8), texture_criterion(pyramid, o), a);
  am.adapt();
  ASSERT_NO_THROW(am.adaptive_mesh().validate());
  const Mesh& m = am.mesh();
  // The level of the face holding a (u,v) point (the finest, if on an edge; -1 if none).
  auto level_at = [&](const Vec2& p) {
    Level l = -1;
    for (Face f : m.faces())
      if (uv_distance(uv_of(am, m.vertices(f)), p) < 1e-9) l = std::max(l, am.hierarchy().level(f));
    return l;
  };
  // Features, located by the face data's landmarks (their (u,v), in the texture's convention):
  // the eyes' rings 0 and 1, the brows' upper and lower arcs, the outer lips; the level of the
  // face holding each.
  auto mean_level = [&](std::initializer_list<const char*> regions) {
    double sum = 0;
    int count = 0;
    for (const char* r : regions)
      for (std::uint32_t id : data.region(r)) {
        const Level l = level_at(data.uv[id]);
        if (l < 0) continue;
        sum += l;
        ++count;
      }
    EXPECT_GT(count, 0);
    return sum / std::max(count, 1);
  };
  const double eyes = mean_level({"rightEyeUpper0", "rightEyeLower0", "leftEyeUpper0", "leftEyeLower0", "rightEyeUpper1", "rightEyeLower1", "leftEyeUpper1", "leftEyeLower1"});
  const double brows = mean_level({"rightEyebrowUpper", "rightEyebrowLower", "leftEyebrowUpper", "leftEyebrowLower"});
  const double lips = mean_level({"lipsUpperOuter", "lipsLowerOuter"});
  // Cheeks: the faces within 0.03 in (u,v) of each cheek landmark.
  double cheeks = 0;
  int n_cheek = 0;
  for (const char* r : {"rightCheek", "leftCheek"}) {
    const Vec2 c = data.uv[data.region(r).front()];
    for (Face f : m.faces())
      if (uv_distance(uv_of(am, m.vertices(f)), c) < 0.03) {
        cheeks += am.hierarchy().level(f);
        ++n_cheek;
      }
  }
  ASSERT_GT(n_cheek, 0);
  cheeks /= n_cheek;
  // Eyes and lips are the photo's strongest detail; the brows are faint in this photo but
  // still finer than the cheeks.
  EXPECT_GT(eyes, cheeks + 1) << "eyes " << eyes << ", cheeks " << cheeks;
  EXPECT_GT(lips, cheeks + 1) << "lips " << lips << ", cheeks " << cheeks;
  EXPECT_GT(brows, cheeks) << "brows " << brows << ", cheeks " << cheeks;
}

TEST(Face, WithTheDomainMaskTheSilhouetteIsNotTakenForDetail) {
  // On the face's own base mesh the texture is black beyond the silhouette: without the mask
  // that edge is detail and the faces along the silhouette are refined like a lid's edge; with
  // texture_domain_mask(base) the outside has no energy and is no neighbour.
  const face::FaceData data = face::load_face_data(ADM_DATA_DIR "/face");
  const render::Image img = render::read_png(data.identity("astronaut").texture);
  const face::BaseMesh b = face::face_base_mesh(data);
  std::vector<Vec2> silhouette;
  const auto loops = data.hole_loops();
  for (std::uint32_t id : loops.front()) silhouette.push_back(data.uv[id]);
  auto near_silhouette = [&](const Vec2& p) {
    double d = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < silhouette.size(); ++i)
      d = std::min(d, segment_distance(p, silhouette[i], silhouette[(i + 1) % silhouette.size()]));
    return d < 0.01;
  };
  TextureOptions o;
  o.threshold = 0.3;
  AdaptOptions a;
  a.max_level = 10;
  struct Result {
    std::size_t faces = 0;
    Level silhouette = 0, inside = 0;
  };
  auto run = [&](std::span<const std::uint8_t> mask) {
    const auto pyramid =
        std::make_shared<const TexturePyramid>(TexturePyramid::from_rgba(img.rgba, img.width, img.height, mask));
    AdaptiveModel am(plane_model(), b.rbmt, texture_criterion(pyramid, o), a);
    am.adapt();
    Result r;
    r.faces = am.mesh().n_faces();
    for (Face f : am.mesh().faces()) {
      const auto uv = uv_of(am, am.mesh().vertices(f));
      const Level l = am.hierarchy().level(f);
      if (near_silhouette((uv[0] + uv[1] + uv[2]) / 3)) r.silhouette = std::max(r.silhouette, l);
      else r.inside = std::max(r.inside, l);
    }
    return r;
  };
  const std::vector<std::uint8_t> mask = texture_domain_mask(b.rbmt, img.width, img.height);
  const Result plain = run({}), masked = run(mask);
  // Skin (luma about 0.6) against black is a step of c ≈ 0.6: faces along it come down to about
  // 2 (τ / c)² ≈ 0.5 texels, below max_level's faces (about a texel along the silhouette).
  EXPECT_EQ(plain.silhouette, a.max_level);
  EXPECT_LT(masked.faces, plain.faces);
  EXPECT_LT(masked.silhouette, plain.silhouette);
  EXPECT_LT(masked.silhouette, masked.inside) << "with the mask the silhouette is no finer than the features";
}

// ---- bad input -----------------------------------------------------------------------------

/// The message of the InvalidInput `f` throws ("" if none).
template <class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "";
}

TEST(Texture, BadInputIsRejectedWithAMessageNamingIt) {
  const std::vector<float> four(4, 0.5f);
  const std::vector<std::uint8_t> rgba(16, 0);
  EXPECT_NE(message_of([&] { (void)TexturePyramid::from_gray(four, 0, 4); }).find("0 x 4"), std::string::npos);
  EXPECT_NE(message_of([&] { (void)TexturePyramid::from_gray(four, 8193, 1); }).find("8192"), std::string::npos);
  EXPECT_NE(message_of([&] { (void)TexturePyramid::from_gray(four, 2, 3); }).find("holds 4 values"), std::string::npos);
  EXPECT_NE(message_of([&] { (void)TexturePyramid::from_rgba(rgba, 2, 3); }).find("holds 16 bytes"), std::string::npos);
  EXPECT_NE(message_of([&] { (void)TexturePyramid::from_rgba(rgba, -1, 2); }).find("size"), std::string::npos);
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    std::vector<float> v = four;
    v[3] = bad;
    EXPECT_NE(message_of([&] { (void)TexturePyramid::from_gray(v, 2, 2); }).find("texel (1, 1)"), std::string::npos) << bad;
  }
  const auto p = std::make_shared<const TexturePyramid>(TexturePyramid::from_gray(four, 2, 2));
  for (double tau : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    TextureOptions o;
    o.threshold = tau;
    EXPECT_NE(message_of([&] { (void)texture_criterion(p, o); }).find("threshold"), std::string::npos) << tau;
  }
  for (double h : {-0.1, 1.0, std::numeric_limits<double>::quiet_NaN()}) {
    TextureOptions o;
    o.hysteresis = h;
    EXPECT_NE(message_of([&] { (void)texture_criterion(p, o); }).find("hysteresis"), std::string::npos) << h;
  }
  TextureOptions o;
  o.max_texels = 8;
  EXPECT_THROW({ (void)texture_criterion(p, o); }, InvalidInput);
  EXPECT_NE(message_of([&] { (void)texture_criterion(nullptr, {}); }).find("pyramid"), std::string::npos);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW({ (void)p->energy({Vec2(0, 0), Vec2(nan, 0), Vec2(0, 1)}); }, InvalidInput);
  EXPECT_THROW({ (void)p->level_energy({Vec2(0, 0), Vec2(1, 0), Vec2(0, 1)}, p->levels()); }, InvalidInput);
  EXPECT_THROW({ (void)p->texel(0, 2, 0); }, InvalidInput);
}

}  // namespace
}  // namespace adm
