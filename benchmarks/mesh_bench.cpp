// adm's side of the mesh workloads (see baselines/ for OpenMesh and CGAL):
//
//   BuildGrid/adm      build the mesh from the grid arrays (build_mesh)
//   SplitAllEdges/adm  split every original edge at its midpoint (2 -> 4 / 1 -> 2)
//   WeldAll/adm        weld every vertex the splits made, last first, then garbage_collection()
//
// Only the measured section is timed (manual time). "bytes_per_face" is the growth of live
// heap bytes (alloc_counter.h) caused by the mesh, divided by its face count: measured the
// same way for all three libraries.
#include <benchmark/benchmark.h>

#include <chrono>
#include <vector>

#include "adm/mesh/build.h"
#include "adm/mesh/mesh.h"
#include "alloc_counter.h"
#include "grid.h"

namespace {

using Clock = std::chrono::steady_clock;

struct Input {
  std::vector<adm::Vec3> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

const Input& input() {
  static const Input in = [] {
    const adm::bench::Grid g = adm::bench::make_grid(adm::bench::kGridCells);
    Input i;
    for (const auto& p : g.points) i.points.emplace_back(p[0], p[1], p[2]);
    i.triangles = g.triangles;
    return i;
  }();
  return in;
}

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double bytes_per_face(std::size_t heap_before, std::size_t faces) {
  return (static_cast<double>(adm::bench::live_heap_bytes()) - static_cast<double>(heap_before)) /
         static_cast<double>(faces);
}

void build_grid(benchmark::State& state) {
  const Input& in = input();
  double bytes = 0;
  for (auto _ : state) {
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    const auto start = Clock::now();
    adm::Mesh mesh = adm::build_mesh(in.points, in.triangles);
    state.SetIterationTime(seconds_since(start));
    bytes = bytes_per_face(heap_before, mesh.n_faces());
    if (mesh.n_faces() != in.triangles.size()) {
      state.SkipWithError("BuildGrid/adm: wrong face count");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(in.triangles.size()) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

void split_all_edges(benchmark::State& state) {
  const Input& in = input();
  double bytes = 0;
  std::size_t n_edges = 0;
  for (auto _ : state) {
    std::vector<adm::Edge> edges;
    edges.reserve(in.points.size() + in.triangles.size());
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    adm::Mesh mesh = adm::build_mesh(in.points, in.triangles);
    std::size_t boundary = 0;
    for (adm::Edge e : mesh.edges()) {
      edges.push_back(e);
      boundary += mesh.is_boundary(e);
    }
    n_edges = edges.size();
    const std::size_t f0 = mesh.n_faces();
    const auto start = Clock::now();
    for (adm::Edge e : edges) mesh.edge_split(e);  // at the midpoint
    state.SetIterationTime(seconds_since(start));
    bytes = bytes_per_face(heap_before, mesh.n_faces());
    if (mesh.n_faces() != f0 + 2 * (n_edges - boundary) + boundary) {
      state.SkipWithError("SplitAllEdges/adm: wrong face count");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(n_edges) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

void weld_all(benchmark::State& state) {
  const Input& in = input();
  double bytes = 0;
  std::size_t n_welds = 0;
  for (auto _ : state) {
    std::vector<adm::Edge> edges;
    std::vector<adm::Vertex> made;
    edges.reserve(in.points.size() + in.triangles.size());
    made.reserve(edges.capacity());
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    adm::Mesh mesh = adm::build_mesh(in.points, in.triangles);
    for (adm::Edge e : mesh.edges()) edges.push_back(e);
    for (adm::Edge e : edges) made.push_back(mesh.edge_split(e));
    n_welds = made.size();
    // No can_edge_weld() in the timed loop: undoing the splits last-first, every weld is
    // legal (as for the baselines' unchecked collapses). edge_weld still checks its
    // precondition, which is part of adm's cost.
    const auto start = Clock::now();
    for (std::size_t i = made.size(); i-- > 0;) mesh.edge_weld(made[i]);
    mesh.garbage_collection();
    state.SetIterationTime(seconds_since(start));
    bytes = bytes_per_face(heap_before, mesh.n_faces());
    if (mesh.n_faces() != in.triangles.size() || mesh.n_vertices() != in.points.size()) {
      state.SkipWithError("WeldAll/adm: wrong counts after welding");
      break;
    }
    for (adm::Vertex v : mesh.vertices())
      if (mesh.point(v) != in.points[v.idx()]) {
        state.SkipWithError("WeldAll/adm: a vertex moved");
        break;
      }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(n_welds) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
}

BENCHMARK(build_grid)->Name("BuildGrid/adm")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(split_all_edges)->Name("SplitAllEdges/adm")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(weld_all)->Name("WeldAll/adm")->Unit(benchmark::kMillisecond)->UseManualTime();

}  // namespace
