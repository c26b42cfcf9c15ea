// adm-view-study: how many triangles the view-dependent criterion saves (issue 17).
//
// For a camera and a screen-space error tau (pixels), on Grace Hopper's face at rest:
//   view     the view criterion at tau (view_criterion.h), adapted from the base;
//   contour  the view-independent contour criterion with a maximum error eps (a fraction of
//            the diagonal, no average bound), eps the largest for which the mesh, seen from the
//            same camera, has every visible face within tau pixels: found by halving eps
//            from 0.064 until the mesh passes, then 6 bisection steps on log eps (to within
//            2^(1/64), 1 %; the mesh's face count falls as eps grows).
// "Visible" and "within tau" are the same measure for both meshes: view_triangle_error()
// (the surface sampled at the rule's 31 points per face, projected), over the faces that are
// neither outside the frustum nor back-facing, faces at the maximum level excepted (neither
// criterion may refine them). Both meshes are checked; the view mesh passes by the criterion's
// guarantee (within kFloatPixels). The cameras:
//   eye    the right eye (MediaPipe 33 and 133) at 12 cm, frontal, 1280 x 720, 30 degrees;
//   face   the whole face at 50 cm, frontal;
//   turned the whole face at 50 cm, turned 40 degrees.
// Prints a table, and with --json the same as JSON; --pictures DIR renders the view meshes at
// tau = 1 through their camera and from the side (docs/adapt.md's pictures). --quick: tau 4 px, the eye only, 2
// bisection steps (the CI smoke test: the programme runs and the view mesh passes its check).
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "adm/adapt/criteria.h"
#include "adm/adapt/view_criterion.h"
#include "adm/render/image.h"
#include "adm/render/render.h"
#include "view_common.h"

namespace {

using namespace adm;

// The view criterion ranks from the float samples of a SampledModel (about 1e-7 of the face's
// 25 cm: 3e-4 px at the eye camera's 12 cm), the check evaluates in double.
constexpr double kFloatPixels = 1e-3;

struct Check {
  std::size_t faces = 0, visible = 0;
  double worst = 0;  ///< the largest projected error of a visible face below the maximum level, px
};

Check check(const AdaptiveModel& am, const ViewCamera& camera, const ViewOptions& options, Level max_level) {
  Check c;
  const Mesh& m = am.mesh();
  const Hierarchy& h = am.hierarchy();
  c.faces = m.n_faces();
  for (Face f : m.faces()) {
    const auto v = m.vertices(f);
    const ViewError e = view_triangle_error(am.surface(), camera, {h.uv(v[0]), h.uv(v[1]), h.uv(v[2])},
                                            {m.point(v[0]), m.point(v[1]), m.point(v[2])}, options);
    if (e.outside || e.back_facing) continue;
    ++c.visible;
    if (h.level(f) < max_level) c.worst = std::max(c.worst, e.pixels);
  }
  return c;
}

AdaptOptions limits(Level max_level) {
  AdaptOptions o;
  o.max_level = max_level;
  o.max_faces = 4'000'000;
  return o;
}

struct Row {
  std::string name;
  double tau = 0;
  Check view, contour;
  double eps = 0;
};

render::TriangleMesh triangles(const AdaptiveModel& am) {
  render::TriangleMesh t;
  const Mesh& m = am.mesh();
  std::vector<std::uint32_t> index(m.vertices_size(), 0);
  for (Vertex v : m.vertices()) {
    index[v.idx()] = static_cast<std::uint32_t>(t.positions.size());
    t.positions.push_back(m.point(v).cast<float>());
    t.uv.push_back(am.hierarchy().uv(v).cast<float>());
  }
  for (Face f : m.faces()) {
    const auto v = m.vertices(f);
    t.triangles.push_back({index[v[0].idx()], index[v[1].idx()], index[v[2].idx()]});
  }
  return t;
}

/// The view mesh through the camera (textured, its edges drawn) and from the side (shaded,
/// orthographic, turned `side_yaw` degrees), at half the camera's size: DIR/view-NAME-camera.png
/// and DIR/view-NAME-side.png.
void pictures(const std::string& dir, const std::string& name, const AdaptiveModel& am, const ViewCamera& camera,
              float side_yaw) {
  static const render::Image texture = render::read_png(std::filesystem::path(ADM_DATA_DIR) / "face" / "texture_hopper.png");
  const render::TriangleMesh t = triangles(am);
  render::RenderOptions o;
  o.width = camera.width / 2;
  o.height = camera.height / 2;
  o.supersample = 3;
  o.style = render::Style::kTexturedWireframe;
  o.texture = &texture;
  o.line_width = 0.6f;
  o.wire = {0.05f, 0.1f, 0.35f, 1};
  o.camera = render::PinholeCamera{camera.focal / 2, camera.cx / 2, camera.cy / 2, camera.rotation, camera.translation};
  render::write_png(std::filesystem::path(dir) / ("view-" + name + "-camera.png"), render::render(t, o));
  o.camera.reset();
  o.style = render::Style::kShadedWireframe;
  o.view = render::View{side_yaw, 10};
  o.width = o.height = 480;
  render::write_png(std::filesystem::path(dir) / ("view-" + name + "-side.png"), render::render(t, o));
}

std::string g_pictures;  // --pictures DIR

Row study(const std::string& name, const ViewCamera& camera, double tau, int steps, Level max_level,
          float side_yaw = 70) {
  const bench::ViewFace& face = bench::view_face();
  ViewOptions vo;
  vo.pixels = tau;
  Row row{name, tau, {}, {}, 0};
  {
    AdaptiveModel am(face.model, face.base, view_criterion(camera, vo), limits(max_level));
    am.adapt();
    row.view = check(am, camera, vo, max_level);
    if (!g_pictures.empty() && tau == 1.0) pictures(g_pictures, name, am, camera, side_yaw);
  }
  auto contour = [&](double eps) {
    ContourOptions co;
    co.avg_error = 0;
    co.max_error = eps;
    AdaptiveModel am(face.model, face.base, contour_criterion(co), limits(max_level));
    am.adapt();
    return check(am, camera, vo, max_level);
  };
  // From a coarse eps down by halves until the mesh passes (the cheap meshes first), then
  // bisection on log eps between the last failing and the first passing one.
  double hi = 6.4e-2, lo = hi;
  Check at_lo;
  while (true) {
    at_lo = contour(lo);
    if (at_lo.worst <= tau) break;
    hi = lo;
    lo /= 2;
    if (lo < 1e-7) {
      std::fprintf(stderr, "ERROR: %s: no contour mesh within tau down to eps %g\n", name.c_str(), lo);
      break;
    }
  }
  for (int k = 0; k < steps && hi > lo; ++k) {
    const double mid = std::sqrt(lo * hi);
    const Check c = contour(mid);
    if (c.worst <= tau) {
      lo = mid;
      at_lo = c;
    } else {
      hi = mid;
    }
  }
  row.contour = at_lo;
  row.eps = lo;
  return row;
}

}  // namespace

int run(int argc, char** argv) {
  bool quick = false, json = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0)
      quick = true;
    else if (std::strcmp(argv[i], "--json") == 0)
      json = true;
    else if (std::strcmp(argv[i], "--pictures") == 0 && i + 1 < argc)
      g_pictures = argv[++i];
    else {
      std::fprintf(stderr, "usage: adm-view-study [--quick] [--json] [--pictures DIR]\n");
      return 2;
    }
  }
  if (!g_pictures.empty()) std::filesystem::create_directories(g_pictures);
  const bench::ViewFace& face = bench::view_face();
  const Vec3 eye = face.model->eval(face.model->defaults(), face.eye_uv);
  const Level max_level = 16;
  std::vector<Row> rows;
  if (quick) {
    rows.push_back(study("eye", bench::camera_on(eye, 12, 0, 0), 4, 2, 12));
  } else {
    for (double tau : {1.0, 0.5}) {
      rows.push_back(study("eye", bench::camera_on(eye, 12, 0, 0), tau, 6, max_level));
      rows.push_back(study("face", bench::camera_on(face.centre, 50, 0, 0), tau, 6, max_level));
      rows.push_back(study("turned", bench::camera_on(face.centre, 50, 40, 0), tau, 6, max_level, -75));
    }
  }
  int status = 0;
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  std::printf("%-7s %6s %10s %10s %9s %10s %10s %9s %10s %7s\n", "camera", "tau px", "view F", "visible", "worst px",
              "contour F", "visible", "worst px", "eps", "ratio");
  for (const Row& r : rows) {
    const double ratio = double(r.view.faces) / double(r.contour.faces);
    std::printf("%-7s %6.2f %10zu %10zu %9.3f %10zu %10zu %9.3f %10.3g %7.3f\n", r.name.c_str(), r.tau, r.view.faces,
                r.view.visible, r.view.worst, r.contour.faces, r.contour.visible, r.contour.worst, r.eps, ratio);
    if (r.view.worst > r.tau + kFloatPixels) {
      std::fprintf(stderr, "ERROR: %s: a visible face of the view mesh is %.6f px off (tau %.3f)\n", r.name.c_str(),
                   r.view.worst, r.tau);
      status = 1;
    }
    out.push_back({{"camera", r.name},
                   {"tau_px", r.tau},
                   {"view", {{"faces", r.view.faces}, {"visible", r.view.visible}, {"worst_px", r.view.worst}}},
                   {"contour",
                    {{"faces", r.contour.faces}, {"visible", r.contour.visible}, {"worst_px", r.contour.worst},
                     {"max_error", r.eps}}},
                   {"ratio", ratio}});
  }
  if (json) std::printf("%s\n", out.dump(2).c_str());
  return status;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "adm-view-study: error: %s\n", e.what());
    return 2;
  }
}
