// adm's side of the adaptive 4-8 workloads (adaptive_workload.h; baselines in baselines/):
//
//   AdaptiveRefine1M/adm    heap-driven restricted refinement of the 100,352-face grid to 1M faces
//   AdaptiveRefine1MCheapRank/adm  the same ranked by the edges' squared (u,v) length (almost
//                           free), so that the mesh's own speed shows apart from the field
//   (the baselines also have AdaptiveRefine1MRekey: re-validating every popped key, as they did
//   before; the fair AdaptiveRefine1M gives them adm's kEdge rule: no re-validation)
//   AdaptiveRefineInCache/adm  the same from the 968-face grid to 20,000 faces (fits in cache)
//   SimplifyAll/adm         weld the result back to the base, then garbage_collection()
//   UniformPaperScale/adm   the 392-face grid refined uniformly to depth 4 (6,272 faces)
//
// All through the library's public API: an AdaptiveMesh driven by a Surface whose sampling
// function is the stand-in field and whose refinement rank is the midpoint error.
#include <benchmark/benchmark.h>

#include <chrono>
#include <limits>

#include "adaptive_workload.h"
#include "adm/hierarchy/adaptive_mesh.h"
#include "adm/mesh/build.h"
#include "alloc_counter.h"
#include "grid.h"

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// The grid as a 4-8 base: (u,v) = (x,y), z = height, each face listed from its diagonal.
adm::Mesh grid_base(int cells) {
  const adm::bench::Grid g = adm::bench::make_grid(cells);
  std::vector<adm::Vec3> p;
  p.reserve(g.points.size());
  for (const auto& q : g.points) p.emplace_back(q[0], q[1], adm::bench::height(q[0], q[1]));
  adm::Mesh m = adm::build_mesh(p, g.triangles);
  auto uv = m.add_attribute<adm::Vertex, adm::Vec2>("v:uv");
  for (adm::Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
  for (adm::Face f : m.faces())
    for (adm::Halfedge h : m.halfedges(f)) {
      const adm::Vec2 d = uv[m.to_vertex(h)] - uv[m.from_vertex(h)];
      if (d.x() != 0 && d.y() != 0) {
        m.set_halfedge(f, h);
        break;
      }
    }
  return m;
}

class FieldSurface final : public adm::Surface {
 public:
  /// cheap: rank by the edge's squared (u,v) length (a key as cheap as a stored one) rather
  /// than the field's midpoint error.
  explicit FieldSurface(int cells, bool cheap = false) : cells_(cells), cheap_(cheap) {}
  adm::Mesh base_mesh() override { return grid_base(cells_); }
  adm::Vec3 sample(adm::Vertex, const adm::Vec2& uv) override { return {uv.x(), uv.y(), adm::bench::height(uv.x(), uv.y())}; }
  double refine_rank(const adm::Hierarchy& h, adm::Edge e) override {
    const auto [a, b] = h.mesh().vertices(e);
    if (cheap_) {
      const adm::Vec2 &ua = h.uv(a), &ub = h.uv(b);
      return static_cast<float>((ua.x() - ub.x()) * (ua.x() - ub.x()) + (ua.y() - ub.y()) * (ua.y() - ub.y()));
    }
    const adm::Vec3 &pa = h.mesh().point(a), &pb = h.mesh().point(b);
    return adm::bench::midpoint_error(pa.x(), pa.y(), pa.z(), pb.x(), pb.y(), pb.z());
  }
  double simplify_rank(const adm::Hierarchy&, adm::Vertex) override { return 0; }
  adm::RankScope rank_scope() const override { return adm::RankScope::kEdge; }  // as the baselines assume

 private:
  int cells_;
  bool cheap_;
};

constexpr double kEverything = -std::numeric_limits<double>::infinity();

adm::AdaptOptions budget() {
  adm::AdaptOptions o;
  o.max_faces = adm::bench::kTargetFaces;
  o.max_level = 40;
  return o;
}

void adaptive_refine(benchmark::State& state, bool cheap) {
  double bytes = 0, splits = 0, max_level = 0, faces = 0, refinements = 0, ranks = 0;
  for (auto _ : state) {
    FieldSurface surface(adm::bench::kGridCells, cheap);
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    adm::AdaptiveMesh am(surface, budget());
    const auto start = Clock::now();
    const adm::AdaptStats s = am.adapt_refine(kEverything);
    state.SetIterationTime(seconds_since(start));
    bytes = (double(adm::bench::live_heap_bytes()) - double(heap_before)) / double(am.mesh().n_faces());
    splits = double(s.splits);
    refinements = double(s.refinements);
    ranks = double(s.rank_evaluations);
    faces = double(am.mesh().n_faces());
    max_level = am.hierarchy().max_level();
    if (am.mesh().n_faces() + 2 * 40 < adm::bench::kTargetFaces || s.stop != adm::AdaptStop::kFaceBudget) {
      state.SkipWithError("AdaptiveRefine1M/adm: did not reach the face budget");
      break;
    }
    state.PauseTiming();  // the restriction check is not part of the workload
    for (adm::Edge e : am.mesh().edges()) {
      if (am.mesh().is_boundary(e)) continue;
      const auto& h = am.hierarchy();
      if (std::abs(h.level(am.mesh().face(adm::halfedge(e, 0))) - h.level(am.mesh().face(adm::halfedge(e, 1)))) > 1) {
        state.SkipWithError("AdaptiveRefine1M/adm: the mesh is not restricted");
        break;
      }
    }
    state.ResumeTiming();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(splits) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
  state.counters["splits"] = splits;
  state.counters["refinements"] = refinements;  // front edges popped; the rest were forced
  state.counters["rank_evaluations"] = ranks;   // during the timed refinement
  state.counters["faces"] = faces;
  state.counters["max_level"] = max_level;
}

void simplify_all(benchmark::State& state) {
  double welds = 0;
  for (auto _ : state) {
    FieldSurface surface(adm::bench::kGridCells);
    adm::AdaptiveMesh am(surface, budget());
    am.adapt_refine(kEverything);
    const std::size_t base_faces = am.conversion().faces_out;
    // Weld everything newest first, as the baselines do (adapt_simplify would also keep the
    // fronts up to date weld by weld); reset_to_base also does the garbage collection the
    // baselines do, and rebuilds the fronts.
    const auto start = Clock::now();
    welds = double(am.reset_to_base());
    state.SetIterationTime(seconds_since(start));
    if (am.mesh().n_faces() != base_faces) {
      state.SkipWithError("SimplifyAll/adm: did not return to the base");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(welds) * state.iterations());
  state.counters["welds"] = welds;
}

void uniform_paper_scale(benchmark::State& state) {
  double splits = 0, faces = 0;
  for (auto _ : state) {
    FieldSurface surface(adm::bench::kPaperCells);
    adm::Hierarchy h(grid_base(adm::bench::kPaperCells));
    h.set_sampler(&surface);
    h.reserve_faces(std::size_t(2 * adm::bench::kPaperCells * adm::bench::kPaperCells) << adm::bench::kPaperDepth);
    const auto start = Clock::now();
    splits = double(adm::refine_uniform(h, adm::bench::kPaperDepth));
    state.SetIterationTime(seconds_since(start));
    faces = double(h.mesh().n_faces());
    if (h.mesh().n_faces() != (std::size_t(2 * adm::bench::kPaperCells * adm::bench::kPaperCells) << adm::bench::kPaperDepth)) {
      state.SkipWithError("UniformPaperScale/adm: wrong face count");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(splits) * state.iterations());
  state.counters["faces"] = faces;
}

// The same refinement on a mesh that stays in cache (the 22 x 22-cell grid, 968 faces, to
// 20,000 faces, about 2 MB): time per split without the cache misses of the 1M-face run, to
// tell how much of that run is memory. adm only: a diagnostic, not a comparison.
void adaptive_refine_in_cache(benchmark::State& state) {
  double splits = 0;
  for (auto _ : state) {
    FieldSurface surface(22);
    adm::AdaptOptions o = budget();
    o.max_faces = 20'000;
    adm::AdaptiveMesh am(surface, o);
    const auto start = Clock::now();
    const adm::AdaptStats s = am.adapt_refine(kEverything);
    state.SetIterationTime(seconds_since(start));
    splits = double(s.splits);
    if (s.stop != adm::AdaptStop::kFaceBudget) {
      state.SkipWithError("AdaptiveRefineInCache/adm: did not reach the face budget");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(splits) * state.iterations());
  state.counters["splits"] = splits;
}

BENCHMARK_CAPTURE(adaptive_refine, field, false)->Name("AdaptiveRefine1M/adm")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK_CAPTURE(adaptive_refine, cheap, true)->Name("AdaptiveRefine1MCheapRank/adm")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(adaptive_refine_in_cache)->Name("AdaptiveRefineInCache/adm")->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(simplify_all)->Name("SimplifyAll/adm")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(uniform_paper_scale)->Name("UniformPaperScale/adm")->Unit(benchmark::kMicrosecond)->UseManualTime();

}  // namespace
