// The OpenGL pass of adm::render: validated, prepared arrays in, supersampled pixels out.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "adm/render/image.h"
#include "adm/render/render.h"

namespace adm::render::internal {

enum class Fill { kFlat, kLit, kLitTextured };

/// One frame to draw. Pointers are borrowed for the call; matrices are column-major.
struct DrawList {
  int width = 0, height = 0;  // the rendered (supersampled) size
  int vertex_size = 3;        // components per vertex: 3 (x, y, z) or 2 (u, v)
  const float* vertices = nullptr;
  const float* normals = nullptr;  // 3 per vertex, for kLit*
  const float* uv = nullptr;       // 2 per vertex, for kLitTextured
  const float* colors = nullptr;   // 3 per vertex multiplying the fill's colour, or null (white)
  std::size_t n_vertices = 0;
  const std::uint32_t* triangles = nullptr;  // 3 per triangle
  std::size_t n_triangles = 0;
  const std::uint32_t* edges = nullptr;  // 2 per edge; drawn when n_edges > 0
  std::size_t n_edges = 0;
  std::array<float, 16> modelview{};
  std::array<float, 16> projection{};
  bool depth_test = true;
  Fill fill = Fill::kLit;
  const Image* texture = nullptr;  // for kLitTextured
  Color background, surface, wire;
  float line_width = 1;          // in rendered pixels
  std::array<float, 3> light{};  // unit, camera frame
  float ambient = 0, specular = 0;
};

/// Draws the frame with the cached OSMesa context (serialised by a mutex) and returns its
/// RGBA pixels, bottom row first. Throws std::runtime_error when OSMesa or OpenGL fails.
std::vector<std::uint8_t> rasterize(const DrawList& frame);

}  // namespace adm::render::internal
