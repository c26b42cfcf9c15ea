// adm::Hierarchy — the restricted 4-8 hierarchy over a half-edge mesh [GVV §4.2].
//
// Only the current mesh is stored, plus one level per vertex; the hierarchy is implicit
// (adaptive-mesh.md §1):
//   * each face's subdivision edge ("he0", the block-internal edge) is its first halfedge,
//     mesh.halfedge(f): Mesh::edge_split makes every child start with its outer edge and
//     Mesh::edge_weld makes the restored faces start with the welded edge, which is exactly
//     the 4-8 bookkeeping (§2);
//   * the apex of face f — its newest vertex, opposite he0 — is the target of next(he0);
//   * level(face) = max level of its vertices, level(edge) = max level of its endpoints;
//   * a vertex's halfedge points to one of its two parents (the endpoints of the edge it
//     split), which is what lets edge_weld undo the right split.
//
// Invariants (validate_hierarchy(), §1.4): I1 the mesh is valid and its faces are
// counter-clockwise in (u,v); I2 boundary vertices keep their outgoing boundary halfedge;
// I3 the halfedge of a weldable vertex points to a parent; I4 level(apex(f)) == level(f)
// and both faces of a block have equal level; I5 the base is a union of basic blocks;
// I6 adjacent faces differ by at most one level; I7 a new vertex gets level
// 1 + max(level of the faces of the edge it splits).
//
// The hierarchy owns its mesh. New vertices get (u,v) = the midpoint of their parent edge's
// (u,v) (bit-for-bit reproducible) and their position from a Sampler — the paper's sampling
// function — or, without one, the midpoint of the parents' positions.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "adm/core/types.h"
#include "adm/mesh/mesh.h"

namespace adm {

using Level = int;

/// The largest level a vertex may have (levels are stored in one byte).
constexpr Level kMaxLevel = 100;

/// What the hierarchy asks of whoever computes positions: the paper's sampling function.
class Sampler {
 public:
  virtual ~Sampler() = default;
  /// The position of new vertex v at parameter uv (the midpoint of its parent edge's (u,v),
  /// or a face centroid during RBMT conversion). v's level and (u,v) are already set.
  virtual Vec3 sample(Vertex v, const Vec2& uv) = 0;
  /// v is about to be deleted (a weld): drop anything cached for it.
  virtual void release(Vertex /*v*/) {}
  /// The surface changed (new parameters): points[v.idx()] = the position of every live
  /// vertex v of mesh (points.size() == mesh.vertices_size()). The default calls sample()
  /// for each; a sampler that caches per vertex re-evaluates its cache instead.
  virtual void resample(const Mesh& mesh, std::span<Vec3> points);
  /// The mesh's vertices were renumbered (garbage collection): re-key anything cached per
  /// vertex; `mesh` has the new numbering, with positions and (u,v).
  virtual void renumbered(const Mesh& /*mesh*/) {}
};

/// Hooks for structures that must follow the hierarchy's changes (the adaptation fronts).
class HierarchyObserver {
 public:
  virtual ~HierarchyObserver() = default;
  /// Edge e (a subdivision edge) is about to be split.
  virtual void before_split(Edge /*e*/) {}
  /// Vertex m was just created by a split.
  virtual void after_split(Vertex /*m*/) {}
  /// Vertex w is about to be welded away.
  virtual void before_weld(Vertex /*w*/) {}
  /// The weld restored edge e.
  virtual void after_weld(Edge /*e*/) {}
};

class Hierarchy {
 public:
  /// Takes a mesh that is already in RBMT form — every interior edge is the subdivision
  /// edge (first halfedge) of both of its faces or of neither (I5) — as the level-0 base.
  /// Use rbmt.h to convert any other mesh. "v:uv" is optional; when present every face must
  /// have positive (u,v) area (counter-clockwise).
  /// \throws InvalidInput naming the first face or edge that breaks this.
  explicit Hierarchy(Mesh base);

  [[nodiscard]] const Mesh& mesh() const noexcept { return mesh_; }
  /// Hands the mesh over (the hierarchy is left empty).
  [[nodiscard]] Mesh release_mesh() && { return std::move(mesh_); }

  void set_sampler(Sampler* sampler) noexcept { sampler_ = sampler; }
  void set_observer(HierarchyObserver* observer) noexcept { observer_ = observer; }
  [[nodiscard]] bool has_uv() const noexcept { return uv_.is_valid(); }

  // ---- levels and blocks ----------------------------------------------------------------
  [[nodiscard]] Level level(Vertex v) const { return level_[v]; }
  /// The largest level of f's vertices, which is its apex's (I4): one lookup.
  [[nodiscard]] Level level(Face f) const { return level_[apex(f)]; }
  /// max level of the endpoints (A48's edge level; not a face level).
  [[nodiscard]] Level level(Edge e) const;
  [[nodiscard]] Level max_level() const;
  [[nodiscard]] bool is_base(Vertex v) const { return level_[v] == 0; }
  /// The subdivision halfedge of f (the block-internal edge): mesh().halfedge(f).
  [[nodiscard]] Halfedge subdivision_halfedge(Face f) const { return mesh_.halfedge(f); }
  /// True if e is the subdivision edge of at least one adjacent face (the refinement front).
  [[nodiscard]] bool is_subdivision_edge(Edge e) const;
  /// The face's newest vertex, opposite its subdivision edge.
  [[nodiscard]] Vertex apex(Face f) const { return mesh_.to_vertex(mesh_.next(mesh_.halfedge(f))); }
  [[nodiscard]] const Vec2& uv(Vertex v) const { return uv_[v]; }
  /// Cache hint: starts loading what a split reads of v (connectivity, position, level,
  /// (u,v)). No effect on results.
  void prefetch(Vertex v) const noexcept {
    mesh_.prefetch(v);
    __builtin_prefetch(&level_[v]);
    if (has_uv()) __builtin_prefetch(&uv_[v]);
  }

  // ---- restricted refinement and simplification (§3) ----------------------------------
  /// Refines the edge of h, splitting coarser neighbours first so the mesh stays
  /// conforming and restricted; any edge is accepted, even one that is a leg on both sides.
  /// \returns the vertex inserted on h's edge. \throws InvalidInput if that vertex would
  /// exceed kMaxLevel. Cost: O(max level) splits in the worst case, O(1) amortised.
  Vertex refine(Halfedge h);
  /// Removes non-base vertex w, welding finer neighbours first (forced welds, which ignore
  /// any simplification test). \pre level(w) > 0.
  /// \returns the restored edge.
  Edge simplify(Vertex w);
  /// True if w can be welded right now without forcing anything (§3.2 option B): a non-base
  /// vertex of valence 4 (boundary: 3) that is the apex of every face around it.
  [[nodiscard]] bool is_weldable(Vertex w) const;
  /// Welds a weldable vertex. \pre is_weldable(w). \returns the restored edge.
  Edge weld(Vertex w);
  /// Splits a subdivision edge that is the subdivision edge of every face beside it (no
  /// forcing needed). \pre can_split(e). \returns the new vertex.
  Vertex split(Edge e);
  [[nodiscard]] bool can_split(Edge e) const;

  /// Checks I1–I7; throws TopologyError naming the broken invariant and the element.
  void validate_hierarchy() const;

  /// Number of splits and welds performed so far (forced ones included).
  [[nodiscard]] std::size_t splits() const noexcept { return splits_; }
  [[nodiscard]] std::size_t welds() const noexcept { return welds_; }

  /// Re-samples every vertex's position from the sampler (or leaves them, without one): for a
  /// surface whose parameters changed. Connectivity and (u,v) are untouched.
  void resample();
  /// Mesh::garbage_collection() on the hierarchy's mesh (levels and (u,v) follow, being
  /// attributes). Invalidates every handle.
  /// The sampler is told (Sampler::renumbered).
  void collect_garbage();

  /// Reserves storage for a mesh of about this many faces (vertices, edges, attributes),
  /// so refinement up to it never reallocates.
  void reserve_faces(std::size_t faces);

 private:
  /// The 4-8 bisection of h's edge, which must be the subdivision edge of all its faces.
  Vertex split_unchecked(Halfedge h, Level new_level);

  Mesh mesh_;
  VertexAttribute<std::uint8_t> level_;
  VertexAttribute<Vec2> uv_;
  Sampler* sampler_ = nullptr;
  HierarchyObserver* observer_ = nullptr;
  std::size_t splits_ = 0, welds_ = 0;
};

/// Is the mesh in RBMT form with halfedge(f) as subdivision edges (I5)? If not and `why`
/// is given, it says which edge breaks it.
[[nodiscard]] bool is_rbmt(const Mesh& mesh, std::string* why = nullptr);

/// Checks that every face has positive (u,v) area; throws InvalidInput naming the first
/// face with zero or negative area (degenerate or flipped parameterization).
void check_uv_orientation(const Mesh& mesh);

}  // namespace adm
