// The camera of adm::vision: a pinhole camera and a rigid pose (docs/vision.md).
//
// Conventions (kept everywhere in adm::vision, the CLI and the viewer):
//   - Image: pixels, origin at the top-left corner of the top-left pixel, x right, y down; the
//     centre of pixel (i, j) is (i + 0.5, j + 0.5).
//   - Model: cm, +y up, +z toward the viewer, the subject's right is -x (the face's frame).
//   - Camera coordinates: OpenGL's: x right, y up, the centre of projection at the origin
//     looking down -z. A model point p goes to camera coordinates X = R p + t, so with R = I
//     and t = (0, 0, -d) the face looks straight into the camera from d cm away.
//   - Projection (no distortion):  x = cx + f X_x / (-X_z),   y = cy - f X_y / (-X_z):
//     the face's +y maps to the image's -y.
//   - Angles: R = Rz(roll) Ry(yaw) Rx(pitch) (rotations about the camera's axes, pitch
//     applied first). Positive yaw turns the face toward its left (+x: the image's right),
//     positive pitch tilts it down (the forehead toward the camera), positive roll tilts it counter-clockwise
//     as seen in the image.
#pragma once

#include <Eigen/Core>

#include "adm/adapt/view_camera.h"
#include "adm/core/types.h"

namespace adm::vision {

/// MediaPipe's geometry pipeline assumes a 63° vertical field of view; an uncalibrated fit
/// starts there and is regularised toward it.
inline constexpr double kDefaultVerticalFovDegrees = 63.0;

/// A pinhole camera: focal length and principal point in pixels, the image's size.
struct Camera {
  double focal = 0;  ///< pixels (> 0)
  double cx = 0, cy = 0;
  int width = 0, height = 0;

  /// The camera of an image: principal point at the centre, the focal length of the given
  /// vertical field of view. \throws InvalidInput for a non-positive size or an angle outside
  /// (0, 180).
  static Camera from_fov(int width, int height, double vertical_fov_degrees = kDefaultVerticalFovDegrees);
  /// The vertical field of view, degrees.
  [[nodiscard]] double vertical_fov_degrees() const;
};

/// A rigid pose: camera coordinates X = rotation p + translation.
struct Pose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Vec3 translation = Vec3(0, 0, -50);
};

struct YawPitchRoll {
  double yaw = 0, pitch = 0, roll = 0;  ///< degrees
};

/// R = Rz(roll) Ry(yaw) Rx(pitch), angles in degrees.
[[nodiscard]] Eigen::Matrix3d rotation_from_angles(const YawPitchRoll& a);
/// The inverse of rotation_from_angles, with yaw in [-90, 90] (at yaw = ±90 pitch and roll
/// share one degree of freedom; roll is then reported as 0). \pre R is a rotation.
[[nodiscard]] YawPitchRoll angles_from_rotation(const Eigen::Matrix3d& R);
/// The standard deviations of R's yaw, pitch and roll (degrees) for a covariance `C` (radians²)
/// of a rotation increment w in camera axes (R -> exp([w]x) R), by the delta method, the
/// angles' derivative by central differences. \pre R is a rotation.
[[nodiscard]] YawPitchRoll angles_std(const Eigen::Matrix3d& R, const Eigen::Matrix3d& C);
/// The geodesic angle between two rotations, degrees: the angle of A B^T.
[[nodiscard]] double rotation_angle_degrees(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B);

/// The pixel of a point in camera coordinates. \pre X.z() < 0 (in front of the camera).
[[nodiscard]] inline Vec2 project(const Camera& c, const Vec3& X) {
  const double inv = 1.0 / -X.z();
  return {c.cx + c.focal * X.x() * inv, c.cy - c.focal * X.y() * inv};
}
/// The pixel of a model point seen in pose `pose`.
[[nodiscard]] inline Vec2 project(const Camera& c, const Pose& pose, const Vec3& p) {
  return project(c, Vec3(pose.rotation * p + pose.translation));
}

/// The camera of view-dependent adaptation (adm/adapt/view_camera.h: the same conventions)
/// for this camera in this pose; `near` in model units.
[[nodiscard]] inline ViewCamera to_view_camera(const Camera& c, const Pose& pose, double near = 1e-3) {
  ViewCamera v;
  v.rotation = pose.rotation;
  v.translation = pose.translation;
  v.focal = c.focal;
  v.cx = c.cx;
  v.cy = c.cy;
  v.width = c.width;
  v.height = c.height;
  v.near = near;
  return v;
}

}  // namespace adm::vision
