// The face data of the case study [GVV §3.4, §6] (data/face/, see its NOTICE.md): three
// registered faces — MediaPipe's canonical face and two real people — sharing vertex ids,
// (u,v) and triangles, so any field defined in (u,v) applies to all of them.
//
// Conventions: positions in cm, +y up, +z toward the viewer, the subject's right is -x;
// (u,v) in OBJ convention (v up) over [0,1]^2; textures 512 x 512 in the same (u,v), texel row
// (1 - v) * 512.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "adm/core/types.h"

namespace adm::face {

/// One person: the 468 positions and, when the data has one, a texture.
struct Identity {
  std::string name;                 ///< "canonical", "astronaut", "hopper"
  std::string description;
  std::vector<Vec3> positions;      ///< by vertex id
  std::filesystem::path texture;    ///< empty if none
};

struct FaceData {
  std::filesystem::path directory;
  std::vector<Vec2> uv;                                 ///< by vertex id (468)
  std::vector<std::array<std::uint32_t, 3>> triangles;  ///< the 898 of the files, eyes and mouth closed
  /// The 852 triangles left when the eyes and the mouth are cut open: those whose three
  /// vertices all lie on the inner lip rings (mouth) or on an eye's ring 0 are removed.
  std::vector<std::array<std::uint32_t, 3>> open_triangles;
  /// Named vertex-id regions of mesh_annotations.json ("silhouette", "lipsUpperInner", ...).
  std::map<std::string, std::vector<std::uint32_t>> regions;
  std::vector<Identity> identities;                     ///< canonical, astronaut, hopper

  /// The region named `name`. \throws InvalidInput naming an unknown one.
  [[nodiscard]] const std::vector<std::uint32_t>& region(const std::string& name) const;
  /// The identity named `name`. \throws InvalidInput naming an unknown one.
  [[nodiscard]] const Identity& identity(const std::string& name) const;
  /// The closed boundary loops of the open mesh in (u,v), as vertex ids: the silhouette
  /// (counter-clockwise), then the mouth, the right eye and the left eye (clockwise: holes).
  [[nodiscard]] std::vector<std::vector<std::uint32_t>> hole_loops() const;
};

/// The default data directory: data/face/ of the source tree this library was built from,
/// or $ADM_FACE_DATA if that is set.
[[nodiscard]] std::filesystem::path default_data_directory();

/// Reads the face data of `directory` (canonical_face_468.obj, individual_*_468.obj,
/// mesh_annotations.json, texture_*.png).
/// \throws IOError for a missing file; InvalidInput naming the file when the meshes do not
///   share their vertex count, (u,v) and triangles, or a region names a vertex that does not
///   exist.
[[nodiscard]] FaceData load_face_data(const std::filesystem::path& directory = default_data_directory());

}  // namespace adm::face
