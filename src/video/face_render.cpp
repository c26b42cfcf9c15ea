#include "adm/video/face_render.h"

#include <cmath>
#include <string>
#include <vector>

#include "adm/adapt/criteria.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/core/check.h"
#include "adm/face/base_mesh.h"

namespace adm::video {

FaceRenderer::FaceRenderer(std::shared_ptr<const Model> model, const face::FaceData& data, const render::Image* texture,
                           const FaceRenderOptions& options)
    : model_(std::move(model)), options_(options) {
  ADM_CHECK(model_ != nullptr, "FaceRenderer: no model");
  ADM_CHECK(options.width >= 1 && options.height >= 1 && options.width <= render::kMaxImageSide &&
                options.height <= render::kMaxImageSide,
            "FaceRenderer: the size ", options.width, " x ", options.height, " is out of range 1 .. ",
            render::kMaxImageSide);
  ADM_CHECK(options.depth >= 0 && options.depth <= 8, "FaceRenderer: depth ", options.depth, " is out of range 0 .. 8");
  if (texture != nullptr) {
    render::validate(*texture, "FaceRenderer: the texture");
    texture_ = *texture;
  }
  face::BaseMesh base = face::face_base_mesh(data);
  AdaptOptions adapt;
  adapt.max_level = Level(options.depth);
  AdaptiveModel am(model_, std::move(base.rbmt), uniform_criterion(Level(options.depth)), adapt);
  am.adapt();
  mesh_ = am.mesh();
  const auto uv = *mesh_.find_attribute<Vertex, Vec2>("v:uv");
  std::vector<SampledModel::Slot> slots;
  std::vector<Vec2> uvs;
  for (Vertex v : mesh_.vertices()) {
    slots.push_back(static_cast<SampledModel::Slot>(v.idx()));
    uvs.push_back(uv[v]);
  }
  // One thread: a frame's evaluation (about 6,500 points) is well under a millisecond, and
  // OpenMP's spinning workers would only take the cores Mesa's rasterizer runs on.
  samples_ = std::make_unique<SampledModel>(*model_, SampledModelOptions{1});
  samples_->reserve(mesh_.vertices_size());
  samples_->insert(slots, uvs);
  openings_ = face::face_openings(data);
}

render::Image FaceRenderer::render(std::span<const double> q, const vision::Camera& camera,
                                   const vision::Pose& pose) const {
  std::vector<Vec3> p(samples_->slot_count());
  samples_->eval(q, p);
  Mesh mesh = mesh_;
  for (Vertex v : mesh.vertices()) mesh.point(v) = p[v.idx()];
  render::TriangleMesh tm;
  if (options_.shown) {
    const face::FaceSurface s = face::face_surface(mesh, openings_);
    tm.positions.reserve(s.positions.size());
    for (std::size_t k = 0; k < s.positions.size(); ++k) {
      tm.positions.push_back(s.positions[k].cast<float>());
      tm.uv.push_back(s.uv[k].cast<float>());
      tm.colors.push_back(s.colours[k].cast<float>());
    }
    tm.triangles = s.triangles;
  } else {
    std::vector<std::uint32_t> index(mesh.vertices_size(), 0);
    const auto uv = *mesh.find_attribute<Vertex, Vec2>("v:uv");
    for (Vertex v : mesh.vertices()) {
      index[v.idx()] = static_cast<std::uint32_t>(tm.positions.size());
      tm.positions.push_back(mesh.point(v).cast<float>());
      tm.uv.push_back(uv[v].cast<float>());
    }
    for (Face f : mesh.faces()) {
      const auto t = mesh.vertices(f);
      tm.triangles.push_back({index[t[0].idx()], index[t[1].idx()], index[t[2].idx()]});
    }
  }
  render::RenderOptions ro;
  ro.width = options_.width;
  ro.height = options_.height;
  ro.supersample = options_.supersample;
  ro.style = texture_ ? render::Style::kTextured : render::Style::kShaded;
  ro.texture = texture_ ? &*texture_ : nullptr;
  ro.background = options_.background;
  ro.ambient = options_.ambient;
  ro.specular = options_.specular;
  ro.light_direction = options_.light_direction;
  ro.camera = render::PinholeCamera{camera.focal, camera.cx, camera.cy, pose.rotation, pose.translation};
  return render::render(tm, ro);
}

}  // namespace adm::video
