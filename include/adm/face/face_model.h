// The deformable, retargetable face [GVV §3.3–3.4, §6]: a rest field per person (a geometry
// image baked from the person's UV mesh with the eyes and the mouth open), a PCA face over
// the people, and muscle fields designed once in the normalized (u,v) space, so that the same
// parameters drive every person. docs/face.md documents every field.
//
// The model, for a rest field R (a person, or the PCA face mean + sum_k q_k C_k):
//   p = Rot_jaw( R + sum_m q_m M_m(u,v) )
// with the AddVector muscles M_m (frontalis, zygomatic major, risorius, left and right) and
// the jaw's WeightedRotation about the hinge axis by q_jaw * w(u,v) * jaw_max_angle.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "adm/face/face_data.h"
#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/field/model.h"
#include "adm/field/pca.h"

namespace adm::face {

/// (u,v) to cm on the face: one unit of u spans about 15.8 cm of face width, one unit of v
/// about 20.8 cm of face height. Falloff radii are given in cm through this scale.
inline const Vec2 kCmPerUV(15.8, 20.8);

/// One AddVector muscle: its parameter, what it does, its field (a FalloffField).
struct Muscle {
  std::string parameter;    ///< e.g. "smile_left"
  std::string description;
  std::shared_ptr<const FalloffField> field;
};

/// The muscles of the face model, all in (u,v).
struct FaceMuscles {
  std::vector<Muscle> muscles;  ///< brow_raise_{left,right}, smile_{..}, stretch_{..}
  /// The jaw: a weight (first component, times jaw_max_radians) over the chin and the lower
  /// lip, walled off from the upper lip along the mouth's slit.
  std::shared_ptr<const FalloffField> jaw_weight;
  Vec3 jaw_centre, jaw_axis;    ///< the hinge axis (cm), axis unit
  double jaw_max_radians = 0;
};

struct FaceModelOptions {
  /// Side of the rest geometry images (samples per side of the unit square). 512 resolves
  /// the closed mouth's slit (0.003 in v) with the bicubic stencil on the correct lip.
  int geometry_image = 512;
  double jaw_max_degrees = 15;
};

/// The muscle fields, designed from the canonical face's landmarks (directions in cm).
[[nodiscard]] FaceMuscles face_muscles(const FaceData& data, const FaceModelOptions& options = {});

/// A person's rest field: the field of its open UV mesh [GVV §3.3 Example 1], extended to
/// the nearest face point within 0.03 of the face in (u,v) (the holes, a margin outside the
/// silhouette) and baked to a size x size bicubic geometry image (masked beyond).
[[nodiscard]] std::shared_ptr<const GridField> rest_field(const FaceData& data, const std::vector<Vec3>& positions,
                                                          int size = 512);

/// Adds the muscles' parameters (range [0, 1], default 0) and nodes after `input`.
/// \returns the output node (the jaw rotation).
Model::NodeId add_muscles(Model& model, Model::NodeId input, const FaceMuscles& muscles);

/// The muscle parameter names in model order: the AddVector muscles, then "jaw_open".
[[nodiscard]] std::vector<std::string> muscle_parameters(const FaceMuscles& muscles);

/// A face model variant: one person, or the PCA face.
struct FaceVariant {
  std::string name;                    ///< "canonical", "astronaut", "hopper", "pca"
  std::string description;
  std::shared_ptr<const Model> model;
  std::filesystem::path texture;       ///< the person's photo; none for canonical; Hopper's for pca
  std::shared_ptr<const GridField> rest;  ///< the person's rest field (PCA: the mean)
};

struct FaceModels {
  std::vector<FaceVariant> variants;   ///< canonical, astronaut, hopper, pca
  FaceMuscles muscles;
  GridPca pca;                         ///< over the three people's rest fields, 2 components
  /// coefficients[i]: person i's PCA parameters (pca_0, pca_1), in standard deviations.
  std::vector<std::vector<double>> coefficients;

  [[nodiscard]] const FaceVariant& variant(const std::string& name) const;
};

/// Builds every variant: each person's rest field followed by the same muscles; and the PCA
/// face (mean + 2 components with parameters pca_0, pca_1 in [-2, 2] standard deviations)
/// followed by the same muscles.
[[nodiscard]] FaceModels build_face_models(const FaceData& data, const FaceModelOptions& options = {});

}  // namespace adm::face
