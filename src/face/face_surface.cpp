#include "adm/face/face_surface.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <cmath>
#include <deque>
#include <limits>
#include <numbers>

#include "adm/core/check.h"
#include "adm/core/planar.h"

namespace adm::face {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<std::uint32_t, K>;
using Fbb = CGAL::Triangulation_face_base_with_info_2<int, K>;  // the nesting level
using Fb = CGAL::Constrained_triangulation_face_base_2<K, Fbb>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;

using Triangle = std::array<std::uint32_t, 3>;

// The largest distance from a loop's (u,v) points to the polygon's boundary.
double distance_to_polygon(const std::vector<Vec2>& points, const std::vector<Vec2>& polygon) {
  double worst = 0;
  for (const Vec2& p : points) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++)
      best = std::min(best, (detail::nearest_on_segment(p, polygon[j], polygon[i]) - p).norm());
    worst = std::max(worst, best);
  }
  return worst;
}

// The rim's vertices (surface indices) and their (u,v), in the loop's order.
struct Rim {
  std::vector<std::uint32_t> vertices;
  std::vector<Vec2> uv;
};

// Triangles over the rim only, inside it in (u,v), counter-clockwise there: the constrained
// Delaunay triangulation of the rim. Refinement puts rim points on the straight segments of
// the data's loop, so three consecutive ones can be collinear but for rounding: the faces
// inside are found from the constraints (the faces reached from outside across an odd number
// of them), with CGAL's exact predicates, never from a rounded centroid.
std::vector<Triangle> close(const Rim& rim) {
  Cdt cdt;
  std::vector<Cdt::Vertex_handle> handles;
  for (std::size_t i = 0; i < rim.uv.size(); ++i) {
    handles.push_back(cdt.insert(Cdt::Point(rim.uv[i].x(), rim.uv[i].y())));
    handles.back()->info() = static_cast<std::uint32_t>(i);
  }
  for (std::size_t i = 0; i < handles.size(); ++i) cdt.insert_constraint(handles[i], handles[(i + 1) % handles.size()]);
  ADM_CHECK(cdt.number_of_vertices() == rim.uv.size(), "face surface: an opening's rim crosses itself in (u,v)");
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  // Nesting levels: 0 outside, +1 across each constraint.
  std::deque<std::pair<Cdt::Face_handle, int>> border{{cdt.infinite_face(), 0}};
  while (!border.empty()) {
    const auto [start, level] = border.front();
    border.pop_front();
    if (start->info() != -1) continue;
    std::deque<Cdt::Face_handle> queue{start};
    while (!queue.empty()) {
      const Cdt::Face_handle f = queue.front();
      queue.pop_front();
      if (f->info() != -1) continue;
      f->info() = level;
      for (int i = 0; i < 3; ++i) {
        const Cdt::Face_handle n = f->neighbor(i);
        if (n->info() != -1) continue;
        if (cdt.is_constrained(Cdt::Edge(f, i)))
          border.emplace_back(n, level + 1);
        else
          queue.push_back(n);
      }
    }
  }
  std::vector<Triangle> out;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (f->info() % 2 != 1) continue;
    // CGAL's faces are counter-clockwise (exactly).
    out.push_back({rim.vertices[f->vertex(0)->info()], rim.vertices[f->vertex(1)->info()],
                   rim.vertices[f->vertex(2)->info()]});
  }
  std::sort(out.begin(), out.end());  // independent of CGAL's memory layout
  return out;
}

void check_colour(const Vec3& c) {
  ADM_CHECK(c.allFinite() && c.minCoeff() >= 0 && c.maxCoeff() <= 1, "face surface: the cavity colour (",
            c.transpose(), ") must be in [0, 1]");
}

}  // namespace

FaceOpenings face_openings(const FaceData& data) {
  const auto loops = data.hole_loops();
  const auto polygon = [&](const std::vector<std::uint32_t>& loop) {
    std::vector<Vec2> out;
    for (std::uint32_t v : loop) out.push_back(data.uv[v]);
    return out;
  };
  return {polygon(loops[1]), polygon(loops[2]), polygon(loops[3])};
}

FaceSurface face_surface(const Mesh& mesh, const FaceOpenings& openings, const FaceSurfaceOptions& options) {
  const auto uv_attr = mesh.find_attribute<Vertex, Vec2>("v:uv");
  ADM_CHECK(uv_attr.has_value(), "face surface: the mesh has no (u,v) ('v:uv')");
  ADM_CHECK(std::isfinite(options.cavity_depth) && options.cavity_depth >= 0, "face surface: the cavity depth ",
            options.cavity_depth, " must be finite and not negative");
  ADM_CHECK(options.cavity_rings >= 1 && options.cavity_rings <= 64, "face surface: cavity rings ",
            options.cavity_rings, " outside 1..64");
  check_colour(options.cavity_colour);
  const auto& uv = *uv_attr;

  FaceSurface s;
  std::vector<std::uint32_t> index(mesh.vertices_size(), std::numeric_limits<std::uint32_t>::max());
  for (Vertex v : mesh.vertices()) {
    index[v.idx()] = static_cast<std::uint32_t>(s.positions.size());
    s.positions.push_back(mesh.point(v));
    s.uv.push_back(uv[v]);
  }
  s.mesh_vertices = s.positions.size();
  s.colours.assign(s.mesh_vertices, Vec3::Ones());
  for (Face f : mesh.faces()) {
    const auto t = mesh.vertices(f);
    s.triangles.push_back({index[t[0].idx()], index[t[1].idx()], index[t[2].idx()]});
  }
  s.mesh_triangles = s.triangles.size();

  // Which boundary loop is which opening: the one whose vertices lie on its polygon.
  std::vector<Rim> rims;
  for (const auto& loop : mesh.boundary_loops()) {
    Rim r;
    for (Halfedge h : loop) {
      const Vertex v = mesh.from_vertex(h);
      r.vertices.push_back(index[v.idx()]);
      r.uv.push_back(uv[v]);
    }
    rims.push_back(std::move(r));
  }
  const auto rim_of = [&](const std::vector<Vec2>& polygon, const char* what) -> const Rim& {
    for (const Rim& r : rims)
      if (distance_to_polygon(r.uv, polygon) <= 1e-9) return r;
    detail::throw_invalid_input(
        detail::concat("face surface: no boundary loop of the mesh is the ", what, " (a mesh of the face's domain, "
                       "refined from face_base_mesh(), has one)"));
  };

  if (options.close_eyes) {
    for (const auto* eye : {&openings.right_eye, &openings.left_eye}) {
      const auto lid = close(rim_of(*eye, eye == &openings.right_eye ? "right eye" : "left eye"));
      s.triangles.insert(s.triangles.end(), lid.begin(), lid.end());
      s.eye_triangles += lid.size();
    }
  }

  if (options.mouth_cavity) {
    const Rim& rim = rim_of(openings.mouth, "mouth");
    const std::size_t n = rim.vertices.size();
    // The rim's centre: its edges' midpoints weighted by length, so that refinement putting
    // more vertices on one lip than on the other does not pull it.
    Vec3 centre = Vec3::Zero();
    Vec2 centre_uv = Vec2::Zero();
    double length = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = (i + 1) % n;
      const Vec3 &a = s.positions[rim.vertices[i]], &b = s.positions[rim.vertices[j]];
      const double l = (b - a).norm();
      centre += l * (a + b) / 2;
      centre_uv += l * (rim.uv[i] + rim.uv[j]) / 2;
      length += l;
    }
    if (length > 0) {
      centre /= length;
      centre_uv /= length;
    } else {
      centre = s.positions[rim.vertices[0]];
      centre_uv = rim.uv[0];
    }
    // Rings k = 0 .. K - 1 at angle theta_k = k/K pi/2 down a quarter ellipse: the rim drawn in
    // toward the centre by cos theta and pushed back by depth sin theta; ring 0 is the rim
    // itself (its own vertices, so that the lips' normals and colours stay the skin's), the
    // innermost point closes the pocket.
    const int rings = options.cavity_rings;
    const Vec3 back(0, 0, -options.cavity_depth);
    const Vec3 rim_colour = (Vec3::Ones() + options.cavity_colour) / 2;
    const auto first = static_cast<std::uint32_t>(s.positions.size());
    for (int k = 0; k < rings; ++k) {
      const double theta = double(k) / rings * std::numbers::pi / 2;
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3 p = s.positions[rim.vertices[i]];
        s.positions.push_back(k == 0 ? p : Vec3(centre + std::cos(theta) * (p - centre) + std::sin(theta) * back));
        s.uv.push_back(rim.uv[i]);
        s.colours.push_back(k == 0 ? rim_colour : options.cavity_colour);
      }
    }
    const auto apex = static_cast<std::uint32_t>(s.positions.size());
    s.positions.push_back(centre + back);
    s.uv.push_back(centre_uv);
    s.colours.push_back(options.cavity_colour);
    // The rim's boundary halfedges run i -> i + 1; the skin's faces use the rim's edges the
    // other way, so the cavity's faces use them this way to continue the skin's orientation.
    const auto at = [&](int k, std::size_t i) { return first + static_cast<std::uint32_t>(std::size_t(k) * n + i % n); };
    const std::size_t before = s.triangles.size();
    for (int k = 0; k < rings; ++k)
      for (std::size_t i = 0; i < n; ++i) {
        if (k + 1 < rings) {
          s.triangles.push_back({at(k, i), at(k, i + 1), at(k + 1, i + 1)});
          s.triangles.push_back({at(k, i), at(k + 1, i + 1), at(k + 1, i)});
        } else {
          s.triangles.push_back({at(k, i), at(k, i + 1), apex});
        }
      }
    s.cavity_triangles = s.triangles.size() - before;
  }
  return s;
}

}  // namespace adm::face
