#include "adm/adapt/view_camera.h"

#include <Eigen/LU>

#include "adm/core/check.h"

namespace adm {

void check_view_camera(const ViewCamera& c) {
  ADM_CHECK(std::isfinite(c.focal) && c.focal > 0, "camera: the focal length ", c.focal,
            " px must be positive and finite");
  ADM_CHECK(c.width > 0 && c.height > 0, "camera: the viewport ", c.width, " x ", c.height, " px must be positive");
  ADM_CHECK(std::isfinite(c.cx) && std::isfinite(c.cy), "camera: the principal point (", c.cx, ", ", c.cy,
            ") px is not finite");
  ADM_CHECK(std::isfinite(c.near) && c.near > 0, "camera: the near distance ", c.near, " must be positive and finite");
  ADM_CHECK(c.translation.allFinite(), "camera: the pose's translation (", c.translation.x(), ", ", c.translation.y(),
            ", ", c.translation.z(), ") is not finite");
  ADM_CHECK(c.rotation.allFinite(), "camera: the pose's rotation is not finite");
  const double off = (c.rotation.transpose() * c.rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  ADM_CHECK(off <= 1e-6 && c.rotation.determinant() > 0, "camera: the pose's rotation is not a rotation (|R^T R - I| = ",
            off, ", det R = ", c.rotation.determinant(), ")");
}

std::array<FrustumPlane, 5> frustum_planes(const ViewCamera& c) {
  // With w = -X_z > 0 the depth: x = cx + f X_x / w >= 0  <=>  f X_x + cx w >= 0, and so on.
  const double f = c.focal, W = c.width, H = c.height;
  return {{
      {Vec3(0, 0, -1), -c.near},           // w >= near
      {Vec3(f, 0, -c.cx), 0},              // x >= 0
      {Vec3(-f, 0, -(W - c.cx)), 0},       // x <= width
      {Vec3(0, -f, -c.cy), 0},             // y >= 0
      {Vec3(0, f, -(H - c.cy)), 0},        // y <= height
  }};
}

}  // namespace adm
