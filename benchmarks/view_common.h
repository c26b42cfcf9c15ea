// What the view-dependent benchmarks (view_bench.cpp) and the efficiency study
// (view_study.cpp) share: Grace Hopper's face, the MediaPipe eye landmarks' (u,v), and cameras
// looking at a point of it.
#pragma once

#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <memory>
#include <numbers>

#include "adm/adapt/view_camera.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"

namespace adm::bench {

struct ViewFace {
  std::shared_ptr<const Model> model;
  Mesh base;        ///< the 792-face RBMT base
  Vec2 eye_uv;      ///< the centre of the right eye (MediaPipe 33 and 133, image left)
  Vec3 centre;      ///< of the rest face's bounding box, cm
};

inline const ViewFace& view_face() {
  static const ViewFace f = [] {
    const face::FaceData data = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
    const face::FaceModels models = face::build_face_models(data);
    ViewFace out{models.variant("hopper").model, face::face_base_mesh(data).rbmt, 0.5 * (data.uv[33] + data.uv[133]),
                 Vec3::Zero()};
    const auto uv = out.base.find_attribute<Vertex, Vec2>("v:uv");
    Eigen::AlignedBox3d box;
    for (Vertex v : out.base.vertices()) box.extend(out.model->eval(out.model->defaults(), (*uv)[v]));
    out.centre = box.center();
    return out;
  }();
  return f;
}

/// A camera `distance` cm from `target`, turned by yaw (about the model's y) and pitch (about
/// its x) from the frontal view (the face looks toward +z, vision::Pose's identity), with the
/// given vertical field of view over a width x height viewport.
inline ViewCamera camera_on(const Vec3& target, double distance, double yaw_degrees, double pitch_degrees,
                            double fov_degrees = 30, int width = 1280, int height = 720) {
  const double d2r = std::numbers::pi / 180;
  ViewCamera c;
  c.rotation = (Eigen::AngleAxisd(pitch_degrees * d2r, Vec3::UnitX()) *
                Eigen::AngleAxisd(-yaw_degrees * d2r, Vec3::UnitY()))
                   .toRotationMatrix();
  c.translation = Vec3(0, 0, -distance) - c.rotation * target;  // the target on the optical axis
  c.width = width;
  c.height = height;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  c.focal = 0.5 * height / std::tan(0.5 * fov_degrees * d2r);
  c.near = 1;
  return c;
}

}  // namespace adm::bench
