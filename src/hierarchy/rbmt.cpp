#include "adm/hierarchy/rbmt.h"

#include <algorithm>
#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/max_cardinality_matching.hpp>
#include <cmath>
#include <numeric>
#include <vector>

#include "adm/core/check.h"

namespace adm {

namespace {

struct Conversion {
  Mesh& mesh;
  std::optional<VertexAttribute<Vec2>> uv;
  Sampler* sampler;

  [[nodiscard]] double length(Edge e) const {
    const auto [a, b] = mesh.vertices(e);
    return uv ? ((*uv)[a] - (*uv)[b]).norm() : (mesh.point(a) - mesh.point(b)).norm();
  }

  // The faces beside e (one for a boundary edge).
  [[nodiscard]] std::pair<Face, Face> faces_of(Edge e) const {
    return {mesh.face(halfedge(e, 0)), mesh.face(halfedge(e, 1))};
  }

  /// Edges chosen by decreasing length, skipping any edge beside an already taken face.
  [[nodiscard]] std::vector<Edge> greedy() const {
    std::vector<Edge> order(mesh.edges().begin(), mesh.edges().end());
    std::vector<double> len(mesh.edges_size());
    for (Edge e : order) len[e.idx()] = length(e);
    std::stable_sort(order.begin(), order.end(), [&](Edge a, Edge b) { return len[a.idx()] > len[b.idx()]; });
    std::vector<std::uint8_t> taken(mesh.faces_size(), 0);
    std::vector<Edge> chosen;
    for (Edge e : order) {
      const auto [f, g] = faces_of(e);
      if ((f.is_valid() && taken[f.idx()]) || (g.is_valid() && taken[g.idx()])) continue;
      if (f.is_valid()) taken[f.idx()] = 1;
      if (g.is_valid()) taken[g.idx()] = 1;
      chosen.push_back(e);
    }
    return chosen;
  }

  /// Split edges that leave the fewest faces for 1 -> 3 splits, from a maximum-cardinality
  /// matching (Edmonds, Boost.Graph) on the dual graph extended with one virtual node per
  /// boundary face (standing for its longest boundary edge). The virtual nodes are also joined
  /// to each other (a clique, plus a dummy if their number is odd), so unused virtual nodes
  /// pair among themselves: then a maximum matching leaves at most one face more unmatched
  /// than the best possible, i.e. it maximises 2k + b within one face. Above
  /// `clique_limit` virtual nodes they are joined in a cycle instead (no such bound).
  [[nodiscard]] std::vector<Edge> matching(std::size_t clique_limit, bool& within_one) const {
    using Graph = boost::adjacency_list<boost::vecS, boost::vecS, boost::undirectedS>;
    const std::size_t nf = mesh.faces_size();
    std::vector<Edge> boundary_edge_of;  // virtual node i -> its boundary edge
    std::vector<std::uint32_t> virtual_of(nf, 0xFFFFFFFFu);
    for (Face f : mesh.faces()) {
      Edge best;
      double best_len = -1;
      for (Halfedge x : mesh.halfedges(f))
        if (mesh.is_boundary(twin(x)) && length(edge(x)) > best_len) { best = edge(x); best_len = length(edge(x)); }
      if (best.is_valid()) {
        virtual_of[f.idx()] = static_cast<std::uint32_t>(boundary_edge_of.size());
        boundary_edge_of.push_back(best);
      }
    }
    std::size_t nv = boundary_edge_of.size();
    const bool clique = nv <= clique_limit;
    within_one = clique;
    const std::size_t dummy = (clique && nv % 2 == 1) ? 1 : 0;
    Graph g(nf + nv + dummy);
    // Interior edges by decreasing length first: Edmonds' greedy start then favours long
    // edges (a tie-break only; the matching is maximum either way).
    std::vector<Edge> interior;
    for (Edge e : mesh.edges())
      if (!mesh.is_boundary(e)) interior.push_back(e);
    std::stable_sort(interior.begin(), interior.end(), [&](Edge x, Edge y) { return length(x) > length(y); });
    for (Edge e : interior) {
      const auto [f, h] = faces_of(e);
      boost::add_edge(f.idx(), h.idx(), g);
    }
    for (Face f : mesh.faces())
      if (virtual_of[f.idx()] != 0xFFFFFFFFu) boost::add_edge(f.idx(), nf + virtual_of[f.idx()], g);
    if (clique) {
      nv += dummy;
      for (std::size_t i = 0; i < nv; ++i)
        for (std::size_t j = i + 1; j < nv; ++j) boost::add_edge(nf + i, nf + j, g);
    } else {
      for (std::size_t i = 0; i < nv; ++i) boost::add_edge(nf + i, nf + (i + 1) % nv, g);
    }
    std::vector<Graph::vertex_descriptor> mate(boost::num_vertices(g));
    boost::edmonds_maximum_cardinality_matching(g, mate.data());
    std::vector<Edge> chosen;
    const auto none = boost::graph_traits<Graph>::null_vertex();
    for (std::size_t f = 0; f < nf; ++f) {
      const auto m = mate[f];
      if (m == none) continue;
      if (m >= nf) {
        chosen.push_back(boundary_edge_of[m - nf]);
      } else if (f < m) {
        for (Halfedge x : mesh.halfedges(Face(static_cast<std::uint32_t>(f))))
          if (!mesh.is_boundary(twin(x)) && mesh.face(twin(x)).idx() == m) { chosen.push_back(edge(x)); break; }
      }
    }
    return chosen;
  }

  [[nodiscard]] std::size_t matched_faces(const std::vector<Edge>& chosen) const {
    std::size_t n = 0;
    for (Edge e : chosen) n += mesh.is_boundary(e) ? 1u : 2u;
    return n;
  }

  void sample(Vertex m, const Vec2& at) {
    if (uv) (*uv)[m] = at;
    if (sampler != nullptr && uv) mesh.point(m) = sampler->sample(m, at);
  }
};

}  // namespace

Mesh to_rbmt(Mesh mesh, const RbmtOptions& options, RbmtReport* report, Sampler* sampler) {
  check_uv_orientation(mesh);
  if (mesh.has_garbage()) mesh.garbage_collection();
  RbmtReport r;
  r.vertices_in = mesh.n_vertices();
  r.faces_in = mesh.n_faces();
  if (is_rbmt(mesh)) {
    r.already_rbmt = true;
    r.optimal = true;
    r.algorithm = "none (already RBMT)";
    r.vertices_out = r.vertices_in;
    r.faces_out = r.faces_in;
    if (report != nullptr) *report = r;
    return mesh;
  }
  Conversion c{mesh, mesh.find_attribute<Vertex, Vec2>("v:uv"), sampler};

  std::vector<Edge> chosen;
  if (options.method == RbmtMethod::kGreedy) {
    chosen = c.greedy();
    r.algorithm = "greedy (longest edge first)";
  } else {
    bool within_one = false;
    chosen = c.matching(options.clique_limit, within_one);
    r.algorithm = within_one ? "maximum matching (within one face of optimal)" : "maximum-cardinality matching";
    std::vector<Edge> g = c.greedy();
    if (c.matched_faces(g) > c.matched_faces(chosen)) {
      chosen = std::move(g);
      r.algorithm = "greedy (better than the matching here)";
    }
  }

  // Split the chosen edges (no face touches two of them, so every handle stays valid),
  // then 1 -> 3 every original face no split touched.
  const std::size_t f0 = mesh.faces_size();
  std::vector<std::uint8_t> touched(f0, 0);
  for (Edge e : chosen) {
    const auto [f, g] = c.faces_of(e);
    if (f.is_valid()) touched[f.idx()] = 1;
    if (g.is_valid()) touched[g.idx()] = 1;
  }
  for (Edge e : chosen) {
    const auto [a, b] = mesh.vertices(e);
    const bool boundary = mesh.is_boundary(e);
    const Vec2 at = c.uv ? Vec2(0.5 * ((*c.uv)[a] + (*c.uv)[b])) : Vec2::Zero();
    const Vertex m = mesh.edge_split(e, 0.5 * (mesh.point(a) + mesh.point(b)));
    c.sample(m, at);
    ++(boundary ? r.boundary_splits : r.interior_splits);
  }
  for (std::size_t i = 0; i < f0; ++i) {
    if (touched[i]) continue;
    const Face f(static_cast<std::uint32_t>(i));
    const auto vs = mesh.vertices(f);
    const Vec2 at = c.uv ? Vec2(((*c.uv)[vs[0]] + (*c.uv)[vs[1]] + (*c.uv)[vs[2]]) / 3.0) : Vec2::Zero();
    const Vertex m = mesh.face_split(f);
    c.sample(m, at);
    ++r.face_splits;
  }
  r.optimal = r.face_splits == 0;
  r.vertices_out = mesh.n_vertices();
  r.faces_out = mesh.n_faces();
  ADM_ASSERT(is_rbmt(mesh), "to_rbmt produced a mesh that is not RBMT");
  ADM_ASSERT(r.faces_out == 4 * r.interior_splits + 2 * r.boundary_splits + 3 * r.face_splits);
  if (report != nullptr) *report = r;
  return mesh;
}

}  // namespace adm
