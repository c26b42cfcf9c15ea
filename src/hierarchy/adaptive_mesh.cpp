#include "adm/hierarchy/adaptive_mesh.h"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <optional>

#include "adm/core/check.h"

namespace adm {

namespace {

// The depth of adapt_refine()'s software pipeline: the refinement k pops ahead gets stage
// kPrefetchStages - k of its loads started (see prefetch_refinement()).
constexpr unsigned kPrefetchStages = 4;

constexpr float kNever = -std::numeric_limits<float>::infinity();
// A vertex enters SF unranked, on top: it is ranked when it is popped (the lazy re-validation
// does that anyway), so vertices whose star changes before the next simplification — most
// of those a refinement creates — are never ranked at all.
constexpr float kUnranked = std::numeric_limits<float>::infinity();

float to_key(double rank) {
  if (std::isnan(rank)) return kNever;
  return static_cast<float>(std::clamp(rank, double(-std::numeric_limits<float>::max()),
                                       double(std::numeric_limits<float>::max())));
}

Mesh converted_base(Surface& surface, const AdaptOptions& options, RbmtReport& report) {
  return to_rbmt(surface.base_mesh(), options.conversion, &report, &surface);
}

}  // namespace

std::string AdaptStats::stop_reason() const {
  switch (stop) {
    case AdaptStop::kConverged: return max_level_reached ? "max_level" : "converged";
    case AdaptStop::kFaceBudget: return "max_faces";
    case AdaptStop::kSwapLimit: return "max_swaps";
  }
  return "?";
}

AdaptiveMesh::AdaptiveMesh(Surface& surface, const AdaptOptions& options)
    : surface_(surface), options_(options), hierarchy_(converted_base(surface, options, conversion_)) {
  set_options(options);
  hierarchy_.set_sampler(&surface_);
  hierarchy_.set_observer(this);
  base_faces_ = hierarchy_.mesh().n_faces();
  fill_fronts();
}

AdaptiveMesh::~AdaptiveMesh() = default;

void AdaptiveMesh::set_options(const AdaptOptions& options) {
  ADM_CHECK(options.max_level >= 0 && options.max_level <= kMaxLevel, "max_level ", options.max_level,
            " is outside [0, ", kMaxLevel, "]");
  options_ = options;
  if (options_.max_faces != 0) {
    // Grow once, up front: refinement then never reallocates (first-touch page faults and
    // copies of half-full arrays cost more than the splits themselves).
    hierarchy_.reserve_faces(options_.max_faces);
    rf_.reserve(hierarchy_.mesh().edges_capacity(), options_.max_faces * 3 / 4 + 64);
  }
}

bool AdaptiveMesh::too_deep(Edge e) const {
  // The new vertex's level would be 1 + the finer of the faces beside e (I7).
  const Mesh& m = hierarchy_.mesh();
  Level l = 0;
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (!m.is_boundary(h)) l = std::max(l, hierarchy_.level(m.face(h)));
  }
  return l + 1 > options_.max_level;
}

// A refinement's loads form a chain — the edge's halfedges give its vertices and faces, the
// faces give the other halfedges, those give the apexes — and on a large mesh each link is a
// cache miss, since the front jumps across the mesh. Each stage reads only what the previous
// stage (one refinement earlier) started loading and starts the next link, so the misses of
// the next few refinements overlap the work of the current one. The entries come from the
// front's upcoming() and may be stale: every handle is checked before it is followed.
void AdaptiveMesh::prefetch_refinement(Edge e, unsigned stage) const noexcept {
  const Mesh& m = hierarchy_.mesh();
  if (!m.is_valid(e)) return;
  if (stage == 0) {
    m.prefetch(halfedge(e, 0));
    rf_.prefetch(e.idx());
    return;
  }
  if (m.is_deleted(e)) return;
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (stage == 1) hierarchy_.prefetch(m.to_vertex(h));
    if (m.is_boundary(h)) continue;
    const Face f = m.face(h);
    switch (stage) {
      case 1: m.prefetch(f); break;
      case 2:
        for (const Halfedge x : m.halfedges(f))
          if (x != h) {
            m.prefetch(x);
            rf_.prefetch(edge(x).idx());
          }
        break;
      default: {
        hierarchy_.prefetch(hierarchy_.apex(f));
        // A coarser face on this side is refined first (a forced split of its subdivision
        // edge): start on the face beyond that edge too.
        const Halfedge s = m.halfedge(f);
        if (s != h && !m.is_boundary(twin(s))) {
          const Face g = m.face(twin(s));
          m.prefetch(g);
          hierarchy_.prefetch(m.to_vertex(s));
        }
        break;
      }
    }
  }
}

float AdaptiveMesh::rank_edge(Edge e) {
  ++rank_evaluations_;
  return to_key(surface_.refine_rank(hierarchy_, e));
}

float AdaptiveMesh::rank_vertex(Vertex w) {
  ++rank_evaluations_;
  return to_key(surface_.simplify_rank(hierarchy_, w));
}

void AdaptiveMesh::fill_fronts() {
  const Mesh& m = hierarchy_.mesh();
  rf_.clear();
  sf_.clear();
  rf_.reserve(m.edges_capacity(), m.n_faces());
  for (Edge e : m.edges())
    if (hierarchy_.is_subdivision_edge(e)) rf_.insert(e.idx(), rank_edge(e));
  if (sf_active_) fill_sf();
  fronts_exact_ = true;
}

void AdaptiveMesh::fill_sf() {
  const Mesh& m = hierarchy_.mesh();
  sf_.clear();
  if (options_.max_faces != 0) sf_.reserve(m.vertices_capacity(), options_.max_faces / 4 + 64);
  for (Vertex v : m.vertices())
    if (hierarchy_.is_weldable(v)) sf_.insert(v.idx(), rank_vertex(v));
  sf_active_ = true;
}

void AdaptiveMesh::invalidate() {
  if (!fronts_exact_) {
    fill_fronts();
    return;
  }
  // The same members, new ranks: no walk over the mesh to find them again. A rank that
  // throws leaves a front partly filled: rebuilt from the mesh next time.
  fronts_exact_ = false;
  rf_.rekey_all([this](std::uint32_t e) { return rank_edge(Edge(e)); });
  if (sf_active_) sf_.rekey_all([this](std::uint32_t v) { return rank_vertex(Vertex(v)); });
  fronts_exact_ = true;
}

void AdaptiveMesh::resample() {
  hierarchy_.resample();
  invalidate();
}

// ---- front maintenance (adaptive-mesh.md §3.3, with SF = weldable vertices) ---------------

void AdaptiveMesh::before_split(Edge e) {
  rf_.remove(e.idx());
  if (!sf_active_) return;
  const Mesh& m = hierarchy_.mesh();
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (!m.is_boundary(h)) sf_.remove(hierarchy_.apex(m.face(h)).idx());  // its star grows
  }
}

void AdaptiveMesh::after_split(Vertex v) {
  const Mesh& m = hierarchy_.mesh();
  if (logging_) split_log_.push_back(v);
  if (sf_active_) sf_.insert(v.idx(), kUnranked);
  std::array<Face, 4> children;
  std::size_t n = 0;
  for (Face f : m.faces(v)) children[n++] = f;
  rank_new_faces({children.data(), n});
}

void AdaptiveMesh::rank_new_faces(std::span<const Face> faces) {
  const Mesh& m = hierarchy_.mesh();
  const RankScope scope = surface_.rank_scope();
  surface_.will_rank(hierarchy_, faces);
  auto rank = [&](Face f) {
    const Edge e = edge(m.halfedge(f));
    rf_.insert(e.idx(), rank_edge(e));
  };
  switch (scope) {
    case RankScope::kEdge:
      // A subdivision edge already in the front keeps its key: its endpoints did not move.
      for (Face f : faces)
        if (const Edge e = edge(m.halfedge(f)); !rf_.contains(e.idx())) rf_.insert(e.idx(), rank_edge(e));
      return;
    case RankScope::kFaces:
      for (Face f : faces) rank(f);
      return;
    case RankScope::kAdjacentFaces:
    case RankScope::kVertexNeighbourhood: {
      // The faces whose rank may read a new face, each subdivision edge ranked once (a stamp
      // per edge marks those already taken; ranks do not depend on the order).
      std::vector<Edge>& edges = scratch_edges_;
      edges.clear();
      if (++seen_stamp_ == 0) {  // wrapped: forget every mark
        std::fill(seen_.begin(), seen_.end(), 0u);
        seen_stamp_ = 1;
      }
      if (seen_.size() < m.edges_size()) seen_.resize(std::max(m.edges_size(), 2 * seen_.size()), 0u);
      auto take = [&](Edge e) {
        std::uint32_t& mark = seen_[e.idx()];
        if (mark != seen_stamp_) {
          mark = seen_stamp_;
          edges.push_back(e);
        }
      };
      std::array<Vertex, 12> corners;
      std::size_t n_corners = 0;
      auto add_corner = [&](Vertex c) {
        if (std::find(corners.begin(), corners.begin() + std::ptrdiff_t(n_corners), c) ==
            corners.begin() + std::ptrdiff_t(n_corners))
          corners[n_corners++] = c;
      };
      for (Face f : faces)
        for (Halfedge h : m.halfedges(f)) {
          take(edge(h));  // f's own subdivision edge is among them
          if (!m.is_boundary(twin(h))) take(edge(m.halfedge(m.face(twin(h)))));
          if (scope == RankScope::kVertexNeighbourhood || m.is_boundary(m.from_vertex(h))) add_corner(m.from_vertex(h));
        }
      for (std::size_t i = 0; i < n_corners; ++i)
        for (Face g : m.faces(corners[i])) take(edge(m.halfedge(g)));
      for (Edge e : edges)
        if (hierarchy_.is_subdivision_edge(e)) rf_.insert(e.idx(), rank_edge(e));
      return;
    }
  }
}

void AdaptiveMesh::before_weld(Vertex w) {
  sf_.remove(w.idx());
  const Mesh& m = hierarchy_.mesh();
  n_welded_outer_ = 0;
  for (Face f : m.faces(w)) welded_outer_[n_welded_outer_++] = edge(m.halfedge(f));
}

void AdaptiveMesh::after_weld(Edge e) {
  const Mesh& m = hierarchy_.mesh();
  // The outer edges are legs of the restored faces now: still in RF only if they are the
  // subdivision edge of the face on their other side (re-ranked below if the scope says so).
  for (std::size_t i = 0; i < n_welded_outer_; ++i) {
    const Edge outer = welded_outer_[i];
    if (!hierarchy_.is_subdivision_edge(outer)) rf_.remove(outer.idx());
    else if (surface_.rank_scope() == RankScope::kFaces) rf_.insert(outer.idx(), rank_edge(outer));
  }
  std::array<Face, 2> restored;
  std::size_t n = 0;
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (m.is_boundary(h)) continue;
    restored[n++] = m.face(h);
    const Vertex a = hierarchy_.apex(m.face(h));
    if (sf_active_ && hierarchy_.is_weldable(a)) sf_.insert(a.idx(), kUnranked);
  }
  rank_new_faces({restored.data(), n});
}

// ---- adaptation ----------------------------------------------------------------------------

AdaptStats AdaptiveMesh::adapt_refine(double threshold) {
  const auto t0 = std::chrono::steady_clock::now();
  AdaptStats s;
  const std::size_t splits0 = hierarchy_.splits(), evals0 = rank_evaluations_;
  const Mesh& m = hierarchy_.mesh();
  fronts_exact_ = false;       // until the deferred edges are back (an exception skips that)
  std::vector<Edge> deferred;  // passed the test but too deep: kept out until the next call
  std::size_t undone = 0;      // splits welded back to keep the face budget
  // Keys of kEdge surfaces never go stale (an edge's endpoints do not move while it exists,
  // and invalidate() re-ranks every member when the surface changes), so only the other
  // scopes re-validate the top.
  const bool revalidate = surface_.rank_scope() != RankScope::kEdge;
  while (!rf_.empty()) {
    const BucketMaxQueue::Entry top = rf_.top();
    if (!(double(top.key) >= threshold)) break;
    const std::span<const BucketMaxQueue::Entry> next = rf_.upcoming();
    for (unsigned k = 0; k < kPrefetchStages && k < next.size(); ++k)
      prefetch_refinement(Edge(next[k].id), kPrefetchStages - 1 - k);
    const Edge e(top.id);
    if (revalidate) {
      const float fresh = rank_edge(e);
      if (fresh != top.key) {  // stale: the neighbourhood changed since it was ranked
        rf_.insert(top.id, fresh);
        continue;
      }
    }
    if (too_deep(e)) {
      s.max_level_reached = true;
      rf_.remove(top.id);
      deferred.push_back(e);
      continue;
    }
    if (options_.max_faces != 0 && m.n_faces() + 2 > options_.max_faces) {
      s.stop = AdaptStop::kFaceBudget;
      break;
    }
    split_log_.clear();
    logging_ = options_.max_faces != 0;
    hierarchy_.refine(halfedge(e, 0));
    logging_ = false;
    if (options_.max_faces != 0 && m.n_faces() > options_.max_faces) {
      // The forced splits took it over the budget: weld them back, newest first (each weld
      // is the exact inverse of its split), and stop with the mesh as it was.
      for (auto v = split_log_.rbegin(); v != split_log_.rend(); ++v) hierarchy_.weld(*v);
      undone += split_log_.size();
      s.stop = AdaptStop::kFaceBudget;
      break;
    }
    ++s.refinements;
  }
  for (Edge e : deferred)
    if (m.is_live(e) && hierarchy_.is_subdivision_edge(e)) rf_.insert(e.idx(), rank_edge(e));
  fronts_exact_ = true;
  s.splits = hierarchy_.splits() - splits0 - undone;
  s.rank_evaluations = rank_evaluations_ - evals0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

AdaptStats AdaptiveMesh::adapt_simplify(double threshold) {
  const auto t0 = std::chrono::steady_clock::now();
  AdaptStats s;
  const std::size_t welds0 = hierarchy_.welds(), evals0 = rank_evaluations_;
  if (!sf_active_) fill_sf();
  fronts_exact_ = false;
  while (!sf_.empty()) {
    const BucketMaxQueue::Entry top = sf_.top();
    if (!(double(top.key) >= threshold)) break;
    const Vertex w(top.id);
    const float fresh = rank_vertex(w);
    if (fresh != top.key) {
      sf_.insert(top.id, fresh);
      continue;
    }
    hierarchy_.weld(w);
  }
  fronts_exact_ = true;
  s.welds = hierarchy_.welds() - welds0;
  s.rank_evaluations = rank_evaluations_ - evals0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

AdaptStats AdaptiveMesh::adapt(double refine_threshold, double simplify_threshold) {
  const AdaptStats a = adapt_simplify(simplify_threshold);
  AdaptStats b = adapt_refine(refine_threshold);
  b.welds = a.welds;
  b.rank_evaluations += a.rank_evaluations;
  b.seconds += a.seconds;
  return b;
}

AdaptStats AdaptiveMesh::adapt_budget(const BudgetOptions& o) {
  ADM_CHECK(o.faces >= base_faces_, "budget: ", o.faces, " faces is below the base's ", base_faces_,
            " (a budget must hold at least the base mesh)");
  const auto t0 = std::chrono::steady_clock::now();
  AdaptStats s;
  const std::size_t splits0 = hierarchy_.splits(), welds0 = hierarchy_.welds(), evals0 = rank_evaluations_;
  const Mesh& m = hierarchy_.mesh();
  const std::size_t n = o.faces, max_swaps = o.max_swaps != 0 ? o.max_swaps : o.faces;
  if (!sf_active_) fill_sf();
  fronts_exact_ = false;  // until the deferred and held elements are back
  const bool revalidate = surface_.rank_scope() != RankScope::kEdge;
  std::vector<Edge> deferred;  // too deep, or refined and undone this call: out until the end
  std::vector<Edge> banned;    // refined, then welded back for want of another weld
  std::vector<Vertex> fresh;   // made by the last refinement: welded last
  std::vector<BucketMaxQueue::Entry> held;  // fresh vertices taken out of SF meanwhile
  Edge last_refined;
  auto release_held = [&] {
    for (const BucketMaxQueue::Entry& x : held)
      if (m.is_live(Vertex(x.id)) && hierarchy_.is_weldable(Vertex(x.id))) sf_.insert(x.id, x.key);
    held.clear();
    fresh.clear();
  };
  // The front edge of highest (current) rank that may be refined, if any.
  auto top_split = [&]() -> std::optional<BucketMaxQueue::Entry> {
    while (!rf_.empty()) {
      const BucketMaxQueue::Entry top = rf_.top();
      const Edge e(top.id);
      if (revalidate) {
        const float r = rank_edge(e);
        if (r != top.key) {
          rf_.insert(top.id, r);
          continue;
        }
      }
      const bool is_banned = std::find(banned.begin(), banned.end(), e) != banned.end();
      if (is_banned || too_deep(e)) {
        if (!is_banned) s.max_level_reached = true;
        rf_.remove(top.id);
        deferred.push_back(e);
        continue;
      }
      return top;
    }
    return std::nullopt;
  };
  // The weldable vertex of highest (current) simplify rank, not a fresh one.
  auto top_weld = [&]() -> std::optional<BucketMaxQueue::Entry> {
    while (!sf_.empty()) {
      const BucketMaxQueue::Entry top = sf_.top();
      const float r = rank_vertex(Vertex(top.id));
      if (r != top.key) {
        sf_.insert(top.id, r);
        continue;
      }
      if (std::find(fresh.begin(), fresh.end(), Vertex(top.id)) != fresh.end()) {
        sf_.remove(top.id);
        held.push_back(top);
        continue;
      }
      return top;
    }
    return std::nullopt;
  };
  auto refine = [&](Edge e) {
    release_held();
    split_log_.clear();
    logging_ = true;
    hierarchy_.refine(halfedge(e, 0));
    logging_ = false;
    fresh = split_log_;
    last_refined = e;
    ++s.refinements;
  };
  for (;;) {
    // 1. Over the budget: weld the cheapest.
    while (m.n_faces() > n) {
      std::optional<BucketMaxQueue::Entry> w = top_weld();
      if (!w) {
        // Only the last refinement's vertices are weldable: it is undone (in part), and its
        // edge is not tried again in this call.
        ADM_ASSERT(!held.empty());
        banned.push_back(last_refined);
        release_held();
        w = top_weld();
        ADM_ASSERT(w.has_value());
        if (!w) break;
      }
      hierarchy_.weld(Vertex(w->id));
    }
    // 2. Under it: refine the worst.
    if (m.n_faces() + 2 <= n) {
      const auto e = top_split();
      if (!e) break;  // every front edge is at max_level
      refine(Edge(e->id));
      continue;
    }
    // 3. At the budget: swap while the queues cross.
    release_held();
    const auto e = top_split();
    const auto w = top_weld();
    if (!e || !w) break;
    const double cost = w->key > 0 ? 1.0 / double(w->key) : std::numeric_limits<double>::infinity();
    if (!(double(e->key) > cost)) break;  // crossed: no split is worth the cheapest weld
    if (s.swaps == max_swaps) {
      s.stop = AdaptStop::kSwapLimit;
      break;
    }
    ++s.swaps;
    refine(Edge(e->id));
  }
  release_held();
  for (Edge e : deferred)
    if (m.is_live(e) && hierarchy_.is_subdivision_edge(e)) rf_.insert(e.idx(), rank_edge(e));
  fronts_exact_ = true;
  s.splits = hierarchy_.splits() - splits0;
  s.welds = hierarchy_.welds() - welds0;
  s.rank_evaluations = rank_evaluations_ - evals0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

std::size_t AdaptiveMesh::reset_to_base() {
  // In bulk, without per-weld front maintenance; the fronts are rebuilt once at the end.
  // Newest first (vertices are numbered in creation order, except reused slots, which
  // simplify() handles by forcing finer neighbours first).
  hierarchy_.set_observer(nullptr);
  const std::size_t welds0 = hierarchy_.welds();
  const Mesh& m = hierarchy_.mesh();
  for (std::size_t i = m.vertices_size(); i-- > 0;) {
    const Vertex v(static_cast<std::uint32_t>(i));
    if (m.is_live(v) && !hierarchy_.is_base(v)) hierarchy_.simplify(v);
  }
  hierarchy_.collect_garbage();
  hierarchy_.set_observer(this);
  fill_fronts();
  return hierarchy_.welds() - welds0;
}

std::size_t AdaptiveMesh::memory_bytes() const noexcept {
  return hierarchy_.mesh().memory_bytes() + rf_.bytes() + sf_.bytes();
}

void AdaptiveMesh::validate() const {
  hierarchy_.validate_hierarchy();
  const Mesh& m = hierarchy_.mesh();
  for (Edge e : m.edges())
    if (hierarchy_.is_subdivision_edge(e) != rf_.contains(e.idx()))
      detail::throw_topology_error(detail::concat("AdaptiveMesh: ", e, hierarchy_.is_subdivision_edge(e)
                                                                           ? " is a subdivision edge missing from RF"
                                                                           : " is in RF but not a subdivision edge"));
  if (!sf_active_) return;
  for (Vertex v : m.vertices())
    if (hierarchy_.is_weldable(v) != sf_.contains(v.idx()))
      detail::throw_topology_error(detail::concat("AdaptiveMesh: ", v, hierarchy_.is_weldable(v)
                                                                           ? " is weldable but missing from SF"
                                                                           : " is in SF but not weldable"));
}

std::size_t refine_uniform(Hierarchy& hierarchy, Level depth) {
  ADM_CHECK(depth >= 0 && depth <= kMaxLevel, "uniform depth ", depth, " is outside [0, ", kMaxLevel, "]");
  const std::size_t before = hierarchy.splits();
  const Mesh& m = hierarchy.mesh();
  for (;;) {
    std::vector<Face> todo;
    for (Face f : m.faces())
      if (hierarchy.level(f) < depth) todo.push_back(f);
    if (todo.empty()) break;
    for (Face f : todo)
      if (m.is_live(f) && hierarchy.level(f) < depth) hierarchy.refine(m.halfedge(f));
  }
  return hierarchy.splits() - before;
}

}  // namespace adm
