// Batches the way the contour criterion meets a field: groups of points inside one small
// triangle (a split's new faces), of every size from a few ulps to a tenth of the domain,
// everywhere over it; and batches that sit on the field's own geometry (its region's points
// and edges, its walls), where a test of eval() flips between neighbouring points. The helper
// checks VectorField::eval_batch against eval() bit for bit on each (memcmp: the sign of a
// zero included, which == does not see).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "adm/field/vector_field.h"

namespace adm::test {

/// Whether a and b are the same doubles, bit for bit.
inline bool same_bits(const Vec3& a, const Vec3& b) { return std::memcmp(a.data(), b.data(), sizeof(Vec3)) == 0; }

/// n points inside the triangle (c, c + a, c + b).
inline std::vector<Vec2> points_in_triangle(std::mt19937& rng, const Vec2& c, const Vec2& a, const Vec2& b,
                                            std::size_t n) {
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<Vec2> out;
  for (std::size_t i = 0; i < n; ++i) {
    double x = u01(rng), y = u01(rng);
    if (x + y > 1) x = 1 - x, y = 1 - y;
    out.push_back(c + x * a + y * b);
  }
  return out;
}

/// Checks eval_batch == eval (bit for bit) on `batches` random small-triangle batches of 56
/// points over [-0.1, 1.1]^2, sizes 10^-12 .. 10^-1, and on batches around each of `features`
/// (points of the field's geometry: region vertices, edge points, wall ends), including the
/// feature itself and points on the segment between two features.
inline void expect_small_batches_match(const VectorField& f, unsigned seed, int batches,
                                       const std::vector<Vec2>& features) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> at(-0.1, 1.1), exponent(-12, -1), angle(0, 6.283185307179586);
  std::uniform_real_distribution<double> grow(0, 0.05);
  const auto check = [&](const std::vector<Vec2>& uv) {
    std::vector<Vec3> out(uv.size());
    f.eval_batch(uv, out);
    for (std::size_t i = 0; i < uv.size(); ++i)
      ASSERT_TRUE(same_bits(out[i], f.eval(uv[i]))) << "at (" << uv[i].x() << ", " << uv[i].y() << ") of a batch of " << uv.size();
    // eval_batch_within's contract: a box larger than the points' bounding box culls less
    // but gives the same values.
    UVBounds box = bounds_of(uv);
    box.lo -= Vec2(grow(rng), grow(rng));
    box.hi += Vec2(grow(rng), grow(rng));
    std::fill(out.begin(), out.end(), Vec3::Constant(7));
    const bool zero = f.eval_batch_within(uv, out, box);
    for (std::size_t i = 0; i < uv.size(); ++i) {
      if (zero) {
        ASSERT_TRUE(out[i] == Vec3::Zero() && !std::signbit(out[i].x()) && !std::signbit(out[i].y()) &&
                    !std::signbit(out[i].z()))
            << "a batch said to be +0 is not, at (" << uv[i].x() << ", " << uv[i].y() << ")";
      }
      ASSERT_TRUE(same_bits(out[i], f.eval(uv[i]))) << "at (" << uv[i].x() << ", " << uv[i].y() << ") of a batch of " << uv.size()
                                       << " in a grown box";
    }
  };
  const auto random_triangle = [&](const Vec2& c) {
    const double size = std::pow(10.0, exponent(rng)), t = angle(rng);
    const Vec2 a = size * Vec2(std::cos(t), std::sin(t)), b = size * Vec2(-std::sin(t), std::cos(t));
    return points_in_triangle(rng, c - (a + b) / 3, a, b, 56);
  };
  for (int k = 0; k < batches; ++k) check(random_triangle(Vec2(at(rng), at(rng))));
  for (std::size_t i = 0; i < features.size(); ++i) {
    for (int k = 0; k < 8; ++k) {
      std::vector<Vec2> uv = random_triangle(features[i]);
      uv.push_back(features[i]);
      check(uv);
    }
    // Along the segment to the next feature: on an edge or a wall, and straddling it.
    const Vec2& a = features[i];
    const Vec2& b = features[(i + 1) % features.size()];
    std::vector<Vec2> line;
    for (int k = 0; k <= 56; ++k) line.push_back(a + (double(k) / 56) * (b - a));
    check(line);
    for (int k = 0; k < 4; ++k) {
      const Vec2 m = a + (double(k + 1) / 5) * (b - a);
      std::vector<Vec2> uv = random_triangle(m);
      uv.push_back(m);
      check(uv);
    }
  }
}

}  // namespace adm::test
