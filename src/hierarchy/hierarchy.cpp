#include "adm/hierarchy/hierarchy.h"

#include <algorithm>
#include <sstream>

#include "adm/core/check.h"

namespace adm {

namespace {

double uv_area2(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

template <class... Args>
[[noreturn]] void broken(const Args&... args) {
  detail::throw_topology_error(detail::concat("validate_hierarchy: ", args...));
}

}  // namespace

bool is_rbmt(const Mesh& mesh, std::string* why) {
  for (Edge e : mesh.edges()) {
    if (mesh.is_boundary(e)) continue;
    const Halfedge h0 = halfedge(e, 0), h1 = halfedge(e, 1);
    const bool s0 = mesh.halfedge(mesh.face(h0)) == h0, s1 = mesh.halfedge(mesh.face(h1)) == h1;
    if (s0 != s1) {
      if (why != nullptr) {
        const auto [a, b] = mesh.vertices(e);
        *why = detail::concat("edge ", e, " (", a, ", ", b, ") is the subdivision edge of face ",
                              s0 ? mesh.face(h0) : mesh.face(h1), " but not of face ", s0 ? mesh.face(h1) : mesh.face(h0),
                              ": the faces are not a union of basic blocks");
      }
      return false;
    }
  }
  return true;
}

void check_uv_orientation(const Mesh& mesh) {
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  if (!uv) return;
  for (Face f : mesh.faces()) {
    const auto vs = mesh.vertices(f);
    const double a2 = uv_area2((*uv)[vs[0]], (*uv)[vs[1]], (*uv)[vs[2]]);
    if (!(a2 > 0)) {
      std::ostringstream os;
      os.precision(17);
      os << "face " << f << " (vertices " << vs[0] << ", " << vs[1] << ", " << vs[2] << ") "
         << (a2 == 0 ? "has zero (u,v) area" : "is flipped in (u,v) (clockwise, or not a number)") << ": uv = ("
         << (*uv)[vs[0]].transpose() << "), (" << (*uv)[vs[1]].transpose() << "), (" << (*uv)[vs[2]].transpose()
         << ")";
      detail::throw_invalid_input(os.str());
    }
  }
}

Hierarchy::Hierarchy(Mesh base) : mesh_(std::move(base)) {
  std::string why;
  ADM_CHECK(is_rbmt(mesh_, &why), "the base mesh is not in RBMT form: ", why,
            " (convert it with adm::to_rbmt first)");
  check_uv_orientation(mesh_);
  ADM_CHECK(!mesh_.has_attribute<Vertex>("v:level"), "the base mesh already has a 'v:level' attribute");
  level_ = mesh_.add_attribute<Vertex, std::uint8_t>("v:level", 0);
  if (auto uv = mesh_.find_attribute<Vertex, Vec2>("v:uv")) uv_ = *uv;
}

Level Hierarchy::level(Edge e) const {
  const auto [a, b] = mesh_.vertices(e);
  return std::max(Level(level_[a]), Level(level_[b]));
}

Level Hierarchy::max_level() const {
  Level l = 0;
  for (Vertex v : mesh_.vertices()) l = std::max(l, Level(level_[v]));
  return l;
}

bool Hierarchy::is_subdivision_edge(Edge e) const {
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (!mesh_.is_boundary(h) && mesh_.halfedge(mesh_.face(h)) == h) return true;
  }
  return false;
}

bool Hierarchy::can_split(Edge e) const {
  if (!mesh_.is_live(e)) return false;
  Level l = 0;
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (mesh_.is_boundary(h)) continue;
    if (mesh_.halfedge(mesh_.face(h)) != h) return false;
    l = std::max(l, level(mesh_.face(h)));
  }
  return l + 1 <= kMaxLevel;
}

Vertex Hierarchy::split(Edge e) {
  ADM_CHECK(can_split(e), "Hierarchy::split: ", e,
            " is not the subdivision edge of every face beside it (use refine), or is at the maximum level");
  Halfedge h = halfedge(e, 0);
  if (mesh_.is_boundary(h)) h = twin(h);
  // I7: the new vertex's level is one more than the finer of the faces being split.
  Level l = level(mesh_.face(h));
  if (!mesh_.is_boundary(twin(h))) l = std::max(l, level(mesh_.face(twin(h))));
  return split_unchecked(h, l + 1);
}

Vertex Hierarchy::split_unchecked(Halfedge h, Level new_level) {
  if (mesh_.is_boundary(h)) h = twin(h);
  const Edge e = edge(h);
  const Vertex a = mesh_.from_vertex(h), b = mesh_.to_vertex(h);
  if (observer_ != nullptr) observer_->before_split(e);
  const Vec3 midpoint = 0.5 * (mesh_.point(a) + mesh_.point(b));
  const Vec2 uv = has_uv() ? Vec2(0.5 * (uv_[a] + uv_[b])) : Vec2::Zero();
  const Vertex m = mesh_.edge_split(h, midpoint);
  level_[m] = static_cast<std::uint8_t>(new_level);
  if (has_uv()) uv_[m] = uv;
  if (sampler_ != nullptr) mesh_.point(m) = sampler_->sample(m, uv);
  ++splits_;
  if (observer_ != nullptr) observer_->after_split(m);
  return m;
}

Vertex Hierarchy::refine(Halfedge h) {
  ADM_CHECK(mesh_.is_live(h), "Hierarchy::refine: ", h, " is not a live halfedge");
  // Make h the subdivision edge on both sides by refining the coarser blocks first; after a
  // forced split on a side, h is an outer edge there and so the child's subdivision edge.
  for (;;) {
    bool forced = false;
    for (const Halfedge s : {h, twin(h)}) {
      if (mesh_.is_boundary(s)) continue;
      const Halfedge he0 = mesh_.halfedge(mesh_.face(s));
      if (he0 != s) {
        refine(he0);
        forced = true;
      }
    }
    if (!forced) break;
  }
  // h is now the subdivision edge of both sides, so only the level needs checking (split()
  // would repeat the whole test).
  const Edge e = edge(h);
  Level l = mesh_.is_boundary(h) ? 0 : level(mesh_.face(h));
  if (!mesh_.is_boundary(twin(h))) l = std::max(l, level(mesh_.face(twin(h))));
  ADM_CHECK(l + 1 <= kMaxLevel, "Hierarchy::refine: splitting ", e, " would exceed the maximum level ", kMaxLevel);
  return split_unchecked(h, l + 1);
}

bool Hierarchy::is_weldable(Vertex w) const {
  if (!mesh_.is_live(w) || mesh_.is_isolated(w) || level_[w] == 0) return false;
  const std::size_t want = mesh_.is_boundary(w) ? 3 : 4;
  std::size_t n = 0;
  for (Halfedge out : mesh_.halfedges_out(w)) {
    if (++n > want) return false;
    if (mesh_.is_boundary(out)) continue;
    const Halfedge he0 = mesh_.halfedge(mesh_.face(out));
    if (mesh_.from_vertex(he0) == w || mesh_.to_vertex(he0) == w) return false;  // w is not this face's apex
  }
  return n == want;
}

Edge Hierarchy::weld(Vertex w) {
  ADM_CHECK(is_weldable(w), "Hierarchy::weld: ", w,
            " is not weldable now (a base vertex, or finer vertices around it: use simplify)");
  if (observer_ != nullptr) observer_->before_weld(w);
  if (sampler_ != nullptr) sampler_->release(w);
  const Edge e = edge(mesh_.edge_weld(w));
  ++welds_;
  if (observer_ != nullptr) observer_->after_weld(e);
  return e;
}

Edge Hierarchy::simplify(Vertex w) {
  ADM_CHECK(mesh_.is_live(w) && level_[w] > 0, "Hierarchy::simplify: ", w, " is not a live non-base vertex");
  for (;;) {
    Vertex finest;
    Level lf = -1;
    for (Vertex u : mesh_.vertices(w))
      if (Level(level_[u]) > lf) { lf = level_[u]; finest = u; }
    if (lf <= Level(level_[w])) break;
    simplify(finest);  // weld the finer neighbours first
  }
  if (!is_weldable(w))
    detail::throw_topology_error(detail::concat("Hierarchy::simplify: ", w, " has no finer neighbours but is not weldable ",
                                                "(valence ", mesh_.valence(w), "): the hierarchy is corrupted"));
  return weld(w);
}

void Hierarchy::resample() {
  if (sampler_ == nullptr) return;
  std::vector<Vec3> points(mesh_.vertices_size());
  sampler_->resample(mesh_, points);
  for (Vertex v : mesh_.vertices()) mesh_.point(v) = points[v.idx()];
}

void Sampler::resample(const Mesh& mesh, std::span<Vec3> points) {
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : mesh.vertices()) points[v.idx()] = sample(v, uv ? (*uv)[v] : Vec2::Zero());
}

void Hierarchy::collect_garbage() {
  mesh_.garbage_collection();
  if (sampler_ != nullptr) sampler_->renumbered(mesh_);
}

void Hierarchy::reserve_faces(std::size_t faces) {
  // Euler: V ~ F/2, E ~ 3F/2 for a disk-like mesh; a little slack for the boundary.
  mesh_.reserve(faces / 2 + faces / 64 + 16, faces + faces / 2 + faces / 32 + 16, faces + 16);
}

void Hierarchy::validate_hierarchy() const {
  try {
    mesh_.validate();
  } catch (const TopologyError& e) {
    broken("I1: ", e.what());
  }
  if (has_uv()) {
    try {
      check_uv_orientation(mesh_);
    } catch (const InvalidInput& e) {
      broken("I1 (counter-clockwise in (u,v)): ", e.what());
    }
  }
  // level(f) is its apex's level, which I4 makes the largest of its vertices': check that
  // from the vertices themselves before relying on it.
  for (Face f : mesh_.faces()) {
    const auto vs = mesh_.vertices(f);
    const Level lf = std::max({Level(level_[vs[0]]), Level(level_[vs[1]]), Level(level_[vs[2]])});
    const Vertex a = apex(f);
    if (Level(level_[a]) != lf)
      broken("I4: face ", f, " has level ", lf, " (its finest vertex) but its apex ", a, " has level ", Level(level_[a]));
  }
  for (Face f : mesh_.faces()) {
    const Level lf = level(f);
    const Halfedge he0 = mesh_.halfedge(f);
    if (!mesh_.is_boundary(twin(he0))) {
      const Face g = mesh_.face(twin(he0));
      if (mesh_.halfedge(g) == twin(he0) && level(g) != lf)
        broken("I4: the block of faces ", f, " and ", g, " has levels ", lf, " and ", level(g));
    }
  }
  for (Edge e : mesh_.edges()) {
    if (mesh_.is_boundary(e)) continue;
    const Face f = mesh_.face(halfedge(e, 0)), g = mesh_.face(halfedge(e, 1));
    if (std::abs(level(f) - level(g)) > 1)
      broken("I6: faces ", f, " and ", g, " across ", e, " differ by ", std::abs(level(f) - level(g)), " levels");
  }
  for (Vertex w : mesh_.vertices()) {
    if (Level(level_[w]) > kMaxLevel) broken("vertex ", w, " has level ", Level(level_[w]), " above ", kMaxLevel);
    if (!is_weldable(w)) continue;
    // I3: a weldable vertex's halfedge points to a parent, and the weld joins the parents.
    std::vector<Vertex> ring(mesh_.vertices(w).begin(), mesh_.vertices(w).end());
    const Vertex p0 = ring[0], p1 = ring[2];
    if (Level(level_[p0]) >= Level(level_[w]) || Level(level_[p1]) >= Level(level_[w]))
      broken("I3: the would-be parents ", p0, ", ", p1, " of ", w, " are not coarser than it");
    if (has_uv() && uv_[w] != Vec2(0.5 * (uv_[p0] + uv_[p1])))
      broken("I3: ", w, " is not at the (u,v) midpoint of its would-be parents ", p0, ", ", p1);
  }
}

}  // namespace adm
