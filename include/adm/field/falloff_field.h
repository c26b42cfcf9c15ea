// Falloff fields for hand-designed deformations [GVV §3.4]: a direction times a weight that
// is 1 on a region of the (u,v) domain, decreases monotonically and smoothly (C2: the
// "smootherstep" 1 - (6t^5 - 15t^4 + 10t^3)) to 0 at distance `radius` from the region, and
// is exactly 0 beyond. The region is a set of points, a polyline, or a polygon (its inside
// included). The direction is a constant vector or itself a field.
#pragma once

#include <variant>
#include <vector>

#include "adm/field/vector_field.h"

namespace adm {

struct FalloffRegion {
  enum class Kind { kPoints, kPolyline, kPolygon };
  Kind kind = Kind::kPoints;
  std::vector<Vec2> points;
};

class FalloffField final : public VectorField {
 public:
  /// \throws InvalidInput for an empty region, a polyline with fewer than 2 or a polygon
  /// with fewer than 3 points, non-finite points, or radius <= 0.
  FalloffField(FalloffRegion region, double radius, Vec3 direction);
  FalloffField(FalloffRegion region, double radius, FieldPtr direction);

  [[nodiscard]] Vec3 eval(const Vec2& uv) const override;
  [[nodiscard]] std::string kind() const override { return "falloff"; }
  /// The weight in [0, 1] at uv.
  [[nodiscard]] double weight(const Vec2& uv) const;
  /// Distance from uv to the region (0 inside a polygon).
  [[nodiscard]] double distance(const Vec2& uv) const;

  [[nodiscard]] const FalloffRegion& region() const noexcept { return region_; }
  [[nodiscard]] double radius() const noexcept { return radius_; }
  /// The direction field, or null when the direction is the constant direction().
  [[nodiscard]] const FieldPtr& direction_field() const noexcept { return direction_field_; }
  [[nodiscard]] const Vec3& direction() const noexcept { return direction_; }

 private:
  FalloffRegion region_;
  double radius_;
  Vec3 direction_ = Vec3::Zero();
  FieldPtr direction_field_;
};

/// The falloff profile: 1 at t <= 0, 0 at t >= 1, smootherstep in between (C2, monotone).
[[nodiscard]] double falloff_profile(double t);

}  // namespace adm
