// Building a Mesh from (V, F) arrays — the one door through which triangle soups enter adm,
// so it checks everything a half-edge mesh cannot represent and rejects it with a message
// that names the element.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "adm/core/types.h"
#include "adm/mesh/mesh.h"

namespace adm {

struct BuildOptions {
  /// Keep vertices no triangle uses (as isolated vertices) instead of dropping them.
  bool keep_isolated_vertices = false;
};

struct BuildReport {
  /// Input indices of the vertices no triangle uses (dropped unless kept).
  std::vector<std::uint32_t> isolated_vertices;
  /// vertex_map[i] = the mesh vertex made from input vertex i, or kInvalidIndex if dropped.
  std::vector<std::uint32_t> vertex_map;
};

/// The error build_mesh() throws: an InvalidInput that also says which input element
/// (vertex or triangle, by its index in the input arrays) is at fault, so file readers
/// can point at the line that defined it.
class MeshInputError : public InvalidInput {
 public:
  enum class Element { kVertex, kFace };
  MeshInputError(Element element, std::size_t index, const std::string& message)
      : InvalidInput(message), element_(element), index_(index) {}
  [[nodiscard]] Element element() const noexcept { return element_; }
  [[nodiscard]] std::size_t index() const noexcept { return index_; }

 private:
  Element element_;
  std::size_t index_;
};

/// Builds a mesh from #V positions and #F counter-clockwise triangles (indices into V).
/// Face i of the result is triangle i and its vertices(f) are the triangle's, in order;
/// vertex i is input vertex i unless isolated vertices were dropped (see the report).
/// \throws MeshInputError, naming the first offending element, for: a non-finite
///   coordinate; an index out of range; a degenerate triangle (a repeated vertex); a
///   non-manifold edge (shared by more than two triangles); inconsistent orientation (two
///   triangles with the same directed edge, which includes duplicated triangles); a
///   non-manifold vertex (its triangles form more than one fan: a bow-tie).
/// O(V + F log(max valence)).
[[nodiscard]] Mesh build_mesh(std::span<const Vec3> points,
                              std::span<const std::array<std::uint32_t, 3>> triangles,
                              const BuildOptions& options = {}, BuildReport* report = nullptr);

/// The unit square [0, 1]^2 in the plane z = 0 as an n x n-cell grid, each cell split along its
/// diagonal from (i, j) to (i + 1, j + 1) into two counter-clockwise triangles, with "v:uv" =
/// (x, y): the default base polyhedron of a model that names none (adm refine, adm serve, the
/// Python module). \throws InvalidInput unless 1 <= n <= 1024.
[[nodiscard]] Mesh unit_square_mesh(int n = 4);

}  // namespace adm
