// Random Delaunay triangulations of (u,v) point sets, for conversion tests (CGAL, kept in
// its own translation unit).
#pragma once

#include "adm/mesh/mesh.h"

namespace adm::test {

/// n random points in the unit disk (centred at (0.5, 0.5), radius 0.5, the boundary sampled
/// by a regular 24-gon) triangulated by Delaunay; with `holes`, triangles whose centroid lies
/// in one of two small discs are removed (making two holes). (u,v) = (x, y) and z = 0.
Mesh random_delaunay_disk(int n, unsigned seed, bool holes);

}  // namespace adm::test
