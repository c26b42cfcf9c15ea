#include "adm/vision/camera.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "adm/core/check.h"

namespace adm::vision {

namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
}

Camera Camera::from_fov(int width, int height, double vertical_fov_degrees) {
  ADM_CHECK(width > 0 && height > 0, "camera: the image size ", width, " x ", height, " must be positive");
  ADM_CHECK(std::isfinite(vertical_fov_degrees) && vertical_fov_degrees > 0 && vertical_fov_degrees < 180,
            "camera: the vertical field of view ", vertical_fov_degrees, "° must be in (0, 180)");
  Camera c;
  c.width = width;
  c.height = height;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  c.focal = 0.5 * height / std::tan(0.5 * vertical_fov_degrees * kDeg);
  return c;
}

double Camera::vertical_fov_degrees() const { return 2.0 * std::atan(0.5 * height / focal) / kDeg; }

Eigen::Matrix3d rotation_from_angles(const YawPitchRoll& a) {
  return (Eigen::AngleAxisd(a.roll * kDeg, Vec3::UnitZ()) * Eigen::AngleAxisd(a.yaw * kDeg, Vec3::UnitY()) *
          Eigen::AngleAxisd(a.pitch * kDeg, Vec3::UnitX()))
      .toRotationMatrix();
}

YawPitchRoll angles_std(const Eigen::Matrix3d& R, const Eigen::Matrix3d& C) {
  Eigen::Matrix3d G;
  const double h = 1e-6;
  for (int a = 0; a < 3; ++a) {
    const Eigen::Matrix3d Rp = Eigen::AngleAxisd(h, Vec3::Unit(a)).toRotationMatrix() * R;
    const Eigen::Matrix3d Rm = Eigen::AngleAxisd(-h, Vec3::Unit(a)).toRotationMatrix() * R;
    const YawPitchRoll p = angles_from_rotation(Rp), m = angles_from_rotation(Rm);
    G.col(a) = Vec3(p.yaw - m.yaw, p.pitch - m.pitch, p.roll - m.roll) / (2 * h);  // degrees per radian
  }
  const Eigen::Matrix3d Ca = G * C * G.transpose();
  return {std::sqrt(std::max(Ca(0, 0), 0.0)), std::sqrt(std::max(Ca(1, 1), 0.0)), std::sqrt(std::max(Ca(2, 2), 0.0))};
}

YawPitchRoll angles_from_rotation(const Eigen::Matrix3d& R) {
  // R = Rz(c) Ry(b) Rx(a):  R(2,0) = -sin b,  R(2,1) = cos b sin a,  R(2,2) = cos b cos a,
  // R(1,0) = sin c cos b,   R(0,0) = cos c cos b.
  YawPitchRoll out;
  const double sb = std::clamp(-R(2, 0), -1.0, 1.0);
  out.yaw = std::asin(sb) / kDeg;
  const double cb = std::sqrt(R(2, 1) * R(2, 1) + R(2, 2) * R(2, 2));
  if (cb > 1e-12) {
    out.pitch = std::atan2(R(2, 1), R(2, 2)) / kDeg;
    out.roll = std::atan2(R(1, 0), R(0, 0)) / kDeg;
  } else {  // gimbal lock: only pitch - roll (yaw = +90) or pitch + roll (yaw = -90) is defined
    out.roll = 0;
    out.pitch = std::atan2(-R(1, 2), R(1, 1)) / kDeg;
  }
  return out;
}

double rotation_angle_degrees(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  const Eigen::Matrix3d D = A * B.transpose();
  // atan2 of |axis sin| and cos is accurate at small angles, where acos((tr - 1) / 2) is not.
  const Vec3 s(D(2, 1) - D(1, 2), D(0, 2) - D(2, 0), D(1, 0) - D(0, 1));
  return std::atan2(0.5 * s.norm(), 0.5 * (D.trace() - 1.0)) / kDeg;
}

}  // namespace adm::vision
