#include "adm/io/svg.h"

#include <cstdio>
#include <limits>
#include <ostream>

#include "adm/io/atomic_file.h"

namespace adm::io {

void write_svg(const Mesh& mesh, const std::filesystem::path& path, const SvgOptions& o) {
  ADM_CHECK(mesh.n_faces() > 0, "write_svg: the mesh has no faces");
  ADM_CHECK(o.width > 0 && o.width < 1e5, "write_svg: width ", o.width, " is out of range (0, 100000)");
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  ADM_CHECK(o.space != SvgOptions::Space::kUV || uv.has_value(),
            "write_svg: the mesh has no (u,v) coordinates (\"v:uv\"); draw a projection instead");
  const auto at = [&](Vertex v) -> Vec2 {
    const Vec3& p = mesh.point(v);
    switch (o.space) {
      case SvgOptions::Space::kUV: return {(*uv)[v].x(), (*uv)[v].y()};
      case SvgOptions::Space::kXY: return {p.x(), p.y()};
      case SvgOptions::Space::kXZ: return {p.x(), p.z()};
      case SvgOptions::Space::kYZ: return {p.y(), p.z()};
    }
    return {};
  };
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (Vertex v : mesh.vertices()) {
    if (mesh.is_isolated(v)) continue;
    lo = lo.cwiseMin(at(v));
    hi = hi.cwiseMax(at(v));
  }
  const double margin = 10;
  const double span = std::max(hi.x() - lo.x(), 1e-300);
  const double scale = (o.width - 2 * margin) / span;
  const double height = (hi.y() - lo.y()) * scale + 2 * margin;
  // SVG's y axis points down; (u,v) and the projections have theirs up.
  const auto X = [&](const Vec2& q) { return margin + (q.x() - lo.x()) * scale; };
  const auto Y = [&](const Vec2& q) { return height - margin - (q.y() - lo.y()) * scale; };
  write_atomically(path, [&](std::ostream& out) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.2f %.2f\">\n",
                  o.width, height, o.width, height);
    out << buf << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    out << "<g fill=\"" << o.fill << "\" stroke=\"none\">\n";
    for (Face f : mesh.faces()) {
      const auto vs = mesh.vertices(f);
      std::snprintf(buf, sizeof buf, "<path d=\"M%.2f %.2fL%.2f %.2fL%.2f %.2fZ\"/>\n", X(at(vs[0])), Y(at(vs[0])),
                    X(at(vs[1])), Y(at(vs[1])), X(at(vs[2])), Y(at(vs[2])));
      out << buf;
    }
    out << "</g>\n<g stroke=\"" << o.stroke << "\" stroke-width=\"" << o.stroke_width
        << "\" stroke-linecap=\"round\" fill=\"none\">\n";
    for (bool boundary : {false, true}) {
      if (boundary)
        out << "</g>\n<g stroke=\"" << o.boundary_stroke << "\" stroke-width=\"" << 2 * o.stroke_width
            << "\" stroke-linecap=\"round\" fill=\"none\">\n";
      for (Edge e : mesh.edges()) {
        if (mesh.is_boundary(e) != boundary) continue;
        const auto [a, b] = mesh.vertices(e);
        std::snprintf(buf, sizeof buf, "<path d=\"M%.2f %.2fL%.2f %.2f\"/>\n", X(at(a)), Y(at(a)), X(at(b)), Y(at(b)));
        out << buf;
      }
    }
    out << "</g>\n</svg>\n";
  });
}

}  // namespace adm::io
