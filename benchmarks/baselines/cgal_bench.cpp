// Baseline benchmarks for CGAL 5.5 (CGAL::Surface_mesh over Simple_cartesian<double>) on the
// shared grid workload of grid.h. The same three workloads exist for OpenMesh
// (openmesh_bench.cpp) and adm:
//
//   BuildGrid/cgal      build the mesh from the grid arrays (exact reserve first)
//   SplitAllEdges/cgal  split every original edge at its midpoint (2-to-4 / 1-to-2)
//   WeldAll/cgal        undo every split by an edge collapse, then collect garbage
//
// Only the measured section is timed (manual time, std::chrono::steady_clock); setup and
// teardown of each iteration are not. "bytes_per_face" is the growth of live heap bytes
// (alloc_counter.h) caused by the mesh, divided by the mesh's face count.

#include <benchmark/benchmark.h>

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/Euler_operations.h>
#include <CGAL/boost/graph/graph_traits_Surface_mesh.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "alloc_counter.h"
#include "grid.h"

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Vertex = Mesh::Vertex_index;
using Halfedge = Mesh::Halfedge_index;
using Edge = Mesh::Edge_index;
using Clock = std::chrono::steady_clock;

/// The workload's input, built once (before any heap measurement) and shared by all runs.
const adm::bench::Grid& grid() {
  static const adm::bench::Grid g = adm::bench::make_grid(adm::bench::kGridCells);
  return g;
}

/// Element counts of the grid; the grid is a topological disk, so E = V + F - 1.
struct Counts {
  std::size_t vertices, edges, faces;
};

Counts grid_counts() {
  const adm::bench::Grid& g = grid();
  const std::size_t v = g.points.size();
  const std::size_t f = g.triangles.size();
  return {v, v + f - 1, f};
}

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// (live heap bytes now - live heap bytes before the mesh existed) / faces.
double bytes_per_face(std::size_t heap_before, std::size_t faces) {
  const double grown = static_cast<double>(adm::bench::live_heap_bytes()) - static_cast<double>(heap_before);
  return grown / static_cast<double>(faces);
}

/// Surface_mesh counts and indexes with 32-bit unsigned integers.
Mesh::size_type to_size(std::size_t n) { return static_cast<Mesh::size_type>(n); }

/// Builds `mesh` (which must be empty) from the grid with the standard add_vertex/add_face,
/// after reserving exactly the grid's vertex, edge and face counts.
void build(Mesh& mesh) {
  const adm::bench::Grid& g = grid();
  const Counts c = grid_counts();
  mesh.reserve(to_size(c.vertices), to_size(c.edges), to_size(c.faces));
  for (const auto& p : g.points) mesh.add_vertex(Point(p[0], p[1], p[2]));
  // A fresh Surface_mesh hands out vertex indices 0, 1, 2, ... in insertion order, so a grid
  // index is its vertex index.
  for (const auto& t : g.triangles) mesh.add_face(Vertex(t[0]), Vertex(t[1]), Vertex(t[2]));
}

bool has_counts(const Mesh& mesh, std::size_t v, std::size_t e, std::size_t f) {
  return mesh.number_of_vertices() == v && mesh.number_of_edges() == e && mesh.number_of_faces() == f;
}

/// Splits `e` at its midpoint with a new vertex and connects that vertex to the opposite
/// vertex of each incident triangle, so an interior edge turns 2 triangles into 4 and a
/// boundary edge 1 into 2. Returns the new vertex. The edge index `e` stays valid: it becomes
/// the half new vertex -> (old) target(halfedge(e)).
Vertex split_at_midpoint(Mesh& mesh, Edge e) {
  // h: a -> b before the split, m -> b after it.
  const Halfedge h = mesh.halfedge(e);
  const Point mid = CGAL::midpoint(mesh.point(mesh.source(h)), mesh.point(mesh.target(h)));
  // hn: a -> m, with next(hn) == h; the opposite side runs b -> m -> a.
  const Halfedge hn = CGAL::Euler::split_edge(h, mesh);
  const Vertex m = mesh.target(hn);
  mesh.point(m) = mid;
  // Face of h, now the quad a -> m -> b -> x: cut it along m -> x.
  if (!mesh.is_border(h)) CGAL::Euler::split_face(hn, mesh.next(h), mesh);
  // Face of opposite(h), now the quad b -> m -> a -> y: cut it along m -> y.
  const Halfedge o = mesh.opposite(h);
  if (!mesh.is_border(o)) CGAL::Euler::split_face(o, mesh.next(mesh.opposite(hn)), mesh);
  return m;
}

// ---------------------------------------------------------------------------------------------

void build_grid(benchmark::State& state) {
  const Counts c = grid_counts();
  double bytes = 0.0;
  for (auto _ : state) {
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    const Clock::time_point start = Clock::now();
    Mesh mesh;
    build(mesh);
    state.SetIterationTime(seconds_since(start));

    bytes = bytes_per_face(heap_before, c.faces);
    if (!has_counts(mesh, c.vertices, c.edges, c.faces)) {
      state.SkipWithError("BuildGrid/cgal: wrong element counts");
      break;
    }
  }  // the mesh is destroyed here, outside the timed section
  state.SetItemsProcessed(static_cast<std::int64_t>(c.faces) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

void split_all_edges(benchmark::State& state) {
  const Counts c = grid_counts();
  double bytes = 0.0;
  for (auto _ : state) {
    // Untimed setup. The handle list gets its capacity before the heap baseline is taken, so
    // the baseline-to-end growth is the mesh's alone.
    std::vector<Edge> edges;
    edges.reserve(c.edges);
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    Mesh mesh;
    build(mesh);
    std::size_t boundary_edges = 0;
    for (const Edge e : mesh.edges()) {
      edges.push_back(e);
      if (mesh.is_border(e)) ++boundary_edges;
    }
    const std::size_t interior_edges = edges.size() - boundary_edges;

    // Timed: one split per original edge, in index order, growing the mesh without a further
    // reserve. No original edge is split twice, so every collected index is still an unsplit
    // edge when its turn comes.
    const Clock::time_point start = Clock::now();
    for (const Edge e : edges) split_at_midpoint(mesh, e);
    state.SetIterationTime(seconds_since(start));

    bytes = bytes_per_face(heap_before, mesh.number_of_faces());
    const std::size_t faces_expected = c.faces + 2 * interior_edges + boundary_edges;
    if (mesh.number_of_faces() != faces_expected ||
        mesh.number_of_vertices() != c.vertices + edges.size()) {
      state.SkipWithError("SplitAllEdges/cgal: wrong element counts after the splits");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(c.edges) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

void weld_all(benchmark::State& state) {
  const adm::bench::Grid& g = grid();
  const Counts c = grid_counts();
  double bytes = 0.0;
  for (auto _ : state) {
    // Untimed setup: build + split exactly as in SplitAllEdges, recording each new vertex and
    // one parent (the target of the split edge's halfedge, an original grid vertex).
    std::vector<Edge> edges;
    std::vector<Vertex> new_vertices;
    std::vector<Vertex> parents;
    edges.reserve(c.edges);
    new_vertices.reserve(c.edges);
    parents.reserve(c.edges);
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    Mesh mesh;  // Surface_mesh always keeps its "removed" flags; nothing to request
    build(mesh);
    for (const Edge e : mesh.edges()) edges.push_back(e);
    for (const Edge e : edges) {
      parents.push_back(mesh.target(mesh.halfedge(e)));
      new_vertices.push_back(split_at_midpoint(mesh, e));
    }

    // Timed: remove the new vertices in reverse creation order, then collect garbage.
    // Euler::collapse_edge(e) removes source(halfedge(e)) and returns/keeps
    // target(halfedge(e)), whose point is left untouched. A Surface_mesh edge index made by
    // edge(h) remembers h (halfedge(edge(h)) == h), so passing edge(new vertex -> parent) keeps
    // the parent. Surface_mesh::halfedge(source, target) circulates around its target, so the
    // lookup asks for parent -> new vertex (walking the new vertex's small star) and takes the
    // opposite. No does_satisfy_link_condition() check: undoing the splits last-first, each new
    // vertex's neighbourhood is exactly as its split left it (the two endpoints and the one or
    // two opposite vertices), so every collapse satisfies the link condition and is the exact
    // inverse of its split.
    const Clock::time_point start = Clock::now();
    for (std::size_t i = new_vertices.size(); i-- > 0;) {
      const Halfedge to_parent = mesh.opposite(mesh.halfedge(parents[i], new_vertices[i]));
      CGAL::Euler::collapse_edge(mesh.edge(to_parent), mesh);
    }
    mesh.collect_garbage();
    state.SetIterationTime(seconds_since(start));

    bytes = bytes_per_face(heap_before, mesh.number_of_faces());
    if (!has_counts(mesh, c.vertices, c.edges, c.faces) || mesh.has_garbage()) {
      state.SkipWithError("WeldAll/cgal: element counts differ from the original grid");
      break;
    }
    // Every new vertex came after the grid's, so collect_garbage() leaves the survivors at
    // their original indices; they must also still be at their original positions.
    bool positions_ok = true;
    for (std::size_t i = 0; i < c.vertices; ++i) {
      const Point& p = mesh.point(Vertex(to_size(i)));
      const auto& q = g.points[i];
      positions_ok = positions_ok && p.x() == q[0] && p.y() == q[1] && p.z() == q[2];
    }
    if (!positions_ok) {
      state.SkipWithError("WeldAll/cgal: a surviving vertex moved");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(c.edges) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

}  // namespace

// Registration (static initializers).
BENCHMARK(build_grid)->Name("BuildGrid/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(split_all_edges)->Name("SplitAllEdges/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(weld_all)->Name("WeldAll/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
