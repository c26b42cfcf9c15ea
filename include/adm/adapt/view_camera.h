// The camera of view-dependent adaptation: a rigid pose, a pinhole and a viewport in pixels.
//
// adm::adapt sits below adm::vision (vision -> face -> adapt), so it cannot use
// vision::Camera / vision::Pose; ViewCamera has the same fields and exactly the same
// conventions (include/adm/vision/camera.h, docs/vision.md), and vision::to_view_camera()
// converts a fitted camera (the one `adm fit` writes) into one:
//   - camera coordinates: OpenGL's, x right, y up, the centre of projection at the origin
//     looking down -z; a model point p goes to X = R p + t;
//   - pixels: origin at the top-left corner of the image, x right, y down;
//   - projection: x = cx + f X_x / (-X_z),  y = cy - f X_y / (-X_z).
// Units: R is a rotation, t and near are in model units (the model's cm for the face), focal,
// cx, cy in pixels, width and height in pixels.
//
// The view frustum is the set of points X with -X_z >= near whose projection lies in
// [0, width] x [0, height]: the intersection of five half-spaces, each linear in X
// (frustum_planes()), with no far plane.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Core>

#include "adm/core/types.h"

namespace adm {

struct ViewCamera {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< R (camera from model)
  Vec3 translation = Vec3(0, 0, -50);                       ///< t, model units
  double focal = 0;                                         ///< pixels, > 0
  double cx = 0, cy = 0;                                    ///< principal point, pixels
  int width = 0, height = 0;                                ///< viewport, pixels, > 0
  double near = 1e-3;  ///< near plane distance, model units, > 0

  /// X = R p + t.
  [[nodiscard]] Vec3 to_camera(const Vec3& p) const { return rotation * p + translation; }
  /// The centre of projection in model coordinates: -R^T t.
  [[nodiscard]] Vec3 centre() const { return -(rotation.transpose() * translation); }
  /// The pixel of camera-space X, its depth clamped to at least `near` (so any point has
  /// one; for points in front of the near plane this is the pinhole projection above).
  [[nodiscard]] Vec2 pixel(const Vec3& X) const {
    const double inv = 1.0 / std::max(-X.z(), near);
    return {cx + focal * X.x() * inv, cy - focal * X.y() * inv};
  }
};

/// \throws InvalidInput, naming the field, unless focal > 0, width > 0, height > 0,
/// near > 0, every value is finite and R is a rotation (|R^T R - I| <= 1e-6 entrywise,
/// det R > 0).
void check_view_camera(const ViewCamera& camera);

/// The frustum's half-spaces as (a, d) with a . X + d >= 0 inside, for camera-space X:
/// near, left (x >= 0), right (x <= width), top (y >= 0), bottom (y <= height).
struct FrustumPlane {
  Vec3 a;
  double d = 0;
  [[nodiscard]] double eval(const Vec3& X) const { return a.dot(X) + d; }
};
[[nodiscard]] std::array<FrustumPlane, 5> frustum_planes(const ViewCamera& camera);

}  // namespace adm
