// Adaptive deformable surfaces [GVV §5]: a deformation-field Model with parameters q, seen by
// the adaptive 4-8 mesh through the paper's four functions, with a pluggable criterion.
//
//   DeformableSurface   the Surface: base polyhedron in (u,v), sampling p = F(q; u, v), and
//                       the refinement / simplification ranks, delegated to a Criterion;
//   Criterion           the refinement test of an edge and the simplification test of a
//                       vertex (criteria.h has the paper's three);
//   AdaptiveModel       a DeformableSurface with its AdaptiveMesh: adapt(), set_parameters(q)
//                       for re-adaptation when q changes, set_view(camera) when the camera
//                       of a view-dependent criterion moves, and set_budget(N) for ROAM's
//                       fixed triangle budget.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "adm/adapt/view_camera.h"
#include "adm/field/model.h"
#include "adm/field/sampled_model.h"
#include "adm/hierarchy/adaptive_mesh.h"

namespace adm {

class DeformableSurface;

/// A refinement criterion with its simplification counterpart [GVV §5.2]. Ranks are
/// normalised: a front edge is refined when refine_rank >= 1, a weldable vertex is welded
/// when simplify_rank >= 1 (a binary test returns 1 or 0). Either may be called for any front
/// edge or weldable vertex, in any order; a criterion may cache per-face values as long as
/// invalidate() drops them.
class Criterion {
 public:
  virtual ~Criterion() = default;
  [[nodiscard]] virtual std::string name() const = 0;
  /// Rank of subdivision edge e: >= 1 to refine it.
  [[nodiscard]] virtual double refine_rank(const DeformableSurface& s, const Hierarchy& h, Edge e) = 0;
  /// Rank of weldable vertex w: >= 1 to weld it (the coarser faces pass the test, with the
  /// criterion's hysteresis margin).
  [[nodiscard]] virtual double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) = 0;
  /// What refine_rank reads (see RankScope): the fronts re-rank accordingly.
  [[nodiscard]] virtual RankScope rank_scope() const = 0;
  /// The surface's positions changed (new q): forget cached values.
  virtual void invalidate() {}
  /// Surface::will_rank's hint, passed on: the faces about to be read by ranks (a split's
  /// children). Ranks must not depend on it. The default ignores it.
  virtual void will_rank(const DeformableSurface& /*s*/, const Hierarchy& /*h*/, std::span<const Face> /*faces*/) {}
  /// True if the ranks depend on a camera (set_view() then matters).
  [[nodiscard]] virtual bool is_view_dependent() const { return false; }
  /// The camera moved: ranks from now on are for `camera`. Caches of camera-independent
  /// values (samples of the surface) stay. \pre check_view_camera(camera) passed. The
  /// default ignores it.
  virtual void set_view(const ViewCamera& /*camera*/) {}
};

/// The Surface of an adaptive deformable model: p(u,v) = F(q; u, v).
class DeformableSurface final : public Surface {
 public:
  /// `base`: a triangle mesh with "v:uv" (the base polyhedron in (u,v), any triangulation;
  /// the AdaptiveMesh converts it to RBMT form), its positions are ignored and re-sampled.
  /// q defaults to the model's defaults.
  /// \throws InvalidInput if the base has no (u,v), the model is undefined at a base vertex,
  /// or q is invalid (wrong size, out of range).
  DeformableSurface(std::shared_ptr<const Model> model, Mesh base, std::unique_ptr<Criterion> criterion,
                    std::vector<double> q = {});

  [[nodiscard]] const Model& model() const noexcept { return *model_; }
  [[nodiscard]] std::span<const double> parameters() const noexcept { return q_; }
  [[nodiscard]] Criterion& criterion() noexcept { return *criterion_; }
  [[nodiscard]] const Criterion& criterion() const noexcept { return *criterion_; }
  /// Sets q. \throws InvalidInput (naming the parameter) for a wrong size, a non-finite
  /// value or one outside its range; nothing changes then. Positions of existing vertices are
  /// the caller's to update (AdaptiveModel::set_parameters does it).
  void set_parameters(std::span<const double> q);

  /// S(u,v) = F(q; u, v) at the current q, in double (Model::eval). Counted in
  /// field_evaluations(). Vertex positions come from the float samples instead, within the
  /// SampledModel's stated bound of this.
  [[nodiscard]] Vec3 eval(const Vec2& uv) const;
  /// Evaluations of the model so far (sampling and criteria).
  [[nodiscard]] std::size_t field_evaluations() const noexcept { return evaluations_.load(std::memory_order_relaxed); }
  /// Adds n to field_evaluations(): for a criterion that evaluates the model through its own
  /// samples (one per point sampled or re-evaluated).
  void count_field_evaluations(std::size_t n) const noexcept { evaluations_.fetch_add(n, std::memory_order_relaxed); }
  /// A counter that grows with every vertex sampled (and every renumbering): birth(v) is its
  /// value when vertex v was created, so a criterion caching per element by vertex indices
  /// can tell a reused index (a value cached at stamp() is stale once a corner's birth
  /// exceeds it). \pre v is a vertex of the mesh being adapted.
  [[nodiscard]] std::uint64_t stamp() const noexcept { return stamp_; }
  [[nodiscard]] std::uint64_t birth(Vertex v) const noexcept { return born_[v.idx()]; }
  /// Length of the diagonal of the surface's bounding box at construction (sampled densely
  /// over the base faces): the unit of scale-dependent thresholds.
  [[nodiscard]] double diagonal() const noexcept { return diagonal_; }

  // Surface. Every vertex's field samples are kept (a SampledModel slot per vertex index):
  // sample() takes a new vertex's, release() frees them, resample() re-evaluates every
  // vertex for the current q in one pass [GVV §3.2], renumbered() re-keys them.
  [[nodiscard]] Mesh base_mesh() override;
  [[nodiscard]] Vec3 sample(Vertex v, const Vec2& uv) override;
  void release(Vertex v) override;
  void resample(const Mesh& mesh, std::span<Vec3> points) override;
  void renumbered(const Mesh& mesh) override;
  [[nodiscard]] double refine_rank(const Hierarchy& h, Edge e) override;
  [[nodiscard]] double simplify_rank(const Hierarchy& h, Vertex w) override;
  [[nodiscard]] RankScope rank_scope() const override { return criterion_->rank_scope(); }
  void will_rank(const Hierarchy& h, std::span<const Face> faces) override { criterion_->will_rank(*this, h, faces); }

 private:
  std::shared_ptr<const Model> model_;
  Mesh base_;
  std::unique_ptr<Criterion> criterion_;
  std::vector<double> q_;
  std::unique_ptr<SampledModel> samples_;  // per vertex index
  std::vector<Vec3> scratch_;
  std::vector<std::uint64_t> born_;  // per vertex index: stamp_ when it was sampled
  std::uint64_t stamp_ = 0;
  mutable std::atomic<std::size_t> evaluations_{0};
  double diagonal_ = 0;
};

/// Statistics of one adaptation.
struct AdaptiveStats {
  AdaptStats adapt;          ///< splits, welds, stop reason, seconds of the adaptation
  double seconds = 0;        ///< everything: re-evaluation, invalidation, adaptation
  std::size_t field_evaluations = 0;
};

/// An adaptive deformable model: the surface and its adaptive mesh [GVV §5.2].
class AdaptiveModel {
 public:
  AdaptiveModel(std::shared_ptr<const Model> model, Mesh base, std::unique_ptr<Criterion> criterion,
                const AdaptOptions& options = {}, std::vector<double> q = {});

  [[nodiscard]] const DeformableSurface& surface() const noexcept { return *surface_; }
  [[nodiscard]] const AdaptiveMesh& adaptive_mesh() const noexcept { return *mesh_; }
  [[nodiscard]] const Mesh& mesh() const noexcept { return mesh_->mesh(); }
  [[nodiscard]] const Hierarchy& hierarchy() const noexcept { return mesh_->hierarchy(); }

  /// Simplify (welds whose coarse faces pass with margin), then refine (edges whose rank
  /// reaches 1), within options' max_level and max_faces; with a budget (set_budget()),
  /// AdaptiveMesh::adapt_budget() instead. At a fixed q a second call changes nothing.
  AdaptiveStats adapt();
  /// Re-adaptation [GVV §5.2]: sets q, re-evaluates every vertex, invalidates the criterion's
  /// caches and both fronts, then adapt(). \throws InvalidInput for a bad q (nothing changes).
  AdaptiveStats set_parameters(std::span<const double> q);
  /// Re-adaptation to a new camera, like a new q: the criterion (and every view-dependent
  /// criterion it combines) gets the camera, both fronts are re-ranked (their members are
  /// topological and stay; the view criterion re-projects its cached surface samples, so no
  /// field is evaluated for triangles it has seen), then adapt(): a small move costs the
  /// re-ranking plus a few splits and welds where the mesh must change.
  /// \throws InvalidInput for a bad camera (check_view_camera) or a criterion that does not
  /// depend on the view; nothing changes then.
  AdaptiveStats set_view(const ViewCamera& camera);
  /// ROAM's fixed budget: from now on adapt() (and so set_parameters() and set_view()) keeps
  /// the mesh at `faces` faces (AdaptiveMesh::adapt_budget(): N - 1 or N on return) holding
  /// the criterion's highest-ranked detail, instead of the thresholds. 0 turns it off (the
  /// next adapt() then simplifies and refines by the thresholds).
  /// \throws InvalidInput if faces is nonzero and below the base's face count.
  void set_budget(std::size_t faces);
  [[nodiscard]] std::size_t budget() const noexcept { return budget_; }

 private:
  std::unique_ptr<DeformableSurface> surface_;
  std::unique_ptr<AdaptiveMesh> mesh_;
  std::size_t budget_ = 0;
};

}  // namespace adm
