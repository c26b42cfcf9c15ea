// A wireframe of a mesh as an SVG drawing: in (u,v) space (the "v:uv" attribute) or as the
// orthographic projection of its positions onto a coordinate plane. For documentation and
// quick looks; the renderer (adm::render) makes shaded images.
#pragma once

#include <filesystem>
#include <string>

#include "adm/mesh/mesh.h"

namespace adm::io {

struct SvgOptions {
  enum class Space { kUV, kXY, kXZ, kYZ };
  Space space = Space::kUV;
  /// Width of the drawing in pixels; the height follows the aspect ratio of the mesh.
  double width = 800;
  std::string stroke = "#1f4e79";
  std::string boundary_stroke = "#c0392b";
  std::string fill = "#eef3f8";
  double stroke_width = 0.6;
};

/// Writes the wireframe atomically. \throws InvalidInput if space is kUV and the mesh has
/// no "v:uv", or the mesh is empty.
void write_svg(const Mesh& mesh, const std::filesystem::path& path, const SvgOptions& options = {});

}  // namespace adm::io
