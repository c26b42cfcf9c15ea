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
  (void)eval_batch_within(uv, out, bounds_of(uv));
}

bool FalloffField::eval_batch_within(std::span<const Vec2> uv, std::span<Vec3> out, const UVBounds& bounds) const {
  ADM_CHECK(uv.size() == out.size(), "eval_batch: ", uv.size(), " points but room for ", out.size(), " values");
  if (uv.empty()) return true;
  // The box in the scaled frame. Rounding is monotone, so scaling by a positive factor keeps
  // the order: the scaled bounding box of the points is their bounding box scaled (and a box
  // that contains theirs scales to one that contains the scaled points).
  const Vec2 lo = bounds.lo.cwiseProduct(options_.scale), hi = bounds.hi.cwiseProduct(options_.scale);
  // Whether every scaled point lies on or beyond one side of the support box: then weight()
  // returns 0 at each of them by its first test.
  if ((hi.array() <= support_lo_.array()).any() || (lo.array() >= support_hi_.array()).any()) {
    std::fill(out.begin(), out.end(), Vec3::Zero());
    return true;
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
      return true;
    }
  }
  const std::size_t n_elements = region_.kind == FalloffRegion::Kind::kPolyline ? scaled_.size() - 1 : scaled_.size();
  // Culling costs about four points' evaluations (each element's bounds at the box's corners),
  // so only batches of kMinCulled points or more pay for it (a split's vertex comes alone).
  if (uv.size() >= kMinCulled && n_elements <= kMaxCulled && walls_.size() <= kMaxCulled &&
      joints_.size() <= kMaxCulled) {
    eval_culled(uv, out, lo, hi);
    return false;
  }
  for (std::size_t i = 0; i < uv.size(); ++i) {
    const Vec2 p = uv[i].cwiseProduct(options_.scale);
    // weight()'s first test, without its checks (done above).
    if ((p.array() <= support_lo_.array()).any() || (p.array() >= support_hi_.array()).any()) out[i] = Vec3::Zero();
    else out[i] = eval(uv[i]);
  }
  return false;
}

namespace {

constexpr std::size_t kCulledCapacity = 64;  // FalloffField::kMaxCulled (asserted in eval_culled)

// What eval_culled() keeps of a batch's tests (element, edge, wall and joint indices) and
// the parity of the edges that cross every point's ray.
struct Culled {
  bool parity = false;
  std::array<std::uint8_t, kCulledCapacity> near{};
  std::size_t n_near = 0;
  std::array<std::uint8_t, kCulledCapacity> maybe{};
  std::size_t n_maybe = 0;
  std::array<std::uint8_t, kCulledCapacity> walls{};
  std::size_t n_walls = 0;
  std::array<std::uint8_t, kCulledCapacity> joints{};
  std::size_t n_joints = 0;
};

// A falloff field's geometry as eval_culled() sees it: the region's points, walls and joints
// and the support box in the scaled frame.
struct Geometry {
  FalloffRegion::Kind kind;
  const std::vector<Vec2>* points;
  const std::vector<std::pair<Vec2, Vec2>>* walls;
  const std::vector<std::array<Vec2, 3>>* joints;
  const std::vector<std::pair<Vec2, double>>* ends;  // each wall end and its distance
  Vec2 scale, lo, hi;
  double radius;
  Vec3 direction;
  const VectorField* field;  // the direction field, or null
};

#if defined(ADM_FIELD_AVX2)
// culled_avx2()'s lane operations.
#define ADM_AVX2_INLINE [[gnu::always_inline]] __attribute__((target("avx2"))) inline
ADM_AVX2_INLINE __m256d gt(__m256d x, __m256d y) { return _mm256_cmp_pd(x, y, _CMP_GT_OQ); }
ADM_AVX2_INLINE __m256d lt(__m256d x, __m256d y) { return _mm256_cmp_pd(x, y, _CMP_LT_OQ); }
// cross2(u, v) = u.x v.y - u.y v.x
ADM_AVX2_INLINE __m256d cross(__m256d ux, __m256d uy, __m256d vx, __m256d vy) {
  return _mm256_sub_pd(_mm256_mul_pd(ux, vy), _mm256_mul_pd(uy, vx));
}
// (x > 0 && y < 0) || (x < 0 && y > 0)
ADM_AVX2_INLINE __m256d opposite(__m256d x, __m256d y) {
  const __m256d zero = _mm256_setzero_pd();
  return _mm256_or_pd(_mm256_and_pd(gt(x, zero), lt(y, zero)), _mm256_and_pd(lt(x, zero), gt(y, zero)));
}
// crosses(p, q, a, b) per lane.
ADM_AVX2_INLINE __m256d crosses4(__m256d px, __m256d py, __m256d qx, __m256d qy, const Vec2& a, const Vec2& b) {
  const __m256d ax = _mm256_set1_pd(a.x()), ay = _mm256_set1_pd(a.y());
  const __m256d bx = _mm256_set1_pd(b.x()), by = _mm256_set1_pd(b.y());
  const __m256d ex = _mm256_set1_pd(b.x() - a.x()), ey = _mm256_set1_pd(b.y() - a.y());
  const __m256d dx = _mm256_sub_pd(qx, px), dy = _mm256_sub_pd(qy, py);
  const __m256d d1 = cross(dx, dy, _mm256_sub_pd(ax, px), _mm256_sub_pd(ay, py));
  const __m256d d2 = cross(dx, dy, _mm256_sub_pd(bx, px), _mm256_sub_pd(by, py));
  const __m256d d3 = cross(ex, ey, _mm256_sub_pd(px, ax), _mm256_sub_pd(py, ay));
  const __m256d d4 = cross(ex, ey, _mm256_sub_pd(qx, ax), _mm256_sub_pd(qy, ay));
  return _mm256_and_pd(opposite(d1, d2), opposite(d3, d4));
}
// through_joint(p, q, a, j, b) per lane.
ADM_AVX2_INLINE __m256d through_joint4(__m256d px, __m256d py, __m256d qx, __m256d qy, const Vec2& a, const Vec2& j,
                                       const Vec2& b) {
  const __m256d zero = _mm256_setzero_pd();
  const __m256d dx = _mm256_sub_pd(qx, px), dy = _mm256_sub_pd(qy, py);
  const __m256d jx = _mm256_set1_pd(j.x()), jy = _mm256_set1_pd(j.y());
  const __m256d jpx = _mm256_sub_pd(jx, px), jpy = _mm256_sub_pd(jy, py);
  const __m256d on = _mm256_cmp_pd(cross(dx, dy, jpx, jpy), zero, _CMP_EQ_OQ);
  const __m256d after_p = gt(_mm256_add_pd(_mm256_mul_pd(jpx, dx), _mm256_mul_pd(jpy, dy)), zero);
  const __m256d before_q =
      gt(_mm256_add_pd(_mm256_mul_pd(_mm256_sub_pd(qx, jx), dx), _mm256_mul_pd(_mm256_sub_pd(qy, jy), dy)), zero);
  const __m256d da = cross(dx, dy, _mm256_sub_pd(_mm256_set1_pd(a.x()), px), _mm256_sub_pd(_mm256_set1_pd(a.y()), py));
  const __m256d db = cross(dx, dy, _mm256_sub_pd(_mm256_set1_pd(b.x()), px), _mm256_sub_pd(_mm256_set1_pd(b.y()), py));
  return _mm256_and_pd(_mm256_and_pd(on, after_p), _mm256_and_pd(before_q, opposite(da, db)));
}
#undef ADM_AVX2_INLINE

// eval_culled()'s per-point loop, four points at a time, for the first uv.size() / 4 * 4
// points (the caller does the rest). Per lane, the loop's operations in its order on its
// operands, with no FMA (adm_field is built with -ffp-contract=off, and these are separate
// multiplies and adds), so every value is the scalar loop's bit for bit:
//   - the support box test, on the scaled point;
//   - the parity: ray_crosses() per kept edge, (a.y > p.y) != (b.y > p.y) and
//     p.x < (b.x - a.x) (p.y - a.y) / (b.y - a.y) + a.x; an edge with a.y == b.y never
//     crosses (its first test is false at every point), so it is left out;
//   - the nearest kept element: for a point, the point itself; for a segment,
//     nearest_on_segment(), t = clamp((p - a).d / l2, 0, 1) (0 when l2 = 0) and a + t d, and
//     (p - c).squaredNorm() = dx dx + dy dy, the first minimum kept; inside the polygon,
//     d = 0 and q = p; sqrt; the radius test;
//   - the walls: crosses() and through_joint() over the kept ones, each cross2 u.x v.y -
//     u.y v.x and each dot u.x v.x + u.y v.y as planar.h writes them; a lane they block goes
//     around the walls as around_walls() does, over every wall, joint and end;
//   - the profile's expression and clamp (as profile()), w * direction, and +0 where the loop
//     returns Vec3::Zero().
// Lanes the loop leaves early (outside the support box, beyond the radius) go through the
// later steps too, on their point clamped into the support box (a lane kept lies strictly
// inside it, so its point is unchanged), and the profile is taken of min(path, radius): every
// intermediate is bounded, so a discarded lane raises no floating-point exception that the
// loop would not (a caller may trap them). Their results are discarded.
__attribute__((target("avx2"))) std::size_t culled_avx2(std::span<const Vec2> uv, std::span<Vec3> out,
                                                        const Culled& c, const Geometry& g) {
  const std::size_t n4 = uv.size() / 4 * 4;
  const std::vector<Vec2>& pts = *g.points;
  const std::size_t np = pts.size();
  const FalloffRegion::Kind kind = g.kind;
  const bool points = kind == FalloffRegion::Kind::kPoints;
  // The kept elements: a, d = b - a and l2 = d.squaredNorm() (computed as nearest_on_segment does).
  struct Element {
    double ax, ay, dx, dy, l2;
  };
  std::array<Element, kCulledCapacity> elements;
  for (std::size_t k = 0; k < c.n_near; ++k) {
    const std::size_t e = c.near[k];
    const Vec2& a = kind == FalloffRegion::Kind::kPolygon ? pts[e == 0 ? np - 1 : e - 1] : pts[e];
    const Vec2& b = kind == FalloffRegion::Kind::kPolyline ? pts[e + 1] : pts[e];
    const Vec2 d = b - a;
    elements[k] = {a.x(), a.y(), d.x(), d.y(), d.squaredNorm()};
  }
  // The kept edges that can cross a ray: a = pts[e], b = pts[prev(e)] (ray_crosses' order).
  std::array<std::array<double, 4>, kCulledCapacity> edges;  // a.x, a.y, b.x, b.y
  std::size_t n_edges = 0;
  for (std::size_t k = 0; k < c.n_maybe; ++k) {
    const std::size_t e = c.maybe[k];
    const Vec2& a = pts[e];
    const Vec2& b = pts[e == 0 ? np - 1 : e - 1];
    if (a.y() != b.y()) edges[n_edges++] = {a.x(), a.y(), b.x(), b.y()};
  }
  const Vec2& scale = g.scale;
  const __m256d sx = _mm256_set1_pd(scale.x()), sy = _mm256_set1_pd(scale.y());
  const __m256d lox = _mm256_set1_pd(g.lo.x()), loy = _mm256_set1_pd(g.lo.y());
  const __m256d hix = _mm256_set1_pd(g.hi.x()), hiy = _mm256_set1_pd(g.hi.y());
  const __m256d r = _mm256_set1_pd(g.radius), zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1);
  const __m256d six = _mm256_set1_pd(6), fifteen = _mm256_set1_pd(15), ten = _mm256_set1_pd(10);
  const __m256d inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
  const __m256d parity = c.parity ? _mm256_castsi256_pd(_mm256_set1_epi64x(-1)) : zero;
  alignas(32) double w[4];
  for (std::size_t i = 0; i < n4; i += 4) {
    const double* q4 = uv[i].data();  // u0 v0 u1 v1 | u2 v2 u3 v3
    const __m256d ab = _mm256_loadu_pd(q4), cd = _mm256_loadu_pd(q4 + 4);
    const __m256d u = _mm256_permute4x64_pd(_mm256_unpacklo_pd(ab, cd), 0xD8);  // u0 u1 u2 u3
    const __m256d v = _mm256_permute4x64_pd(_mm256_unpackhi_pd(ab, cd), 0xD8);
    const __m256d px0 = _mm256_mul_pd(u, sx), py0 = _mm256_mul_pd(v, sy);
    // The support box test: out where any coordinate is <= lo or >= hi.
    const __m256d outside = _mm256_or_pd(
        _mm256_or_pd(_mm256_cmp_pd(px0, lox, _CMP_LE_OQ), _mm256_cmp_pd(py0, loy, _CMP_LE_OQ)),
        _mm256_or_pd(_mm256_cmp_pd(px0, hix, _CMP_GE_OQ), _mm256_cmp_pd(py0, hiy, _CMP_GE_OQ)));
    const __m256d px = _mm256_min_pd(_mm256_max_pd(px0, lox), hix), py = _mm256_min_pd(_mm256_max_pd(py0, loy), hiy);
    __m256d inside = parity;
    for (std::size_t k = 0; k < n_edges; ++k) {
      const auto& [ax, ay, bx, by] = edges[k];
      const __m256d vax = _mm256_set1_pd(ax), vay = _mm256_set1_pd(ay);
      const __m256d spans = _mm256_xor_pd(gt(vay, py), gt(_mm256_set1_pd(by), py));
      const __m256d x = _mm256_add_pd(
          _mm256_div_pd(_mm256_mul_pd(_mm256_set1_pd(bx - ax), _mm256_sub_pd(py, vay)), _mm256_set1_pd(by - ay)), vax);
      inside = _mm256_xor_pd(inside, _mm256_and_pd(spans, lt(px, x)));
    }
    __m256d d2 = inf, qx = px, qy = py;
    // Every lane inside the polygon: the loop finds no nearest element (d = 0, q = p).
    const std::size_t n_near = _mm256_movemask_pd(inside) == 0xF ? 0 : c.n_near;
    for (std::size_t k = 0; k < n_near; ++k) {
      const Element& e = elements[k];
      const __m256d ax = _mm256_set1_pd(e.ax), ay = _mm256_set1_pd(e.ay);
      __m256d ex = ax, ey = ay;
      if (!points) {
        const __m256d dx = _mm256_set1_pd(e.dx), dy = _mm256_set1_pd(e.dy);
        __m256d t = zero;
        if (e.l2 > 0) {
          const __m256d dot = _mm256_add_pd(_mm256_mul_pd(_mm256_sub_pd(px, ax), dx), _mm256_mul_pd(_mm256_sub_pd(py, ay), dy));
          t = _mm256_div_pd(dot, _mm256_set1_pd(e.l2));
          // std::clamp(t, 0, 1): t < 0 ? 0 : (1 < t ? 1 : t)
          t = _mm256_blendv_pd(_mm256_blendv_pd(t, one, lt(one, t)), zero, lt(t, zero));
        }
        ex = _mm256_add_pd(ax, _mm256_mul_pd(t, dx));
        ey = _mm256_add_pd(ay, _mm256_mul_pd(t, dy));
      }
      const __m256d dx = _mm256_sub_pd(px, ex), dy = _mm256_sub_pd(py, ey);
      const __m256d e2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
      const __m256d nearer = lt(e2, d2);
      d2 = _mm256_blendv_pd(d2, e2, nearer);
      qx = _mm256_blendv_pd(qx, ex, nearer);
      qy = _mm256_blendv_pd(qy, ey, nearer);
    }
    const __m256d d = _mm256_blendv_pd(_mm256_sqrt_pd(d2), zero, inside);
    qx = _mm256_blendv_pd(qx, px, inside);
    qy = _mm256_blendv_pd(qy, py, inside);
    const __m256d dead = _mm256_or_pd(outside, _mm256_cmp_pd(d, r, _CMP_GE_OQ));
    __m256d path = d;
    // The lanes whose path the walls may block: kept, at d != 0 (the others do not ask).
    const __m256d ask = _mm256_andnot_pd(dead, _mm256_cmp_pd(d, zero, _CMP_NEQ_UQ));
    if (c.n_walls + c.n_joints > 0 && _mm256_movemask_pd(ask) != 0) {
      __m256d blocked = zero;
      for (std::size_t k = 0; k < c.n_walls; ++k) {
        const auto& [a, b] = (*g.walls)[c.walls[k]];
        blocked = _mm256_or_pd(blocked, crosses4(px, py, qx, qy, a, b));
      }
      for (std::size_t k = 0; k < c.n_joints; ++k) {
        const auto& [a, j, b] = (*g.joints)[c.joints[k]];
        blocked = _mm256_or_pd(blocked, through_joint4(px, py, qx, qy, a, j, b));
      }
      // around_barriers(): a kept lane at d != 0 that a wall blocks goes around the walls
      // (around_walls()): the shortest |p - e| + d(e) over the ends e that p sees, every
      // wall and joint tested, the minimum as std::min takes it.
      const __m256d go_around = _mm256_and_pd(ask, blocked);
      if (_mm256_movemask_pd(go_around) != 0) {
        __m256d best = inf;
        for (const auto& [e, de] : *g.ends) {
          if (!std::isfinite(de)) continue;
          const __m256d ex = _mm256_set1_pd(e.x()), ey = _mm256_set1_pd(e.y());
          __m256d hidden = zero;
          for (const auto& [a, b] : *g.walls) hidden = _mm256_or_pd(hidden, crosses4(px, py, ex, ey, a, b));
          for (const auto& [a, j, b] : *g.joints) hidden = _mm256_or_pd(hidden, through_joint4(px, py, ex, ey, a, j, b));
          const __m256d dx = _mm256_sub_pd(px, ex), dy = _mm256_sub_pd(py, ey);
          const __m256d way = _mm256_add_pd(_mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy))),
                                            _mm256_set1_pd(de));
          best = _mm256_blendv_pd(best, way, _mm256_andnot_pd(hidden, lt(way, best)));
        }
        path = _mm256_blendv_pd(path, best, go_around);
      }
    }
    // profile(path / radius): 1 where !(t > 0), 0 where t >= 1, else the clamped polynomial.
    // min(path, radius) leaves t as it is where path < radius and keeps the other lanes from
    // overflowing (path / radius, then t^3), which the loop never computes.
    const __m256d t = _mm256_div_pd(_mm256_min_pd(path, r), r);
    const __m256d t3 = _mm256_mul_pd(_mm256_mul_pd(t, t), t);
    const __m256d inner = _mm256_add_pd(_mm256_mul_pd(t, _mm256_sub_pd(_mm256_mul_pd(six, t), fifteen)), ten);
    const __m256d poly = _mm256_sub_pd(one, _mm256_mul_pd(t3, inner));
    // std::clamp(x, 0, 1): x < 0 ? 0 : (1 < x ? 1 : x).
    __m256d prof = _mm256_blendv_pd(poly, one, lt(one, poly));
    prof = _mm256_blendv_pd(prof, zero, lt(poly, zero));
    prof = _mm256_blendv_pd(prof, zero, _mm256_cmp_pd(t, one, _CMP_GE_OQ));
    prof = _mm256_blendv_pd(prof, one, _mm256_cmp_pd(t, zero, _CMP_NGT_UQ));
    prof = _mm256_blendv_pd(prof, zero, dead);
    _mm256_store_pd(w, prof);
    for (std::size_t k = 0; k < 4; ++k)
      out[i + k] = w[k] == 0 ? Vec3::Zero() : Vec3(w[k] * (g.field ? g.field->eval(uv[i + k]) : g.direction));
  }
  return n4;
}
#endif

}  // namespace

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
  static_assert(kCulledCapacity == kMaxCulled);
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
  // In squared distances, so that an element costs no square root: a corner's distance to
  // the element is taken to a point of it (the nearest, found with 1 / l2: any point of the
  // element bounds the distance from above, and the rounding is far inside the margin).
  std::array<double, kMaxCulled> lower2{};
  double upper2 = std::numeric_limits<double>::infinity();
  for (std::size_t e = 0; e < n_elements; ++e) {
    const auto [a, b] = ends(e);
    const Vec2 d = b - a;
    const double l2 = d.squaredNorm(), inv = l2 > 0 ? 1 / l2 : 0;  // a point: d = 0, the point a
    double far2 = 0;
    for (const Vec2& c : corners) {
      const Vec2 x = a + std::clamp((c - a).dot(d) * inv, 0.0, 1.0) * d;
      far2 = std::max(far2, (c - x).squaredNorm());
    }
    upper2 = std::min(upper2, far2);
    const Vec2 smin = a.cwiseMin(b), smax = a.cwiseMax(b);
    const Vec2 gap = (smin - hi).cwiseMax(lo - smax).cwiseMax(Vec2::Zero());
    lower2[e] = gap.squaredNorm();
  }
  const double cut = std::sqrt(upper2) * (1 + 1e-9) + 1e-100;
  Culled lists;
  bool& parity = lists.parity;
  auto& near = lists.near;
  auto& maybe = lists.maybe;
  auto& walls = lists.walls;
  auto& joints = lists.joints;
  std::size_t& n_near = lists.n_near;
  std::size_t& n_maybe = lists.n_maybe;
  std::size_t& n_walls = lists.n_walls;
  std::size_t& n_joints = lists.n_joints;
  for (std::size_t e = 0; e < n_elements; ++e)
    if (lower2[e] <= cut * cut) near[n_near++] = static_cast<std::uint8_t>(e);
  // The polygon's edges in ray_crosses(p, pts[i], pts[j]) order: j = prev(i).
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
  if (detail::has_avx2()) {
    const Geometry g{kind,        &pts,        &walls_,     &joints_,   &ends_,     options_.scale,
                     support_lo_, support_hi_, radius_, direction_, direction_field_.get()};
    first = culled_avx2(uv, out, lists, g);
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
