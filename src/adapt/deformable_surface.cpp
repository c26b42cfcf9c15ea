#include "adm/adapt/deformable_surface.h"

#include <algorithm>
#include <chrono>

#include "adm/core/check.h"

namespace adm {

DeformableSurface::DeformableSurface(std::shared_ptr<const Model> model, Mesh base, std::unique_ptr<Criterion> criterion,
                                     std::vector<double> q)
    : model_(std::move(model)), base_(std::move(base)), criterion_(std::move(criterion)), q_(std::move(q)) {
  ADM_CHECK(model_ != nullptr, "DeformableSurface: no model");
  ADM_CHECK(criterion_ != nullptr, "DeformableSurface: no criterion");
  ADM_CHECK(model_->n_nodes() > 0, "DeformableSurface: the model has no nodes");
  const auto uv = base_.find_attribute<Vertex, Vec2>("v:uv");
  ADM_CHECK(uv.has_value(), "DeformableSurface: the base mesh has no (u,v) ('v:uv')");
  ADM_CHECK(base_.n_faces() > 0, "DeformableSurface: the base mesh has no faces");
  if (q_.empty()) q_ = model_->defaults();
  model_->check_q(q_);
  // The bounding box, sampled over every base face on a lattice of 8 x 8 sub-triangles.
  Eigen::AlignedBox3d box;
  constexpr int n = 8;
  for (Face f : base_.faces()) {
    const auto vs = base_.vertices(f);
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const double a = double(i) / n, b = double(j) / n;
        box.extend(eval((1 - a - b) * (*uv)[vs[0]] + a * (*uv)[vs[1]] + b * (*uv)[vs[2]]));
      }
  }
  diagonal_ = box.diagonal().norm();
  ADM_CHECK(std::isfinite(diagonal_), "DeformableSurface: the surface is not finite over its base");
}

void DeformableSurface::set_parameters(std::span<const double> q) {
  model_->check_q(q);
  q_.assign(q.begin(), q.end());
  criterion_->invalidate();
}

Vec3 DeformableSurface::eval(const Vec2& uv) const {
  evaluations_.fetch_add(1, std::memory_order_relaxed);
  return model_->eval(q_, uv);
}

Mesh DeformableSurface::base_mesh() {
  // The base's vertices keep their indices through the RBMT conversion (it only adds).
  renumbered(base_);
  Mesh m = base_;
  std::vector<Vec3> points(m.vertices_size());
  resample(m, points);
  for (Vertex v : m.vertices()) m.point(v) = points[v.idx()];
  return m;
}

Vec3 DeformableSurface::sample(Vertex v, const Vec2& uv) {
  samples_->insert(v.idx(), uv);
  if (v.idx() >= born_.size()) born_.resize(std::max(std::size_t(v.idx()) + 1, 2 * born_.size()), 0);
  born_[v.idx()] = ++stamp_;
  evaluations_.fetch_add(1, std::memory_order_relaxed);
  return samples_->eval(q_, v.idx());
}

void DeformableSurface::release(Vertex v) { samples_->erase(v.idx()); }

void DeformableSurface::resample(const Mesh& mesh, std::span<Vec3> points) {
  scratch_.resize(std::max(samples_->slot_count(), mesh.vertices_size()));
  samples_->eval(q_, scratch_);
  for (Vertex v : mesh.vertices()) points[v.idx()] = scratch_[v.idx()];
  evaluations_.fetch_add(mesh.n_vertices(), std::memory_order_relaxed);
}

void DeformableSurface::renumbered(const Mesh& mesh) {
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  ADM_CHECK(uv.has_value(), "DeformableSurface: the mesh has no (u,v) ('v:uv')");
  std::vector<SampledModel::Slot> slots;
  std::vector<Vec2> at;
  for (Vertex v : mesh.vertices()) {
    slots.push_back(v.idx());
    at.push_back((*uv)[v]);
  }
  born_.assign(mesh.vertices_size(), ++stamp_);  // every index may now hold another vertex
  samples_ = std::make_unique<SampledModel>(*model_);
  samples_->reserve(mesh.vertices_size());
  samples_->insert(slots, at);
}

double DeformableSurface::refine_rank(const Hierarchy& h, Edge e) { return criterion_->refine_rank(*this, h, e); }

double DeformableSurface::simplify_rank(const Hierarchy& h, Vertex w) { return criterion_->simplify_rank(*this, h, w); }

// ---- AdaptiveModel --------------------------------------------------------------------------

AdaptiveModel::AdaptiveModel(std::shared_ptr<const Model> model, Mesh base, std::unique_ptr<Criterion> criterion,
                             const AdaptOptions& options, std::vector<double> q)
    : surface_(std::make_unique<DeformableSurface>(std::move(model), std::move(base), std::move(criterion), std::move(q))),
      mesh_(std::make_unique<AdaptiveMesh>(*surface_, options)) {}

AdaptiveStats AdaptiveModel::adapt() {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t evals0 = surface_->field_evaluations();
  AdaptiveStats s;
  s.adapt = budget_ != 0 ? mesh_->adapt_budget({budget_, 0}) : mesh_->adapt(1.0, 1.0);
  s.field_evaluations = surface_->field_evaluations() - evals0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

AdaptiveStats AdaptiveModel::set_parameters(std::span<const double> q) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t evals0 = surface_->field_evaluations();
  surface_->set_parameters(q);
  mesh_->resample();  // every vertex from the surface, then both fronts re-ranked
  AdaptiveStats s = adapt();
  s.field_evaluations = surface_->field_evaluations() - evals0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}


AdaptiveStats AdaptiveModel::set_view(const ViewCamera& camera) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t evals0 = surface_->field_evaluations();
  check_view_camera(camera);
  ADM_CHECK(surface_->criterion().is_view_dependent(), "set_view: the criterion '", surface_->criterion().name(),
            "' does not depend on the view (use view_criterion, alone or combined)");
  surface_->criterion().set_view(camera);
  mesh_->invalidate();  // re-rank both fronts; positions and the criterion's samples stay
  AdaptiveStats s = adapt();
  s.field_evaluations = surface_->field_evaluations() - evals0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

void AdaptiveModel::set_budget(std::size_t faces) {
  ADM_CHECK(faces == 0 || faces >= mesh_->base_faces(), "budget: ", faces, " faces is below the base's ",
            mesh_->base_faces(), " (a budget must hold at least the base mesh; 0 turns it off)");
  budget_ = faces;
}

}  // namespace adm
