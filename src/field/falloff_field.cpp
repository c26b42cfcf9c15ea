#include "adm/field/falloff_field.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "adm/core/check.h"
#include "adm/core/planar.h"
#include "avx2.h"

namespace adm {

namespace {

// falloff_profile(), inlined in the batch loop.
inline double profile(double t) {
  if (!(t > 0)) return 1;
  if (t >= 1) return 0;
  return std::clamp(1 - t * t * t * (t * (6 * t - 15) + 10), 0.0, 1.0);
}

}  // namespace

double falloff_profile(double t) { return profile(t); }

namespace {

void check_region(const FalloffRegion& r, double radius) {
  const std::size_t need = r.kind == FalloffRegion::Kind::kPoints ? 1 : r.kind == FalloffRegion::Kind::kPolyline ? 2 : 3;
  ADM_CHECK(r.points.size() >= need, "falloff field: the region needs at least ", need, " points, got ", r.points.size());
  for (std::size_t i = 0; i < r.points.size(); ++i)
    ADM_CHECK(r.points[i].allFinite(), "falloff field: region point ", i, " is not finite");
  ADM_CHECK(std::isfinite(radius) && radius > 0, "falloff field: radius ", radius, " must be positive");
}

using detail::cross2;
using detail::nearest_on_segment;

// Segments pq and ab cross at a point interior to both (touching is not crossing).
bool crosses(const Vec2& p, const Vec2& q, const Vec2& a, const Vec2& b) {
  const double d1 = cross2(q - p, a - p), d2 = cross2(q - p, b - p);
  const double d3 = cross2(b - a, p - a), d4 = cross2(b - a, q - a);
  return ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0));
}

// Segment pq goes through the joint j of a wall (its segments aj and jb) from one side of the
// wall to the other: j is on pq strictly between p and q, and a and b are strictly on opposite
// sides of pq's line. crosses() cannot see it: pq only touches each of the two segments at its
// end, so a polyline wall would have a gap at every joint.
bool through_joint(const Vec2& p, const Vec2& q, const Vec2& a, const Vec2& j, const Vec2& b) {
  const Vec2 d = q - p;
  if (cross2(d, j - p) != 0 || !((j - p).dot(d) > 0) || !((q - j).dot(d) > 0)) return false;
  const double da = cross2(d, a - p), db = cross2(d, b - p);
  return (da > 0 && db < 0) || (da < 0 && db > 0);
}

#if defined(ADM_FIELD_AVX2)
/// eval() of a field whose region is points, without walls, with a constant direction, four
/// points at a time for the first uv.size() / 4 * 4 points (the caller does the rest): per lane
/// the operations of weight() and eval() in their order (the support box test, the nearest of
/// `near` points by (p - q).squaredNorm() = dx dx + dy dy with the first minimum kept, sqrt,
/// the radius test, d / radius, the profile's expression and its clamp, w * direction, and
/// +0 where eval() returns Vec3::Zero()), so the values are bit for bit eval()'s. No FMA
/// (adm_field is built with -ffp-contract=off and these are separate multiplies and adds).
__attribute__((target("avx2"))) std::size_t points_avx2(std::span<const Vec2> uv, std::span<Vec3> out,
                                                        const Vec2& scale, const Vec2& slo, const Vec2& shi,
                                                        const Vec2* near, std::size_t n_near, double radius,
                                                        const Vec3& direction) {
  const std::size_t n4 = uv.size() / 4 * 4;
  const __m256d sx = _mm256_set1_pd(scale.x()), sy = _mm256_set1_pd(scale.y());
  const __m256d lox = _mm256_set1_pd(slo.x()), loy = _mm256_set1_pd(slo.y());
  const __m256d hix = _mm256_set1_pd(shi.x()), hiy = _mm256_set1_pd(shi.y());
  const __m256d r = _mm256_set1_pd(radius), zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1);
  const __m256d six = _mm256_set1_pd(6), fifteen = _mm256_set1_pd(15), ten = _mm256_set1_pd(10);
  const __m256d inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
  alignas(32) double w[4];
  for (std::size_t i = 0; i < n4; i += 4) {
    const double* q = uv[i].data();  // u0 v0 u1 v1 | u2 v2 u3 v3
    const __m256d a = _mm256_loadu_pd(q), b = _mm256_loadu_pd(q + 4);
    const __m256d u = _mm256_permute4x64_pd(_mm256_unpacklo_pd(a, b), 0xD8);  // u0 u1 u2 u3
    const __m256d v = _mm256_permute4x64_pd(_mm256_unpackhi_pd(a, b), 0xD8);
    const __m256d px = _mm256_mul_pd(u, sx), py = _mm256_mul_pd(v, sy);
    // weight()'s first test: out where any coordinate is <= lo or >= hi.
    const __m256d outside = _mm256_or_pd(
        _mm256_or_pd(_mm256_cmp_pd(px, lox, _CMP_LE_OQ), _mm256_cmp_pd(py, loy, _CMP_LE_OQ)),
        _mm256_or_pd(_mm256_cmp_pd(px, hix, _CMP_GE_OQ), _mm256_cmp_pd(py, hiy, _CMP_GE_OQ)));
    __m256d d2 = inf;
    for (std::size_t k = 0; k < n_near; ++k) {
      const __m256d dx = _mm256_sub_pd(px, _mm256_set1_pd(near[k].x()));
      const __m256d dy = _mm256_sub_pd(py, _mm256_set1_pd(near[k].y()));
      const __m256d e = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
      d2 = _mm256_blendv_pd(d2, e, _mm256_cmp_pd(e, d2, _CMP_LT_OQ));
    }
    const __m256d d = _mm256_sqrt_pd(d2);
    const __m256d beyond = _mm256_cmp_pd(d, r, _CMP_GE_OQ);
    // falloff_profile(d / radius): 1 where !(t > 0), 0 where t >= 1, else the clamped polynomial.
    // min(d, radius) leaves t as it is where d < radius (the lanes kept) and keeps the others
    // from overflowing (d / radius, then t^3), which eval() never computes and which would
    // raise FE_OVERFLOW in a process that traps it.
    const __m256d t = _mm256_div_pd(_mm256_min_pd(d, r), r);
    const __m256d t3 = _mm256_mul_pd(_mm256_mul_pd(t, t), t);
    const __m256d inner = _mm256_add_pd(_mm256_mul_pd(t, _mm256_sub_pd(_mm256_mul_pd(six, t), fifteen)), ten);
    const __m256d poly = _mm256_sub_pd(one, _mm256_mul_pd(t3, inner));
    // std::clamp(x, 0, 1): x < 0 ? 0 : (1 < x ? 1 : x).
    __m256d prof = _mm256_blendv_pd(poly, one, _mm256_cmp_pd(one, poly, _CMP_LT_OQ));
    prof = _mm256_blendv_pd(prof, zero, _mm256_cmp_pd(poly, zero, _CMP_LT_OQ));
    prof = _mm256_blendv_pd(prof, zero, _mm256_cmp_pd(t, one, _CMP_GE_OQ));
    prof = _mm256_blendv_pd(prof, one, _mm256_cmp_pd(t, zero, _CMP_NGT_UQ));
    prof = _mm256_blendv_pd(prof, zero, _mm256_or_pd(outside, beyond));
    _mm256_store_pd(w, prof);
    for (std::size_t k = 0; k < 4; ++k) out[i + k] = w[k] == 0 ? Vec3::Zero() : Vec3(w[k] * direction);
  }
  return n4;
}
#endif

}  // namespace

FalloffField::FalloffField(FalloffRegion region, double radius, Vec3 direction, const FalloffOptions& options)
    : region_(std::move(region)), radius_(radius), direction_(direction), options_(options) {
  check_region(region_, radius_);
  ADM_CHECK(direction_.allFinite(), "falloff field: the direction is not finite");
  init();
}

FalloffField::FalloffField(FalloffRegion region, double radius, FieldPtr direction, const FalloffOptions& options)
    : region_(std::move(region)), radius_(radius), direction_field_(std::move(direction)), options_(options) {
  check_region(region_, radius_);
  ADM_CHECK(direction_field_ != nullptr, "falloff field: no direction field given");
  init();
}

void FalloffField::init() {
  const Vec2& s = options_.scale;
  ADM_CHECK(std::isfinite(s.x()) && std::isfinite(s.y()) && s.x() > 0 && s.y() > 0, "falloff field: scale (",
            s.x(), ", ", s.y(), ") must be positive and finite");
  for (const Vec2& p : region_.points) scaled_.push_back(p.cwiseProduct(s));
  support_lo_ = support_hi_ = scaled_.front();
  for (const Vec2& p : scaled_) {
    support_lo_ = support_lo_.cwiseMin(p);
    support_hi_ = support_hi_.cwiseMax(p);
  }
  support_lo_.array() -= radius_;
  support_hi_.array() += radius_;
  // Dividing by the scale rounds; the margin keeps every (u,v) whose scaled point the box
  // test in weight() would pass inside the (u,v) box.
  const auto grow = [](double x, double sign) { return x + sign * 1e-12 * (std::abs(x) + 1); };
  for (Eigen::Index a = 0; a < 2; ++a) {
    support_uv_lo_[a] = grow(support_lo_[a] / s[a], -1);
    support_uv_hi_[a] = grow(support_hi_[a] / s[a], 1);
  }
  for (std::size_t b = 0; b < options_.barriers.size(); ++b) {
    const auto& wall = options_.barriers[b];
    ADM_CHECK(wall.size() >= 2, "falloff field: barrier ", b, " needs at least 2 points, got ", wall.size());
    for (std::size_t i = 0; i < wall.size(); ++i)
      ADM_CHECK(wall[i].allFinite(), "falloff field: barrier ", b, " point ", i, " is not finite");
    for (std::size_t i = 0; i + 1 < wall.size(); ++i) walls_.emplace_back(wall[i].cwiseProduct(s), wall[i + 1].cwiseProduct(s));
    for (std::size_t i = 1; i + 1 < wall.size(); ++i)
      joints_.push_back({wall[i - 1].cwiseProduct(s), wall[i].cwiseProduct(s), wall[i + 1].cwiseProduct(s)});
  }
  // A wall's end sees the region directly or not at all (no path bends twice).
  for (const auto& wall : options_.barriers)
    for (const Vec2& e : {wall.front(), wall.back()}) {
      const Vec2 es = e.cwiseProduct(s);
      Vec2 q;
      const double d = straight(es, q);
      ends_.emplace_back(es, blocked(es, q) ? std::numeric_limits<double>::infinity() : d);
    }
}

bool FalloffField::blocked(const Vec2& a, const Vec2& b) const {
  for (const auto& [p, q] : walls_)
    if (crosses(a, b, p, q)) return true;
  for (const auto& [p, j, q] : joints_)
    if (through_joint(a, b, p, j, q)) return true;
  return false;
}

double FalloffField::straight(const Vec2& p, Vec2& nearest) const {
  const auto& pts = scaled_;
  double d2 = std::numeric_limits<double>::infinity();
  const auto consider = [&](const Vec2& q) {
    if (const double e = (p - q).squaredNorm(); e < d2) {
      d2 = e;
      nearest = q;
    }
  };
  switch (region_.kind) {
    case FalloffRegion::Kind::kPoints:
      for (const Vec2& q : pts) consider(q);
      break;
    case FalloffRegion::Kind::kPolyline:
      for (std::size_t i = 0; i + 1 < pts.size(); ++i) consider(nearest_on_segment(p, pts[i], pts[i + 1]));
      break;
    case FalloffRegion::Kind::kPolygon: {
      bool inside = false;  // even-odd rule
      for (std::size_t i = 0, j = pts.size() - 1; i < pts.size(); j = i++) {
        consider(nearest_on_segment(p, pts[j], pts[i]));
        inside ^= detail::ray_crosses(p, pts[i], pts[j]);
      }
      if (inside) {
        nearest = p;
        return 0;
      }
      break;
    }
  }
  return std::sqrt(d2);
}

double FalloffField::distance(const Vec2& uv) const {
  const Vec2 p = uv.cwiseProduct(options_.scale);
  Vec2 q;
  return around_barriers(p, q, straight(p, q));
}

double FalloffField::around_barriers(const Vec2& p, const Vec2& q, double d) const {
  if (walls_.empty() || d == 0 || !blocked(p, q)) return d;
  return around_walls(p);
}

double FalloffField::around_walls(const Vec2& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [e, de] : ends_)
    if (std::isfinite(de) && !blocked(p, e)) best = std::min(best, (p - e).norm() + de);
  return best;
}

double FalloffField::weight(const Vec2& uv) const {
  ADM_CHECK(std::isfinite(uv.x()) && std::isfinite(uv.y()), "falloff field evaluated at a non-finite (u,v)");
  const Vec2 p = uv.cwiseProduct(options_.scale);
  // Outside the support box, or farther than the radius in a straight line: the weight is 0,
  // as the profile would give, since a way around a barrier is never shorter.
  if ((p.array() <= support_lo_.array()).any() || (p.array() >= support_hi_.array()).any()) return 0;
  Vec2 q;
  const double d = straight(p, q);
  if (d >= radius_) return 0;
  return falloff_profile(around_barriers(p, q, d) / radius_);
}

Vec3 FalloffField::eval(const Vec2& uv) const {
  const double w = weight(uv);
  if (w == 0) return Vec3::Zero();
  return w * (direction_field_ ? direction_field_->eval(uv) : direction_);
}

void FalloffField::eval_batch(std::span<const Vec2> uv, std::span<Vec3> out) const {
  ADM_CHECK(uv.size() == out.size(), "eval_batch: ", uv.size(), " points but room for ", out.size(), " values");
  if (uv.empty()) return;
  eval_batch_within(uv, out, bounds_of(uv));
}

void FalloffField::eval_batch_within(std::span<const Vec2> uv, std::span<Vec3> out, const UVBounds& bounds) const {
  ADM_CHECK(uv.size() == out.size(), "eval_batch: ", uv.size(), " points but room for ", out.size(), " values");
  if (uv.empty()) return;
  // The box in the scaled frame. Rounding is monotone, so scaling by a positive factor keeps
  // the order: the scaled bounding box of the points is their bounding box scaled (and a box
  // that contains theirs scales to one that contains the scaled points).
  const Vec2 lo = bounds.lo.cwiseProduct(options_.scale), hi = bounds.hi.cwiseProduct(options_.scale);
  // Whether every scaled point lies on or beyond one side of the support box: then weight()
  // returns 0 at each of them by its first test.
  if ((hi.array() <= support_lo_.array()).any() || (lo.array() >= support_hi_.array()).any()) {
    std::fill(out.begin(), out.end(), Vec3::Zero());
    return;
  }
  // The straight distance is 1-Lipschitz, so every point is at least d(c) - r from the region
  // (c the batch box's centre, r its half-diagonal), and a way around a barrier is never
  // shorter. With a margin far above the rounding of straight(), a batch beyond the radius
  // by that bound is zero, as weight()'s second test would find at each point.
  {
    const Vec2 c = (lo + hi) / 2;
    Vec2 nearest;
    if (straight(c, nearest) - (hi - lo).norm() / 2 >= radius_ * (1 + 1e-9) + 1e-12) {
      std::fill(out.begin(), out.end(), Vec3::Zero());
      return;
    }
  }
  const std::size_t n_elements = region_.kind == FalloffRegion::Kind::kPolyline ? scaled_.size() - 1 : scaled_.size();
  // Culling costs about four points' evaluations (each element's bounds at the box's corners),
  // so only batches of kMinCulled points or more pay for it (a split's vertex comes alone).
  if (uv.size() >= kMinCulled && n_elements <= kMaxCulled && walls_.size() <= kMaxCulled &&
      joints_.size() <= kMaxCulled) {
    eval_culled(uv, out, lo, hi);
    return;
  }
  for (std::size_t i = 0; i < uv.size(); ++i) {
    const Vec2 p = uv[i].cwiseProduct(options_.scale);
    // weight()'s first test, without its checks (done above).
    if ((p.array() <= support_lo_.array()).any() || (p.array() >= support_hi_.array()).any()) out[i] = Vec3::Zero();
    else out[i] = eval(uv[i]);
  }
}

// eval() at every point of a batch whose scaled points lie in the box [lo, hi], with the
// region's elements, the polygon's edges and the walls that cannot matter anywhere in the box
// left out. Each test left out is one whose outcome is known for the whole box, and the tests
// kept run in eval()'s order with its arguments, so every value is eval()'s bit for bit:
//   - the nearest element: every point of the box is within U = min over the elements of
//     their largest distance to a corner of the box (the distance to a point or a segment is
//     convex, so its maximum over the box is at a corner). An element farther than U from the
//     box (its bounding box's distance, a lower bound), with a relative margin of 1e-9 far
//     above the rounding, is strictly farther from every point than its nearest element, so
//     it is never straight()'s minimum (nor its first minimum, the nearest point it returns);
//   - the even-odd test: an edge entirely above or below the box in y never crosses a point's
//     ray (the comparisons are exact); one spanning the box's y range crosses every ray when it
//     lies right of the box, and none when it lies left of it (by a margin above the rounding
//     of its intersection); the others are tested per point. The parity is the XOR of them all;
//   - the walls: the path from a point to its nearest region point lies in the box grown by
//     U. A wall whose line has that grown box strictly on one side (by a margin above the
//     rounding of cross2) leaves both ends of every such path on one side, so crosses() is
//     false; a joint outside the grown box (by a margin) is not strictly inside any such path,
//     so through_joint() is false. When a kept wall blocks, the way around (around_walls())
//     is found as around_barriers() finds it, over every wall.
void FalloffField::eval_culled(std::span<const Vec2> uv, std::span<Vec3> out, const Vec2& lo, const Vec2& hi) const {
  const std::vector<Vec2>& pts = scaled_;
  const FalloffRegion::Kind kind = region_.kind;
  const std::size_t np = pts.size();
  // Element e: the point pts[e] (kPoints), the segment pts[e], pts[e + 1] (kPolyline), the edge
  // pts[prev(e)], pts[e] (kPolygon), each with straight()'s argument order.
  const auto ends = [&](std::size_t e) -> std::pair<const Vec2&, const Vec2&> {
    switch (kind) {
      case FalloffRegion::Kind::kPoints: return {pts[e], pts[e]};
      case FalloffRegion::Kind::kPolyline: return {pts[e], pts[e + 1]};
      case FalloffRegion::Kind::kPolygon: break;
    }
    return {pts[e == 0 ? np - 1 : e - 1], pts[e]};
  };
  const std::size_t n_elements = kind == FalloffRegion::Kind::kPolyline ? np - 1 : np;
  const std::array<Vec2, 4> corners{lo, Vec2(hi.x(), lo.y()), Vec2(lo.x(), hi.y()), hi};
  const auto distance_to = [&](const Vec2& c, std::size_t e) {
    const auto [a, b] = ends(e);
    return kind == FalloffRegion::Kind::kPoints ? (c - a).norm() : (c - detail::nearest_on_segment(c, a, b)).norm();
  };
  std::array<double, kMaxCulled> lower{};
  double upper = std::numeric_limits<double>::infinity();
  for (std::size_t e = 0; e < n_elements; ++e) {
    double far = 0;
    for (const Vec2& c : corners) far = std::max(far, distance_to(c, e));
    upper = std::min(upper, far);
    const auto [a, b] = ends(e);
    const Vec2 smin = a.cwiseMin(b), smax = a.cwiseMax(b);
    const Vec2 gap = (smin - hi).cwiseMax(lo - smax).cwiseMax(Vec2::Zero());
    lower[e] = gap.norm();
  }
  const double cut = upper * (1 + 1e-9) + 1e-100;
  std::array<std::uint8_t, kMaxCulled> near{};
  std::size_t n_near = 0;
  for (std::size_t e = 0; e < n_elements; ++e)
    if (lower[e] <= cut) near[n_near++] = static_cast<std::uint8_t>(e);
  // The polygon's edges in ray_crosses(p, pts[i], pts[j]) order: j = prev(i).
  bool parity = false;
  std::array<std::uint8_t, kMaxCulled> maybe{};
  std::size_t n_maybe = 0;
  if (kind == FalloffRegion::Kind::kPolygon)
    for (std::size_t i = 0; i < np; ++i) {
      const Vec2& a = pts[i];
      const Vec2& b = pts[i == 0 ? np - 1 : i - 1];
      if ((a.y() > hi.y() && b.y() > hi.y()) || (a.y() <= lo.y() && b.y() <= lo.y())) continue;  // never
      const bool spans = (a.y() > hi.y() && b.y() <= lo.y()) || (b.y() > hi.y() && a.y() <= lo.y());
      const double m = 1e-9 * (std::abs(a.x()) + std::abs(b.x())) + 1e-100;
      if (spans && std::max(a.x(), b.x()) + m < lo.x()) continue;  // left of every point: never
      if (spans && std::min(a.x(), b.x()) - m > hi.x()) {
        parity = !parity;  // right of every point: always
        continue;
      }
      maybe[n_maybe++] = static_cast<std::uint8_t>(i);
    }
  // The walls and joints that a path from the box to its nearest region points may meet.
  std::array<std::uint8_t, kMaxCulled> walls{}, joints{};
  std::size_t n_walls = 0, n_joints = 0;
  if (!walls_.empty()) {
    const Vec2 glo = lo.array() - cut, ghi = hi.array() + cut;
    const std::array<Vec2, 4> grown{glo, Vec2(ghi.x(), glo.y()), Vec2(glo.x(), ghi.y()), ghi};
    for (std::size_t w = 0; w < walls_.size(); ++w) {
      const auto& [a, b] = walls_[w];
      const Vec2 d = b - a;
      double smallest = std::numeric_limits<double>::infinity(), largest = -smallest, reach = 0;
      for (const Vec2& c : grown) {
        const double side = detail::cross2(d, c - a);
        smallest = std::min(smallest, side);
        largest = std::max(largest, side);
        reach = std::max(reach, (c - a).lpNorm<1>());
      }
      const double m = 1e-9 * d.lpNorm<1>() * reach + 1e-100;
      if (smallest > m || largest < -m) continue;  // the grown box on one side of the wall's line
      walls[n_walls++] = static_cast<std::uint8_t>(w);
    }
    const double m = 1e-9 * (1 + std::max(glo.cwiseAbs().maxCoeff(), ghi.cwiseAbs().maxCoeff()));
    for (std::size_t j = 0; j < joints_.size(); ++j) {
      const Vec2& c = joints_[j][1];
      if ((c.array() < glo.array() - m).any() || (c.array() > ghi.array() + m).any()) continue;
      joints[n_joints++] = static_cast<std::uint8_t>(j);
    }
  }
  const auto blocked_near = [&](const Vec2& a, const Vec2& b) {
    for (std::size_t k = 0; k < n_walls; ++k)
      if (const auto& [p, q] = walls_[walls[k]]; crosses(a, b, p, q)) return true;
    for (std::size_t k = 0; k < n_joints; ++k)
      if (const auto& [p, j, q] = joints_[joints[k]]; through_joint(a, b, p, j, q)) return true;
    return false;
  };
  std::size_t first = 0;
#if defined(ADM_FIELD_AVX2)
  if (kind == FalloffRegion::Kind::kPoints && walls_.empty() && !direction_field_ && detail::has_avx2()) {
    std::array<Vec2, kMaxCulled> points;
    for (std::size_t k = 0; k < n_near; ++k) points[k] = pts[near[k]];
    first = points_avx2(uv, out, options_.scale, support_lo_, support_hi_, points.data(), n_near, radius_, direction_);
  }
#endif
  for (std::size_t i = first; i < uv.size(); ++i) {
    const Vec2 p = uv[i].cwiseProduct(options_.scale);
    // weight(), test by test.
    if ((p.array() <= support_lo_.array()).any() || (p.array() >= support_hi_.array()).any()) {
      out[i] = Vec3::Zero();
      continue;
    }
    bool inside = parity;
    for (std::size_t k = 0; k < n_maybe; ++k) {
      const std::size_t e = maybe[k];
      inside ^= detail::ray_crosses(p, pts[e], pts[e == 0 ? np - 1 : e - 1]);
    }
    Vec2 q = p;
    double d = 0;
    if (!inside) {
      double d2 = std::numeric_limits<double>::infinity();
      for (std::size_t k = 0; k < n_near; ++k) {
        const auto [a, b] = ends(near[k]);
        const Vec2 c = kind == FalloffRegion::Kind::kPoints ? a : detail::nearest_on_segment(p, a, b);
        if (const double e = (p - c).squaredNorm(); e < d2) {
          d2 = e;
          q = c;
        }
      }
      d = std::sqrt(d2);
    }
    if (d >= radius_) {
      out[i] = Vec3::Zero();
      continue;
    }
    // around_barriers(p, q, d), its first test on the walls that can block (the same answer).
    const double path = walls_.empty() || d == 0 || !blocked_near(p, q) ? d : around_walls(p);
    const double w = profile(path / radius_);
    out[i] = w == 0 ? Vec3::Zero() : Vec3(w * (direction_field_ ? direction_field_->eval(uv[i]) : direction_));
  }
}

}  // namespace adm
