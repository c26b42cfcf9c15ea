// View-dependent adaptation: the screen-space error of the contour criterion (criteria.h)
// seen through a camera (view_camera.h), after ROAM's screen-space error bounds [ROAMd].
//
// For a triangle T (a face, or a face a weld would restore) with (u,v) corners u_i, 3D
// corners P_i (the mesh's) and the surface S = F(q; u, v), the criterion samples S at the
// n = 2^k lattice of T — the points Σ λ_i u_i with λ = (1 - a - b, a, b), a = i/n, b = j/n,
// i + j <= n, corners included — and at the centroids of its n^2 congruent sub-triangles:
// (n + 1)(n + 2)/2 + n^2 points (k = 2: 31). At each, with π the camera's projection
// (ViewCamera::pixel, depth clamped to the near plane),
//
//     e_px(u,v) = | π(R S(u,v) + t) - π(R Σ λ_i P_i + t) |      (pixels)
//
// is the contour error e(u,v) = |S - Σ λ_i P_i| [GVV §5.2.3] projected: to first order it
// is f |d_⊥| / z for the error vector d = S - Σ λ_i P_i, z = the depth and d_⊥ the part of
// d across the line of sight — f e / z for a face seen edge-on (the silhouette, where the
// whole error shows), less where d runs along the ray (a face seen head-on, whose error
// moves points toward the camera). Projecting the samples, rather than bounding f ê / z,
// keeps the foreshortening and the perspective magnification off the optical axis exact.
// ê_px(T) = the maximum of e_px over the samples.
//
// Each triangle is classified from the same samples:
//   outside      every sample is strictly outside one and the same frustum plane
//                (frustum_planes(); the flat triangle is the hull of three of them);
//   back-facing  the flat triangle faces away from the camera by more than the silhouette
//                margin δ, and every lattice sub-triangle (cell) of the sampled surface by
//                more than δ + ω: n̂ · v̂ < -sin(δ + ω), n the (u,v)-counter-clockwise
//                normal, v from the cell's centroid to the centre of projection, ω the
//                largest angle between the normals of two cells sharing an edge (how far
//                the surface's normal may turn inside a cell, so a coarse triangle whose
//                cells hide a front-facing fold is not taken for back-facing). Triangles
//                within that margin of edge-on are the silhouette band: visible;
//   visible      otherwise.
// Refinement: a front edge's rank is the largest over the faces that have it as
// subdivision edge of 0 (outside or back-facing) or ê_px / τ (visible): refined while a
// visible face's projected error reaches τ pixels — the silhouette included, to the pixel
// bound. Simplification: a weldable vertex's rank is the smallest over the faces its weld
// restores of +∞ (outside or back-facing) or (1 - h) τ / ê_px (visible): welded when each
// restored face is outside, back-facing, or within (1 - h) τ. So faces wholly outside the
// frustum and back-facing regions go back to the base (as far as the restriction of the
// hierarchy allows: their neighbours' levels may force some of them to stay finer).
//
// The classification is sampled (at the lattice and centroids): a surface that bulges back
// into the frustum between samples, or turns toward the camera inside a sub-triangle by
// more than δ + ω, is not seen. Occlusion is not considered: a front-facing face hidden behind
// another part of the surface is refined like a visible one.
//
// Caching [GVV §3.2]: the samples of S are world-space and do not depend on the camera.
// Each triangle's are kept, keyed by its corners' (u,v) (which with q determine them), per
// face and per weld candidate: the model's field samples at its rule points (a SampledModel
// slot per point, taken when the triangle is first ranked, replaced when its slot holds
// another triangle) and S there for the current q. A new camera (set_view) re-projects them
// (no evaluation of the model); a new q (invalidate()) re-evaluates a triangle's S from its
// field samples when it is next ranked (no field evaluated again; counted in
// field_evaluations() as one per point, like the contour criterion's). S then comes from
// the float samples, within the SampledModel's bound (about 1e-7 of the surface's size), and
// is kept in float (a rounding of the same order; the projection is in double).
// A rank costs O(samples) projections. Memory: slots are per face index and two per vertex
// index, and the storage spans every slot up to the highest in use (faces_size() and
// 2 vertices_size() triangles), each of 31 points at k = 2, a point taking 12 bytes (S in
// float, as x, y and z arrays padded to a multiple of 4 points: 32 at k = 2) plus the
// SampledModel's 12 (n + 1) for n linear terms (about 1.5 KiB per face and 3.0 KiB per vertex
// index for n = 2).
#pragma once

#include <array>
#include <memory>

#include "adm/adapt/deformable_surface.h"
#include "adm/adapt/view_camera.h"

namespace adm {

struct ViewOptions {
  double pixels = 1.0;              ///< τ, pixels (> 0): the largest projected error of a visible face
  double silhouette_margin = 0.1;   ///< δ, radians in [0, π/2): the band around edge-on kept visible
  double hysteresis = 0.1;          ///< h in [0, 1): weld a visible face when its error is below (1-h) τ
  int quadrature_level = 2;         ///< k in [1, 4]: the 2^k lattice (see above)
};

/// The view-dependent screen-space error criterion above, for `camera` until set_view()
/// moves it. Rank scope: the faces.
/// \throws InvalidInput for a bad camera (check_view_camera), τ <= 0 or not finite, δ
/// outside [0, π/2), h outside [0, 1) or k outside [1, 4].
[[nodiscard]] std::unique_ptr<Criterion> view_criterion(const ViewCamera& camera, const ViewOptions& options = {});

/// How a triangle is seen, by the rule above (exposed for tests and tools).
struct ViewError {
  bool outside = false;      ///< wholly outside the frustum
  bool back_facing = false;  ///< facing away by more than the silhouette margin
  double pixels = 0;         ///< ê_px, the largest projected error of the samples
};
/// Evaluates s.eval() (Model::eval, in double) at the rule's points of the (u,v) triangle `uv` with corners `p`,
/// rounded to float as the criterion keeps its samples, then classifies as the criterion does.
/// \throws InvalidInput as view_criterion.
[[nodiscard]] ViewError view_triangle_error(const DeformableSurface& s, const ViewCamera& camera,
                                            const std::array<Vec2, 3>& uv, const std::array<Vec3, 3>& p,
                                            const ViewOptions& options = {});

}  // namespace adm
