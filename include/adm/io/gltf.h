// glTF 2.0 output (and input, for tests and round trips) of one triangle mesh with optional
// normals, texture coordinates, an embedded PNG base-colour texture and morph targets.
// The file layout is documented in docs/gltf.md; the format is the Khronos glTF 2.0
// specification (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html).
//
// Arrays are plain: #V positions, #V normals (or none), #V uv (or none), #F triangles of
// 0-based vertex indices, and per morph target #V position deltas and #V normal deltas
// (or none). glTF stores all of them as 32-bit floats (indices as unsigned integers), so
// a write followed by a read gives back every value bit for bit, with one exception: see
// GltfMesh::uv.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace adm::io {

/// A morph target ("blend shape"): per-vertex offsets added, times its weight, to the base
/// mesh. A renderer shows positions + sum_k weight_k * position_deltas_k.
struct GltfMorphTarget {
  /// Stored in mesh.extras.targetNames (the convention three.js and Blender read); may be empty.
  std::string name;
  /// #V offsets of the positions; required (one per vertex).
  std::vector<Eigen::Vector3f> position_deltas;
  /// #V offsets of the normals, or empty. Only allowed when the mesh has normals.
  std::vector<Eigen::Vector3f> normal_deltas;
};

/// An animation of the mesh's node (glTF's animation 0, one LINEAR sampler per animated
/// property): at each keyframe time the morph weights, the node's rotation and its
/// translation. Between keyframes a glTF player interpolates the weights and the translation
/// linearly and the rotation by spherical linear interpolation; before the first and after
/// the last keyframe it holds the end values.
struct GltfAnimation {
  std::string name;
  /// Keyframe times in seconds: at least one, finite, >= 0, strictly increasing.
  std::vector<float> times;
  /// #times x #targets weights, keyframe-major (weights[i * #targets + k]: target k at times[i]);
  /// or empty (the weights are not animated). Requires morph targets.
  std::vector<float> weights;
  /// #times unit quaternions (x, y, z, w), glTF's order: the node's rotation; or empty.
  std::vector<Eigen::Vector4f> rotations;
  /// #times translations of the node; or empty.
  std::vector<Eigen::Vector3f> translations;
};

/// One mesh as written to (and read from) glTF: one node, one mesh, one triangle primitive.
struct GltfMesh {
  std::string name;
  /// #V vertex positions; at least one vertex.
  std::vector<Eigen::Vector3f> positions;
  /// #V unit normals (| |n| - 1 | <= kGltfUnitTolerance), or empty.
  std::vector<Eigen::Vector3f> normals;
  /// #V texture coordinates in adm's (OBJ) convention, v pointing up with v = 0 at the
  /// bottom of the image; or empty. glTF's TEXCOORD_0 has v pointing down (v = 0 is the
  /// top row), so the writer stores (u, 1 - v) and the reader returns (u, 1 - v') again.
  /// 1 - v is rounded to float, so the round trip is exact when 1 - v is a float (every v
  /// in [0.5, 1]; every v in [0, 1] that is a multiple of 2^-24) and otherwise off by at
  /// most half an ulp of 1 - v (2^-25 for v in [0, 0.5)).
  std::vector<Eigen::Vector2f> uv;
  /// #V vertex colours, linear RGB in [0, 1], or empty: COLOR_0, which glTF multiplies with
  /// the base colour and its texture (e.g. a dark inside of a mouth on a textured face).
  std::vector<Eigen::Vector3f> colors;
  /// #F triangles, counter-clockwise seen from the front (glTF's winding); at least one.
  std::vector<std::array<std::uint32_t, 3>> triangles;
  /// The bytes of a PNG file, embedded as the material's base-colour texture; or empty.
  /// Requires uv. Not decoded: only the PNG signature is checked.
  std::vector<std::uint8_t> texture_png;
  std::vector<GltfMorphTarget> morph_targets;
  /// Default morph weights, one per morph target (mesh.weights); empty means all zeros.
  /// read_gltf always returns one per target.
  std::vector<float> weights;
  /// Material: pbrMetallicRoughness factors in [0, 1], and whether back faces are drawn.
  float metallic = 0;
  float roughness = 0.8f;
  bool double_sided = true;
  /// The node's animation, if any (at most one: glTF's animations[0]).
  std::vector<GltfAnimation> animations;
};

/// The tolerance on the length of a normal: glTF requires unit normals, and the Khronos
/// validator accepts | |n| - 1 | up to 0.00674; adm asks for a little less.
inline constexpr float kGltfUnitTolerance = 0.005f;

/// Checks what write_gltf requires, naming the array and the element of the first defect:
/// at least one vertex and one triangle; normals, uv, colors and every target's deltas empty or #V
/// long (position deltas always #V); normal deltas only with normals; weights empty or one
/// per target; indices < #V; every coordinate, delta and weight finite; colors in [0, 1]; normals of unit
/// length; metallic and roughness in [0, 1]; texture_png starts with the PNG signature and
/// comes with uv; fewer than 2^32 - 1 vertices; at most one animation, whose times are
/// finite, >= 0 and strictly increasing, whose weights are empty or #times x #targets (with
/// targets), rotations empty or #times unit quaternions (| |q| - 1 | <= kGltfUnitTolerance),
/// translations empty or #times, every value finite, and at least one of the three animated.
/// \throws InvalidInput ("positions[3].y is NaN", "triangles[7][2] = 12 is out of range
///   (12 vertices)", ...).
void validate(const GltfMesh& mesh);

/// Writes `mesh` as glTF 2.0, atomically (a temporary file beside `path` renamed over it
/// when complete: a failed write leaves an existing file untouched and no temporary).
/// The container follows the extension (case-insensitive): ".glb" is binary glTF (JSON and
/// BIN chunks), ".gltf" is JSON with the buffer embedded as a base64 data URI (the PNG is
/// a bufferView of that buffer). Layout: asset {version "2.0", generator "adm"}, one scene
/// with one node with mesh 0; one primitive (TRIANGLES) with POSITION (min/max), NORMAL,
/// TEXCOORD_0, COLOR_0 (VEC3 FLOAT), indices (UNSIGNED_SHORT up to 65535 vertices, since 65535 is the primitive
/// restart value, else UNSIGNED_INT), targets (POSITION with min/max, NORMAL), one
/// material; an animation as one glTF animation with a LINEAR sampler and a channel on node 0
/// per animated property (weights, rotation, translation), its input the keyframe times (with
/// min/max); every bufferView tightly packed, 4-byte aligned, with its target set (none for
/// animation data).
/// \throws InvalidInput if validate(mesh) fails, the extension is neither, or the binary
///   data exceed 2 GiB (all before the file is touched); IOError if writing fails.
void write_gltf(const std::filesystem::path& path, const GltfMesh& mesh);

/// Reads the first primitive of the first mesh of a .gltf or .glb file (recognised by its
/// content: GLB starts with the magic "glTF"). Reads what write_gltf writes, and files of
/// other tools that use the same features: TRIANGLES mode; FLOAT positions, normals and
/// deltas; FLOAT or normalized UNSIGNED_BYTE/SHORT uv and COLOR_0 (VEC3, or VEC4 whose alpha
/// is dropped); indices of any unsigned type or none;
/// buffers embedded, in the GLB BIN chunk or in files beside `path`. The base-colour
/// texture is returned when it is a PNG (other image types leave texture_png empty).
/// Missing material values take glTF's defaults (metallic 1, roughness 1, single-sided);
/// missing weights are zeros, missing target names empty. The first animation's channels
/// on the mesh's node (LINEAR samplers with FLOAT data, one input shared by all of them or
/// equal inputs) are returned as animations[0]; other animations are ignored.
/// \throws IOError if the file cannot be opened or read; InvalidInput naming the file and
///   the defect: not glTF, truncated, an accessor of the wrong type or outside its
///   buffer, sparse accessors, a non-triangle primitive, or anything validate() rejects
///   except the length of normals.
[[nodiscard]] GltfMesh read_gltf(const std::filesystem::path& path);

}  // namespace adm::io
