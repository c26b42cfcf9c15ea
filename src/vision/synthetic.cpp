#include "adm/vision/synthetic.h"

#include <algorithm>
#include <cmath>

#include "adm/core/check.h"

namespace adm::vision {

SyntheticCase synthesize(const LandmarkModel& lm, const SyntheticOptions& o, std::mt19937_64& rng) {
  ADM_CHECK(o.width > 0 && o.height > 0 && o.min_iod > 0 && o.max_iod >= o.min_iod && o.noise >= 0 &&
                o.outlier_fraction >= 0 && o.outlier_fraction <= 1,
            "synthesize: invalid options");
  std::uniform_real_distribution<double> U(-1, 1), U01(0, 1);
  SyntheticCase c;
  c.camera = Camera::from_fov(o.width, o.height);
  const Model& model = lm.model();
  const auto& ps = model.parameters();
  c.q = model.defaults();
  for (std::size_t k : lm.identity_parameters())
    c.q[k] = std::clamp(o.identity_sd * U(rng), ps[k].min, ps[k].max);
  if (o.random_expression)
    for (std::size_t k : lm.expression_parameters()) {
      const double a = o.expression_min + (o.expression_max - o.expression_min) * U01(rng);
      c.q[k] = ps[k].min + a * (ps[k].max - ps[k].min);
    }
  const YawPitchRoll angles{o.max_yaw * U(rng), o.max_pitch * U(rng), o.max_roll * U(rng)};
  c.pose.rotation = rotation_from_angles(angles);
  std::vector<Vec3> p(lm.size());
  for (std::size_t i = 0; i < lm.size(); ++i) p[i] = model.eval(c.q, lm.uv()[i]);
  Vec3 centre = Vec3::Zero();
  for (const Vec3& x : p) centre += x;
  centre /= static_cast<double>(p.size());
  const double iod_cm = (p[LandmarkModel::kRightEyeOuter] - p[LandmarkModel::kLeftEyeOuter]).norm();
  const double iod_px = o.min_iod + (o.max_iod - o.min_iod) * U01(rng);
  const double depth = c.camera.focal * iod_cm / iod_px;
  // The centre's pixel, within the middle half of the image.
  const Vec2 pix(c.camera.cx + 0.25 * o.width * U(rng), c.camera.cy + 0.25 * o.height * U(rng));
  const Vec3 C((pix.x() - c.camera.cx) * depth / c.camera.focal, -(pix.y() - c.camera.cy) * depth / c.camera.focal,
               -depth);
  c.pose.translation = C - c.pose.rotation * centre;
  c.points.resize(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) c.points[i] = c.pose.rotation * p[i] + c.pose.translation;
  c.landmarks = observe(c, o, rng);
  c.outlier.assign(p.size(), false);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec2 clean = project(c.camera, c.points[i]);
    c.outlier[i] = (c.landmarks.points[i].position.head<2>() - clean).norm() >= o.outlier_min &&
                   o.outlier_fraction > 0;
  }
  return c;
}

Landmarks observe(const SyntheticCase& c, const SyntheticOptions& o, std::mt19937_64& rng) {
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U01(0, 1);
  Landmarks l;
  l.image_width = o.width;
  l.image_height = o.height;
  l.image_file = "synthetic";
  l.points.resize(c.points.size());
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    Landmark& m = l.points[i];
    m.present = true;
    Vec2 x = project(c.camera, c.points[i]);
    if (o.noise > 0) x += o.noise * Vec2(N(rng), N(rng));
    if (o.outlier_fraction > 0 && U01(rng) < o.outlier_fraction) {
      const double r = o.outlier_min + (o.outlier_max - o.outlier_min) * U01(rng);
      const double a = 2 * 3.141592653589793 * U01(rng);
      x += r * Vec2(std::cos(a), std::sin(a));
    }
    m.position.head<2>() = x;
    if (o.depth) {
      // MediaPipe-style: depth relative to the face, in pixels at the face's distance.
      const double scale = c.camera.focal / -c.pose.translation.z();
      m.position.z() = scale * (-c.points[i].z() + c.pose.translation.z());
      m.has_z = true;
    }
  }
  return l;
}

}  // namespace adm::vision
