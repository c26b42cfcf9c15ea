// The tests' own statement of the faces a weld restores (independent of src/adapt/stars.h, the
// library's): for weldable w, whose ring starts at a parent p0 with the other parent p1 two
// steps on (I3), each face of w's star holding p0, with w replaced by p1.
#pragma once

#include <algorithm>
#include <array>
#include <vector>

#include "adm/mesh/mesh.h"

namespace adm::test {

inline std::vector<std::array<Vertex, 3>> restored_faces(const Mesh& m, Vertex w) {
  std::vector<Vertex> ring;
  for (Vertex r : m.vertices(w)) ring.push_back(r);
  std::vector<std::array<Vertex, 3>> out;
  for (Face f : m.faces(w)) {
    auto vs = m.vertices(f);
    if (std::find(vs.begin(), vs.end(), ring[0]) == vs.end()) continue;
    std::replace(vs.begin(), vs.end(), w, ring[2]);
    out.push_back(vs);
  }
  return out;
}

}  // namespace adm::test
