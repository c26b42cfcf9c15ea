// What the criteria (criteria.cpp, view_criterion.cpp, texture_criterion.cpp) read of the 4-8
// mesh around the element they rank: the faces of a refinement front edge and the faces a weld
// would restore. Private to adm::adapt.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>

#include "adm/core/check.h"
#include "adm/mesh/mesh.h"

namespace adm::detail {

/// The faces that have e as their subdivision edge (one or two).
template <class F>
void for_each_block_face(const Mesh& m, Edge e, F&& f) {
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (!m.is_boundary(h) && m.halfedge(m.face(h)) == h) f(m.face(h));
  }
}

/// The faces that welding w would restore, as vertex triples in the mesh's orientation: each
/// fine face (p0, w, a) of w's star becomes (p0, p1, a) — w lies on p0-p1, so the cyclic order
/// is kept. One per fine face that contains parent p0 (w's halfedge points to a parent, I3), in
/// the order of w's faces.
struct CoarseFaces {
  std::array<std::array<Vertex, 3>, 2> faces;
  std::array<Halfedge, 4> outer;  // the star's outer halfedges (inside the star's faces)
  std::size_t n_faces = 0, n_outer = 0;
  Vertex p0, p1;  // the parents: the restored edge
};

/// \pre w is weldable: valence 4 (boundary: 3), its ring starting at a parent, the other parent
/// two steps on (I3; the boundary halfedge of a boundary vertex leads to a parent, I2).
inline CoarseFaces coarse_faces(const Mesh& m, Vertex w) {
  std::array<Vertex, 4> ring;
  std::size_t k = 0;
  for (Vertex r : m.vertices(w)) {
    ADM_ASSERT(k < 4);
    if (k < 4) ring[k] = r;
    ++k;
  }
  const Vertex p0 = ring[0], p1 = ring[2];
  CoarseFaces c;
  for (Face f : m.faces(w)) {
    auto vs = m.vertices(f);
    for (Halfedge h : m.halfedges(f))
      if (m.from_vertex(h) != w && m.to_vertex(h) != w && c.n_outer < 4) c.outer[c.n_outer++] = h;
    if (std::find(vs.begin(), vs.end(), p0) == vs.end() || c.n_faces == 2) continue;
    std::replace(vs.begin(), vs.end(), w, p1);
    c.faces[c.n_faces++] = vs;
  }
  c.p0 = p0;
  c.p1 = p1;
  return c;
}

}  // namespace adm::detail
