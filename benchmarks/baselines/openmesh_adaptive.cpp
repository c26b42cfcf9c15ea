// Baseline benchmarks for OpenMesh 9 (OpenMesh::TriMesh_ArrayKernelT) on the adaptive 4-8
// workload of adaptive_workload.h. The same three workloads exist for CGAL
// (cgal_adaptive.cpp) and adm:
//
//   AdaptiveRefine1M/openmesh   refinement-front driven restricted 4-8 refinement of the
//                               224-cell grid until it has >= 1,000,000 faces
//   SimplifyAll/openmesh        weld every vertex that refinement made (newest first) by a
//                               halfedge collapse, then garbage-collect: the base again
//   UniformPaperScale/openmesh  the 14-cell grid refined uniformly to depth 4 (6,272 faces)
//
// The 4-8 hierarchy is kept the way adm keeps it (design/adaptive-mesh.md §1-3): a per-vertex
// level and (u,v), and per face its subdivision halfedge "he0". Splits are OpenMesh's own
// TriMesh::split(EdgeHandle, VertexHandle). Only the measured section is timed (manual time,
// std::chrono::steady_clock); setup, checks and teardown are not.

#include <benchmark/benchmark.h>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <vector>

#include "adaptive_workload.h"
#include "adm/hierarchy/bucket_queue.h"
#include "alloc_counter.h"
#include "grid.h"

namespace {

// Double-precision points, as in openmesh_bench.cpp (DefaultTraits otherwise).
struct Traits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};

using Mesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;
using VH = OpenMesh::VertexHandle;
using HH = OpenMesh::HalfedgeHandle;
using EH = OpenMesh::EdgeHandle;
using FH = OpenMesh::FaceHandle;
using Level = std::int16_t;
using UV = std::array<double, 2>;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

int to_int(std::size_t n) { return static_cast<int>(n); }
std::uint32_t to_index(int idx) { return static_cast<std::uint32_t>(idx); }

// ---------------------------------------------------------------------------------------------
// The refinement front: the same priority queue adm uses (adm::BucketMaxQueue: float keys, ties broken by the
// smaller edge index), so the three implementations differ only in their mesh.
using EdgeFront = adm::BucketMaxQueue;

// ---------------------------------------------------------------------------------------------
// The 4-8 hierarchy on an OpenMesh mesh.

/// The properties adaptation adds to the mesh.
struct Props {
  OpenMesh::VPropHandleT<Level> level;
  OpenMesh::VPropHandleT<UV> uv;
  OpenMesh::FPropHandleT<HH> he0;  // the face's subdivision halfedge (inside the face)
};

/// A vertex made by a split, with the split edge's endpoints: `parent` is the one it is welded
/// back into, `other` the far end of the edge that the weld restores.
struct SplitRecord {
  VH vertex, parent, other;
};

/// Grid vertex index -> (i, j); the cell diagonal joins vertices differing in both.
bool is_cell_diagonal(int n, VH a, VH b) {
  const int ia = a.idx() % (n + 1), ja = a.idx() / (n + 1);
  const int ib = b.idx() % (n + 1), jb = b.idx() / (n + 1);
  return ia != ib && ja != jb;
}

/// The workload's inputs, built once on first use and shared by all runs.
const adm::bench::Grid& grid(int cells) {
  static const adm::bench::Grid big = adm::bench::make_grid(adm::bench::kGridCells);
  static const adm::bench::Grid paper = adm::bench::make_grid(adm::bench::kPaperCells);
  return cells == adm::bench::kGridCells ? big : paper;
}

/// Builds the n-cell grid into the empty `mesh` as a 4-8 base: properties first (so that the
/// exact reserve covers them), vertices at (u, v, height(u, v)) with level 0 and uv = (u, v),
/// he0 of every face = its halfedge on the cell diagonal.
Props build_base(Mesh& mesh, int n) {
  const adm::bench::Grid& g = grid(n);
  Props p;
  mesh.add_property(p.level);
  mesh.add_property(p.uv);
  mesh.add_property(p.he0);
  const std::size_t nv = g.points.size(), nf = g.triangles.size();
  mesh.reserve(nv, nv + nf - 1, nf);  // a disk: E = V + F - 1
  for (const auto& q : g.points) {
    const VH v = mesh.add_vertex(Mesh::Point(q[0], q[1], adm::bench::height(q[0], q[1])));
    mesh.property(p.level, v) = 0;
    mesh.property(p.uv, v) = UV{q[0], q[1]};
  }
  // A fresh ArrayKernel hands out vertex handles 0, 1, 2, ... in insertion order.
  for (const auto& t : g.triangles) {
    const FH f = mesh.add_face(VH(static_cast<int>(t[0])), VH(static_cast<int>(t[1])),
                               VH(static_cast<int>(t[2])));
    HH h = mesh.halfedge_handle(f);
    for (int k = 0; k < 3 && !is_cell_diagonal(n, mesh.from_vertex_handle(h), mesh.to_vertex_handle(h)); ++k)
      h = mesh.next_halfedge_handle(h);
    mesh.property(p.he0, f) = h;
  }
  return p;
}

class Adaptive {
 public:
  /// `front` (refinement front) and `records` (split log) may be null.
  Adaptive(Mesh& mesh, const Props& props, EdgeFront* front, std::vector<SplitRecord>* records)
      : mesh_(mesh), p_(props), front_(front), records_(records) {}

  /// The front's rules: `rekey` re-validates every popped key (needless here: a key depends
  /// only on its edge's endpoints, which never move while the edge is in the front, so adm's
  /// RankScope::kEdge skips it, and so would any user of this library); `cheap` ranks by the
  /// squared (u,v) length instead of the field's midpoint error (a key as cheap as a stored
  /// one, so that the mesh's own speed shows).
  void set_rules(bool rekey, bool cheap) {
    rekey_ = rekey;
    cheap_ = cheap;
  }

  Level level(VH v) const { return mesh_.property(p_.level, v); }
  HH he0(FH f) const { return mesh_.property(p_.he0, f); }

  /// max level of the face's three vertices.
  Level face_level(FH f) const {
    const HH h = mesh_.halfedge_handle(f);
    const HH n = mesh_.next_halfedge_handle(h);
    return std::max({level(mesh_.from_vertex_handle(h)), level(mesh_.to_vertex_handle(h)),
                     level(mesh_.to_vertex_handle(n))});
  }

  /// Refinement rank: how far the field's midpoint is from the edge's midpoint.
  float key(EH e) const {
    ++keys_;
    const HH h = mesh_.halfedge_handle(e, 0);
    const VH a = mesh_.from_vertex_handle(h), b = mesh_.to_vertex_handle(h);
    const UV& ua = mesh_.property(p_.uv, a);
    const UV& ub = mesh_.property(p_.uv, b);
    if (cheap_) return static_cast<float>((ua[0] - ub[0]) * (ua[0] - ub[0]) + (ua[1] - ub[1]) * (ua[1] - ub[1]));
    return static_cast<float>(adm::bench::midpoint_error(ua[0], ua[1], mesh_.point(a)[2], ub[0], ub[1], mesh_.point(b)[2]));
  }

  /// True if e is the subdivision edge of at least one adjacent face.
  bool is_subdivision_edge(EH e) const {
    for (unsigned i = 0; i < 2; ++i) {
      const HH h = mesh_.halfedge_handle(e, i);
      if (!mesh_.is_boundary(h) && he0(mesh_.face_handle(h)) == h) return true;
    }
    return false;
  }

  /// Fills the front with every subdivision edge.
  void fill_front() {
    for (const EH e : mesh_.edges())
      if (is_subdivision_edge(e)) front_->insert(to_index(e.idx()), key(e));
  }

  /// The front's best edge, validated lazily: entries that are no longer live subdivision
  /// edges are dropped, and (rekey) an entry whose key changed is re-keyed. Invalid if empty.
  EH next_edge() {
    while (!front_->empty()) {
      const std::uint32_t i = front_->top().id;
      const EH e(to_int(i));
      const bool live = i < mesh_.n_edges() && !(mesh_.has_edge_status() && mesh_.status(e).deleted());
      if (!live || !is_subdivision_edge(e)) {
        front_->remove(i);
        continue;
      }
      if (!rekey_) return e;
      const float k = key(e);
      if (k != front_->top().key) {
        front_->insert(i, k);
        continue;
      }
      return e;
    }
    return EH();
  }

  /// Restricted refinement (spec §3.1): first split the subdivision edges of the faces on
  /// either side that do not have h as theirs (recursively), then split h's edge.
  void refine(HH h) {
    for (;;) {
      bool forced = false;
      const HH sides[2] = {h, mesh_.opposite_halfedge_handle(h)};
      for (const HH s : sides) {
        if (mesh_.is_boundary(s)) continue;
        const HH sub = he0(mesh_.face_handle(s));
        if (sub != s) {
          refine(sub);
          forced = true;
        }
      }
      if (!forced) break;
    }
    split(mesh_.edge_handle(h));
  }

  std::size_t splits() const { return splits_; }
  /// Refinement ranks computed so far (key() calls).
  std::size_t rank_evaluations() const { return keys_; }
  int max_level() const { return max_level_; }

 private:
  /// OpenMesh's 2->4 (boundary 1->2) split with the 4-8 bookkeeping. split(e, m) turns
  /// halfedge(e, 0) = a->b into m->b (the edge keeps its index), so welding m into a later is
  /// the exact inverse. The outer halfedges of the split faces keep their handles and each
  /// becomes the subdivision halfedge of the child that holds it.
  void split(EH e) {
    const HH h = mesh_.halfedge_handle(e, 0);
    const VH a = mesh_.from_vertex_handle(h), b = mesh_.to_vertex_handle(h);
    HH outer[4];
    int n_outer = 0;
    Level top = std::max(level(a), level(b));
    const HH sides[2] = {h, mesh_.opposite_halfedge_handle(h)};
    for (const HH s : sides) {
      if (mesh_.is_boundary(s)) continue;
      const HH next = mesh_.next_halfedge_handle(s);
      top = std::max(top, level(mesh_.to_vertex_handle(next)));
      outer[n_outer++] = next;
      outer[n_outer++] = mesh_.next_halfedge_handle(next);
    }
    const auto level_m = static_cast<Level>(top + 1);  // I7, before the split
    const UV ua = mesh_.property(p_.uv, a), ub = mesh_.property(p_.uv, b);
    const UV um{0.5 * (ua[0] + ub[0]), 0.5 * (ua[1] + ub[1])};

    if (front_ != nullptr) front_->remove(to_index(e.idx()));
    const VH m = mesh_.add_vertex(Mesh::Point(um[0], um[1], adm::bench::height(um[0], um[1])));
    mesh_.property(p_.level, m) = level_m;
    mesh_.property(p_.uv, m) = um;
    mesh_.split(e, m);

    for (int i = 0; i < n_outer; ++i) {
      const HH o = outer[i];
      mesh_.property(p_.he0, mesh_.face_handle(o)) = o;
      if (front_ != nullptr) {
        // An edge already in the front keeps its key (its endpoints have not moved).
        const EH oe = mesh_.edge_handle(o);
        if (!front_->contains(to_index(oe.idx()))) front_->insert(to_index(oe.idx()), key(oe));
      }
    }
    if (records_ != nullptr) records_->push_back({m, a, b});
    ++splits_;
    max_level_ = std::max(max_level_, int{level_m});
  }

  Mesh& mesh_;
  Props p_;
  EdgeFront* front_;
  std::vector<SplitRecord>* records_;
  std::size_t splits_ = 0;
  mutable std::size_t keys_ = 0;
  int max_level_ = 0;
  bool rekey_ = false, cheap_ = false;
};

/// Refines by the front until the mesh has kTargetFaces faces.
void refine_to_target(Mesh& mesh, Adaptive& adaptive) {
  while (mesh.n_faces() < adm::bench::kTargetFaces) {
    const EH e = adaptive.next_edge();
    if (!e.is_valid()) break;
    adaptive.refine(mesh.halfedge_handle(e, 0));
  }
}

/// The hierarchy's invariants: he0 lies in its face and its opposite vertex is the face's
/// newest (level(apex) == level(face)); across every interior edge face levels differ by <= 1.
const char* check_hierarchy(const Mesh& mesh, const Props& p, const Adaptive& adaptive) {
  for (const FH f : mesh.faces()) {
    const HH h = mesh.property(p.he0, f);
    if (!h.is_valid() || mesh.face_handle(h) != f) return "a face's he0 is not in that face";
    const VH apex = mesh.to_vertex_handle(mesh.next_halfedge_handle(h));
    if (adaptive.level(apex) != adaptive.face_level(f)) return "a face's he0 is not opposite its newest vertex";
  }
  for (const EH e : mesh.edges()) {
    if (mesh.is_boundary(e)) continue;
    const int lf = adaptive.face_level(mesh.face_handle(mesh.halfedge_handle(e, 0)));
    const int lg = adaptive.face_level(mesh.face_handle(mesh.halfedge_handle(e, 1)));
    if (std::abs(lf - lg) > 1) return "the mesh is not restricted (adjacent face levels differ by > 1)";
  }
  return nullptr;
}

// ---------------------------------------------------------------------------------------------

void adaptive_refine(benchmark::State& state, bool rekey, bool cheap) {
  static_cast<void>(grid(adm::bench::kGridCells));  // the shared input exists before any heap baseline
  double bytes = 0.0, ranks = 0.0;
  std::size_t splits = 0, faces = 0;
  int max_level = 0;
  for (auto _ : state) {
    // Untimed setup: base mesh with the hierarchy's properties, front of all base
    // subdivision edges. Everything from here on counts toward the memory figure.
    const std::size_t heap_before = adm::bench::live_heap_bytes();
    Mesh mesh;
    const Props props = build_base(mesh, adm::bench::kGridCells);
    EdgeFront front;
    Adaptive adaptive(mesh, props, &front, nullptr);
    adaptive.set_rules(rekey, cheap);
    adaptive.fill_front();
    const std::size_t keys_before = adaptive.rank_evaluations();

    const Clock::time_point start = Clock::now();
    refine_to_target(mesh, adaptive);
    state.SetIterationTime(seconds_since(start));
    ranks = static_cast<double>(adaptive.rank_evaluations() - keys_before);

    faces = mesh.n_faces();
    bytes = (static_cast<double>(adm::bench::live_heap_bytes()) - static_cast<double>(heap_before)) /
            static_cast<double>(faces);
    splits = adaptive.splits();
    max_level = adaptive.max_level();
    if (faces < adm::bench::kTargetFaces) {
      state.SkipWithError("AdaptiveRefine1M/openmesh: the front ran empty before the target");
      break;
    }
    if (const char* error = check_hierarchy(mesh, props, adaptive)) {
      state.SkipWithError(error);
      break;
    }
    bool front_complete = true;
    for (const EH e : mesh.edges())
      front_complete = front_complete && (!adaptive.is_subdivision_edge(e) || front.contains(to_index(e.idx())));
    if (!front_complete) {
      state.SkipWithError("AdaptiveRefine1M/openmesh: a subdivision edge is missing from the front");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(splits) * state.iterations());
  state.counters["bytes_per_face"] = bytes;
  state.counters["splits"] = static_cast<double>(splits);
  state.counters["max_level"] = max_level;
  state.counters["rank_evaluations"] = ranks;
  state.counters["faces"] = static_cast<double>(faces);
}

void simplify_all(benchmark::State& state) {
  const adm::bench::Grid& g = grid(adm::bench::kGridCells);
  const std::size_t base_v = g.points.size(), base_f = g.triangles.size(), base_e = base_v + base_f - 1;
  std::size_t welds = 0;
  for (auto _ : state) {
    // Untimed setup: the AdaptiveRefine1M result, logging every split. collapse() and
    // garbage_collection() need the vertex, edge and face status attributes.
    Mesh mesh;
    mesh.request_vertex_status();
    mesh.request_edge_status();
    mesh.request_face_status();
    const Props props = build_base(mesh, adm::bench::kGridCells);
    std::vector<SplitRecord> records;
    {
      EdgeFront front;
      Adaptive adaptive(mesh, props, &front, &records);
      adaptive.fill_front();
      refine_to_target(mesh, adaptive);
    }

    // Timed: weld every split vertex, newest first. collapse(h) removes h's from-vertex and
    // keeps its to-vertex, so h runs new vertex -> parent. Undoing last-first, each vertex's
    // star is exactly as its split left it, so every collapse is legal and the exact inverse
    // of its split; the edge new vertex -> other end survives it as the restored edge, which
    // becomes again the subdivision edge of its one or two faces.
    const Clock::time_point start = Clock::now();
    for (std::size_t i = records.size(); i-- > 0;) {
      const SplitRecord& r = records[i];
      HH to_parent, to_other;
      for (const HH x : mesh.voh_range(r.vertex)) {
        const VH t = mesh.to_vertex_handle(x);
        if (t == r.parent) to_parent = x;
        else if (t == r.other) to_other = x;
      }
      mesh.collapse(to_parent);
      const HH restored[2] = {to_other, mesh.opposite_halfedge_handle(to_other)};
      for (const HH x : restored)
        if (!mesh.is_boundary(x)) mesh.property(props.he0, mesh.face_handle(x)) = x;
    }
    // Garbage collection renumbers halfedges but not the handles stored in he0: carry each
    // he0 across it as its offset from the face's own halfedge, which OpenMesh does remap.
    OpenMesh::FPropHandleT<std::uint8_t> offset;
    mesh.add_property(offset);
    for (const FH f : mesh.faces()) {
      HH x = mesh.halfedge_handle(f);
      std::uint8_t k = 0;
      while (k < 3 && x != mesh.property(props.he0, f)) {
        x = mesh.next_halfedge_handle(x);
        ++k;
      }
      mesh.property(offset, f) = k;
    }
    mesh.garbage_collection();
    for (const FH f : mesh.faces()) {
      HH x = mesh.halfedge_handle(f);
      for (std::uint8_t k = mesh.property(offset, f); k > 0; --k) x = mesh.next_halfedge_handle(x);
      mesh.property(props.he0, f) = x;
    }
    mesh.remove_property(offset);
    state.SetIterationTime(seconds_since(start));

    welds = records.size();
    if (mesh.n_vertices() != base_v || mesh.n_edges() != base_e || mesh.n_faces() != base_f) {
      state.SkipWithError("SimplifyAll/openmesh: element counts differ from the base grid");
      break;
    }
    bool base_ok = true;
    for (const FH f : mesh.faces()) {
      const HH h = mesh.property(props.he0, f);
      base_ok = base_ok && mesh.face_handle(h) == f &&
                is_cell_diagonal(adm::bench::kGridCells, mesh.from_vertex_handle(h), mesh.to_vertex_handle(h));
    }
    for (const VH v : mesh.vertices()) base_ok = base_ok && mesh.property(props.level, v) == 0;
    if (!base_ok) {
      state.SkipWithError("SimplifyAll/openmesh: he0 or levels differ from the base");
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(welds) * state.iterations());
  state.counters["welds"] = static_cast<double>(welds);
}

void uniform_paper_scale(benchmark::State& state) {
  constexpr Level depth = adm::bench::kPaperDepth;
  const std::size_t expected_faces = grid(adm::bench::kPaperCells).triangles.size() * 16;
  std::size_t splits = 0, faces = 0;
  for (auto _ : state) {
    Mesh mesh;
    const Props props = build_base(mesh, adm::bench::kPaperCells);
    Adaptive adaptive(mesh, props, nullptr, nullptr);
    std::vector<FH> candidates;
    candidates.reserve(expected_faces);

    // Timed: sweep until every face has level `depth`; each sweep collects the faces below it
    // in index order, then refines those still below it.
    const Clock::time_point start = Clock::now();
    for (;;) {
      candidates.clear();
      for (const FH f : mesh.faces())
        if (adaptive.face_level(f) < depth) candidates.push_back(f);
      if (candidates.empty()) break;
      for (const FH f : candidates)
        if (adaptive.face_level(f) < depth) adaptive.refine(adaptive.he0(f));
    }
    state.SetIterationTime(seconds_since(start));

    splits = adaptive.splits();
    faces = mesh.n_faces();
    if (faces != expected_faces) {
      state.SkipWithError("UniformPaperScale/openmesh: wrong face count");
      break;
    }
    if (const char* error = check_hierarchy(mesh, props, adaptive)) {
      state.SkipWithError(error);
      break;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(splits) * state.iterations());
  state.counters["faces"] = static_cast<double>(faces);
  state.counters["splits"] = static_cast<double>(splits);
}

}  // namespace

// Registration (static initializers).
BENCHMARK_CAPTURE(adaptive_refine, fair, false, false)->Name("AdaptiveRefine1M/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK_CAPTURE(adaptive_refine, rekey, true, false)->Name("AdaptiveRefine1MRekey/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK_CAPTURE(adaptive_refine, cheap, false, true)->Name("AdaptiveRefine1MCheapRank/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(simplify_all)->Name("SimplifyAll/openmesh")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(uniform_paper_scale)->Name("UniformPaperScale/openmesh")->Unit(benchmark::kMicrosecond)->UseManualTime();
