// Offscreen rendering of triangle meshes to images with Mesa's OSMesa (software OpenGL: no
// display, no GPU): the paper's pictures of a model, its mesh in (u,v), the polygonal mesh and
// the textured surface. See docs/render.md.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "adm/render/image.h"

namespace adm::render {

/// A triangle soup on plain arrays; callers convert their meshes. #V positions; normals and
/// uv are empty or #V long; #F triangles of vertex indices, counter-clockwise seen from the
/// front (the side the normals point to).
struct TriangleMesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;  // empty: computed by vertex_normals()
  std::vector<Eigen::Vector2f> uv;       // OBJ convention, v up; needed by kUV and kTextured*
  /// Empty, or #V linear RGB in [0, 1] multiplying the surface colour or the texture at each
  /// vertex (interpolated across triangles): e.g. a dark inside of a mouth on a textured face.
  std::vector<Eigen::Vector3f> colors;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

enum class Style {
  kUV,                 ///< the triangles in (u,v): the unit square fills the image (v up), triangles
                       ///< flat in `surface`, edges in `wire`; positions are not used
  kShaded,             ///< the lit surface in `surface`
  kShadedWireframe,    ///< kShaded with the edges on top (hidden edges stay hidden)
  kTextured,           ///< the lit surface coloured by `texture` at each point's uv
  kTexturedWireframe,  ///< kTextured with the edges on top
};

/// The direction the orthographic camera looks from. At yaw = pitch = 0 it is on +z looking
/// toward -z with +y up (a face modelled +y up, +z toward the viewer is seen from the front).
/// Positive yaw turns the camera about +y toward +x; positive pitch raises it (looking down).
struct View {
  float yaw_degrees = 0;
  float pitch_degrees = 0;
};
inline constexpr View kFrontView{0, 0};
inline constexpr View kThreeQuarterView{35, 0};

/// A perspective pinhole camera, in adm::vision's convention (docs/vision.md, adm/vision/camera.h),
/// so that a render and adm::vision::project agree: the centre of projection at the origin
/// looking down -z, x right, y up; a model point p goes to camera coordinates X = R p + t, and
/// to the image pixel x = cx + f X_x / (-X_z), y = cy - f X_y / (-X_z) (pixels, origin at the
/// top-left corner of the top-left pixel, y down: pixel (i, j)'s centre is (i + 0.5, j + 0.5)).
/// No distortion. Only points in front of the camera (X_z < 0) are drawn.
struct PinholeCamera {
  double focal = 0;        ///< pixels, > 0
  double cx = 0, cy = 0;   ///< the principal point, pixels (the image's centre: width / 2, height / 2)
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< R, a rotation (model to camera)
  Eigen::Vector3d translation = Eigen::Vector3d(0, 0, -50);  ///< t, in the model's units
};

/// Linear 0..1 channels. Only the background's alpha is used: surfaces and wires are opaque.
struct Color {
  float r = 0, g = 0, b = 0, a = 1;
};

struct RenderOptions {
  int width = 512;       ///< output size in pixels, 1 .. kMaxImageSide
  int height = 512;
  int supersample = 2;   ///< renders at supersample² samples per pixel, box-filtered (1 .. 8;
                         ///< width and height times supersample at most kMaxImageSide)
  Style style = Style::kShaded;
  View view;
  /// Fraction of the image width and height left empty on each side, in [0, 0.5). The
  /// content (the mesh, or fit_box) is scaled uniformly to the largest size that fits.
  float margin = 0.05f;
  /// Frame this box instead of the mesh's vertices, so that renders of a deforming mesh with
  /// the same box, view and size share one camera (parts of the mesh outside the box's view
  /// can leave the image). Ignored by kUV, which always frames the unit square.
  std::optional<Eigen::AlignedBox3f> fit_box;
  /// A perspective camera instead of the orthographic framing: when set, `view`, `margin`
  /// and `fit_box` are not used and the mesh is drawn where the camera sees it (it may leave
  /// the image). The light direction stays in camera coordinates (x right, y up, z toward the
  /// viewer); the highlight takes the view direction as +z everywhere, as the orthographic
  /// camera does. Ignored by kUV.
  std::optional<PinholeCamera> camera;
  /// The texture of kTextured*: texel row (1 - v) height, column u width (image rows grow
  /// downward), bilinear with mipmaps, clamped at the edges. Not owned; must outlive the call.
  const Image* texture = nullptr;
  Color background{1, 1, 1, 1};
  Color surface{0.8f, 0.8f, 0.8f, 1};
  Color wire{0.1f, 0.1f, 0.1f, 1};
  float line_width = 1;  ///< edge width in output pixels, (0, 32]
  /// The wireframe styles draw the edges of the first this many triangles only (all by
  /// default): a mesh's own triangles, not those added after them to close it for display.
  std::size_t wire_triangles = static_cast<std::size_t>(-1);
  /// Toward the directional light, in camera coordinates (x right, y up, z toward the
  /// viewer); normalised. Lambert diffuse plus a Blinn-Phong highlight, per pixel, both sides
  /// of each triangle lit (the back with the flipped normal).
  Eigen::Vector3f light_direction{-0.35f, 0.45f, 1.0f};
  float ambient = 0.25f;   ///< in [0, 1]: the light on surfaces facing away from the light
  float specular = 0.15f;  ///< in [0, 1]: the white highlight's strength
};

/// Renders `mesh` into a new options.width x options.height image.
///
/// Framing: orthographic; the vertices' (or fit_box's corners') extent seen from the view is
/// centred and scaled to fit inside the margins, keeping the aspect ratio. With
/// RenderOptions::camera, the pinhole camera's perspective projection instead.
///
/// Throws adm::InvalidInput naming the offending element for invalid input: a triangle
/// index out of range, a non-finite position, normal or uv, normals or uv of the wrong
/// length, colors of the wrong length or outside [0, 1], uv missing for kUV / kTextured*, texture missing or invalid for kTextured*, a size,
/// supersample, margin, colour, line width or light out of range, a camera with a non-positive
/// or non-finite focal length, a non-finite principal point or translation, or a rotation that
/// is not one (|R^T R - I| > 1e-6 or det R < 0). Throws std::runtime_error
/// when OSMesa or OpenGL fails (context creation, out of memory).
///
/// Thread safety: safe to call from several threads; the OpenGL part of calls is serialised
/// by a process-wide mutex around one cached OSMesa context (validation, normals and edges
/// run concurrently). It makes that context current on the calling thread and releases it
/// before returning, so a thread's own current OpenGL context (if any) is not current after
/// the call. Floating-point exception traps are masked while Mesa runs and then restored.
///
/// Cost: O(V + F log F) on the CPU (normals, the unique edges of wireframes), plus software
/// rasterisation of (width supersample) x (height supersample) samples.
Image render(const TriangleMesh& mesh, const RenderOptions& options);

/// Area-weighted vertex normals (the sum of the cross products of each vertex's triangles,
/// normalised); (0, 0, 1) for a vertex without a non-degenerate triangle. \pre the mesh's
/// indices are in range (checked: adm::InvalidInput).
std::vector<Eigen::Vector3f> vertex_normals(const TriangleMesh& mesh);

/// The bounding box of the positions (empty for no positions); a fit_box for a sequence is
/// the union (`extend`) of its meshes' boxes.
Eigen::AlignedBox3f bounding_box(const TriangleMesh& mesh);

}  // namespace adm::render
