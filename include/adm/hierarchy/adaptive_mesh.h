// Surface-driven adaptation of a 4-8 mesh [GVV §5] (adaptive-mesh.md §3.3, §4).
//
// A Surface supplies the paper's four functions: the base polyhedron, the sampling function,
// the refinement rank of an edge and the simplification rank of a vertex (A48's Surface).
// An AdaptiveMesh keeps a Hierarchy built from the surface's base plus two fronts:
//   RF — every subdivision edge (the edge of a block that refinement would split), and
//   SF — every vertex that can be welded right now (§3.2 option B: no forced welds, so the
//        simplification pass never undoes detail the refinement pass would rebuild);
//        built by the first adapt_simplify() (a refinement-only user never pays for it),
// each a BucketMaxQueue (bucket_queue.h) keyed by rank, ties broken by the smaller index, re-validated
// lazily: a popped element's rank is recomputed and, if it changed, the element goes back
// in with the new rank (except for RankScope::kEdge, whose keys never go stale). While one
// refinement runs, the loads of the next few (the front's upcoming entries) are started, in
// stages, so their cache misses overlap (prefetch_refinement()). Refinement of a front edge is restricted (forced splits of coarser
// neighbours); welds are plain.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "adm/hierarchy/hierarchy.h"
#include "adm/hierarchy/bucket_queue.h"
#include "adm/hierarchy/rbmt.h"

namespace adm {

/// What a refinement rank depends on, so the fronts know which keys a split or weld makes
/// stale (keys are otherwise re-validated only when they reach the top, which would leave an
/// edge whose rank rose while it sat below the threshold unrefined).
enum class RankScope {
  kEdge,   ///< only the edge's endpoints (e.g. a midpoint error): never stale
  kFaces,  ///< the faces that have the edge as subdivision edge (e.g. their error)
  /// also the faces across those faces' edges, and every face around one of their boundary
  /// vertices (normal angles across edges; averaged vertex normals at the boundary)
  kAdjacentFaces,
  kVertexNeighbourhood,  ///< every face sharing a vertex with those faces (the safe default)
};

class Surface : public Sampler {
 public:
  /// 1. The base polyhedron: positions and (u,v) ("v:uv"). Need not be in RBMT form:
  ///    AdaptiveMesh converts it (new vertices are sampled through sample()).
  [[nodiscard]] virtual Mesh base_mesh() = 0;
  /// 2. sample(v, uv) — the position of a new vertex (from Sampler).
  /// 3. Refinement rank of subdivision edge e; the edge is refined when rank >= threshold.
  [[nodiscard]] virtual double refine_rank(const Hierarchy& h, Edge e) = 0;
  /// 4. Simplification rank of weldable vertex w; it is welded when rank >= threshold.
  [[nodiscard]] virtual double simplify_rank(const Hierarchy& h, Vertex w) = 0;
  /// What refine_rank() reads. After a split or weld the AdaptiveMesh re-ranks the front
  /// edges whose rank may have changed: the subdivision edges of the faces that the scope
  /// says read the new faces (none for kEdge, whose keys never go stale).
  [[nodiscard]] virtual RankScope rank_scope() const { return RankScope::kVertexNeighbourhood; }
  /// A hint, just before the AdaptiveMesh ranks the front edges around new faces (a split's
  /// children, a weld's restored faces): a surface whose ranks sample per face may take all
  /// of them at once. Ranks must not depend on whether, or with which faces, it is called.
  /// The default does nothing.
  virtual void will_rank(const Hierarchy& /*h*/, std::span<const Face> /*faces*/) {}
};

struct AdaptOptions {
  /// No vertex gets a level above this (a front edge whose split would is never refined).
  Level max_level = 24;
  /// Refinement never leaves more faces than this (0: no limit): a refinement whose forced
  /// splits would exceed it is undone and stops adaptation (the base itself may have more).
  std::size_t max_faces = 0;
  /// How the base is converted if it is not in RBMT form.
  RbmtOptions conversion;
};

enum class AdaptStop {
  kConverged,   ///< no front element left with rank >= threshold (except at max_level)
  kFaceBudget,  ///< stopped because the next refinement would exceed max_faces
  kSwapLimit,   ///< adapt_budget(): stopped after BudgetOptions::max_swaps swaps
};

/// ROAM's fixed-budget mode (adapt_budget()).
struct BudgetOptions {
  /// N: the number of faces to keep, >= the RBMT base's face count.
  std::size_t faces = 0;
  /// Most split/weld swaps per call once the count is at N (0: N); a guard against
  /// criteria whose ranks are not consistent, where the queues might never cross.
  std::size_t max_swaps = 0;
};

struct AdaptStats {
  AdaptStop stop = AdaptStop::kConverged;
  /// Some front edges passed the test but were not refined because of max_level.
  bool max_level_reached = false;
  std::size_t refinements = 0;  ///< front edges refined
  std::size_t splits = 0;       ///< edge splits, forced ones included
  std::size_t welds = 0;
  std::size_t swaps = 0;  ///< adapt_budget(): refinements made at the budget (each paid by welds)
  std::size_t rank_evaluations = 0;
  double seconds = 0;
  [[nodiscard]] std::string stop_reason() const;
};

class AdaptiveMesh : private HierarchyObserver {
 public:
  /// Builds the base from surface.base_mesh() (converted to RBMT form if needed) and fills
  /// the refinement front. The surface must outlive the AdaptiveMesh.
  explicit AdaptiveMesh(Surface& surface, const AdaptOptions& options = {});
  AdaptiveMesh(const AdaptiveMesh&) = delete;
  AdaptiveMesh& operator=(const AdaptiveMesh&) = delete;
  ~AdaptiveMesh() override;

  [[nodiscard]] const Hierarchy& hierarchy() const noexcept { return hierarchy_; }
  [[nodiscard]] const Mesh& mesh() const noexcept { return hierarchy_.mesh(); }
  [[nodiscard]] const RbmtReport& conversion() const noexcept { return conversion_; }
  [[nodiscard]] const AdaptOptions& options() const noexcept { return options_; }
  /// \throws InvalidInput if max_level is outside [0, kMaxLevel].
  void set_options(const AdaptOptions& options);

  /// Refines front edges with rank >= threshold, highest first, until none is left or the
  /// face budget stops it.
  AdaptStats adapt_refine(double threshold);
  /// Welds weldable vertices with rank >= threshold, highest first, until none is left.
  AdaptStats adapt_simplify(double threshold);
  /// adapt_simplify(simplify_threshold), then adapt_refine(refine_threshold) [ADM].
  AdaptStats adapt(double refine_threshold, double simplify_threshold);
  /// Fixed budget (ROAM's split and merge queues [ROAMq]): keeps the mesh at N =
  /// options.faces faces holding the highest-ranked detail. Priorities are the surface's:
  /// a front edge's split priority is its refine rank, a weldable vertex's weld cost is
  /// 1 / its simplify rank (the error its weld would leave, in the refine rank's units, for
  /// criteria whose simplify rank is the inverse of an error ratio, as all of criteria.h
  /// but uniform; a rank <= 0 is an infinite cost). The loop, highest priority first, with
  /// the lazy re-validation of adapt_refine():
  ///   1. while F > N: weld the vertex of least cost (not one the last refinement made,
  ///      unless no other is weldable);
  ///   2. while F <= N - 2: refine the front edge of highest rank (whatever its rank, so
  ///      the count is kept even where nothing asks for detail), then 1.;
  ///   3. at the budget (F in {N - 1, N}): while the queues cross — the top split priority
  ///      exceeds the least weld cost — refine the top edge, then 1. (a swap).
  /// A refinement adds 2 faces per split (1 at the boundary) and its forced splits more;
  /// step 1 welds them back down, so on return F is N - 1 or N (welds remove 2 faces, 1 at
  /// the boundary) unless every front edge is at max_level (F < N - 1 then, and
  /// max_level_reached is set). A weldable vertex exists whenever F exceeds the base's
  /// count (one of the highest level always is), so step 1 always ends. max_faces is not
  /// used. Calling it again with nothing changed makes no change (unless it stopped at max_swaps). A mesh whose surface or
  /// view changed costs about one split or weld per face that changes (ROAM's frame
  /// coherence): the fronts keep their members.
  /// \throws InvalidInput if N is below the base's face count.
  AdaptStats adapt_budget(const BudgetOptions& options);
  /// The number of faces of the RBMT base (after conversion).
  [[nodiscard]] std::size_t base_faces() const noexcept { return base_faces_; }
  /// The surface changed (new parameters): re-rank both fronts (their members are topological
  /// and stay). Positions are the surface's business (it re-evaluates its vertices before
  /// calling this).
  void invalidate();
  /// Re-samples every vertex's position from the surface (sample(v, uv)), then invalidate().
  void resample();

  /// Welds every non-base vertex (forced welds included), compacts the mesh (so element
  /// indices change, as after Mesh::garbage_collection) and rebuilds the fronts: back to the
  /// base mesh. \returns the number of welds. O(V log V).
  std::size_t reset_to_base();
  /// Heap bytes of everything adaptation uses: mesh, hierarchy, fronts.
  [[nodiscard]] std::size_t memory_bytes() const noexcept;
  /// Checks the hierarchy and that both fronts hold exactly what they should.
  void validate() const;

 private:
  void before_split(Edge e) override;
  void after_split(Vertex m) override;
  void before_weld(Vertex w) override;
  void after_weld(Edge e) override;
  [[nodiscard]] float rank_edge(Edge e);
  [[nodiscard]] float rank_vertex(Vertex w);
  void fill_fronts();
  void fill_sf();
  [[nodiscard]] bool too_deep(Edge e) const;
  /// Stage `stage` (0..kPrefetchStages-1) of loading what refining e will read; see
  /// adapt_refine().
  void prefetch_refinement(Edge e, unsigned stage) const noexcept;
  /// Ranks the subdivision edges of the new faces `faces` (those of a split or a weld) and
  /// re-ranks the front edges they may have made stale, by the surface's rank scope.
  void rank_new_faces(std::span<const Face> faces);

  Surface& surface_;
  AdaptOptions options_;
  RbmtReport conversion_;
  Hierarchy hierarchy_;
  std::size_t base_faces_ = 0;
  BucketMaxQueue rf_, sf_;
  std::array<Edge, 4> welded_outer_{};  // outer edges of the vertex being welded
  std::size_t n_welded_outer_ = 0;
  std::vector<Edge> scratch_edges_;  // rank_new_faces()
  std::vector<std::uint32_t> seen_;   // rank_new_faces(): per edge, the call that took it
  std::uint32_t seen_stamp_ = 0;
  std::vector<Vertex> split_log_;     // the splits of one refine(), while logging_
  bool logging_ = false;
  std::size_t rank_evaluations_ = 0;
  bool sf_active_ = false;  // SF is built by the first adapt_simplify, then kept up to date
  // RF and SF hold exactly the subdivision edges and weldable vertices (false while an
  // adaptation runs, so one left by an exception is rebuilt rather than re-ranked).
  bool fronts_exact_ = false;
};

/// Refines every face to `depth` levels (a face's level is the largest of its vertices'):
/// from an RBMT base of F faces, exactly 2^depth * F faces [GVV §5.2.1].
/// \returns the number of splits.
std::size_t refine_uniform(Hierarchy& hierarchy, Level depth);

}  // namespace adm
