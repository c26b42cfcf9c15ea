// The paper's three refinement strategies [GVV §5.2] as Criteria (deformable_surface.h), each
// with a simplification test that has hysteresis: a vertex is welded only when the coarser
// faces its weld would restore pass the test with a margin h (angle < (1-h) θ, error <
// (1-h) τ), so a mesh refined at some q is not simplified back at the same q. A larger h
// keeps more faces after q moves back (faces refined earlier whose parents' errors lie in
// [(1-h) τ, τ) stay): the reference ADM model used 0.5; the default 0.1 keeps re-adapted
// meshes within a few percent of meshes adapted from scratch.
//
//   uniform   every face to a fixed depth [GVV §5.2.1]
//   normals   ridges and valleys: the angle between the normals of an interior edge's faces,
//             and at the boundary between its endpoints' averaged normals [GVV §5.2.2]
//   contour   the distance between the surface and each triangle, averaged over the
//             triangle's (u,v) area and at most [GVV §5.2.3, eqs. 5-7]
//
// Angles are ang(a, b) = atan2(|a x b|, a . b) in radians. Face normals are taken from the
// current 3D positions.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "adm/adapt/deformable_surface.h"

namespace adm {

/// [GVV §5.2.1] Refine every face whose level is below `depth`; weld vertices above it.
/// From an RBMT base of F faces the result has exactly 2^depth F faces.
[[nodiscard]] std::unique_ptr<Criterion> uniform_criterion(Level depth);

struct NormalsOptions {
  double ridge_angle = 0.35;     ///< θ, radians: refine an interior edge whose faces' normals differ more
  double boundary_angle = 0.35;  ///< θ_b, radians: refine a boundary edge whose endpoints' normals differ more
  double hysteresis = 0.1;       ///< h in [0, 1): weld when the coarse angles are below (1-h) θ
};
/// [GVV §5.2.2] The rank of a front edge is the largest angle ratio (angle / θ) over the edges
/// of the faces that have it as subdivision edge: each failing edge gets its faces split.
/// Vertex normals are the normalised sum of the unit normals of the faces around the vertex.
/// At a true crease the angle does not shrink: only max_level stops it (as the paper notes).
/// \throws InvalidInput for angles outside (0, π] or h outside [0, 1).
[[nodiscard]] std::unique_ptr<Criterion> normals_criterion(const NormalsOptions& options);

struct ContourOptions {
  /// τ_avg and τ_max, as fractions of the surface's bounding-box diagonal (0: not tested).
  double avg_error = 1e-3;
  double max_error = 0;
  double hysteresis = 0.1;  ///< h in [0, 1): weld when the coarse errors are below (1-h) τ
  int quadrature_level = 2;  ///< k in [1, 5]: 4^k sub-triangles (see below)
  /// Threads for re-evaluating the cached samples after a new q (0: OpenMP's default, all
  /// cores; 1: serial). The results are the same for any number.
  int threads = 0;
  /// After a new q, re-evaluate only the triangles whose (u,v) box meets the support of a
  /// parameter that changed (the others' errors are unchanged bit for bit); false: all.
  bool skip_unchanged = true;
};
/// [GVV §5.2.3] For triangle T with (u,v) corners u_i and 3D corners P_i, the error at
/// (u,v) = Σ λ_i u_i is e = |S(u,v) - Σ λ_i P_i|. ē (eq. 6, the integral over the (u,v)
/// triangle divided by its area) is the mean of e at the centroids of the 4^k congruent
/// sub-triangles (the equal-area midpoint rule: exact for e affine in (u,v), error O(h²) for
/// smooth e); ê (eq. 7) is the maximum of e over those centroids and the sub-triangle corners
/// ((n+1)(n+2)/2 - 3 lattice points with n = 2^k, which include the edge midpoints where the
/// next split inserts its vertex; e = 0 at the corners). k = 2: 16 + 12 = 28 evaluations of S;
/// without τ_max (max_error = 0, the default) ê is not read and only the 16 centroids are
/// sampled, for the same ē bit for bit. A front edge is ranked by the worst of its faces,
/// max(ē/τ_avg, ê/τ_max) over the thresholds in use.
///
/// Caching [GVV §3.2]: every triangle the criterion has ranked (each face, and the one or two
/// coarse faces of each weld candidate) keeps the model's field samples at its rule points
/// (a SampledModel, one slot per point it reads, taken when the triangle is first ranked,
/// freed when it is gone) and its errors. A new q (invalidate()) re-evaluates S at every kept point in
/// one streaming pass, in parallel, before the next rank: no field is evaluated again, and
/// (skip_unchanged) a triangle outside the supports of the parameters that changed keeps its
/// errors. The triangles a rank needs anew (a split's new faces, a weld's coarse faces) are
/// sampled together, each field over all their points (VectorField::eval_batch). S then
/// comes from the float samples instead of Model::eval, so the errors differ from
/// triangle_error() by the SampledModel's float bound (about 1e-7 of the surface's size);
/// non-linear nodes (rigid, weighted rotations) are applied per point in double, as in
/// SampledModel, so any model is exact up to that bound.
/// \throws InvalidInput for negative or non-finite thresholds, both zero, h outside [0, 1),
/// k outside [1, 5] or negative threads.
[[nodiscard]] std::unique_ptr<Criterion> contour_criterion(const ContourOptions& options);

/// Combination: the maximum of several criteria's normalised ranks. A front edge's rank is
/// the largest of the criteria's refine ranks (refined when any of them asks, rank >= 1); a
/// weldable vertex's rank is the smallest of their simplify ranks (welded only when all of
/// them allow it) — the largest of their weld costs 1 / rank, the scale adapt_budget() reads.
/// Its rank scope is the widest of theirs; invalidate() and set_view() go to each; it is
/// view-dependent if one of them is. Its name joins theirs with '+'.
/// \throws InvalidInput for no criteria or a null one.
[[nodiscard]] std::unique_ptr<Criterion> combined_criterion(std::vector<std::unique_ptr<Criterion>> criteria);

/// The errors of one triangle by the rule above (exposed for tests and tools).
struct TriangleError {
  double average = 0;  ///< ē
  double maximum = 0;  ///< ê
};
[[nodiscard]] TriangleError triangle_error(const DeformableSurface& s, const std::array<Vec2, 3>& uv,
                                           const std::array<Vec3, 3>& p, int quadrature_level);

}  // namespace adm
