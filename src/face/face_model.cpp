#include "adm/face/face_model.h"

#include <Eigen/Dense>
#include <cmath>
#include <numbers>

#include "adm/core/check.h"
#include "adm/field/mesh_field.h"

namespace adm::face {

namespace {

Vec2 mirror(const Vec2& uv) { return Vec2(1 - uv.x(), uv.y()); }
Vec3 mirror(const Vec3& p) { return Vec3(-p.x(), p.y(), p.z()); }

std::vector<Vec2> uvs(const FaceData& data, const std::vector<std::uint32_t>& ids) {
  std::vector<Vec2> out;
  for (std::uint32_t v : ids) out.push_back(data.uv[v]);
  return out;
}

// A right-side muscle and its left mirror image (u -> 1 - u, x -> -x).
void add_pair(std::vector<Muscle>& out, const std::string& name, const std::string& what, FalloffRegion region,
              double radius_cm, const Vec3& direction) {
  const FalloffOptions metric{kCmPerUV, {}};
  FalloffRegion left = region;
  for (Vec2& p : left.points) p = mirror(p);
  out.push_back({name + "_right", what + " (the subject's right, -x)",
                 std::make_shared<FalloffField>(std::move(region), radius_cm, direction, metric)});
  out.push_back({name + "_left", what + " (the subject's left, +x)",
                 std::make_shared<FalloffField>(std::move(left), radius_cm, mirror(direction), metric)});
}

}  // namespace

FaceMuscles face_muscles(const FaceData& data, const FaceModelOptions& options) {
  ADM_CHECK(std::isfinite(options.jaw_max_degrees) && options.jaw_max_degrees > 0 && options.jaw_max_degrees < 90,
            "face model: jaw_max_degrees ", options.jaw_max_degrees, " must be in (0, 90)");
  const auto& p = data.identity("canonical").positions;
  FaceMuscles m;
  // Frontalis: lifts the brow (up, slightly forward), weight 1 along the brow's top arc.
  add_pair(m.muscles, "brow_raise", "frontalis: raises the brow",
           {FalloffRegion::Kind::kPolyline, uvs(data, {70, 63, 105, 66, 107})}, 1.8,
           0.8 * Vec3(0, 1, 0.15).normalized());
  // Zygomatic major: pulls the lip corner toward the temple (up and out).
  add_pair(m.muscles, "smile", "zygomatic major: pulls the lip corner toward the temple",
           {FalloffRegion::Kind::kPoints, {data.uv[61]}}, 3.5, 1.0 * (p[21] - p[61]).normalized());
  // Risorius: pulls the lip corner toward the ear (outward, slightly back).
  add_pair(m.muscles, "stretch", "risorius: pulls the lip corner toward the ear",
           {FalloffRegion::Kind::kPoints, {data.uv[61]}}, 3.0, 0.8 * Vec3(-1, 0.05, -0.35).normalized());

  // The jaw: weight 1 on the chin and the lower lip (inside the polygon from the lower inner
  // lip down to the chin arc of the silhouette), falling to 0 over 2 cm toward the cheeks; a
  // wall along the slit of the closed mouth keeps the upper lip out of reach except around
  // the lip corners.
  // The polygon keeps about 0.7 cm from the lip corners, so the corners follow the jaw by
  // about three quarters and the upper lip beside them less and less. Both it and the wall
  // are built from the subject's right half and its mirror image, so the weight is exactly
  // symmetric (the data is, to about 1e-3).
  const auto& lower = data.region("lipsLowerInner");
  const auto& upper = data.region("lipsUpperInner");
  ADM_CHECK(lower.size() == 11 && upper.size() == 11, "face data: the inner lip rings must have 11 vertices");
  // From the lower lip's middle (14), along the right half, down to the chin (152).
  const std::vector<Vec2> half = uvs(data, {lower[5], lower[4], lower[3], 181, 150, 149, 176, 148, 152});
  const auto symmetric = [](std::vector<Vec2> right) {
    right.front().x() = 0.5;
    right.back().x() = 0.5;
    std::vector<Vec2> out = right;
    for (auto it = right.rbegin() + 1; it + 1 != right.rend(); ++it) out.push_back(mirror(*it));
    return out;
  };
  const std::vector<Vec2> polygon = symmetric(half);
  // The wall: the slit's midline, from the right corner to the left one.
  std::vector<Vec2> wall;
  for (std::size_t i = 0; i <= 5; ++i) wall.push_back((data.uv[lower[i]] + data.uv[upper[i]]) / 2);
  wall.back().x() = 0.5;
  for (std::size_t i = 5; i-- > 0;) wall.push_back(mirror(wall[i]));
  const double max_radians = options.jaw_max_degrees * std::numbers::pi / 180;
  m.jaw_weight = std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPolygon, polygon}, 2.0,
                                                Vec3(max_radians, 0, 0), FalloffOptions{kCmPerUV, {wall}});
  // The hinge line sits further back than the anatomical joints (x = +-7.5, y = -1, z = -2):
  // a wide opening also slides the condyles forward, which a pure rotation about the joints
  // misses (it would send the chin mostly backward); this axis gives the net motion, mostly
  // down.
  m.jaw_centre = Vec3(0, -1, -5);
  m.jaw_axis = Vec3(1, 0, 0);      // a positive angle moves the chin down and back
  m.jaw_max_radians = max_radians;
  return m;
}

std::shared_ptr<const GridField> rest_field(const FaceData& data, const std::vector<Vec3>& positions, int size) {
  ADM_CHECK(positions.size() == data.uv.size(), "face rest field: ", positions.size(), " positions for ",
            data.uv.size(), " vertices");
  const MeshUVField field(data.uv, data.open_triangles, positions, {MeshFieldOptions::Outside::kNearest, 0.03});
  return GridField::bake(field, size, size, Interpolation::kBicubic);
}

Model::NodeId add_muscles(Model& model, Model::NodeId input, const FaceMuscles& muscles) {
  Model::NodeId n = input;
  for (const Muscle& m : muscles.muscles) {
    const std::size_t k = model.add_parameter({m.parameter, 0, 0, 1, m.description});
    n = model.add_vector(n, k, m.field);
  }
  const std::size_t jaw = model.add_parameter(
      {"jaw_open", 0, 0, 1,
       detail::concat("opens the jaw: rotates the chin and the lower lip about the hinge axis, up to ",
                      muscles.jaw_max_radians * 180 / std::numbers::pi, " degrees")});
  return model.add_weighted_rotation(n, jaw, muscles.jaw_weight, muscles.jaw_centre, muscles.jaw_axis);
}

std::vector<std::string> muscle_parameters(const FaceMuscles& muscles) {
  std::vector<std::string> out;
  for (const Muscle& m : muscles.muscles) out.push_back(m.parameter);
  out.push_back("jaw_open");
  return out;
}

const FaceVariant& FaceModels::variant(const std::string& name) const {
  for (const FaceVariant& v : variants)
    if (v.name == name) return v;
  detail::throw_invalid_input(detail::concat("face model: no variant named '", name,
                                             "' (canonical, astronaut, hopper, pca)"));
}

FaceModels build_face_models(const FaceData& data, const FaceModelOptions& options) {
  ADM_CHECK(options.geometry_image >= 16 && options.geometry_image <= 4096, "face model: geometry image side ",
            options.geometry_image, " outside 16..4096");
  FaceModels out;
  out.muscles = face_muscles(data, options);
  std::vector<std::shared_ptr<const GridField>> rests;
  for (const Identity& id : data.identities) {
    rests.push_back(rest_field(data, id.positions, options.geometry_image));
    auto model = std::make_shared<Model>();
    add_muscles(*model, model->add_constant(rests.back()), out.muscles);
    out.variants.push_back({id.name, id.description, std::move(model), id.texture, rests.back()});
  }

  out.pca = grid_pca(rests, 2);
  auto pca_model = std::make_shared<Model>();
  add_muscles(*pca_model, add_pca(*pca_model, out.pca, {"pca_", 2}), out.muscles);
  // Each person's coefficients: the least-squares fit of its samples by the components (exact
  // here: 3 people, mean + 2 components span them).
  const auto& mask = out.pca.mean->mask();
  const std::size_t n = out.pca.mean->samples().size();
  for (const auto& rest : rests) {
    Eigen::Matrix2d ctc = Eigen::Matrix2d::Zero();
    Eigen::Vector2d ctd = Eigen::Vector2d::Zero();
    for (std::size_t s = 0; s < n; ++s) {
      if (!mask.empty() && !mask[s]) continue;
      const Vec3 d = rest->samples()[s] - out.pca.mean->samples()[s];
      const Vec3& c0 = out.pca.components[0]->samples()[s];
      const Vec3& c1 = out.pca.components[1]->samples()[s];
      ctc(0, 0) += c0.dot(c0);
      ctc(0, 1) += c0.dot(c1);
      ctc(1, 1) += c1.dot(c1);
      ctd += Eigen::Vector2d(c0.dot(d), c1.dot(d));
    }
    ctc(1, 0) = ctc(0, 1);
    const Eigen::Vector2d c = ctc.ldlt().solve(ctd);
    out.coefficients.push_back({c[0], c[1]});
  }
  out.variants.push_back({"pca", "the PCA face over the three people: mean + 2 components (pca_0, pca_1)",
                          std::move(pca_model), data.identity("hopper").texture, out.pca.mean});
  return out;
}

}  // namespace adm::face
