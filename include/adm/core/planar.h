// Small exact-as-double predicates in the plane, shared by the (u,v) code of adm::field and
// adm::face (point location, falloff distances, domain tests).
#pragma once

#include <algorithm>
#include <vector>

#include "adm/core/types.h"

namespace adm::detail {

/// The z component of the cross product: twice the signed area of (0, a, b).
[[nodiscard]] inline double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// The point of segment ab nearest p (a when the segment is a point).
[[nodiscard]] inline Vec2 nearest_on_segment(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 d = b - a;
  const double l2 = d.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return a + t * d;
}

/// Whether the ray from p toward +x crosses edge ab (half-open in y, so a vertex on the ray is
/// counted once): the even-odd rule's step.
[[nodiscard]] inline bool ray_crosses(const Vec2& p, const Vec2& a, const Vec2& b) {
  return (a.y() > p.y()) != (b.y() > p.y()) && p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x();
}

/// p inside the closed polygon (even-odd rule; its boundary may go either way).
[[nodiscard]] inline bool inside_polygon(const std::vector<Vec2>& polygon, const Vec2& p) {
  bool in = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) in ^= ray_crosses(p, polygon[i], polygon[j]);
  return in;
}

}  // namespace adm::detail
