// The adaptive-refinement workload shared by adm and the OpenMesh/CGAL baselines, so all
// three run identical field code and identical rules.
//
// Base mesh: make_grid(kGridCells) of grid.h, whose (u,v) is (x,y) in the unit square. It is
// already a 4-8 base (RBMT form): each cell's diagonal is the subdivision edge ("he0") of both
// of the cell's triangles, every vertex has level 0.
//
// Surface: p(u,v) = (u, v, height(u,v)). A new vertex's (u,v) is the midpoint of its parent
// edge's (u,v); its position is sampled from the field (the paper's sampling function).
//
// AdaptiveRefine1M: the refinement front RF holds every edge that is the subdivision edge of
// at least one adjacent face, keyed by midpoint_error(), in adm::BucketMaxQueue (for all three), ties broken by
// the smaller edge index. Repeatedly pop the edge with the largest key and refine it with
// restricted 4-8 refinement (forced splits of coarser neighbours first, spec §3.1), updating
// RF after every split (spec §3.3: the split edge leaves, the children's subdivision edges —
// the old block's outer edges — enter with their keys), until the mesh has >= kTargetFaces
// faces.
//
// SimplifyAll: weld every non-base vertex of that result back (newest first), restoring
// the base.
//
// UniformPaperScale: the 14 x 14-cell grid (392 faces) refined uniformly kPaperDepth levels
// (every face split until its level is kPaperDepth): 392 * 2^4 = 6,272 faces.
#pragma once

#include <cmath>

namespace adm::bench {

constexpr std::size_t kTargetFaces = 1'000'000;
constexpr int kPaperCells = 14;
constexpr int kPaperDepth = 4;

/// A mean height plus four Gaussian bumps over the unit square.
inline double height(double u, double v) {
  struct Bump { double u, v, amplitude, sigma; };
  constexpr Bump bumps[4] = {{0.30, 0.30, 0.25, 0.06}, {0.70, 0.35, -0.15, 0.10},
                             {0.45, 0.75, 0.20, 0.04}, {0.80, 0.80, 0.10, 0.15}};
  double h = 0.1;
  for (const Bump& b : bumps) {
    const double du = u - b.u, dv = v - b.v;
    h += b.amplitude * std::exp(-(du * du + dv * dv) / (2 * b.sigma * b.sigma));
  }
  return h;
}

/// How far the field's midpoint is from the edge's midpoint: the refinement rank of edge
/// (ua,va)-(ub,vb) whose endpoints have heights ha and hb.
inline double midpoint_error(double ua, double va, double ha, double ub, double vb, double hb) {
  return std::abs(height(0.5 * (ua + ub), 0.5 * (va + vb)) - 0.5 * (ha + hb));
}

}  // namespace adm::bench
