// Writes examples/models/bumps.json (+ its grid field): a deformable sheet for trying
// `adm refine` with every strategy. The rest surface is a geometry image [GVV §3.3] — a wavy
// sheet over the unit square baked into a 65 x 65 bicubic grid field — and three
// hand-designed falloff fields [GVV §3.4] are added to it by named parameters [GVV eq. 4]:
//   bump   a round bump around (0.35, 0.6)
//   ridge  a ridge along a segment (a bent polyline's distance has a crease on the inner
//          side of each bend, which normals-based refinement would chase to max_level)
//   dent   a square dent
// Usage: make_bumps_model OUT.json
#include <cmath>
#include <iostream>
#include <numbers>

#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/io/model_io.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_bumps_model OUT.json\n";
    return 2;
  }
  using namespace adm;
  const auto sheet = analytic_field([](const Vec2& uv) {
    const double z = 0.06 * std::sin(2 * std::numbers::pi * uv.x()) * std::cos(std::numbers::pi * uv.y());
    return Vec3(uv.x(), uv.y(), z);
  });
  Model m;
  const std::size_t bump = m.add_parameter({"bump", 0.5, 0, 1, "height of the round bump"});
  const std::size_t ridge = m.add_parameter({"ridge", 0, -1, 1, "height of the ridge (negative: a groove)"});
  const std::size_t dent = m.add_parameter({"dent", 0, 0, 1, "depth of the square dent"});
  auto node = m.add_constant(GridField::bake(*sheet, 65, 65));
  node = m.add_vector(node, bump,
                      std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {{0.35, 0.6}}}, 0.22,
                                                     Vec3(0, 0, 0.25)));
  node = m.add_vector(node, ridge,
                      std::make_shared<FalloffField>(
                          FalloffRegion{FalloffRegion::Kind::kPolyline, {{0.15, 0.22}, {0.85, 0.3}}}, 0.08,
                          Vec3(0, 0, 0.08)));
  m.add_vector(node, dent,
               std::make_shared<FalloffField>(
                   FalloffRegion{FalloffRegion::Kind::kPolygon, {{0.65, 0.65}, {0.85, 0.65}, {0.85, 0.85}, {0.65, 0.85}}},
                   0.06, Vec3(0, 0, -0.1)));
  io::save_model(m, argv[1]);
  return 0;
}
