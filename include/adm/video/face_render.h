// The face model rendered through a pinhole camera, textured: the frames of `adm animate` and the
// synthetic images of the fitting study (benchmarks/fit_study.cpp --e2e), so that tracking and
// fitting are measured against pictures whose parameters and pose are known exactly.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <optional>
#include <span>

#include "adm/face/face_data.h"
#include "adm/face/face_surface.h"
#include "adm/field/model.h"
#include "adm/field/sampled_model.h"
#include "adm/mesh/mesh.h"
#include "adm/render/image.h"
#include "adm/render/render.h"
#include "adm/vision/camera.h"

namespace adm::video {

struct FaceRenderOptions {
  int width = 640, height = 480;  ///< the image, pixels (1 .. render::kMaxImageSide)
  int supersample = 2;            ///< render::RenderOptions::supersample
  /// The face's base mesh (face::face_base_mesh) refined uniformly to this 4-8 level (0 .. 8):
  /// 4 gives 16 times the base's triangles (about 12,700), finer than the texture's detail at
  /// 640 x 480.
  int depth = 4;
  /// Show the face as face::face_surface does (the eyes closed, the mouth's dark cavity); false
  /// draws the mesh as it is (the eyes and the mouth see-through).
  bool shown = true;
  render::Color background{0.45f, 0.45f, 0.45f, 1};
  float ambient = 0.55f, specular = 0.05f;         ///< render::RenderOptions' lighting
  Eigen::Vector3f light_direction{0, 0.3f, 1};     ///< camera coordinates, toward the light
};

/// Renders a face model at any parameters and pose. The mesh is refined once, at construction;
/// each render() evaluates the model at its vertices' (u,v) (adm::SampledModel) and draws it with
/// adm::render (Style::kTextured with a texture, kShaded without), the camera and pose in
/// adm::vision's convention (adm/vision/camera.h): so vision::project of a model point lands on
/// the pixel where the render shows it. A face partly or wholly outside the view (or behind the
/// camera) leaves the background there.
class FaceRenderer {
 public:
  /// \pre `model` is defined over the face's (u,v) domain (the face models of face::build_face_models
  ///   and the models adm fit --new-person writes). `texture` may be null (shaded, untextured); it
  ///   is copied.
  /// \throws InvalidInput for options out of range, a model undefined at a vertex's (u,v), or an
  ///   invalid texture. Cost: the base mesh, the refinement and one sampling of every field at
  ///   every vertex (about a second for the shipped faces at depth 4).
  FaceRenderer(std::shared_ptr<const Model> model, const face::FaceData& data, const render::Image* texture,
               const FaceRenderOptions& options = {});

  /// The image of the face at parameters q (the model's, in its order) seen by `camera` in pose
  /// `pose`. The camera's width and height are not used (options' are). \throws InvalidInput for
  /// a bad q (Model::check_q) or a pose that is not a rotation and a finite translation.
  /// Thread-safe with other const calls (render::render serialises its OpenGL part).
  [[nodiscard]] render::Image render(std::span<const double> q, const vision::Camera& camera,
                                     const vision::Pose& pose) const;

  /// The refined face mesh in (u,v) ("v:uv"), at the model's defaults.
  [[nodiscard]] const Mesh& mesh() const noexcept { return mesh_; }
  [[nodiscard]] const FaceRenderOptions& options() const noexcept { return options_; }

 private:
  std::shared_ptr<const Model> model_;
  FaceRenderOptions options_;
  std::optional<render::Image> texture_;
  Mesh mesh_;
  std::unique_ptr<SampledModel> samples_;  // slot = vertex index
  face::FaceOpenings openings_;
};

}  // namespace adm::video
