// The face as it is shown and exported [GVV §6]. The model's (u,v) domain has the eyes and the
// mouth as holes (docs/face.md: the jaw can open only because the mouth is one), so a mesh of
// it, drawn as it is, shows them as see-through holes: a mask. face_surface() turns a posed
// face mesh into the surface that renders, the viewer and glTF files show:
//   - each eye closed as the data closes it: triangles over the eye's rim only (no new
//     vertex), textured through the rim's (u,v) by the photo, whose eyes are there;
//   - the mouth lined with a dark cavity behind the lips: a pocket hanging from the mouth's
//     rim as posed, so whatever moves the lips (the jaw) carries it; closed lips hide it.
// The mesh itself is not changed: its vertices and faces come first, in index order.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "adm/core/types.h"
#include "adm/face/face_data.h"
#include "adm/mesh/mesh.h"

namespace adm::face {

/// The holes of the face's domain in (u,v): FaceData::hole_loops()'s mouth and eyes as
/// polygons of (u,v) points.
struct FaceOpenings {
  std::vector<Vec2> mouth, right_eye, left_eye;
};

/// The openings of the face data (its inner lip loop, its eyes' rings 0).
[[nodiscard]] FaceOpenings face_openings(const FaceData& data);

struct FaceSurfaceOptions {
  /// Close the eyes. A model with a blink or eye parameter, which needs them open, sets false.
  bool close_eyes = true;
  /// Line the mouth with the cavity.
  bool mouth_cavity = true;
  /// How far the cavity reaches behind the mouth's rim, along -z (the face looks toward +z), cm.
  double cavity_depth = 1.5;
  /// Rings of the cavity between the rim and its innermost point (>= 1).
  int cavity_rings = 3;
  /// The cavity's colour beyond the rim (linear RGB in [0, 1], multiplying the surface's
  /// colour or texture); its first ring, at the rim, is half way between this and white.
  Vec3 cavity_colour = Vec3(0.06, 0.02, 0.02);
};

/// A triangle surface on plain arrays (the layout of render::TriangleMesh and io::GltfMesh).
struct FaceSurface {
  /// #V: the mesh's live vertices in index order (mesh_vertices of them), then the cavity's.
  std::vector<Vec3> positions;
  /// #V (u,v): the mesh's; a cavity vertex has the (u,v) of the rim vertex it hangs from
  /// (the innermost point the rim's mean).
  std::vector<Vec2> uv;
  /// #V linear RGB in [0, 1], multiplying the surface's colour or texture: 1 on the mesh's
  /// vertices, dark on the cavity's.
  std::vector<Vec3> colours;
  /// The mesh's faces in index order (counter-clockwise in (u,v)), then the eyes' triangles
  /// (counter-clockwise in (u,v) too, over mesh vertices only), then the cavity's (oriented
  /// as a continuation of the skin across the rim).
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::size_t mesh_vertices = 0, mesh_triangles = 0;
  std::size_t eye_triangles = 0;     ///< after the mesh's
  std::size_t cavity_triangles = 0;  ///< last
};

/// The shown surface of `mesh`, a face mesh at its current positions (a model's, posed):
/// the mesh, the eyes' triangles, the mouth's cavity (as options ask).
/// \pre mesh has "v:uv", and each opening asked for is one of its boundary loops: the loop
///   whose vertices all lie on the opening's polygon (within 1e-9 in (u,v)), as in any mesh
///   refined from face_base_mesh() (a boundary edge splits at its (u,v) midpoint).
/// \throws InvalidInput if the mesh has no "v:uv", an opening asked for is not a boundary
///   loop of the mesh, or the options are out of range (a depth that is negative or not
///   finite, rings < 1, a colour outside [0, 1]).
/// Deterministic: meshes with the same connectivity and (u,v) give the same vertex and
/// triangle lists (so surfaces of two poses of one mesh differ by positions only: morph
/// targets).
/// Cost: O(V + F) plus a constrained Delaunay triangulation of each eye's rim.
[[nodiscard]] FaceSurface face_surface(const Mesh& mesh, const FaceOpenings& openings,
                                       const FaceSurfaceOptions& options = {});

}  // namespace adm::face
