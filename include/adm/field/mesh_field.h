// A vector field from a UV-mapped triangle mesh [GVV §3.3 Example 1]: the value at (u,v)
// interpolates the mesh's per-vertex vectors (typically its positions) barycentrically in
// the (u,v) triangle that contains (u,v). It reads a triangle list — (u,v) and a value per
// vertex, three vertex indices per triangle — so adm::field needs nothing of adm::mesh. Point location goes through a uniform grid of
// buckets over the (u,v) bounding box. Outside the UV coverage, by policy: an error, or the
// value at the nearest point of the mesh within a margin.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "adm/field/vector_field.h"

namespace adm {

struct MeshFieldOptions {
  enum class Outside { kError, kNearest };
  Outside outside = Outside::kError;
  /// With kNearest: how far in (u,v) outside the coverage a point may be (beyond: error).
  double margin = 0.02;
};

class MeshUVField final : public VectorField {
 public:
  /// uv and values: one per vertex; triangles: counter-clockwise in (u,v), each of positive
  /// (u,v) area. The data is copied.
  /// \throws InvalidInput naming the vertex or triangle that is missing, out of range,
  ///   degenerate, flipped or non-finite.
  MeshUVField(std::span<const Vec2> uv, std::span<const std::array<std::uint32_t, 3>> triangles,
              std::vector<Vec3> values, const MeshFieldOptions& options = {});

  [[nodiscard]] Vec3 eval(const Vec2& uv) const override;
  [[nodiscard]] std::string kind() const override { return "mesh_uv"; }
  /// True if uv lies in a (u,v) triangle of the mesh (on its edges included).
  [[nodiscard]] bool covers(const Vec2& uv) const;

 private:
  struct Tri {
    Vec2 a, b, c;
    std::uint32_t v[3];
    double area2;
  };
  /// The triangle containing uv and its barycentric coordinates, if any.
  [[nodiscard]] bool locate(const Vec2& uv, std::size_t& tri, Vec3& bary) const;
  [[nodiscard]] Vec3 interpolate(std::size_t tri, const Vec3& bary) const;

  std::vector<Tri> tris_;
  std::vector<Vec3> values_;
  MeshFieldOptions options_;
  Vec2 lo_, hi_;
  int nx_ = 1, ny_ = 1;
  std::vector<std::uint32_t> bucket_start_, bucket_tris_;
};

}  // namespace adm
