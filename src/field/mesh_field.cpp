#include "adm/field/mesh_field.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "adm/core/check.h"
#include "adm/core/planar.h"

namespace adm {

using detail::cross2;
using detail::nearest_on_segment;

MeshUVField::MeshUVField(std::span<const Vec2> uv, std::span<const std::array<std::uint32_t, 3>> triangles,
                         std::vector<Vec3> values, const MeshFieldOptions& options)
    : values_(std::move(values)), options_(options) {
  ADM_CHECK(!triangles.empty(), "mesh field: no triangles");
  ADM_CHECK(values_.size() == uv.size(), "mesh field: ", values_.size(), " values for ", uv.size(), " vertices");
  ADM_CHECK(options.margin >= 0 && std::isfinite(options.margin), "mesh field: margin ", options.margin, " must be >= 0");
  for (std::size_t v = 0; v < uv.size(); ++v) {
    ADM_CHECK(uv[v].allFinite(), "mesh field: vertex ", v, " has a non-finite (u,v)");
    ADM_CHECK(values_[v].allFinite(), "mesh field: vertex ", v, " has a non-finite value");
  }
  lo_ = Vec2::Constant(std::numeric_limits<double>::infinity());
  hi_ = -lo_;
  tris_.reserve(triangles.size());
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    const auto& tv = triangles[f];
    for (std::uint32_t v : tv)
      ADM_CHECK(v < uv.size(), "mesh field: triangle ", f, " uses vertex ", v, ", but there are ", uv.size());
    Tri t{uv[tv[0]], uv[tv[1]], uv[tv[2]], {tv[0], tv[1], tv[2]}, 0};
    t.area2 = cross2(t.b - t.a, t.c - t.a);
    ADM_CHECK(t.area2 > 0, "mesh field: triangle ", f, (t.area2 == 0 ? " has zero (u,v) area" : " is flipped in (u,v)"));
    lo_ = lo_.cwiseMin(t.a).cwiseMin(t.b).cwiseMin(t.c);
    hi_ = hi_.cwiseMax(t.a).cwiseMax(t.b).cwiseMax(t.c);
    tris_.push_back(t);
  }
  // Buckets: about one triangle per bucket on average.
  const double side = std::sqrt(double(tris_.size()));
  nx_ = std::clamp(static_cast<int>(side), 1, 4096);
  ny_ = nx_;
  const Vec2 span = (hi_ - lo_).cwiseMax(Vec2::Constant(1e-300));
  const auto bucket_range = [&](const Tri& t, int& x0, int& x1, int& y0, int& y1) {
    const Vec2 a = t.a.cwiseMin(t.b).cwiseMin(t.c), b = t.a.cwiseMax(t.b).cwiseMax(t.c);
    x0 = std::clamp(static_cast<int>((a.x() - lo_.x()) / span.x() * nx_), 0, nx_ - 1);
    x1 = std::clamp(static_cast<int>((b.x() - lo_.x()) / span.x() * nx_), 0, nx_ - 1);
    y0 = std::clamp(static_cast<int>((a.y() - lo_.y()) / span.y() * ny_), 0, ny_ - 1);
    y1 = std::clamp(static_cast<int>((b.y() - lo_.y()) / span.y() * ny_), 0, ny_ - 1);
  };
  std::vector<std::uint32_t> count(static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_) + 1, 0);
  for (const Tri& t : tris_) {
    int x0, x1, y0, y1;
    bucket_range(t, x0, x1, y0, y1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) ++count[static_cast<std::size_t>(y * nx_ + x) + 1];
  }
  for (std::size_t k = 1; k < count.size(); ++k) count[k] += count[k - 1];
  bucket_start_ = count;
  bucket_tris_.resize(count.back());
  for (std::size_t k = 0; k < tris_.size(); ++k) {
    int x0, x1, y0, y1;
    bucket_range(tris_[k], x0, x1, y0, y1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) bucket_tris_[count[static_cast<std::size_t>(y * nx_ + x)]++] = static_cast<std::uint32_t>(k);
  }
}

bool MeshUVField::locate(const Vec2& p, std::size_t& tri, Vec3& bary) const {
  if (p.x() < lo_.x() || p.y() < lo_.y() || p.x() > hi_.x() || p.y() > hi_.y()) return false;
  const Vec2 span = (hi_ - lo_).cwiseMax(Vec2::Constant(1e-300));
  const int x = std::clamp(static_cast<int>((p.x() - lo_.x()) / span.x() * nx_), 0, nx_ - 1);
  const int y = std::clamp(static_cast<int>((p.y() - lo_.y()) / span.y() * ny_), 0, ny_ - 1);
  const std::size_t b = static_cast<std::size_t>(y * nx_ + x);
  for (std::uint32_t k = bucket_start_[b]; k < bucket_start_[b + 1]; ++k) {
    const Tri& t = tris_[bucket_tris_[k]];
    // Barycentric coordinates with the formulas that give exactly (1,0,0), (0,1,0), (0,0,1)
    // at the corners, so the field reproduces the mesh's vertex values exactly.
    const double l1 = cross2(p - t.a, t.c - t.a) / t.area2;
    const double l2 = cross2(t.b - t.a, p - t.a) / t.area2;
    const double l0 = 1 - l1 - l2;
    // A point on an edge may come out a rounding error outside both of its triangles.
    constexpr double eps = -1e-12;
    if (l0 >= eps && l1 >= eps && l2 >= eps) {
      tri = bucket_tris_[k];
      bary = Vec3(l0, l1, l2);
      return true;
    }
  }
  return false;
}

Vec3 MeshUVField::interpolate(std::size_t k, const Vec3& bary) const {
  const Tri& t = tris_[k];
  return bary.x() * values_[t.v[0]] + bary.y() * values_[t.v[1]] + bary.z() * values_[t.v[2]];
}

bool MeshUVField::covers(const Vec2& uv) const {
  std::size_t k;
  Vec3 bary;
  return locate(uv, k, bary);
}

Vec3 MeshUVField::eval(const Vec2& uv) const {
  ADM_CHECK(std::isfinite(uv.x()) && std::isfinite(uv.y()), "mesh field evaluated at a non-finite (u,v)");
  std::size_t k;
  Vec3 bary;
  if (locate(uv, k, bary)) return interpolate(k, bary);
  ADM_CHECK(options_.outside == MeshFieldOptions::Outside::kNearest, "mesh field: (u,v) = (", uv.x(), ", ", uv.y(),
            ") is outside the mesh's (u,v) coverage");
  // Nearest point of the coverage within the margin: only triangles whose bounding box
  // meets the square of half-side `margin` around uv can be that near, and those are in the
  // buckets that square overlaps.
  double best = std::numeric_limits<double>::infinity();
  Vec3 value = Vec3::Zero();
  const double m = options_.margin;
  if (uv.x() >= lo_.x() - m && uv.y() >= lo_.y() - m && uv.x() <= hi_.x() + m && uv.y() <= hi_.y() + m) {
    const Vec2 span = (hi_ - lo_).cwiseMax(Vec2::Constant(1e-300));
    const auto cell = [&](double t, double l, double s, int n) {
      return std::clamp(static_cast<int>((t - l) / s * n), 0, n - 1);
    };
    const int x0 = cell(uv.x() - m, lo_.x(), span.x(), nx_), x1 = cell(uv.x() + m, lo_.x(), span.x(), nx_);
    const int y0 = cell(uv.y() - m, lo_.y(), span.y(), ny_), y1 = cell(uv.y() + m, lo_.y(), span.y(), ny_);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const std::size_t b = static_cast<std::size_t>(y * nx_ + x);
        for (std::uint32_t slot = bucket_start_[b]; slot < bucket_start_[b + 1]; ++slot) {
          const std::size_t i = bucket_tris_[slot];
          const Tri& t = tris_[i];
          const Vec2* c[3] = {&t.a, &t.b, &t.c};
          for (int e = 0; e < 3; ++e) {
            const Vec2 q = nearest_on_segment(uv, *c[e], *c[(e + 1) % 3]);
            const double d = (q - uv).norm();
            if (d < best) {
              best = d;
              const double l1 = cross2(q - t.a, t.c - t.a) / t.area2, l2 = cross2(t.b - t.a, q - t.a) / t.area2;
              value = interpolate(i, Vec3(1 - l1 - l2, l1, l2));
            }
          }
        }
      }
  }
  ADM_CHECK(best <= options_.margin, "mesh field: (u,v) = (", uv.x(), ", ", uv.y(), ") is ", best,
            " from the mesh's (u,v) coverage, beyond the margin ", options_.margin);
  return value;
}

}  // namespace adm
