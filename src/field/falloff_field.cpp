#include "adm/field/falloff_field.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "adm/core/check.h"

namespace adm {

double falloff_profile(double t) {
  if (!(t > 0)) return 1;
  if (t >= 1) return 0;
  return std::clamp(1 - t * t * t * (t * (6 * t - 15) + 10), 0.0, 1.0);
}

namespace {

double segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 d = b - a;
  const double l2 = d.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (a + t * d - p).norm();
}

void check_region(const FalloffRegion& r, double radius) {
  const std::size_t need = r.kind == FalloffRegion::Kind::kPoints ? 1 : r.kind == FalloffRegion::Kind::kPolyline ? 2 : 3;
  ADM_CHECK(r.points.size() >= need, "falloff field: the region needs at least ", need, " points, got ", r.points.size());
  for (std::size_t i = 0; i < r.points.size(); ++i)
    ADM_CHECK(r.points[i].allFinite(), "falloff field: region point ", i, " is not finite");
  ADM_CHECK(std::isfinite(radius) && radius > 0, "falloff field: radius ", radius, " must be positive");
}

}  // namespace

FalloffField::FalloffField(FalloffRegion region, double radius, Vec3 direction)
    : region_(std::move(region)), radius_(radius), direction_(direction) {
  check_region(region_, radius_);
  ADM_CHECK(direction_.allFinite(), "falloff field: the direction is not finite");
}

FalloffField::FalloffField(FalloffRegion region, double radius, FieldPtr direction)
    : region_(std::move(region)), radius_(radius), direction_field_(std::move(direction)) {
  check_region(region_, radius_);
  ADM_CHECK(direction_field_ != nullptr, "falloff field: no direction field given");
}

double FalloffField::distance(const Vec2& p) const {
  const auto& pts = region_.points;
  double d = std::numeric_limits<double>::infinity();
  switch (region_.kind) {
    case FalloffRegion::Kind::kPoints:
      for (const Vec2& q : pts) d = std::min(d, (p - q).norm());
      return d;
    case FalloffRegion::Kind::kPolyline:
      for (std::size_t i = 0; i + 1 < pts.size(); ++i) d = std::min(d, segment_distance(p, pts[i], pts[i + 1]));
      return d;
    case FalloffRegion::Kind::kPolygon: {
      bool inside = false;  // even-odd rule
      for (std::size_t i = 0, j = pts.size() - 1; i < pts.size(); j = i++) {
        d = std::min(d, segment_distance(p, pts[j], pts[i]));
        if ((pts[i].y() > p.y()) != (pts[j].y() > p.y()) &&
            p.x() < (pts[j].x() - pts[i].x()) * (p.y() - pts[i].y()) / (pts[j].y() - pts[i].y()) + pts[i].x())
          inside = !inside;
      }
      return inside ? 0 : d;
    }
  }
  return d;
}

double FalloffField::weight(const Vec2& uv) const {
  ADM_CHECK(std::isfinite(uv.x()) && std::isfinite(uv.y()), "falloff field evaluated at a non-finite (u,v)");
  return falloff_profile(distance(uv) / radius_);
}

Vec3 FalloffField::eval(const Vec2& uv) const {
  const double w = weight(uv);
  if (w == 0) return Vec3::Zero();
  return w * (direction_field_ ? direction_field_->eval(uv) : direction_);
}

}  // namespace adm
