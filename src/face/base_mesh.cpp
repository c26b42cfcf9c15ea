#include "adm/face/base_mesh.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <cmath>
#include <set>

#include "adm/core/check.h"
#include "adm/core/planar.h"
#include "adm/field/mesh_field.h"
#include "adm/mesh/build.h"

namespace adm::face {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<std::uint32_t, K>;
using Fb = CGAL::Constrained_triangulation_face_base_2<K>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;

double segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  return (detail::nearest_on_segment(p, a, b) - p).norm();
}

}  // namespace

BaseMesh face_base_mesh(const FaceData& data, const BaseMeshOptions& options) {
  const double h = options.fill_spacing;
  ADM_CHECK(std::isfinite(h) && h > 0, "face base mesh: fill spacing ", h, " must be positive");

  // Feature points: vertex ids of the regions, each once, in a fixed order.
  std::vector<std::uint32_t> ids;
  std::set<std::uint32_t> seen;
  const auto take = [&](const std::vector<std::uint32_t>& r) {
    for (std::uint32_t v : r)
      if (seen.insert(v).second) ids.push_back(v);
  };
  const auto loops = data.hole_loops();
  for (const auto& l : loops) take(l);
  const std::vector<std::string> polylines = {"lipsUpperOuter", "lipsLowerOuter", "rightEyebrowUpper",
                                              "leftEyebrowUpper"};
  for (const auto& name : polylines) take(data.region(name));
  for (const char* name : {"rightEyebrowLower", "leftEyebrowLower", "noseTip", "noseBottom", "noseRightCorner",
                           "noseLeftCorner", "rightCheek", "leftCheek", "midwayBetweenEyes"})
    take(data.region(name));

  std::vector<Vec2> uv;
  for (std::uint32_t v : ids) uv.push_back(data.uv[v]);
  const std::size_t n_features = uv.size();

  std::vector<std::vector<Vec2>> polygons;
  for (const auto& l : loops) {
    polygons.emplace_back();
    for (std::uint32_t v : l) polygons.back().push_back(data.uv[v]);
  }
  std::vector<std::pair<Vec2, Vec2>> segments;
  for (const auto& poly : polygons)
    for (std::size_t i = 0; i < poly.size(); ++i) segments.emplace_back(poly[i], poly[(i + 1) % poly.size()]);
  for (const auto& name : polylines) {
    const auto& r = data.region(name);
    for (std::size_t i = 0; i + 1 < r.size(); ++i) segments.emplace_back(data.uv[r[i]], data.uv[r[i + 1]]);
  }
  const auto in_domain = [&](const Vec2& p) {
    if (!detail::inside_polygon(polygons[0], p)) return false;
    for (std::size_t k = 1; k < polygons.size(); ++k)
      if (detail::inside_polygon(polygons[k], p)) return false;
    return true;
  };

  // Fill points on a hexagonal lattice, where nothing is near.
  const double dy = h * std::sqrt(3.0) / 2;
  for (int row = 0; row * dy <= 1.0; ++row) {
    for (int col = 0; col * h <= 1.0; ++col) {
      const Vec2 p(col * h + (row % 2 ? h / 2 : 0), row * dy);
      if (!in_domain(p)) continue;
      bool near = false;
      for (const Vec2& q : uv) near = near || (p - q).norm() < 0.6 * h;
      for (const auto& [a, b] : segments) near = near || segment_distance(p, a, b) < 0.4 * h;
      if (!near) uv.push_back(p);
    }
  }

  Cdt cdt;
  std::vector<Cdt::Vertex_handle> handles;
  for (std::size_t i = 0; i < uv.size(); ++i) {
    handles.push_back(cdt.insert(Cdt::Point(uv[i].x(), uv[i].y())));
    handles.back()->info() = static_cast<std::uint32_t>(i);
  }
  const auto handle = [&](std::uint32_t vertex_id) {
    return handles[static_cast<std::size_t>(std::find(ids.begin(), ids.end(), vertex_id) - ids.begin())];
  };
  std::size_t n_constraints = 0;
  for (const auto& l : loops)
    for (std::size_t i = 0; i < l.size(); ++i, ++n_constraints)
      cdt.insert_constraint(handle(l[i]), handle(l[(i + 1) % l.size()]));
  for (const auto& name : polylines) {
    const auto& r = data.region(name);
    for (std::size_t i = 0; i + 1 < r.size(); ++i, ++n_constraints) cdt.insert_constraint(handle(r[i]), handle(r[i + 1]));
  }
  ADM_CHECK(cdt.number_of_vertices() == uv.size(), "face base mesh: the constraints cross (",
            cdt.number_of_vertices() - uv.size(), " intersection points)");

  std::vector<std::array<std::uint32_t, 3>> triangles;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    const std::array<std::uint32_t, 3> t{f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()};
    if (in_domain((uv[t[0]] + uv[t[1]] + uv[t[2]]) / 3)) triangles.push_back(t);
  }
  // Deterministic face order (CGAL's iteration order follows its internal memory layout).
  std::sort(triangles.begin(), triangles.end());

  // Positions: the canonical face at each (u,v), through its open UV mesh.
  const MeshUVField canonical(data.uv, data.open_triangles, data.identities.front().positions,
                              {MeshFieldOptions::Outside::kNearest, 1e-6});
  std::vector<Vec3> points;
  for (const Vec2& p : uv) points.push_back(canonical.eval(p));

  BaseMesh out;
  out.triangulation = build_mesh(points, triangles);
  auto attr = out.triangulation.add_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : out.triangulation.vertices()) attr[v] = uv[v.idx()];

  struct CanonicalSampler final : Sampler {
    const MeshUVField* field;
    explicit CanonicalSampler(const MeshUVField* f) : field(f) {}
    Vec3 sample(Vertex, const Vec2& p) override { return field->eval(p); }
  } sampler(&canonical);
  out.report.feature_points = n_features;
  out.report.fill_points = uv.size() - n_features;
  out.report.constraint_edges = n_constraints;
  out.report.holes = loops.size() - 1;
  out.rbmt = to_rbmt(out.triangulation, {.method = options.method}, &out.report.rbmt, &sampler);
  return out;
}

}  // namespace adm::face
