// adm::Mesh — an index-based half-edge triangle mesh with boundary, built to be mutated
// by the stellar operators (edge split / edge weld, face split / face weld) [GVV §4.1].
//
// Storage (32-bit indices throughout, about 50 bytes per face with double positions):
//   * halfedge h: its target vertex and one link word — for a halfedge inside a face, the
//     face index and the halfedge's slot (0, 1, 2) in that face; for a boundary halfedge
//     (no face), the next boundary halfedge of its loop;
//   * face f: its three halfedges in counter-clockwise order; halfedge(f) is the first,
//     and the operators below document which halfedge each face they touch starts with,
//     so a face's first halfedge can carry meaning (the 4-8 hierarchy keeps its subdivision
//     edge there);
//   * vertex v: one outgoing halfedge — the outgoing *boundary* halfedge when v is on the
//     boundary, so a circulation started from it covers v's whole fan;
//   * the two halves of edge e are halfedges 2e and 2e + 1, so twin(h) = h ^ 1.
// next(h) and prev(h) are O(1) for halfedges inside faces (a lookup in the face's triple);
// prev(h) of a boundary halfedge is O(valence) (a rotation around its source).
//
// Deleted elements stay in the arrays, marked, and go to free lists that the operators
// reuse last-in first-out (so an operator followed by its inverse, then the operator again,
// reproduces the same indices); ranges skip them; garbage_collection() compacts.
//
// Limits: at most 2^29 - 1 faces and 2^31 - 1 halfedges (InvalidInput beyond).
//
// The mesh owns one attribute that always exists, the vertex positions "v:point" (Vec3);
// it has no other geometric policy: operators that create a vertex take its position.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "adm/core/check.h"
#include "adm/core/types.h"
#include "adm/mesh/attributes.h"
#include "adm/mesh/handles.h"

namespace adm {

class Mesh;

/// Index maps returned by garbage_collection(): map[old index] = new index, or
/// kInvalidIndex for an element that was deleted. Halfedge h maps to
/// halfedge(Edge(edges[edge(h)]), h & 1).
struct GarbageCollectionMaps {
  std::vector<std::uint32_t> vertices;
  std::vector<std::uint32_t> edges;
  std::vector<std::uint32_t> faces;
  [[nodiscard]] Halfedge halfedge(Halfedge h) const;
};

namespace detail {

/// Forward range over the live elements of one kind.
template <class H>
class ElementRange {
 public:
  class iterator {
   public:
    using iterator_category = std::forward_iterator_tag;
    using value_type = H;
    using difference_type = std::ptrdiff_t;
    using pointer = void;
    using reference = H;
    iterator() = default;
    iterator(const Mesh* mesh, std::uint32_t i, std::uint32_t end) : mesh_(mesh), i_(i), end_(end) { skip(); }
    H operator*() const { return H(i_); }
    iterator& operator++() { ++i_; skip(); return *this; }
    iterator operator++(int) { iterator t = *this; ++*this; return t; }
    bool operator==(const iterator& o) const { return i_ == o.i_; }

   private:
    void skip();
    const Mesh* mesh_ = nullptr;
    std::uint32_t i_ = 0;
    std::uint32_t end_ = 0;
  };
  ElementRange(const Mesh* mesh, std::uint32_t end) : mesh_(mesh), end_(end) {}
  [[nodiscard]] iterator begin() const { return iterator(mesh_, 0, end_); }
  [[nodiscard]] iterator end() const { return iterator(mesh_, end_, end_); }

 private:
  const Mesh* mesh_;
  std::uint32_t end_;
};

/// What a circulation around a vertex yields.
enum class StarItem { kOutgoing, kIncoming, kFace, kVertex };

/// Range over the star of a vertex: its outgoing halfedges in the order
/// h <- next(twin(h)) (counter-clockwise in the incoming halfedges, as A48's star walk),
/// starting at halfedge(v), mapped to what Item asks for. Faces skip the boundary gap.
template <StarItem Item>
class StarRange {
 public:
  using value_type = std::conditional_t<
      Item == StarItem::kFace, Face,
      std::conditional_t<Item == StarItem::kVertex, Vertex, Halfedge>>;
  class iterator {
   public:
    using iterator_category = std::forward_iterator_tag;
    using value_type = StarRange::value_type;
    using difference_type = std::ptrdiff_t;
    using pointer = void;
    using reference = value_type;
    iterator() = default;
    iterator(const Mesh* mesh, Halfedge start, bool at_end);
    value_type operator*() const;
    iterator& operator++();
    iterator operator++(int) { iterator t = *this; ++*this; return t; }
    bool operator==(const iterator& o) const { return h_ == o.h_ && lap_ == o.lap_; }

   private:
    void advance();
    const Mesh* mesh_ = nullptr;
    Halfedge start_;
    Halfedge h_;
    bool lap_ = false;  // true once the circulation has come back to start_
  };
  StarRange(const Mesh* mesh, Vertex v);
  [[nodiscard]] iterator begin() const { return iterator(mesh_, start_, !start_.is_valid()); }
  [[nodiscard]] iterator end() const { return iterator(mesh_, start_, true); }

 private:
  const Mesh* mesh_;
  Halfedge start_;
};

}  // namespace detail

class Mesh {
 public:
  /// An empty mesh with the "v:point" attribute.
  Mesh();
  Mesh(const Mesh& other);
  Mesh& operator=(const Mesh& other);
  Mesh(Mesh&& other) noexcept;
  Mesh& operator=(Mesh&& other) noexcept;
  ~Mesh();

  // ---- sizes -------------------------------------------------------------------------
  /// Live element counts.
  [[nodiscard]] std::size_t n_vertices() const noexcept { return n_vertices_; }
  [[nodiscard]] std::size_t n_halfedges() const noexcept { return 2 * n_edges_; }
  [[nodiscard]] std::size_t n_edges() const noexcept { return n_edges_; }
  [[nodiscard]] std::size_t n_faces() const noexcept { return n_faces_; }
  /// Array sizes, deleted slots included: every handle index is below these.
  [[nodiscard]] std::size_t vertices_size() const noexcept { return vh_.size(); }
  [[nodiscard]] std::size_t halfedges_size() const noexcept { return he_.size(); }
  [[nodiscard]] std::size_t edges_size() const noexcept { return he_.size() / 2; }
  [[nodiscard]] std::size_t faces_size() const noexcept { return fh_.size(); }
  [[nodiscard]] bool is_empty() const noexcept { return n_vertices_ == 0; }
  /// True if some elements are deleted (garbage_collection() would change indices).
  [[nodiscard]] bool has_garbage() const noexcept;

  /// Reserves room for this many elements in total (connectivity and attributes).
  void reserve(std::size_t vertices, std::size_t edges, std::size_t faces);
  /// How many vertices / edges fit before the connectivity arrays reallocate.
  [[nodiscard]] std::size_t vertices_capacity() const noexcept { return vh_.capacity(); }
  [[nodiscard]] std::size_t edges_capacity() const noexcept { return he_.capacity() / 2; }
  /// Removes every element (attributes stay registered, emptied).
  void clear();
  /// Heap bytes held by the connectivity arrays, free lists and attributes (capacity).
  [[nodiscard]] std::size_t memory_bytes() const noexcept;

  // ---- element status ----------------------------------------------------------------
  [[nodiscard]] bool is_valid(Vertex v) const noexcept { return v.idx() < vh_.size(); }
  [[nodiscard]] bool is_valid(Halfedge h) const noexcept { return h.idx() < he_.size(); }
  [[nodiscard]] bool is_valid(Edge e) const noexcept { return 2 * std::size_t{e.idx()} < he_.size(); }
  [[nodiscard]] bool is_valid(Face f) const noexcept { return f.idx() < fh_.size(); }
  [[nodiscard]] bool is_deleted(Vertex v) const noexcept { return vh_[v.idx()] == kDeleted; }
  [[nodiscard]] bool is_deleted(Halfedge h) const noexcept { return he_[h.idx() & ~1u].to == kDeleted; }
  [[nodiscard]] bool is_deleted(Edge e) const noexcept { return he_[2 * e.idx()].to == kDeleted; }
  [[nodiscard]] bool is_deleted(Face f) const noexcept { return fh_[f.idx()][0] == kDeleted; }
  /// Valid index and not deleted.
  [[nodiscard]] bool is_live(Vertex v) const noexcept { return is_valid(v) && !is_deleted(v); }
  [[nodiscard]] bool is_live(Halfedge h) const noexcept { return is_valid(h) && !is_deleted(h); }
  [[nodiscard]] bool is_live(Edge e) const noexcept { return is_valid(e) && !is_deleted(e); }
  [[nodiscard]] bool is_live(Face f) const noexcept { return is_valid(f) && !is_deleted(f); }

  // ---- ranges over live elements -----------------------------------------------------
  [[nodiscard]] detail::ElementRange<Vertex> vertices() const { return {this, u32(vh_.size())}; }
  [[nodiscard]] detail::ElementRange<Halfedge> halfedges() const { return {this, u32(he_.size())}; }
  [[nodiscard]] detail::ElementRange<Edge> edges() const { return {this, u32(he_.size() / 2)}; }
  [[nodiscard]] detail::ElementRange<Face> faces() const { return {this, u32(fh_.size())}; }

  // ---- connectivity ------------------------------------------------------------------
  // Connectivity accessors take live handles (checked by ADM_ASSERT in debug builds).
  [[nodiscard]] Vertex to_vertex(Halfedge h) const noexcept {
    ADM_ASSERT(is_valid(h), h);
    return Vertex(he_[h.idx()].to);
  }
  [[nodiscard]] Vertex from_vertex(Halfedge h) const noexcept {
    ADM_ASSERT(is_valid(h), h);
    return Vertex(he_[h.idx() ^ 1u].to);
  }
  /// The face left of h, or the invalid face for a boundary halfedge.
  [[nodiscard]] Face face(Halfedge h) const noexcept {
    ADM_ASSERT(is_valid(h), h);
    const std::uint32_t link = he_[h.idx()].link;
    return (link & kBoundaryBit) ? Face() : Face(link >> 2);
  }
  [[nodiscard]] bool is_boundary(Halfedge h) const noexcept { return (he_[h.idx()].link & kBoundaryBit) != 0; }
  /// True if either half of e is a boundary halfedge.
  [[nodiscard]] bool is_boundary(Edge e) const noexcept {
    return is_boundary(adm::halfedge(e, 0)) || is_boundary(adm::halfedge(e, 1));
  }
  /// True if v lies on the boundary (its outgoing halfedge has no face). Isolated vertices
  /// are not boundary vertices.
  [[nodiscard]] bool is_boundary(Vertex v) const noexcept {
    const std::uint32_t h = vh_[v.idx()];
    return h < kDeleted && is_boundary(Halfedge(h));
  }
  [[nodiscard]] bool is_isolated(Vertex v) const noexcept { return vh_[v.idx()] == kInvalid; }

  [[nodiscard]] Halfedge next(Halfedge h) const noexcept {
    ADM_ASSERT(is_live(h), h);
    const std::uint32_t link = he_[h.idx()].link;
    if (link & kBoundaryBit) return Halfedge(link & kIndexMask);
    return Halfedge(fh_[link >> 2][kNextSlot[link & 3u]]);
  }
  /// O(1) inside a face, O(valence of from_vertex(h)) for a boundary halfedge.
  [[nodiscard]] Halfedge prev(Halfedge h) const noexcept {
    ADM_ASSERT(is_live(h), h);
    const std::uint32_t link = he_[h.idx()].link;
    if (link & kBoundaryBit) return boundary_prev(h);
    return Halfedge(fh_[link >> 2][kPrevSlot[link & 3u]]);
  }
  /// An outgoing halfedge of v — the outgoing boundary halfedge if v is on the boundary —
  /// or the invalid halfedge if v is isolated.
  [[nodiscard]] Halfedge halfedge(Vertex v) const noexcept {
    ADM_ASSERT(is_valid(v), v);
    const std::uint32_t h = vh_[v.idx()];
    return h < kDeleted ? Halfedge(h) : Halfedge();
  }
  /// The first of f's three halfedges (see each operator for which one that is).
  [[nodiscard]] Halfedge halfedge(Face f) const noexcept {
    ADM_ASSERT(is_live(f), f);
    return Halfedge(fh_[f.idx()][0]);
  }
  /// f's halfedges in counter-clockwise order, starting with halfedge(f).
  [[nodiscard]] std::array<Halfedge, 3> halfedges(Face f) const noexcept {
    const auto& t = fh_[f.idx()];
    return {Halfedge(t[0]), Halfedge(t[1]), Halfedge(t[2])};
  }
  /// f's vertices in counter-clockwise order, starting with the source of halfedge(f)
  /// (for a face made by build_mesh, the order of the input triangle).
  [[nodiscard]] std::array<Vertex, 3> vertices(Face f) const noexcept {
    const auto& t = fh_[f.idx()];
    return {Vertex(he_[t[2]].to), Vertex(he_[t[0]].to), Vertex(he_[t[1]].to)};
  }
  /// The endpoints of e: from_vertex and to_vertex of halfedge(e, 0).
  [[nodiscard]] std::array<Vertex, 2> vertices(Edge e) const noexcept {
    return {Vertex(he_[2 * e.idx() + 1].to), Vertex(he_[2 * e.idx()].to)};
  }
  /// Vertex i (0 or 1) of e: i = 0 is from_vertex(halfedge(e, 0)).
  [[nodiscard]] Vertex vertex(Edge e, unsigned i) const noexcept {
    return Vertex(he_[2 * e.idx() + 1 - (i & 1u)].to);
  }
  /// The halfedge from a to b, or the invalid halfedge. O(valence of a).
  [[nodiscard]] Halfedge find_halfedge(Vertex a, Vertex b) const;
  /// The edge between a and b, or the invalid edge. O(valence of a).
  [[nodiscard]] Edge find_edge(Vertex a, Vertex b) const;

  // ---- stars (one-ring circulation) --------------------------------------------------
  /// Outgoing halfedges of v, starting at halfedge(v).
  [[nodiscard]] detail::StarRange<detail::StarItem::kOutgoing> halfedges_out(Vertex v) const { return {this, v}; }
  /// Incoming halfedges of v: the twins of halfedges_out(v), in the same order.
  [[nodiscard]] detail::StarRange<detail::StarItem::kIncoming> halfedges_in(Vertex v) const { return {this, v}; }
  /// Faces around v (the boundary gap skipped).
  [[nodiscard]] detail::StarRange<detail::StarItem::kFace> faces(Vertex v) const { return {this, v}; }
  /// The one-ring: the targets of halfedges_out(v).
  [[nodiscard]] detail::StarRange<detail::StarItem::kVertex> vertices(Vertex v) const { return {this, v}; }
  /// Number of edges at v (0 for an isolated vertex).
  [[nodiscard]] std::size_t valence(Vertex v) const noexcept;

  // ---- global queries ----------------------------------------------------------------
  /// V - E + F over live elements (isolated vertices count).
  [[nodiscard]] long long euler_characteristic() const noexcept {
    return static_cast<long long>(n_vertices_) - static_cast<long long>(n_edges_) +
           static_cast<long long>(n_faces_);
  }
  /// The boundary loops, each as its boundary halfedges in order (next(h) follows h).
  [[nodiscard]] std::vector<std::vector<Halfedge>> boundary_loops() const;
  [[nodiscard]] std::size_t n_boundary_loops() const { return boundary_loops().size(); }
  [[nodiscard]] bool is_closed() const noexcept;

  // ---- positions -------------------------------------------------------------------
  [[nodiscard]] Vec3& point(Vertex v) { return points_[v]; }
  [[nodiscard]] const Vec3& point(Vertex v) const { return points_[v]; }
  [[nodiscard]] VertexAttribute<Vec3> points() const noexcept { return points_; }

  // ---- attributes --------------------------------------------------------------------
  /// Adds an attribute of element kind H (Vertex, Halfedge, Edge, Face) named `name`, every
  /// element set to `default_value`. \throws InvalidInput if the name exists for that kind.
  template <class H, class T>
  Attribute<H, T> add_attribute(const std::string& name, T default_value = T{});
  /// The attribute of kind H named `name` with value type T, if there is one.
  /// \throws InvalidInput if it exists with another value type.
  template <class H, class T>
  [[nodiscard]] std::optional<Attribute<H, T>> find_attribute(const std::string& name) const;
  /// The attribute if it exists, else a new one with `default_value`.
  template <class H, class T>
  Attribute<H, T> attribute(const std::string& name, T default_value = T{});
  template <class H>
  [[nodiscard]] bool has_attribute(const std::string& name) const;
  /// Removes an attribute; returns false if there was none. "v:point" cannot be removed.
  template <class H>
  bool remove_attribute(const std::string& name);
  template <class H>
  [[nodiscard]] std::vector<std::string> attribute_names() const;

  // ---- construction ------------------------------------------------------------------
  /// Adds an isolated vertex at p. Faces are made by build_mesh() (adm/mesh/build.h) and
  /// by the operators below.
  Vertex add_vertex(const Vec3& p);

  // ---- stellar operators [GVV §4.1] --------------------------------------------------
  // Notation: an interior edge a-b with faces f = (a, b, c) left of h = a->b and
  // g = (b, a, d) left of twin(h); a boundary edge has only f.

  /// Always true for a live edge (splitting never breaks a triangle mesh); false for a
  /// deleted or out-of-range one, or when the mesh is full.
  [[nodiscard]] bool can_edge_split(Edge e) const noexcept;
  /// Stellar edge split: inserts a new vertex m at position p on the edge of h and joins it
  /// to the opposite vertices: an interior edge's 2 faces become 4, a boundary edge's face
  /// becomes 2. O(1) (plus O(valence of b) for a boundary edge).
  /// If face(h) is invalid the split works from twin(h), so let h = a->b below be the half
  /// that has a face.
  /// \pre can_edge_split(edge(h))
  /// \post The edge of h is reused for a-m: h = a->m, twin(h) = m->a. New edges m-b, c-m
  ///   (and d-m), new vertex m with halfedge(m) = m->a (so to_vertex(halfedge(m)) is the
  ///   endpoint a of the split edge, the "parent" the 4-8 hierarchy relies on).
  ///   f is reused as (b, c, m) starting with b->c; a new face (c, a, m) starts with c->a;
  ///   g (if any) is reused as (a, d, m) starting with a->d; a new face (d, b, m) starts
  ///   with d->b. So each child starts with its edge opposite m (an "outer edge"),
  ///   which is the interleaved refinement of [GVV §4.2].
  ///   New faces copy the face attributes of f (resp. g); new vertex, edges and halfedges
  ///   get their attributes' defaults; "v:point" of m is p. If halfedge(b) was b->a it
  ///   becomes b->m; no other vertex's halfedge changes.
  /// \invalidates nothing: every other handle stays valid and keeps its meaning except that
  ///   f and g now denote children.
  /// \returns m. Inverse: edge_weld(m).
  Vertex edge_split(Halfedge h, const Vec3& p);
  /// edge_split at the midpoint of the edge.
  Vertex edge_split(Halfedge h);
  Vertex edge_split(Edge e, const Vec3& p) { return edge_split(adm::halfedge(e, 0), p); }
  Vertex edge_split(Edge e) { return edge_split(adm::halfedge(e, 0)); }

  /// True if w can be welded: w is live; interior w has valence 4 and boundary w has
  /// valence 3 (2 faces); with a = to_vertex(halfedge(w)) and b the vertex two steps
  /// around w's star, a and b are not already joined by an edge, and for interior w the
  /// other two neighbours differ.
  [[nodiscard]] bool can_edge_weld(Vertex w) const;
  /// Stellar edge weld, the inverse of edge_split: removes w and joins a =
  /// to_vertex(halfedge(w)) to the opposite neighbour b, turning w's 4 (boundary: 2) faces
  /// into 2 (1). O(1) (plus O(valence) on the boundary).
  /// Name w's neighbours in star order (halfedges_in) V0 = a, V1 = c, V2 = b, V3 = d.
  /// \pre can_edge_weld(w). The local part of it (w live, the valence, the shape of the
  ///   star) is always checked and throws InvalidInput; the part that needs a walk around
  ///   a (a and b not already joined, O(valence of a)) is checked only with internal checks
  ///   on, as for CGAL's and OpenMesh's collapses: in a 4-8 hierarchy it holds by
  ///   construction, elsewhere call can_edge_weld() first.
  /// \post The edge of a->w is reused as h = a->b. The face left of c->w is kept as
  ///   (a, b, c) starting with a->b; for interior w the face left of d->w is kept as
  ///   (b, a, d) starting with b->a. The faces left of a->w and b->w, the edges w-b, w-c,
  ///   w-d and the vertex w are deleted. Vertices whose halfedge was deleted get another.
  ///   For a vertex made by edge_split(h, p) this restores the mesh exactly: the same index
  ///   for every surviving element, the same incidences, every vertex's halfedge and all
  ///   attributes; each restored face starts with the welded edge, as before the split when
  ///   the split edge was its first halfedge (the 4-8 hierarchy's case; otherwise the face
  ///   is the same triangle, rotated).
  /// \returns the halfedge a->b.
  Halfedge edge_weld(Vertex w);

  /// True for a live face when the mesh is not full.
  [[nodiscard]] bool can_face_split(Face f) const noexcept;
  /// Stellar face split 1 -> 3: inserts m at p inside f = (A, B, C) (halfedges
  /// hA = A->B, hB = B->C, hC = C->A, starting with halfedge(f)) and joins it to the
  /// corners. O(1).
  /// \post f is reused as (A, B, m) starting with hA; new faces (B, C, m) and (C, A, m)
  ///   start with hB and hC (each child keeps an old edge first) and copy f's face
  ///   attributes; halfedge(m) = m->A. \returns m. Inverse: face_weld(m).
  Vertex face_split(Face f, const Vec3& p);
  /// face_split at the centroid.
  Vertex face_split(Face f);
  /// True if m is an interior vertex of valence 3 whose removal leaves a triangle that does
  /// not already exist (m is not a vertex of a tetrahedron).
  [[nodiscard]] bool can_face_weld(Vertex m) const;
  /// Stellar face weld, the inverse of face_split: removes m and merges its 3 faces into the
  /// face of halfedge(m), which is kept and starts with next(halfedge(m)). For a vertex
  /// made by face_split this restores the mesh exactly. \pre can_face_weld(m)
  /// \returns the kept face.
  Face face_weld(Vertex m);

  /// Makes h the first halfedge of its face (a rotation of the face's triple: no
  /// connectivity changes). \pre h is live and not a boundary halfedge.
  void set_halfedge(Face f, Halfedge h);

  // ---- maintenance -------------------------------------------------------------------
  /// Removes deleted elements, compacting all arrays and attributes while keeping the
  /// order of the live ones, into storage of exactly the live size (so memory grown by
  /// refinement is returned). Invalidates every handle; returns the old -> new index maps.
  /// O(V + E + F).
  GarbageCollectionMaps garbage_collection();
  /// Releases unused capacity.
  void shrink_to_fit();

  /// Checks every half-edge invariant; throws TopologyError naming the first one broken
  /// (and the element). O(E log E).
  // ---- cache hints ---------------------------------------------------------------------
  /// Start loading what a caller will read soon: h's record (shared with its twin), f's
  /// halfedges, v's halfedge and position. Hints only: no effect on any result, any valid
  /// handle (live or not) allowed.
  void prefetch(Halfedge h) const noexcept { __builtin_prefetch(he_.data() + h.idx()); }
  void prefetch(Face f) const noexcept { __builtin_prefetch(fh_.data() + f.idx()); }
  void prefetch(Vertex v) const noexcept {
    __builtin_prefetch(vh_.data() + v.idx());
    __builtin_prefetch(&points_[v]);
  }

  void validate() const;

 private:
  friend class MeshBuilder;

  struct HalfedgeRecord {
    std::uint32_t to;    // target vertex, kDeleted for a deleted edge's halfedges
    std::uint32_t link;  // interior: face << 2 | slot; boundary: kBoundaryBit | next halfedge
  };

  static constexpr std::uint32_t kInvalid = 0xFFFFFFFFu;
  static constexpr std::uint32_t kDeleted = 0xFFFFFFFEu;
  static constexpr std::uint32_t kBoundaryBit = 0x80000000u;
  static constexpr std::uint32_t kIndexMask = 0x7FFFFFFFu;
  static constexpr std::uint32_t kMaxFaces = (1u << 29) - 1;
  static constexpr std::uint32_t kMaxHalfedges = kIndexMask;
  static constexpr std::uint8_t kNextSlot[4] = {1, 2, 0, 0};
  static constexpr std::uint8_t kPrevSlot[4] = {2, 0, 1, 0};

  static std::uint32_t u32(std::size_t n) noexcept { return static_cast<std::uint32_t>(n); }

  [[nodiscard]] Halfedge boundary_prev(Halfedge h) const noexcept;
  [[nodiscard]] bool can_grow(std::size_t vertices, std::size_t edges, std::size_t faces) const noexcept;
  /// The local part of can_edge_weld: fills w's incoming halfedges in star order and
  /// returns their count (3 boundary, 4 interior), or 0 if w's star has the wrong shape.
  [[nodiscard]] std::size_t weld_star(Vertex w, std::array<std::uint32_t, 4>& E) const noexcept;
  void set_face(std::uint32_t f, std::uint32_t h0, std::uint32_t h1, std::uint32_t h2) noexcept {
    fh_[f] = {h0, h1, h2};
    he_[h0].link = f << 2;
    he_[h1].link = (f << 2) | 1u;
    he_[h2].link = (f << 2) | 2u;
  }
  void set_boundary_next(std::uint32_t h, std::uint32_t next) noexcept { he_[h].link = kBoundaryBit | next; }

  std::uint32_t new_vertex(const Vec3& p);  // "v:point" is vertex attribute 0
  std::uint32_t new_edge(std::uint32_t from, std::uint32_t to);  // returns halfedge from->to
  std::uint32_t new_face();
  void delete_vertex(std::uint32_t v);
  void delete_edge(std::uint32_t e);
  void delete_face(std::uint32_t f);

  std::vector<HalfedgeRecord> he_;
  std::vector<std::array<std::uint32_t, 3>> fh_;
  std::vector<std::uint32_t> vh_;
  std::vector<std::uint32_t> free_vertices_, free_edges_, free_faces_;
  std::size_t n_vertices_ = 0, n_edges_ = 0, n_faces_ = 0;

  detail::AttributeSet vattrs_, hattrs_, eattrs_, fattrs_;
  VertexAttribute<Vec3> points_;

  template <class H>
  [[nodiscard]] detail::AttributeSet& attrs() noexcept;
  template <class H>
  [[nodiscard]] const detail::AttributeSet& attrs() const noexcept;
  template <class H>
  [[nodiscard]] std::size_t elements_size() const noexcept;
};

// ---- inline implementation --------------------------------------------------------------

template <class H>
void detail::ElementRange<H>::iterator::skip() {
  while (i_ < end_ && mesh_->is_deleted(H(i_))) ++i_;
}

template <detail::StarItem Item>
detail::StarRange<Item>::StarRange(const Mesh* mesh, Vertex v) : mesh_(mesh), start_(mesh->halfedge(v)) {}

template <detail::StarItem Item>
detail::StarRange<Item>::iterator::iterator(const Mesh* mesh, Halfedge start, bool at_end)
    : mesh_(mesh), start_(start), h_(start), lap_(at_end) {
  if constexpr (Item == StarItem::kFace) {
    if (!lap_ && mesh_->is_boundary(h_)) advance();
  }
}

template <detail::StarItem Item>
void detail::StarRange<Item>::iterator::advance() {
  h_ = mesh_->next(twin(h_));
  if (h_ == start_) lap_ = true;
}

template <detail::StarItem Item>
auto detail::StarRange<Item>::iterator::operator++() -> iterator& {
  advance();
  if constexpr (Item == StarItem::kFace) {
    while (!lap_ && mesh_->is_boundary(h_)) advance();
  }
  return *this;
}

template <detail::StarItem Item>
auto detail::StarRange<Item>::iterator::operator*() const -> value_type {
  if constexpr (Item == StarItem::kOutgoing) return h_;
  else if constexpr (Item == StarItem::kIncoming) return twin(h_);
  else if constexpr (Item == StarItem::kFace) return mesh_->face(h_);
  else return mesh_->to_vertex(h_);
}

template <class H>
detail::AttributeSet& Mesh::attrs() noexcept {
  if constexpr (std::is_same_v<H, Vertex>) return vattrs_;
  else if constexpr (std::is_same_v<H, Halfedge>) return hattrs_;
  else if constexpr (std::is_same_v<H, Edge>) return eattrs_;
  else {
    static_assert(std::is_same_v<H, Face>, "attributes exist for Vertex, Halfedge, Edge, Face");
    return fattrs_;
  }
}

template <class H>
const detail::AttributeSet& Mesh::attrs() const noexcept {
  return const_cast<Mesh*>(this)->attrs<H>();
}

template <class H>
std::size_t Mesh::elements_size() const noexcept {
  if constexpr (std::is_same_v<H, Vertex>) return vh_.size();
  else if constexpr (std::is_same_v<H, Halfedge>) return he_.size();
  else if constexpr (std::is_same_v<H, Edge>) return he_.size() / 2;
  else return fh_.size();
}

template <class H, class T>
Attribute<H, T> Mesh::add_attribute(const std::string& name, T default_value) {
  auto* base = attrs<H>().add(std::make_unique<detail::AttributeArray<T>>(name, std::move(default_value)),
                              elements_size<H>());
  return Attribute<H, T>(static_cast<detail::AttributeArray<T>*>(base));
}

template <class H, class T>
std::optional<Attribute<H, T>> Mesh::find_attribute(const std::string& name) const {
  detail::AttributeArrayBase* base = attrs<H>().find(name);
  if (base == nullptr) return std::nullopt;
  ADM_CHECK(base->type() == typeid(T), "attribute '", name, "' exists with another value type");
  return Attribute<H, T>(static_cast<detail::AttributeArray<T>*>(base));
}

template <class H, class T>
Attribute<H, T> Mesh::attribute(const std::string& name, T default_value) {
  if (auto a = find_attribute<H, T>(name)) return *a;
  return add_attribute<H, T>(name, std::move(default_value));
}

template <class H>
bool Mesh::has_attribute(const std::string& name) const {
  return attrs<H>().find(name) != nullptr;
}

template <class H>
bool Mesh::remove_attribute(const std::string& name) {
  if constexpr (std::is_same_v<H, Vertex>) {
    ADM_CHECK(name != "v:point", "the attribute 'v:point' cannot be removed");
  }
  return attrs<H>().remove(name);
}

template <class H>
std::vector<std::string> Mesh::attribute_names() const {
  return attrs<H>().names();
}

}  // namespace adm
