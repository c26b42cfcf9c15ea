// Baseline benchmarks for CGAL 5.5 (CGAL::Surface_mesh over Simple_cartesian<double>) on the
// adaptive 4-8 workload of adaptive_workload.h. The same three workloads exist for OpenMesh
// (openmesh_adaptive.cpp) and adm:
//
//   AdaptiveRefine1M/cgal   refinement-front driven restricted 4-8 refinement of the 224-cell
//                           grid until it has >= 1,000,000 faces
//   SimplifyAll/cgal        weld every vertex that refinement made (newest first) by an edge
//                           collapse, then collect garbage: the base again
//   UniformPaperScale/cgal  the 14-cell grid refined uniformly to depth 4 (6,272 faces)
//
// The 4-8 hierarchy is kept the way adm keeps it (design/adaptive-mesh.md §1-3): a per-vertex
// level and (u,v), and per face its subdivision halfedge "he0", all as Surface_mesh property
// maps. Splits are CGAL's own Euler::split_edge + Euler::split_face, as in cgal_bench.cpp. Only
// the measured section is timed (manual time, std::chrono::steady_clock); setup, checks and
// teardown are not.

#include <benchmark/benchmark.h>

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/Euler_operations.h>
#include <CGAL/boost/graph/graph_traits_Surface_mesh.h>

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

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Vertex = Mesh::Vertex_index;
using Halfedge = Mesh::Halfedge_index;
using Edge = Mesh::Edge_index;
using Face = Mesh::Face_index;
using Level = std::int16_t;
using UV = std::array<double, 2>;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Surface_mesh counts and indexes with 32-bit unsigned integers.
Mesh::size_type to_size(std::size_t n) { return static_cast<Mesh::size_type>(n); }

// ---------------------------------------------------------------------------------------------
// The refinement front: the same priority queue adm uses (adm::BucketMaxQueue: float keys, ties broken by the
// smaller edge index), so the three implementations differ only in their mesh.
using EdgeFront = adm::BucketMaxQueue;

// ---------------------------------------------------------------------------------------------
// The 4-8 hierarchy on a Surface_mesh.

/// The property maps adaptation adds to the mesh.
struct Props {
  Mesh::Property_map<Vertex, Level> level;
  Mesh::Property_map<Vertex, UV> uv;
  Mesh::Property_map<Face, Halfedge> he0;  // the face's subdivision halfedge (inside the face)
};

/// A vertex made by a split, with the split edge's endpoints: `parent` is the one it is welded
/// back into, `other` the far end of the edge that the weld restores.
struct SplitRecord {
  Vertex vertex, parent, other;
};

/// Grid vertex index -> (i, j); the cell diagonal joins vertices differing in both.
bool is_cell_diagonal(int n, Vertex a, Vertex b) {
  const auto w = static_cast<Mesh::size_type>(n + 1);
  const Mesh::size_type ia = a.idx() % w, ja = a.idx() / w, ib = b.idx() % w, jb = b.idx() / w;
  return ia != ib && ja != jb;
}

/// The workload's inputs, built once on first use and shared by all runs.
const adm::bench::Grid& grid(int cells) {
  static const adm::bench::Grid big = adm::bench::make_grid(adm::bench::kGridCells);
  static const adm::bench::Grid paper = adm::bench::make_grid(adm::bench::kPaperCells);
  return cells == adm::bench::kGridCells ? big : paper;
}

/// Builds the n-cell grid into the empty `mesh` as a 4-8 base: property maps first (so that the
/// exact reserve covers them), vertices at (u, v, height(u, v)) with level 0 and uv = (u, v),
/// he0 of every face = its halfedge on the cell diagonal.
Props build_base(Mesh& mesh, int n) {
  const adm::bench::Grid& g = grid(n);
  Props p;
  p.level = mesh.add_property_map<Vertex, Level>("v:level", 0).first;
  p.uv = mesh.add_property_map<Vertex, UV>("v:uv", UV{0.0, 0.0}).first;
  p.he0 = mesh.add_property_map<Face, Halfedge>("f:he0", Mesh::null_halfedge()).first;
  const std::size_t nv = g.points.size(), nf = g.triangles.size();
  mesh.reserve(to_size(nv), to_size(nv + nf - 1), to_size(nf));  // a disk: E = V + F - 1
  for (const auto& q : g.points) {
    const Vertex v = mesh.add_vertex(Point(q[0], q[1], adm::bench::height(q[0], q[1])));
    p.level[v] = 0;
    p.uv[v] = UV{q[0], q[1]};
  }
  // A fresh Surface_mesh hands out vertex indices 0, 1, 2, ... in insertion order.
  for (const auto& t : g.triangles) {
    const Face f = mesh.add_face(Vertex(t[0]), Vertex(t[1]), Vertex(t[2]));
    Halfedge h = mesh.halfedge(f);
    for (int k = 0; k < 3 && !is_cell_diagonal(n, mesh.source(h), mesh.target(h)); ++k) h = mesh.next(h);
    p.he0[f] = h;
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

  Level level(Vertex v) const { return p_.level[v]; }
  Halfedge he0(Face f) const { return p_.he0[f]; }

  /// max level of the face's three vertices.
  Level face_level(Face f) const {
    const Halfedge h = mesh_.halfedge(f);
    return std::max({level(mesh_.source(h)), level(mesh_.target(h)), level(mesh_.target(mesh_.next(h)))});
  }

  /// Refinement rank: how far the field's midpoint is from the edge's midpoint.
  float key(Edge e) const {
    ++keys_;
    const Halfedge h = mesh_.halfedge(e);
    const Vertex a = mesh_.source(h), b = mesh_.target(h);
    const UV& ua = p_.uv[a];
    const UV& ub = p_.uv[b];
    if (cheap_) return static_cast<float>((ua[0] - ub[0]) * (ua[0] - ub[0]) + (ua[1] - ub[1]) * (ua[1] - ub[1]));
    return static_cast<float>(adm::bench::midpoint_error(ua[0], ua[1], mesh_.point(a).z(), ub[0], ub[1], mesh_.point(b).z()));
  }

  /// True if e is the subdivision edge of at least one adjacent face.
  bool is_subdivision_edge(Edge e) const {
    for (unsigned i = 0; i < 2; ++i) {
      const Halfedge h = mesh_.halfedge(e, i);
      if (!mesh_.is_border(h) && he0(mesh_.face(h)) == h) return true;
    }
    return false;
  }

  /// Fills the front with every subdivision edge.
  void fill_front() {
    for (const Edge e : mesh_.edges())
      if (is_subdivision_edge(e)) front_->insert(e.idx(), key(e));
  }

  /// The front's best edge, validated lazily: entries that are no longer live subdivision
  /// edges are dropped, and (rekey) an entry whose key changed is re-keyed. Null if empty.
  Edge next_edge() {
    while (!front_->empty()) {
      const std::uint32_t i = front_->top().id;
      const Edge e(i);
      const bool live = i < mesh_.num_edges() && !mesh_.is_removed(e);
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
    return Mesh::null_edge();
  }

  /// Restricted refinement (spec §3.1): first split the subdivision edges of the faces on
  /// either side that do not have h as theirs (recursively), then split h's edge.
  void refine(Halfedge h) {
    for (;;) {
      bool forced = false;
      const Halfedge sides[2] = {h, mesh_.opposite(h)};
      for (const Halfedge s : sides) {
        if (mesh_.is_border(s)) continue;
        const Halfedge sub = he0(mesh_.face(s));
        if (sub != s) {
          refine(sub);
          forced = true;
        }
      }
      if (!forced) break;
    }
    split(mesh_.edge(h));
  }

  std::size_t splits() const { return splits_; }
  /// Refinement ranks computed so far (key() calls).
  std::size_t rank_evaluations() const { return keys_; }
  int max_level() const { return max_level_; }

 private:
  /// Euler::split_edge + Euler::split_face (2->4, boundary 1->2) with the 4-8 bookkeeping.
  /// split_edge(h) turns h = a->b into m->b (the edge keeps its index) and returns the new
  /// a->m; each split_face is called so that the old face stays on the m-b side, so welding m
  /// into a later removes only faces the split made. The outer halfedges of the split faces
  /// keep their indices and each becomes the subdivision halfedge of the child that holds it.
  void split(Edge e) {
    const Halfedge h = mesh_.halfedge(e);
    const Halfedge o = mesh_.opposite(h);
    const Vertex a = mesh_.source(h), b = mesh_.target(h);
    Halfedge outer[4];
    int n_outer = 0;
    Level top = std::max(level(a), level(b));
    const Halfedge sides[2] = {h, o};
    for (const Halfedge s : sides) {
      if (mesh_.is_border(s)) continue;
      const Halfedge next = mesh_.next(s);
      top = std::max(top, level(mesh_.target(next)));
      outer[n_outer++] = next;
      outer[n_outer++] = mesh_.next(next);
    }
    const auto level_m = static_cast<Level>(top + 1);  // I7, before the split
    const UV ua = p_.uv[a], ub = p_.uv[b];
    const UV um{0.5 * (ua[0] + ub[0]), 0.5 * (ua[1] + ub[1])};

    if (front_ != nullptr) front_->remove(e.idx());
    const Halfedge hn = CGAL::Euler::split_edge(h, mesh_);  // a->m; h is now m->b
    const Vertex m = mesh_.target(hn);
    mesh_.point(m) = Point(um[0], um[1], adm::bench::height(um[0], um[1]));
    p_.level[m] = level_m;
    p_.uv[m] = um;
    // Face of h, now the quad a->m->b->x: cut along x->m, keeping the old face on m->b->x.
    if (!mesh_.is_border(h)) CGAL::Euler::split_face(mesh_.next(h), hn, mesh_);
    // Face of o, now the quad b->m->a->y: cut along m->y, keeping the old face on b->m->y.
    if (!mesh_.is_border(o)) CGAL::Euler::split_face(o, mesh_.next(mesh_.opposite(hn)), mesh_);

    for (int i = 0; i < n_outer; ++i) {
      const Halfedge oh = outer[i];
      p_.he0[mesh_.face(oh)] = oh;
      if (front_ != nullptr) {
        // An edge already in the front keeps its key (its endpoints have not moved).
        const Edge oe = mesh_.edge(oh);
        if (!front_->contains(oe.idx())) front_->insert(oe.idx(), key(oe));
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
  while (mesh.number_of_faces() < adm::bench::kTargetFaces) {
    const Edge e = adaptive.next_edge();
    if (e == Mesh::null_edge()) break;
    adaptive.refine(mesh.halfedge(e));
  }
}

/// The hierarchy's invariants: he0 lies in its face and its opposite vertex is the face's
/// newest (level(apex) == level(face)); across every interior edge face levels differ by <= 1.
const char* check_hierarchy(const Mesh& mesh, const Props& p, const Adaptive& adaptive) {
  for (const Face f : mesh.faces()) {
    const Halfedge h = p.he0[f];
    if (h == Mesh::null_halfedge() || h.idx() >= mesh.num_halfedges() || mesh.is_removed(h) || mesh.face(h) != f)
      return "a face's he0 is not in that face";
    if (adaptive.level(mesh.target(mesh.next(h))) != adaptive.face_level(f))
      return "a face's he0 is not opposite its newest vertex";
  }
  for (const Edge e : mesh.edges()) {
    if (mesh.is_border(e)) continue;
    const int lf = adaptive.face_level(mesh.face(mesh.halfedge(e, 0)));
    const int lg = adaptive.face_level(mesh.face(mesh.halfedge(e, 1)));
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
    // Untimed setup: base mesh with the hierarchy's property maps, front of all base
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

    faces = mesh.number_of_faces();
    bytes = (static_cast<double>(adm::bench::live_heap_bytes()) - static_cast<double>(heap_before)) /
            static_cast<double>(faces);
    splits = adaptive.splits();
    max_level = adaptive.max_level();
    if (faces < adm::bench::kTargetFaces) {
      state.SkipWithError("AdaptiveRefine1M/cgal: the front ran empty before the target");
      break;
    }
    if (const char* error = check_hierarchy(mesh, props, adaptive)) {
      state.SkipWithError(error);
      break;
    }
    bool front_complete = true;
    for (const Edge e : mesh.edges())
      front_complete = front_complete && (!adaptive.is_subdivision_edge(e) || front.contains(e.idx()));
    if (!front_complete) {
      state.SkipWithError("AdaptiveRefine1M/cgal: a subdivision edge is missing from the front");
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
    // Untimed setup: the AdaptiveRefine1M result, logging every split. (Surface_mesh always
    // keeps its "removed" flags; nothing to request.)
    Mesh mesh;
    const Props props = build_base(mesh, adm::bench::kGridCells);
    Mesh::Property_map<Face, Halfedge> he0 = props.he0;
    std::vector<SplitRecord> records;
    {
      EdgeFront front;
      Adaptive adaptive(mesh, props, &front, &records);
      adaptive.fill_front();
      refine_to_target(mesh, adaptive);
    }

    // Timed: weld every split vertex, newest first. Euler::collapse_edge(e) removes
    // source(halfedge(e)) and keeps target(halfedge(e)); edge(h) remembers h, so passing
    // edge(new vertex -> parent) keeps the parent. Undoing last-first, each vertex's star is
    // exactly as its split left it, so every collapse is legal and topologically the inverse
    // of its split; the edge new vertex -> other end survives it as the restored edge, which
    // becomes again the subdivision edge of its one or two faces.
    const Clock::time_point start = Clock::now();
    for (std::size_t i = records.size(); i-- > 0;) {
      const SplitRecord& r = records[i];
      Halfedge to_parent, to_other;
      for (const Halfedge x : mesh.halfedges_around_target(mesh.halfedge(r.vertex))) {
        const Vertex s = mesh.source(x);
        if (s == r.parent) to_parent = mesh.opposite(x);
        else if (s == r.other) to_other = x;
      }
      // collapse_edge documents that on the side of opposite(h) (h = new vertex -> parent) it
      // removes the edge of prev(opposite(h)), here an outer edge, and keeps the leg of
      // next(opposite(h)) in its place: if the face across that outer edge had it as he0, its
      // he0 becomes the kept halfedge next(opposite(h)).
      const Halfedge qp = mesh.opposite(to_parent);
      Halfedge moved_he0 = Mesh::null_halfedge();
      if (!mesh.is_border(qp)) {
        const Halfedge across = mesh.opposite(mesh.prev(qp));
        if (!mesh.is_border(across) && he0[mesh.face(across)] == across) moved_he0 = mesh.next(qp);
      }
      CGAL::Euler::collapse_edge(mesh.edge(to_parent), mesh);
      if (moved_he0 != Mesh::null_halfedge()) he0[mesh.face(moved_he0)] = moved_he0;
      const Halfedge restored[2] = {to_other, mesh.opposite(to_other)};
      for (const Halfedge x : restored)
        if (!mesh.is_border(x)) he0[mesh.face(x)] = x;
    }
    // collect_garbage() renumbers halfedges but not the indices stored in he0: carry each he0
    // across it as its offset from the face's own halfedge, which Surface_mesh does remap.
    Mesh::Property_map<Face, std::uint8_t> offset =
        mesh.add_property_map<Face, std::uint8_t>("f:he0-offset", 0).first;
    for (const Face f : mesh.faces()) {
      Halfedge x = mesh.halfedge(f);
      std::uint8_t k = 0;
      while (k < 3 && x != he0[f]) {
        x = mesh.next(x);
        ++k;
      }
      offset[f] = k;
    }
    mesh.collect_garbage();
    for (const Face f : mesh.faces()) {
      Halfedge x = mesh.halfedge(f);
      for (std::uint8_t k = offset[f]; k > 0; --k) x = mesh.next(x);
      he0[f] = x;
    }
    mesh.remove_property_map(offset);
    state.SetIterationTime(seconds_since(start));

    welds = records.size();
    if (mesh.number_of_vertices() != base_v || mesh.number_of_edges() != base_e ||
        mesh.number_of_faces() != base_f || mesh.has_garbage()) {
      state.SkipWithError("SimplifyAll/cgal: element counts differ from the base grid");
      break;
    }
    bool base_ok = true;
    for (const Face f : mesh.faces()) {
      const Halfedge h = he0[f];
      base_ok = base_ok && mesh.face(h) == f &&
                is_cell_diagonal(adm::bench::kGridCells, mesh.source(h), mesh.target(h));
    }
    for (const Vertex v : mesh.vertices()) base_ok = base_ok && props.level[v] == 0;
    if (!base_ok) {
      state.SkipWithError("SimplifyAll/cgal: he0 or levels differ from the base");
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
    std::vector<Face> candidates;
    candidates.reserve(expected_faces);

    // Timed: sweep until every face has level `depth`; each sweep collects the faces below it
    // in index order, then refines those still below it.
    const Clock::time_point start = Clock::now();
    for (;;) {
      candidates.clear();
      for (const Face f : mesh.faces())
        if (adaptive.face_level(f) < depth) candidates.push_back(f);
      if (candidates.empty()) break;
      for (const Face f : candidates)
        if (adaptive.face_level(f) < depth) adaptive.refine(adaptive.he0(f));
    }
    state.SetIterationTime(seconds_since(start));

    splits = adaptive.splits();
    faces = mesh.number_of_faces();
    if (faces != expected_faces) {
      state.SkipWithError("UniformPaperScale/cgal: wrong face count");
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
BENCHMARK_CAPTURE(adaptive_refine, fair, false, false)->Name("AdaptiveRefine1M/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK_CAPTURE(adaptive_refine, rekey, true, false)->Name("AdaptiveRefine1MRekey/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK_CAPTURE(adaptive_refine, cheap, false, true)->Name("AdaptiveRefine1MCheapRank/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(simplify_all)->Name("SimplifyAll/cgal")->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(uniform_paper_scale)->Name("UniformPaperScale/cgal")->Unit(benchmark::kMicrosecond)->UseManualTime();
