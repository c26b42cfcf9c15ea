// Falloff fields for hand-designed deformations [GVV §3.4]: a direction times a weight that
// is 1 on a region of the (u,v) domain, decreases monotonically and smoothly (C2: the
// "smootherstep" 1 - (6t^5 - 15t^4 + 10t^3)) to 0 at distance `radius` from the region, and
// is exactly 0 beyond. The region is a set of points, a polyline, or a polygon (its inside
// included). The direction is a constant vector or itself a field.
//
// Options shape the distance:
//   scale     distances are measured as |diag(scale) (p - q)|, so radii can be given in the
//             surface's units where the (u,v) map is not isotropic (on the face, about
//             (15.8, 20.8) cm per (u,v) unit: radii in cm);
//   barriers  walls in (u,v) that a path from a point to the region may not cross, such as
//             the slit of a closed mouth, so that the upper lip does not follow a region on
//             the lower lip a fraction of a millimetre away in (u,v). A point whose straight
//             path to its nearest region point crosses a wall goes around a wall's end e:
//             its distance is min over the ends e it sees of |p - e| + d(e) (one bend: the
//             geodesic distance when the wall is one segment and the region is in sight of its
//             ends, an upper bound of it otherwise). A path that only touches a wall at an
//             end is not blocked; one through a joint of a wall's polyline is, when it passes
//             from one side of the wall to the other there (a polyline has no gap at a joint).
#pragma once

#include <array>
#include <variant>
#include <vector>

#include "adm/field/vector_field.h"

namespace adm {

struct FalloffRegion {
  enum class Kind { kPoints, kPolyline, kPolygon };
  Kind kind = Kind::kPoints;
  std::vector<Vec2> points;
};

struct FalloffOptions {
  /// The metric's per-axis scale, both > 0; (1, 1) measures in (u,v).
  Vec2 scale = Vec2(1, 1);
  /// Walls, each a polyline of at least 2 points in (u,v).
  std::vector<std::vector<Vec2>> barriers;
};

class FalloffField final : public VectorField {
 public:
  /// \throws InvalidInput for an empty region, a polyline with fewer than 2 or a polygon
  /// with fewer than 3 points, non-finite points, radius <= 0, a scale that is not positive
  /// and finite, or a barrier with fewer than 2 or non-finite points.
  FalloffField(FalloffRegion region, double radius, Vec3 direction, const FalloffOptions& options = {});
  FalloffField(FalloffRegion region, double radius, FieldPtr direction, const FalloffOptions& options = {});

  [[nodiscard]] Vec3 eval(const Vec2& uv) const override;
  /// eval() at every point, bit-identical to it; a batch whose bounding box misses the support
  /// box (support_lo(), support_hi()) is zero without a distance computed.
  /// \throws InvalidInput for a non-finite uv (as eval()).
  void eval_batch(std::span<const Vec2> uv, std::span<Vec3> out) const override;
  /// eval_batch() with the batch's box given (VectorField::eval_batch_within): the box is what
  /// the support and distance tests cull by, so a larger box culls less but gives the same
  /// values.
  /// \returns true when the support box or the distance bound culled the whole batch.
  bool eval_batch_within(std::span<const Vec2> uv, std::span<Vec3> out, const UVBounds& bounds) const override;
  [[nodiscard]] std::string kind() const override { return "falloff"; }
  /// A box in (u,v) outside which the weight (and the value) is exactly 0: the region's
  /// bounding box grown by the radius in the options' metric, and by a relative 1e-12 so that
  /// a point the box leaves out is left out of the scaled box eval() tests too.
  [[nodiscard]] Vec2 support_lo() const noexcept { return support_uv_lo_; }
  [[nodiscard]] Vec2 support_hi() const noexcept { return support_uv_hi_; }
  /// The weight in [0, 1] at uv.
  [[nodiscard]] double weight(const Vec2& uv) const;
  /// Distance from uv to the region (0 inside a polygon), in the options' metric and around
  /// its barriers (infinite when every path is walled off).
  [[nodiscard]] double distance(const Vec2& uv) const;

  [[nodiscard]] const FalloffRegion& region() const noexcept { return region_; }
  [[nodiscard]] double radius() const noexcept { return radius_; }
  /// The direction field, or null when the direction is the constant direction().
  [[nodiscard]] const FieldPtr& direction_field() const noexcept { return direction_field_; }
  [[nodiscard]] const Vec3& direction() const noexcept { return direction_; }
  [[nodiscard]] const FalloffOptions& options() const noexcept { return options_; }

 private:
  void init();
  // Straight distance in the scaled frame to the region, and the nearest region point.
  [[nodiscard]] double straight(const Vec2& p, Vec2& nearest) const;
  [[nodiscard]] bool blocked(const Vec2& a, const Vec2& b) const;
  /// eval_batch() for a batch whose scaled points lie in [lo, hi], with the tests whose outcome
  /// is known for the whole box left out (eval()'s values bit for bit; falloff_field.cpp).
  void eval_culled(std::span<const Vec2> uv, std::span<Vec3> out, const Vec2& lo, const Vec2& hi) const;
  /// The most region elements, walls and joints eval_culled() takes (more: point by point),
  /// and the fewest points of a batch it is used for (fewer: point by point).
  static constexpr std::size_t kMaxCulled = 64, kMinCulled = 16;
  /// The distance from p (scaled frame) given its straight distance d to the nearest region
  /// point q: d itself, or the shortest way around the barriers when they block p-q.
  [[nodiscard]] double around_barriers(const Vec2& p, const Vec2& q, double d) const;
  /// around_barriers() once p's straight path is known to be blocked: around a wall's end.
  [[nodiscard]] double around_walls(const Vec2& p) const;

  FalloffRegion region_;
  double radius_;
  Vec3 direction_ = Vec3::Zero();
  FieldPtr direction_field_;
  FalloffOptions options_;
  // In the scaled frame: the region's points, the walls' segments, their ends and d(end).
  std::vector<Vec2> scaled_;
  std::vector<std::pair<Vec2, Vec2>> walls_;
  std::vector<std::array<Vec2, 3>> joints_;  // each wall's interior points with their neighbours
  std::vector<std::pair<Vec2, double>> ends_;
  // The region's bounding box grown by the radius: the weight is 0 outside it (every path is
  // at least the straight distance, which is at least the distance to the box).
  Vec2 support_lo_, support_hi_;
  Vec2 support_uv_lo_, support_uv_hi_;  // the same box in (u,v), grown slightly
};

/// The falloff profile: 1 at t <= 0, 0 at t >= 1, smootherstep in between (C2, monotone).
[[nodiscard]] double falloff_profile(double t);

}  // namespace adm
