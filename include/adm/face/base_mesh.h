// The face's base mesh in (u,v) [GVV §5.1, Figure 2a -> 2b]: a few hundred points chosen
// from the annotated regions plus fill points, triangulated by CGAL's constrained Delaunay
// triangulation with the contours as constraints (silhouette, inner lips, eyes: closed
// loops; outer lips and brows: polylines), the mouth and the eyes removed as holes, then
// converted to RBMT form.
#pragma once

#include <cstddef>

#include "adm/face/face_data.h"
#include "adm/hierarchy/rbmt.h"
#include "adm/mesh/mesh.h"

namespace adm::face {

struct BaseMeshOptions {
  /// Spacing, in (u,v), of the fill points (a hexagonal lattice, kept where no feature point
  /// is nearer than 0.6 spacing), so that triangles away from the features have about equal
  /// areas. Smaller is denser: 0.07 gives about 230 points.
  double fill_spacing = 0.07;
  /// How the triangulation is made RBMT: greedy as in the paper's library, or matching.
  RbmtMethod method = RbmtMethod::kGreedy;
};

struct BaseMeshReport {
  std::size_t feature_points = 0;  ///< points taken from the annotated regions
  std::size_t fill_points = 0;
  std::size_t constraint_edges = 0;
  std::size_t holes = 0;           ///< boundary loops besides the silhouette (mouth, eyes)
  RbmtReport rbmt;                 ///< triangulation -> RBMT counts (vertices_in/faces_in: the triangulation)
};

struct BaseMesh {
  /// The triangulation, "v:uv" set, positions those of the canonical face at each (u,v).
  Mesh triangulation;
  /// Its RBMT form (faces listed from their subdivision edge), positions likewise.
  Mesh rbmt;
  BaseMeshReport report;
};

/// Builds the base mesh. Deterministic (no randomness: the same data gives the same mesh).
/// \throws InvalidInput for a non-positive or non-finite spacing, or if the constraints cross
///   (the triangulation would need points that no region gives).
[[nodiscard]] BaseMesh face_base_mesh(const FaceData& data, const BaseMeshOptions& options = {});

}  // namespace adm::face
