#include "shapes.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace adm::test {

Soup grid_soup(int nx, int ny) {
  Soup s;
  const auto vid = [nx](int i, int j) { return static_cast<std::uint32_t>(j * (nx + 1) + i); };
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) s.points.emplace_back(i, j, 0.0);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const auto a = vid(i, j), b = vid(i + 1, j), c = vid(i + 1, j + 1), d = vid(i, j + 1);
      if ((i + j) % 2 == 0) {
        s.triangles.push_back({a, b, c});
        s.triangles.push_back({a, c, d});
      } else {
        s.triangles.push_back({a, b, d});
        s.triangles.push_back({b, c, d});
      }
    }
  return s;
}

Mesh grid(int nx, int ny) {
  const Soup s = grid_soup(nx, ny);
  Mesh m = build_mesh(s.points, s.triangles);
  auto uv = m.add_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : m.vertices()) uv[v] = Vec2(m.point(v).x() / nx, m.point(v).y() / ny);
  return m;
}

Mesh disk_with_holes() {
  Soup s = grid_soup(8, 8);
  std::vector<std::array<std::uint32_t, 3>> kept;
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    const std::size_t cell = t / 2;
    const std::size_t i = cell % 8, j = cell / 8;
    if ((i == 2 && j == 2) || (i == 5 && j == 5)) continue;
    kept.push_back(s.triangles[t]);
  }
  return build_mesh(s.points, kept);
}

Mesh torus(int n, int m) {
  Soup s;
  const double R = 3, r = 1;
  const auto vid = [n, m](int i, int j) { return static_cast<std::uint32_t>(((j + m) % m) * n + (i + n) % n); };
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) {
      const double a = 2 * std::numbers::pi * i / n, b = 2 * std::numbers::pi * j / m;
      s.points.emplace_back((R + r * std::cos(b)) * std::cos(a), (R + r * std::cos(b)) * std::sin(a), r * std::sin(b));
    }
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) {
      const auto a = vid(i, j), b = vid(i + 1, j), c = vid(i + 1, j + 1), d = vid(i, j + 1);
      s.triangles.push_back({a, b, c});
      s.triangles.push_back({a, c, d});
    }
  return build_mesh(s.points, s.triangles);
}

Mesh octahedron() {
  const std::vector<Vec3> p{{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const std::vector<std::array<std::uint32_t, 3>> t{{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                                                    {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  return build_mesh(p, t);
}

namespace {
template <class H>
std::string tag_of(const Mesh& mesh, const char* name, H h) {
  if (auto a = mesh.find_attribute<H, int>(name)) return " tag=" + std::to_string((*a)[h]);
  return "";
}
}  // namespace

namespace {
Snapshot make_snapshot(const Mesh& mesh, bool canonical_faces) {
  Snapshot s;
  std::ostringstream os;
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : mesh.vertices()) {
    os.str("");
    os.precision(17);
    os << v << " h=" << mesh.halfedge(v) << " p=(" << mesh.point(v).transpose() << ")" << tag_of(mesh, "v:tag", v);
    if (uv) os << " uv=(" << (*uv)[v].transpose() << ")";
    s.lines.push_back(os.str());
  }
  for (Halfedge h : mesh.halfedges()) {
    os.str("");
    os << h << " to=" << mesh.to_vertex(h) << " next=" << mesh.next(h) << " face=" << mesh.face(h)
       << tag_of(mesh, "h:tag", h);
    s.lines.push_back(os.str());
  }
  for (Edge e : mesh.edges()) {
    os.str("");
    os << e << tag_of(mesh, "e:tag", e);
    s.lines.push_back(os.str());
  }
  for (Face f : mesh.faces()) {
    os.str("");
    auto hs = mesh.halfedges(f);
    if (canonical_faces) std::rotate(hs.begin(), std::min_element(hs.begin(), hs.end()), hs.end());
    os << f << " h=" << hs[0] << "," << hs[1] << "," << hs[2] << tag_of(mesh, "f:tag", f);
    s.lines.push_back(os.str());
  }
  return s;
}

}  // namespace

Snapshot snapshot(const Mesh& mesh) { return make_snapshot(mesh, false); }
Snapshot canonical_snapshot(const Mesh& mesh) { return make_snapshot(mesh, true); }

std::string first_difference(const Snapshot& a, const Snapshot& b) {
  const std::size_t n = std::min(a.lines.size(), b.lines.size());
  for (std::size_t i = 0; i < n; ++i)
    if (a.lines[i] != b.lines[i]) return "'" + a.lines[i] + "' vs '" + b.lines[i] + "'";
  if (a.lines.size() != b.lines.size())
    return "sizes " + std::to_string(a.lines.size()) + " vs " + std::to_string(b.lines.size());
  return "none";
}

void add_tags(Mesh& mesh) {
  auto vt = mesh.attribute<Vertex, int>("v:tag", -1);
  auto ht = mesh.attribute<Halfedge, int>("h:tag", -2);
  auto et = mesh.attribute<Edge, int>("e:tag", -3);
  auto ft = mesh.attribute<Face, int>("f:tag", -4);
  for (Vertex v : mesh.vertices()) vt[v] = 1000 + static_cast<int>(v.idx());
  for (Halfedge h : mesh.halfedges()) ht[h] = 2000 + static_cast<int>(h.idx());
  for (Edge e : mesh.edges()) et[e] = 3000 + static_cast<int>(e.idx());
  for (Face f : mesh.faces()) ft[f] = 4000 + static_cast<int>(f.idx());
}

}  // namespace adm::test
