#include "vision_common.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "adm/core/check.h"
#include "adm/face/face_model.h"
#include "adm/io/model_io.h"

namespace adm::cli {

LoadedModel load_fit_model(const std::string& name, const face::FaceData& data, const std::string& option) {
  static const std::vector<std::string> variants = {"canonical", "astronaut", "hopper", "pca"};
  if (std::find(variants.begin(), variants.end(), name) != variants.end()) {
    const face::FaceModels models = face::build_face_models(data);
    const face::FaceVariant& v = models.variant(name);
    return {v.model, v.texture};
  }
  ADM_CHECK(std::filesystem::path(name).extension() == ".json", option, " ", name,
            ": expected canonical, astronaut, hopper, pca or a face model file (.json)");
  try {
    return {std::make_shared<const Model>(io::load_model(name)), {}};
  } catch (const IOError& e) {
    throw InvalidInput(e.what());
  }
}

void blend(render::Image& im, int x, int y, const std::array<std::uint8_t, 3>& c, double a) {
  if (x < 0 || y < 0 || x >= im.width || y >= im.height || a <= 0) return;
  auto* p = im.rgba.data() + 4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) +
                                  static_cast<std::size_t>(x));
  a = std::min(a, 1.0);
  for (int k = 0; k < 3; ++k)
    p[k] = static_cast<std::uint8_t>(std::lround((1 - a) * p[k] + a * c[static_cast<std::size_t>(k)]));
  p[3] = 255;
}

// By distance to the segment.
void line(render::Image& im, Vec2 a, Vec2 b, const std::array<std::uint8_t, 3>& c, double width, double alpha) {
  if (!a.allFinite() || !b.allFinite()) return;
  const double r = 0.5 * width + 1;
  const int x0 = static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)),
            x1 = static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r));
  const int y0 = static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)),
            y1 = static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r));
  if (x1 < 0 || y1 < 0 || x0 >= im.width || y0 >= im.height) return;
  const Vec2 d = b - a;
  const double dd = std::max(d.squaredNorm(), 1e-12);
  for (int y = std::max(y0, 0); y <= std::min(y1, im.height - 1); ++y)
    for (int x = std::max(x0, 0); x <= std::min(x1, im.width - 1); ++x) {
      const Vec2 p(x + 0.5, y + 0.5);
      const double t = std::clamp((p - a).dot(d) / dd, 0.0, 1.0);
      const double dist = (p - (a + t * d)).norm();
      blend(im, x, y, c, alpha * std::clamp(0.5 * width + 0.5 - dist, 0.0, 1.0));
    }
}

void dot(render::Image& im, const Vec2& p, const std::array<std::uint8_t, 3>& c, double radius) {
  line(im, p, p, c, 2 * radius);
}

void draw_wireframe(render::Image& photo, const vision::Camera& camera, const Mesh& posed, double alpha) {
  const double scale = std::max(1.0, std::min(photo.width, photo.height) / 512.0);
  // The fitted mesh's edges, projected (front-facing triangles only, so the wireframe reads).
  std::vector<Vec2> px(posed.vertices_size(), Vec2::Constant(std::nan("")));
  for (Vertex v : posed.vertices()) {
    const Vec3& X = posed.point(v);
    if (X.z() < 0) px[v.idx()] = vision::project(camera, X);
  }
  for (Face f : posed.faces()) {
    const auto t = posed.vertices(f);
    const Vec2 &a = px[t[0].idx()], &b = px[t[1].idx()], &c = px[t[2].idx()];
    if (!a.allFinite() || !b.allFinite() || !c.allFinite()) continue;
    // Image y points down: a front face (counter-clockwise seen from the camera) is clockwise here.
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (area > 0) continue;
    line(photo, a, b, {40, 220, 90}, 0.8 * scale, alpha);
    line(photo, b, c, {40, 220, 90}, 0.8 * scale, alpha);
    line(photo, c, a, {40, 220, 90}, 0.8 * scale, alpha);
  }
}

render::Image overlay(render::Image photo, const vision::Landmarks& landmarks, const vision::FitResult& r,
                      const Mesh& posed) {
  const double scale = std::max(1.0, std::min(photo.width, photo.height) / 512.0);
  draw_wireframe(photo, r.camera, posed);
  for (std::size_t i = 0; i < landmarks.points.size(); ++i) {
    if (!landmarks.points[i].present) continue;
    const Vec2 x = landmarks.points[i].position.head<2>();
    line(photo, x, r.fitted[i], {235, 40, 40}, 1.0 * scale);
    dot(photo, x, {30, 90, 255}, 1.6 * scale);
  }
  return photo;
}

}  // namespace adm::cli
