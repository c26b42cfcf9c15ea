// Rotation matrices and their derivatives, shared by Model and SampledModel so that both
// evaluate the non-linear nodes with the same double-precision expressions. Private to
// adm::field (not installed).
#pragma once

#include <cmath>

#include "adm/core/types.h"

namespace adm::detail {

inline Eigen::Matrix3d rot_x(double a) {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return r;
}
inline Eigen::Matrix3d rot_y(double a) {
  Eigen::Matrix3d r;
  r << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return r;
}
inline Eigen::Matrix3d rot_z(double a) {
  Eigen::Matrix3d r;
  r << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return r;
}
inline Eigen::Matrix3d drot_x(double a) {
  Eigen::Matrix3d r;
  r << 0, 0, 0, 0, -std::sin(a), -std::cos(a), 0, std::cos(a), -std::sin(a);
  return r;
}
inline Eigen::Matrix3d drot_y(double a) {
  Eigen::Matrix3d r;
  r << -std::sin(a), 0, std::cos(a), 0, 0, 0, -std::cos(a), 0, -std::sin(a);
  return r;
}
inline Eigen::Matrix3d drot_z(double a) {
  Eigen::Matrix3d r;
  r << -std::sin(a), -std::cos(a), 0, std::cos(a), -std::sin(a), 0, 0, 0, 0;
  return r;
}

/// Rodrigues: v rotated about the unit axis a by the angle t.
inline Vec3 rotate(const Vec3& v, const Vec3& a, double t) {
  return v * std::cos(t) + a.cross(v) * std::sin(t) + a * a.dot(v) * (1 - std::cos(t));
}
/// The same with c = cos t and s = sin t given (bit-identical to rotate(v, a, t)), for many
/// vectors rotated by one angle.
inline Vec3 rotate(const Vec3& v, const Vec3& a, double c, double s) {
  return v * c + a.cross(v) * s + a * a.dot(v) * (1 - c);
}

}  // namespace adm::detail
