#include "adm/mesh/mesh.h"

#include <algorithm>
#include <utility>

namespace adm {

Halfedge GarbageCollectionMaps::halfedge(Halfedge h) const {
  const std::uint32_t e = edges.at(h.idx() >> 1);
  return e == Halfedge::kInvalidIndex ? Halfedge() : Halfedge((e << 1) | (h.idx() & 1u));
}

Mesh::Mesh() { points_ = add_attribute<Vertex, Vec3>("v:point", Vec3::Zero()); }

Mesh::Mesh(const Mesh& other)
    : he_(other.he_),
      fh_(other.fh_),
      vh_(other.vh_),
      free_vertices_(other.free_vertices_),
      free_edges_(other.free_edges_),
      free_faces_(other.free_faces_),
      n_vertices_(other.n_vertices_),
      n_edges_(other.n_edges_),
      n_faces_(other.n_faces_),
      vattrs_(other.vattrs_),
      hattrs_(other.hattrs_),
      eattrs_(other.eattrs_),
      fattrs_(other.fattrs_) {
  points_ = *find_attribute<Vertex, Vec3>("v:point");
}

Mesh& Mesh::operator=(const Mesh& other) {
  if (this != &other) {
    Mesh copy(other);
    *this = std::move(copy);
  }
  return *this;
}

// The attribute arrays live on the heap, so views into the moved mesh stay valid. A
// moved-from mesh may only be destroyed or assigned to.
Mesh::Mesh(Mesh&& other) noexcept
    : he_(std::move(other.he_)),
      fh_(std::move(other.fh_)),
      vh_(std::move(other.vh_)),
      free_vertices_(std::move(other.free_vertices_)),
      free_edges_(std::move(other.free_edges_)),
      free_faces_(std::move(other.free_faces_)),
      n_vertices_(std::exchange(other.n_vertices_, 0)),
      n_edges_(std::exchange(other.n_edges_, 0)),
      n_faces_(std::exchange(other.n_faces_, 0)),
      vattrs_(std::move(other.vattrs_)),
      hattrs_(std::move(other.hattrs_)),
      eattrs_(std::move(other.eattrs_)),
      fattrs_(std::move(other.fattrs_)),
      points_(other.points_) {
  other.clear();
  other.points_ = VertexAttribute<Vec3>();
}

Mesh& Mesh::operator=(Mesh&& other) noexcept {
  if (this != &other) {
    he_ = std::move(other.he_);
    fh_ = std::move(other.fh_);
    vh_ = std::move(other.vh_);
    free_vertices_ = std::move(other.free_vertices_);
    free_edges_ = std::move(other.free_edges_);
    free_faces_ = std::move(other.free_faces_);
    n_vertices_ = std::exchange(other.n_vertices_, 0);
    n_edges_ = std::exchange(other.n_edges_, 0);
    n_faces_ = std::exchange(other.n_faces_, 0);
    vattrs_ = std::move(other.vattrs_);
    hattrs_ = std::move(other.hattrs_);
    eattrs_ = std::move(other.eattrs_);
    fattrs_ = std::move(other.fattrs_);
    points_ = other.points_;
    other.clear();
    other.points_ = VertexAttribute<Vec3>();
  }
  return *this;
}

Mesh::~Mesh() = default;

bool Mesh::has_garbage() const noexcept {
  return n_vertices_ != vh_.size() || 2 * n_edges_ != he_.size() || n_faces_ != fh_.size();
}

void Mesh::reserve(std::size_t vertices, std::size_t edges, std::size_t faces) {
  vh_.reserve(vertices);
  he_.reserve(2 * edges);
  fh_.reserve(faces);
  vattrs_.reserve(vertices);
  hattrs_.reserve(2 * edges);
  eattrs_.reserve(edges);
  fattrs_.reserve(faces);
}

void Mesh::clear() {
  he_.clear();
  fh_.clear();
  vh_.clear();
  free_vertices_.clear();
  free_edges_.clear();
  free_faces_.clear();
  n_vertices_ = n_edges_ = n_faces_ = 0;
  vattrs_.resize(0);
  hattrs_.resize(0);
  eattrs_.resize(0);
  fattrs_.resize(0);
}

std::size_t Mesh::memory_bytes() const noexcept {
  return he_.capacity() * sizeof(HalfedgeRecord) + fh_.capacity() * sizeof(fh_[0]) +
         vh_.capacity() * sizeof(std::uint32_t) +
         (free_vertices_.capacity() + free_edges_.capacity() + free_faces_.capacity()) * sizeof(std::uint32_t) +
         vattrs_.bytes() + hattrs_.bytes() + eattrs_.bytes() + fattrs_.bytes();
}

void Mesh::shrink_to_fit() {
  he_.shrink_to_fit();
  fh_.shrink_to_fit();
  vh_.shrink_to_fit();
  free_vertices_.shrink_to_fit();
  free_edges_.shrink_to_fit();
  free_faces_.shrink_to_fit();
  vattrs_.shrink_to_fit();
  hattrs_.shrink_to_fit();
  eattrs_.shrink_to_fit();
  fattrs_.shrink_to_fit();
}

// ---- element allocation ----------------------------------------------------------------
// Free lists are stacks: the last element deleted is the first reused, so an operator, its
// inverse and the operator again give the same indices.

std::uint32_t Mesh::new_vertex(const Vec3& position) {
  const Vec3 p = position;  // a copy: `position` may live in the points array itself
  std::uint32_t v;
  if (!free_vertices_.empty()) {
    v = free_vertices_.back();
    free_vertices_.pop_back();
    vattrs_.reset(v);
    points_.vector()[v] = p;
  } else {
    ADM_CHECK(vh_.size() < kDeleted, "mesh is full: too many vertices");
    v = u32(vh_.size());
    vh_.push_back(kInvalid);
    points_.vector().push_back(p);  // written once, not defaulted and then overwritten
    vattrs_.push_default_after(1);
  }
  vh_[v] = kInvalid;
  ++n_vertices_;
  return v;
}

std::uint32_t Mesh::new_edge(std::uint32_t from, std::uint32_t to) {
  std::uint32_t e;
  if (!free_edges_.empty()) {
    e = free_edges_.back();
    free_edges_.pop_back();
    eattrs_.reset(e);
    hattrs_.reset(2 * e);
    hattrs_.reset(2 * e + 1);
  } else {
    ADM_CHECK(he_.size() + 2 <= kMaxHalfedges, "mesh is full: too many edges");
    e = u32(he_.size() / 2);
    he_.push_back({to, kInvalid});
    he_.push_back({from, kInvalid});
    eattrs_.push_default();
    hattrs_.push_default();
    hattrs_.push_default();
    ++n_edges_;
    return 2 * e;
  }
  he_[2 * e] = {to, kInvalid};
  he_[2 * e + 1] = {from, kInvalid};
  ++n_edges_;
  return 2 * e;
}

std::uint32_t Mesh::new_face() {
  std::uint32_t f;
  if (!free_faces_.empty()) {
    f = free_faces_.back();
    free_faces_.pop_back();
    fattrs_.reset(f);
  } else {
    ADM_CHECK(fh_.size() < kMaxFaces, "mesh is full: at most ", kMaxFaces, " faces");
    f = u32(fh_.size());
    fh_.push_back({kInvalid, kInvalid, kInvalid});
    fattrs_.push_default();
  }
  ++n_faces_;
  return f;
}

void Mesh::delete_vertex(std::uint32_t v) {
  vh_[v] = kDeleted;
  free_vertices_.push_back(v);
  --n_vertices_;
}

void Mesh::delete_edge(std::uint32_t e) {
  he_[2 * e] = {kDeleted, kInvalid};
  he_[2 * e + 1] = {kDeleted, kInvalid};
  free_edges_.push_back(e);
  --n_edges_;
}

void Mesh::delete_face(std::uint32_t f) {
  fh_[f] = {kDeleted, kInvalid, kInvalid};
  free_faces_.push_back(f);
  --n_faces_;
}

Vertex Mesh::add_vertex(const Vec3& p) {
  return Vertex(new_vertex(p));
}

// ---- queries -----------------------------------------------------------------------------

Halfedge Mesh::boundary_prev(Halfedge h) const noexcept {
  // Rotate around from_vertex(h) through its incoming halfedges until the one with no face.
  std::uint32_t x = h.idx() ^ 1u;  // incoming to from_vertex(h), inside a face
  for (;;) {
    const std::uint32_t n = next(Halfedge(x)).idx();
    x = n ^ 1u;
    if (he_[x].link & kBoundaryBit) return Halfedge(x);
  }
}

Halfedge Mesh::find_halfedge(Vertex a, Vertex b) const {
  for (Halfedge h : halfedges_out(a))
    if (to_vertex(h) == b) return h;
  return {};
}

Edge Mesh::find_edge(Vertex a, Vertex b) const {
  const Halfedge h = find_halfedge(a, b);
  return h.is_valid() ? edge(h) : Edge();
}

std::size_t Mesh::valence(Vertex v) const noexcept {
  std::size_t n = 0;
  for ([[maybe_unused]] Halfedge h : halfedges_out(v)) ++n;
  return n;
}

std::vector<std::vector<Halfedge>> Mesh::boundary_loops() const {
  std::vector<std::vector<Halfedge>> loops;
  std::vector<std::uint8_t> seen(he_.size(), 0);
  for (Halfedge h : halfedges()) {
    if (!is_boundary(h) || seen[h.idx()]) continue;
    std::vector<Halfedge> loop;
    Halfedge x = h;
    do {
      seen[x.idx()] = 1;
      loop.push_back(x);
      x = next(x);
    } while (x != h && loop.size() <= he_.size());
    loops.push_back(std::move(loop));
  }
  return loops;
}

bool Mesh::is_closed() const noexcept {
  for (Halfedge h : halfedges())
    if (is_boundary(h)) return false;
  return true;
}

// ---- stellar operators ---------------------------------------------------------------------

bool Mesh::can_grow(std::size_t vertices, std::size_t edges, std::size_t faces) const noexcept {
  // Conservative: as if no free slot could be reused.
  return vh_.size() + vertices < kDeleted && he_.size() + 2 * edges <= kMaxHalfedges && fh_.size() + faces <= kMaxFaces;
}

bool Mesh::can_edge_split(Edge e) const noexcept { return is_live(e) && can_grow(1, 3, 2); }

Vertex Mesh::edge_split(Halfedge h0, const Vec3& p) {
  ADM_CHECK(is_live(h0), "edge_split: ", h0, " is not a live halfedge");
  std::uint32_t h = h0.idx();
  if (he_[h].link & kBoundaryBit) h ^= 1u;  // work from the side that has a face
  const std::uint32_t t = h ^ 1u;
  const bool interior = !(he_[t].link & kBoundaryBit);
  const std::uint32_t f = he_[h].link >> 2;
  const std::uint32_t b = he_[h].to;
  const std::uint32_t n1 = next(Halfedge(h)).idx(), p1 = prev(Halfedge(h)).idx();
  const std::uint32_t c = he_[n1].to;
  std::uint32_t g = kInvalid, n2 = kInvalid, p2 = kInvalid, d = kInvalid, x = kInvalid;
  if (interior) {
    g = he_[t].link >> 2;
    n2 = next(Halfedge(t)).idx();
    p2 = prev(Halfedge(t)).idx();
    d = he_[n2].to;
  } else {
    x = boundary_prev(Halfedge(t)).idx();  // the boundary halfedge entering b
  }

  // Capacity is checked before anything changes, so a full mesh throws with nothing modified.
  ADM_CHECK(can_grow(1, 3, 2), "edge_split: the mesh is full");
  const std::uint32_t m = new_vertex(p);
  const std::uint32_t r = new_edge(m, b);  // r: m->b
  const std::uint32_t s = new_edge(c, m);  // s: c->m
  const std::uint32_t q = interior ? new_edge(d, m) : kInvalid;  // q: d->m
  const std::uint32_t nf1 = new_face();
  const std::uint32_t nf2 = interior ? new_face() : kInvalid;

  he_[h].to = m;  // h = a->m, t = m->a
  set_face(f, n1, s, r);             // (b, c, m)
  set_face(nf1, p1, h, s ^ 1u);      // (c, a, m)
  fattrs_.copy(f, nf1);
  if (interior) {
    set_face(g, n2, q, t);                 // (a, d, m)
    set_face(nf2, p2, r ^ 1u, q ^ 1u);     // (d, b, m)
    fattrs_.copy(g, nf2);
  } else {
    // boundary loop ... x -> t(b->a) -> y  becomes  x -> (b->m) -> t(m->a) -> y
    set_boundary_next(r ^ 1u, t);
    set_boundary_next(x, r ^ 1u);
  }
  if (vh_[b] == t) vh_[b] = r ^ 1u;
  vh_[m] = t;
  return Vertex(m);
}

Vertex Mesh::edge_split(Halfedge h) {
  ADM_CHECK(is_live(h), "edge_split: ", h, " is not a live halfedge");
  return edge_split(h, 0.5 * (point(from_vertex(h)) + point(to_vertex(h))));
}

std::size_t Mesh::weld_star(Vertex w, std::array<std::uint32_t, 4>& E) const noexcept {
  if (!is_live(w) || is_isolated(w)) return 0;
  const bool boundary = is_boundary(w);
  const std::size_t want = boundary ? 3 : 4;
  std::uint32_t e = vh_[w.idx()] ^ 1u;  // E0: incoming from to_vertex(halfedge(w))
  for (std::size_t n = 0;; ++n) {
    E[n] = e;
    if (he_[e].link & kBoundaryBit) return (boundary && n + 1 == want) ? want : 0;
    e = next(Halfedge(e)).idx() ^ 1u;
    if (e == E[0]) return (!boundary && n + 1 == want) ? want : 0;
    if (n + 1 == want) return 0;  // valence above what a weld takes
  }
}

bool Mesh::can_edge_weld(Vertex w) const {
  std::array<std::uint32_t, 4> E{};
  const std::size_t n = weld_star(w, E);
  if (n == 0) return false;
  const Vertex v0(he_[E[0] ^ 1u].to), v1(he_[E[1] ^ 1u].to), v2(he_[E[2] ^ 1u].to);
  if (v0 == v2) return false;
  if (n == 4 && Vertex(he_[E[3] ^ 1u].to) == v1) return false;
  return !find_halfedge(v0, v2).is_valid();
}

Halfedge Mesh::edge_weld(Vertex w) {
  std::array<std::uint32_t, 4> E{};
  const std::size_t n = weld_star(w, E);
  ADM_CHECK(n != 0, "edge_weld: ", w, " cannot be welded: ",
            !is_live(w) ? std::string("not a live vertex")
                        : detail::concat(is_boundary(w) ? "boundary" : "interior", " vertex of valence ", valence(w),
                                         " (a weld needs ", is_boundary(w) ? 3 : 4, ")"));
  ADM_ASSERT(can_edge_weld(w), w, ": its weld would duplicate an edge");
  const bool boundary = n == 3;
  const std::uint32_t e0 = E[0], e1 = E[1], e2 = E[2];  // V0 -> w, V1 -> w, V2 -> w
  const std::uint32_t e3 = boundary ? kInvalid : E[3];   // V3 -> w
  const std::uint32_t v1 = he_[e1 ^ 1u].to, v2 = he_[e2 ^ 1u].to;
  const std::uint32_t f0 = he_[e0].link >> 2, f1 = he_[e1].link >> 2;
  const std::uint32_t p0 = prev(Halfedge(e0)).idx();           // V1 -> V0
  const std::uint32_t n2 = next(Halfedge(e2 ^ 1u)).idx();      // V2 -> V1
  std::uint32_t f2 = kInvalid, f3 = kInvalid, n0 = kInvalid, p2 = kInvalid, v3 = kInvalid, x = kInvalid;
  if (!boundary) {
    f2 = he_[e2].link >> 2;
    f3 = he_[e3].link >> 2;
    n0 = next(Halfedge(e0 ^ 1u)).idx();                         // V0 -> V3
    p2 = prev(Halfedge(e2)).idx();                              // V3 -> V2
    v3 = he_[e3 ^ 1u].to;
  } else {
    x = boundary_prev(Halfedge(e2)).idx();                      // boundary halfedge entering V2
  }

  he_[e0].to = v2;  // e0 = V0 -> V2, twin = V2 -> V0
  set_face(f1, e0, n2, p0);  // (V0, V2, V1)
  if (!boundary) {
    set_face(f3, e0 ^ 1u, n0, p2);  // (V2, V0, V3)
    // Free in the reverse order edge_split allocates, so a new split reuses the same slots.
    delete_face(f2);
    delete_face(f0);
  } else {
    delete_face(f0);
    set_boundary_next(x, e0 ^ 1u);  // twin(e0) = V2 -> V0 keeps its successor
  }
  // Vertices whose halfedge was one of the deleted spokes.
  if (vh_[v2] == e2) vh_[v2] = e0 ^ 1u;
  if (vh_[v1] == e1) vh_[v1] = n2 ^ 1u;
  if (!boundary && vh_[v3] == e3) vh_[v3] = n0 ^ 1u;
  if (!boundary) delete_edge(e3 >> 1);
  delete_edge(e1 >> 1);
  delete_edge(e2 >> 1);
  delete_vertex(w.idx());
  return Halfedge(e0);
}

bool Mesh::can_face_split(Face f) const noexcept { return is_live(f) && can_grow(1, 3, 2); }

Vertex Mesh::face_split(Face f0, const Vec3& p) {
  ADM_CHECK(is_live(f0), "face_split: ", f0, " is not a live face");
  const std::uint32_t f = f0.idx();
  const auto [ha, hb, hc] = fh_[f];  // A->B, B->C, C->A
  const std::uint32_t A = he_[hc].to, B = he_[ha].to, C = he_[hb].to;
  ADM_CHECK(can_grow(1, 3, 2), "face_split: the mesh is full");
  const std::uint32_t m = new_vertex(p);
  const std::uint32_t sa = new_edge(A, m);  // A->m
  const std::uint32_t sb = new_edge(B, m);  // B->m
  const std::uint32_t sc = new_edge(C, m);  // C->m
  const std::uint32_t fb = new_face();
  const std::uint32_t fc = new_face();
  set_face(f, ha, sb, sa ^ 1u);   // (A, B, m)
  set_face(fb, hb, sc, sb ^ 1u);  // (B, C, m)
  set_face(fc, hc, sa, sc ^ 1u);  // (C, A, m)
  fattrs_.copy(f, fb);
  fattrs_.copy(f, fc);
  vh_[m] = sa ^ 1u;
  return Vertex(m);
}

Vertex Mesh::face_split(Face f) {
  ADM_CHECK(is_live(f), "face_split: ", f, " is not a live face");
  const auto vs = vertices(f);
  return face_split(f, (point(vs[0]) + point(vs[1]) + point(vs[2])) / 3.0);
}

bool Mesh::can_face_weld(Vertex m) const {
  if (!is_live(m) || is_isolated(m) || is_boundary(m) || valence(m) != 3) return false;
  const std::uint32_t s0 = vh_[m.idx()];
  const std::uint32_t s1 = next(Halfedge(s0 ^ 1u)).idx();
  const std::uint32_t s2 = next(Halfedge(s1 ^ 1u)).idx();
  const std::uint32_t o0 = next(Halfedge(s0)).idx();  // A -> Y, an edge of the merged face
  const std::uint32_t y = he_[o0].to;
  const std::uint32_t third = he_[s1].to == y ? he_[s2].to : he_[s1].to;
  // The merged triangle must not exist already (m would be a tetrahedron's vertex).
  const std::uint32_t across = o0 ^ 1u;
  if (he_[across].link & kBoundaryBit) return true;
  return he_[next(Halfedge(across)).idx()].to != third;
}

Face Mesh::face_weld(Vertex m) {
  ADM_CHECK(can_face_weld(m), "face_weld: ", m, " cannot be welded (needs an interior vertex of valence 3)");
  // Spokes out of m in star order; each spoke's face holds one outer halfedge, next(spoke).
  const std::uint32_t s0 = vh_[m.idx()];            // m->A in the kept face
  const std::uint32_t s1 = next(Halfedge(s0 ^ 1u)).idx();
  const std::uint32_t s2 = next(Halfedge(s1 ^ 1u)).idx();
  const std::uint32_t o0 = next(Halfedge(s0)).idx(), o1 = next(Halfedge(s1)).idx(), o2 = next(Halfedge(s2)).idx();
  const std::uint32_t f0 = he_[s0].link >> 2, f1 = he_[s1].link >> 2, f2 = he_[s2].link >> 2;
  // Around m the spokes go A, then the vertex before A in f0's order, ...: order the outer
  // halfedges so they form the counter-clockwise cycle starting with o0 = A->X.
  std::array<std::uint32_t, 3> cyc{o0, kInvalid, kInvalid};
  cyc[1] = (he_[o1 ^ 1u].to == he_[o0].to) ? o1 : o2;
  cyc[2] = (cyc[1] == o1) ? o2 : o1;
  set_face(f0, cyc[0], cyc[1], cyc[2]);
  delete_face(f1);
  delete_face(f2);
  for (std::uint32_t s : {s0, s1, s2}) {
    const std::uint32_t v = he_[s].to;
    if (vh_[v] == (s ^ 1u)) {
      // v's outgoing halfedge was the spoke v->m: use its outer halfedge leaving v.
      for (std::uint32_t o : cyc)
        if (he_[o ^ 1u].to == v) vh_[v] = o;
    }
  }
  delete_edge(s1 >> 1);  // reverse of face_split's allocation order (C, B, A spokes)
  delete_edge(s2 >> 1);
  delete_edge(s0 >> 1);
  delete_vertex(m.idx());
  return Face(f0);
}

void Mesh::set_halfedge(Face f, Halfedge h) {
  ADM_CHECK(is_live(f) && is_live(h) && face(h) == f, "set_halfedge: ", h, " is not a halfedge of ", f);
  const auto t = fh_[f.idx()];
  const std::uint32_t slot = he_[h.idx()].link & 3u;
  set_face(f.idx(), t[slot], t[kNextSlot[slot]], t[kPrevSlot[slot]]);
}

// ---- garbage collection ------------------------------------------------------------------

GarbageCollectionMaps Mesh::garbage_collection() {
  GarbageCollectionMaps maps;
  maps.vertices.assign(vh_.size(), kInvalid);
  maps.edges.assign(he_.size() / 2, kInvalid);
  maps.faces.assign(fh_.size(), kInvalid);
  std::vector<std::uint32_t> keep_v, keep_e, keep_f, keep_h;
  keep_v.reserve(n_vertices_);
  keep_e.reserve(n_edges_);
  keep_f.reserve(n_faces_);
  keep_h.reserve(2 * n_edges_);
  for (std::uint32_t v = 0; v < vh_.size(); ++v)
    if (vh_[v] != kDeleted) { maps.vertices[v] = u32(keep_v.size()); keep_v.push_back(v); }
  for (std::uint32_t e = 0; e < he_.size() / 2; ++e)
    if (he_[2 * e].to != kDeleted) {
      maps.edges[e] = u32(keep_e.size());
      keep_e.push_back(e);
      keep_h.push_back(2 * e);
      keep_h.push_back(2 * e + 1);
    }
  for (std::uint32_t f = 0; f < fh_.size(); ++f)
    if (fh_[f][0] != kDeleted) { maps.faces[f] = u32(keep_f.size()); keep_f.push_back(f); }

  const auto map_h = [&](std::uint32_t h) { return (maps.edges[h >> 1] << 1) | (h & 1u); };
  std::vector<HalfedgeRecord> he(keep_h.size());
  for (std::size_t i = 0; i < keep_h.size(); ++i) {
    const HalfedgeRecord& r = he_[keep_h[i]];
    he[i].to = maps.vertices[r.to];
    he[i].link = (r.link & kBoundaryBit) ? (kBoundaryBit | map_h(r.link & kIndexMask))
                                         : ((maps.faces[r.link >> 2] << 2) | (r.link & 3u));
  }
  std::vector<std::array<std::uint32_t, 3>> fh(keep_f.size());
  for (std::size_t i = 0; i < keep_f.size(); ++i) {
    const auto& t = fh_[keep_f[i]];
    fh[i] = {map_h(t[0]), map_h(t[1]), map_h(t[2])};
  }
  std::vector<std::uint32_t> vh(keep_v.size());
  for (std::size_t i = 0; i < keep_v.size(); ++i) {
    const std::uint32_t h = vh_[keep_v[i]];
    vh[i] = h == kInvalid ? kInvalid : map_h(h);
  }
  he_ = std::move(he);
  fh_ = std::move(fh);
  vh_ = std::move(vh);
  // Release, not just clear (`= {}` would pick the initializer-list assignment and keep capacity).
  std::vector<std::uint32_t>().swap(free_vertices_);
  std::vector<std::uint32_t>().swap(free_edges_);
  std::vector<std::uint32_t>().swap(free_faces_);
  vattrs_.compact(keep_v);
  hattrs_.compact(keep_h);
  eattrs_.compact(keep_e);
  fattrs_.compact(keep_f);
  return maps;
}

}  // namespace adm
