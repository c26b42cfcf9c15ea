#include "adm/mesh/build.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace adm {

namespace {

constexpr std::uint32_t kNone = 0xFFFFFFFFu;

[[noreturn]] void fail(MeshInputError::Element element, std::size_t index, const std::string& message) {
  throw MeshInputError(element, index, message);
}

std::string triangle_text(const std::array<std::uint32_t, 3>& t) {
  std::ostringstream os;
  os << "(" << t[0] << ", " << t[1] << ", " << t[2] << ")";
  return os.str();
}

}  // namespace

/// Has access to Mesh's arrays; fills them in one pass instead of going through
/// incremental face insertion.
class MeshBuilder {
 public:
  static Mesh build(std::span<const Vec3> points, std::span<const std::array<std::uint32_t, 3>> triangles,
                    const BuildOptions& options, BuildReport* report);
};

Mesh MeshBuilder::build(std::span<const Vec3> points, std::span<const std::array<std::uint32_t, 3>> triangles,
                        const BuildOptions& options, BuildReport* report) {
  using Element = MeshInputError::Element;
  const std::size_t nv_in = points.size();
  const std::size_t nf = triangles.size();
  ADM_CHECK(nv_in < Mesh::kDeleted, "build_mesh: too many vertices (", nv_in, ")");
  ADM_CHECK(nf <= Mesh::kMaxFaces, "build_mesh: too many triangles (", nf, "), at most ", Mesh::kMaxFaces);

  // 1. Coordinates and indices.
  for (std::size_t i = 0; i < nv_in; ++i) {
    const Vec3& p = points[i];
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z())) {
      std::ostringstream os;
      os << "vertex " << i << " has a non-finite coordinate (" << p.x() << ", " << p.y() << ", " << p.z() << ")";
      fail(Element::kVertex, i, os.str());
    }
  }
  std::vector<std::uint32_t> vmap(nv_in, kNone);
  for (std::size_t t = 0; t < nf; ++t) {
    const auto& tri = triangles[t];
    for (std::uint32_t v : tri) {
      if (v >= nv_in)
        fail(Element::kFace, t, detail::concat("triangle ", t, " ", triangle_text(tri), " uses vertex ", v,
                                               ", but there are only ", nv_in, " vertices"));
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2])
      fail(Element::kFace, t, detail::concat("triangle ", t, " ", triangle_text(tri),
                                             " is degenerate: a vertex appears twice"));
    for (std::uint32_t v : tri) vmap[v] = 0;
  }

  // 2. Isolated vertices: report, then keep or drop.
  std::vector<std::uint32_t> isolated;
  std::uint32_t nv = 0;
  for (std::size_t i = 0; i < nv_in; ++i) {
    const bool used = vmap[i] == 0;
    if (!used) isolated.push_back(static_cast<std::uint32_t>(i));
    vmap[i] = (used || options.keep_isolated_vertices) ? nv++ : kNone;
  }
  std::vector<std::uint32_t> orig(nv);  // mesh vertex -> input index, for messages
  for (std::size_t i = 0; i < nv_in; ++i)
    if (vmap[i] != kNone) orig[vmap[i]] = static_cast<std::uint32_t>(i);

  // 3. Corners grouped by source vertex (counting sort), each group sorted by target.
  //    Corner c = 3t + k is the directed edge tri[k] -> tri[k+1].
  const std::size_t nc = 3 * nf;
  const auto corner_from = [&](std::size_t c) { return vmap[triangles[c / 3][c % 3]]; };
  const auto corner_to = [&](std::size_t c) { return vmap[triangles[c / 3][(c % 3 + 1) % 3]]; };
  std::vector<std::uint32_t> offset(std::size_t{nv} + 1, 0);
  for (std::size_t c = 0; c < nc; ++c) ++offset[corner_from(c) + 1];
  for (std::size_t v = 0; v < nv; ++v) offset[v + 1] += offset[v];
  std::vector<std::uint32_t> bucket(nc);
  {
    std::vector<std::uint32_t> fill(offset.begin(), offset.end() - 1);
    for (std::size_t c = 0; c < nc; ++c) bucket[fill[corner_from(c)]++] = static_cast<std::uint32_t>(c);
  }
  for (std::uint32_t v = 0; v < nv; ++v) {
    auto b = bucket.begin() + offset[v], e = bucket.begin() + offset[v + 1];
    std::sort(b, e, [&](std::uint32_t x, std::uint32_t y) {
      const auto tx = corner_to(x), ty = corner_to(y);
      return tx != ty ? tx < ty : x < y;
    });
  }
  // Corners a->b in a's group; returns the range [first, last) of those with target b.
  const auto find_range = [&](std::uint32_t a, std::uint32_t b) {
    auto first = bucket.begin() + offset[a], last = bucket.begin() + offset[a + 1];
    auto lo = std::lower_bound(first, last, b, [&](std::uint32_t c, std::uint32_t key) { return corner_to(c) < key; });
    auto hi = lo;
    while (hi != last && corner_to(*hi) == b) ++hi;
    return std::pair{lo, hi};
  };

  // 4. Edges: orientation and manifoldness, then halfedge indices for every corner.
  std::vector<std::uint32_t> corner_he(nc, kNone);
  std::size_t n_edges = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    if (corner_he[c] != kNone) continue;
    const std::uint32_t a = corner_from(c), b = corner_to(c);
    const auto [f_lo, f_hi] = find_range(a, b);
    const auto [t_lo, t_hi] = find_range(b, a);
    const auto n_fwd = static_cast<std::size_t>(f_hi - f_lo), n_bwd = static_cast<std::size_t>(t_hi - t_lo);
    if (n_fwd + n_bwd > 2) {
      std::vector<std::uint32_t> tris;
      for (auto it = f_lo; it != f_hi; ++it) tris.push_back(*it / 3);
      for (auto it = t_lo; it != t_hi; ++it) tris.push_back(*it / 3);
      std::sort(tris.begin(), tris.end());
      std::ostringstream os;
      os << "edge (" << orig[a] << ", " << orig[b] << ") is shared by " << tris.size() << " triangles (";
      for (std::size_t i = 0; i < tris.size(); ++i) os << (i ? ", " : "") << tris[i];
      os << "): non-manifold edge";
      fail(Element::kFace, tris.back(), os.str());
    }
    if (n_fwd == 2) {
      const std::uint32_t t0 = f_lo[0] / 3, t1 = f_lo[1] / 3;
      fail(Element::kFace, t1,
           detail::concat("triangles ", t0, " ", triangle_text(triangles[t0]), " and ", t1, " ",
                          triangle_text(triangles[t1]), " both contain the directed edge ", orig[a], " -> ",
                          orig[b], ": inconsistent orientation (or a duplicated triangle)"));
    }
    const auto e = static_cast<std::uint32_t>(n_edges++);
    corner_he[c] = 2 * e;
    if (n_bwd == 1) corner_he[*t_lo] = 2 * e + 1;
  }
  ADM_CHECK(2 * n_edges <= Mesh::kMaxHalfedges, "build_mesh: too many edges (", n_edges, ")");

  // 5. Fill the arrays.
  Mesh mesh;
  mesh.reserve(nv, n_edges, nf);
  mesh.vh_.assign(nv, Mesh::kInvalid);
  mesh.he_.assign(2 * n_edges, {Mesh::kInvalid, Mesh::kInvalid});
  mesh.fh_.resize(nf);
  for (std::size_t c = 0; c < nc; ++c) {
    const std::uint32_t h = corner_he[c];
    mesh.he_[h].to = corner_to(c);
    mesh.he_[h ^ 1u].to = corner_from(c);
  }
  for (std::size_t t = 0; t < nf; ++t)
    mesh.set_face(static_cast<std::uint32_t>(t), corner_he[3 * t], corner_he[3 * t + 1], corner_he[3 * t + 2]);
  // Boundary halfedges: the halves no corner claimed. Each vertex may have one leaving it.
  std::vector<std::uint32_t> boundary_out(nv, kNone);
  for (std::uint32_t h = 0; h < mesh.he_.size(); ++h) {
    if (mesh.he_[h].link != Mesh::kInvalid) continue;
    const std::uint32_t from = mesh.he_[h ^ 1u].to;
    if (boundary_out[from] != kNone)
      fail(Element::kVertex, orig[from],
           detail::concat("vertex ", orig[from],
                          " is non-manifold: its triangles form more than one fan (a bow-tie: the boundary passes "
                          "through it twice)"));
    boundary_out[from] = h;
  }
  for (std::uint32_t h = 0; h < mesh.he_.size(); ++h) {
    if (mesh.he_[h].link != Mesh::kInvalid) continue;
    mesh.he_[h].link = Mesh::kBoundaryBit | boundary_out[mesh.he_[h].to];
  }
  for (std::size_t c = 0; c < nc; ++c) {
    const std::uint32_t v = corner_from(c);
    if (mesh.vh_[v] == Mesh::kInvalid) mesh.vh_[v] = corner_he[c];
  }
  for (std::uint32_t v = 0; v < nv; ++v)
    if (boundary_out[v] != kNone) mesh.vh_[v] = boundary_out[v];

  // 6. Manifold vertices: circulating from halfedge(v) must reach all of v's edges.
  for (std::uint32_t v = 0; v < nv; ++v) {
    if (mesh.vh_[v] == Mesh::kInvalid) continue;
    const std::size_t expected = (offset[v + 1] - offset[v]) + (boundary_out[v] != kNone ? 1 : 0);
    std::size_t n = 0;
    const Halfedge start(mesh.vh_[v]);
    Halfedge h = start;
    do {
      ++n;
      h = mesh.next(twin(h));
    } while (h != start && n <= expected);
    if (n != expected)
      fail(Element::kVertex, orig[v],
           detail::concat("vertex ", orig[v],
                          " is non-manifold: its triangles form more than one fan that meet only at this vertex "
                          "(a bow-tie)"));
  }

  // 7. Positions and counts.
  mesh.n_vertices_ = nv;
  mesh.n_edges_ = n_edges;
  mesh.n_faces_ = nf;
  mesh.vattrs_.resize(nv);
  mesh.hattrs_.resize(2 * n_edges);
  mesh.eattrs_.resize(n_edges);
  mesh.fattrs_.resize(nf);
  auto& pts = mesh.points_.vector();
  for (std::size_t i = 0; i < nv_in; ++i)
    if (vmap[i] != kNone) pts[vmap[i]] = points[i];

  if (report != nullptr) {
    report->isolated_vertices = std::move(isolated);
    report->vertex_map = std::move(vmap);
  }
  return mesh;
}

Mesh build_mesh(std::span<const Vec3> points, std::span<const std::array<std::uint32_t, 3>> triangles,
                const BuildOptions& options, BuildReport* report) {
  return MeshBuilder::build(points, triangles, options, report);
}

Mesh unit_square_mesh(int n) {
  if (n < 1 || n > 1024) throw InvalidInput(detail::concat("unit square: ", n, " cells per side is not in 1 .. 1024"));
  std::vector<Vec3> p;
  std::vector<std::array<std::uint32_t, 3>> t;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) p.emplace_back(double(i) / n, double(j) / n, 0);
  const auto id = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      t.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      t.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  Mesh m = build_mesh(p, t);
  auto uv = m.add_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
  return m;
}

}  // namespace adm
