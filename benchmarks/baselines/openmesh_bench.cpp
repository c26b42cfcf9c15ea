// Baseline benchmarks for OpenMesh 9 (OpenMesh::TriMesh_ArrayKernelT) on the shared grid
// workload of grid.h. The same three workloads exist for CGAL (cgal_bench.cpp) and adm:
//
//   BuildGrid/openmesh      build the mesh from the grid arrays (exact reserve first)
//   SplitAllEdges/openmesh  split every original edge at its midpoint (2-to-4 / 1-to-2)
//   WeldAll/openmesh        undo every split by a halfedge collapse, then garbage-collect
//
// Only the measured section is timed (manual time, std::chrono::steady_clock); setup and
// teardown of each iteration are not. "bytes_per_face" is the growth of live heap bytes
// (alloc_counter.h) caused by the mesh, divided by the mesh's face count.

#include <benchmark/benchmark.h>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "alloc_counter.h"
#include "grid.h"

namespace {

// Double-precision points, so that OpenMesh, CGAL and adm all store the same point type.
// Nothing else is added: the attributes are DefaultTraits' (only the prev-halfedge link a
// TriMesh uses by default). Normal is made double too for consistency; normals are not stored
// unless requested, so it costs nothing.
struct Traits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};

using Mesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;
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

int to_int(std::size_t n) { return static_cast<int>(n); }

/// Builds `mesh` (which must be empty) from the grid with the standard add_vertex/add_face,
/// after reserving exactly the grid's vertex, edge and face counts.
void build(Mesh& mesh) {
  const adm::bench::Grid& g = grid();
  const Counts c = grid_counts();
  mesh.reserve(c.vertices, c.edges, c.faces);
  for (const auto& p : g.points) mesh.add_vertex(Mesh::Point(p[0], p[1], p[2]));
  // A fresh ArrayKernel hands out vertex handles 0, 1, 2, ... in insertion order, so a grid
  // index is its vertex handle's index.
  for (const auto& t : g.triangles) {
    mesh.add_face(OpenMesh::VertexHandle(static_cast<int>(t[0])),
                  OpenMesh::VertexHandle(static_cast<int>(t[1])),
                  OpenMesh::VertexHandle(static_cast<int>(t[2])));
  }
}

bool has_counts(const Mesh& mesh, std::size_t v, std::size_t e, std::size_t f) {
  return mesh.n_vertices() == v && mesh.n_edges() == e && mesh.n_faces() == f;
}

/// Splits `e` at its midpoint with a new vertex: TriMesh::split(EdgeHandle, VertexHandle)
/// connects the new vertex to the opposite vertex of each incident triangle, so an interior
/// edge turns 2 triangles into 4 and a boundary edge 1 into 2. Returns the new vertex.
OpenMesh::VertexHandle split_at_midpoint(Mesh& mesh, OpenMesh::EdgeHandle e) {
  const OpenMesh::HalfedgeHandle h = mesh.halfedge_handle(e, 0);
  const Mesh::Point mid = (mesh.point(mesh.from_vertex_handle(h)) + mesh.point(mesh.to_vertex_handle(h))) * 0.5;
  const OpenMesh::VertexHandle v = mesh.add_vertex(mid);
  mesh.split(e, v);
  return v;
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
      state.SkipWithError("BuildGrid/openmesh: wrong element counts");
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
    std::vector<OpenMesh::EdgeHandle> edges;
    edges.reserve(c.edges);
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    Mesh mesh;
    build(mesh);
    std::size_t boundary_edges = 0;
    for (const auto e : mesh.edges()) {
      edges.push_back(e);
      if (e.is_boundary()) ++boundary_edges;
    }
    const std::size_t interior_edges = edges.size() - boundary_edges;

    // Timed: one split per original edge, in handle order, growing the mesh without a
    // further reserve. Splitting keeps the edge handle valid (it becomes one half), and no
    // original edge is split twice, so every collected handle is still an unsplit edge.
    const Clock::time_point start = Clock::now();
    for (const OpenMesh::EdgeHandle e : edges) split_at_midpoint(mesh, e);
    state.SetIterationTime(seconds_since(start));

    bytes = bytes_per_face(heap_before, mesh.n_faces());
    const std::size_t faces_expected = c.faces + 2 * interior_edges + boundary_edges;
    if (mesh.n_faces() != faces_expected || mesh.n_vertices() != c.vertices + edges.size()) {
      state.SkipWithError("SplitAllEdges/openmesh: wrong element counts after the splits");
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
    // one parent (the to-vertex of the split edge's halfedge 0, an original grid vertex).
    std::vector<OpenMesh::EdgeHandle> edges;
    std::vector<OpenMesh::VertexHandle> new_vertices;
    std::vector<OpenMesh::VertexHandle> parents;
    edges.reserve(c.edges);
    new_vertices.reserve(c.edges);
    parents.reserve(c.edges);
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    Mesh mesh;
    // collapse() marks the removed vertices, edges and faces deleted and garbage_collection()
    // drops the marked ones, which needs the vertex, edge and face status attributes. A user
    // doing this must request them too, so they are requested before the build and count
    // toward the mesh's memory. (Halfedge status is optional for both calls and not used.)
    mesh.request_vertex_status();
    mesh.request_edge_status();
    mesh.request_face_status();
    build(mesh);
    for (const auto e : mesh.edges()) edges.push_back(e);
    for (const OpenMesh::EdgeHandle e : edges) {
      parents.push_back(mesh.to_vertex_handle(mesh.halfedge_handle(e, 0)));
      new_vertices.push_back(split_at_midpoint(mesh, e));
    }

    // Timed: remove the new vertices in reverse creation order, then garbage-collect.
    // collapse(h) removes h's from-vertex and keeps its to-vertex (at its own position), so h
    // runs new vertex -> parent. No is_collapse_ok() check: undoing the splits last-first, each
    // new vertex's neighbourhood is exactly as its split left it (the two endpoints and the one
    // or two opposite vertices), so every collapse satisfies the link condition and is the
    // exact inverse of its split.
    const Clock::time_point start = Clock::now();
    for (std::size_t i = new_vertices.size(); i-- > 0;) {
      mesh.collapse(mesh.find_halfedge(new_vertices[i], parents[i]));
    }
    mesh.garbage_collection();
    state.SetIterationTime(seconds_since(start));

    bytes = bytes_per_face(heap_before, mesh.n_faces());
    if (!has_counts(mesh, c.vertices, c.edges, c.faces)) {
      state.SkipWithError("WeldAll/openmesh: element counts differ from the original grid");
      break;
    }
    // Every new vertex came after the grid's, so garbage collection leaves the survivors at
    // their original indices; they must also still be at their original positions.
    bool positions_ok = true;
    for (std::size_t i = 0; i < c.vertices; ++i) {
      const Mesh::Point& p = mesh.point(OpenMesh::VertexHandle(to_int(i)));
      const auto& q = g.points[i];
      positions_ok = positions_ok && p[0] == q[0] && p[1] == q[1] && p[2] == q[2];
    }
    if (!positions_ok) {
      state.SkipWithError("WeldAll/openmesh: a surviving vertex moved");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(c.edges) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

}  // namespace

// Registration (static initializers).
BENCHMARK(build_grid)->Name("BuildGrid/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(split_all_edges)->Name("SplitAllEdges/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(weld_all)->Name("WeldAll/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
