// adm fit (IMAGE | --landmarks FILE) [--model canonical|astronaut|hopper|pca|MODEL.json]
//         [--free pose,camera,expression,identity] [--focal PX] [--loss huber|cauchy|none]
//         [--solver auto|ceres|dense]
//         --out DIR [--json]
// Fits the face model to a photo's landmarks (adm::vision, docs/vision.md) and writes, in DIR:
//   fit.json        the fit (adm-fit v1: parameters, pose, camera, standard deviations,
//                   residuals, solver), see include/adm/vision/fit_io.h
//   landmarks.json  the detected landmarks (when fitting an image)
//   overlay.png     the photo with the landmarks (blue), the fitted model's projected wireframe
//                   (green) and a line from each landmark to its fitted point (red)
//   mesh.obj        the model adaptively refined (contour error) at the fitted parameters,
//                   posed as in the photo: camera coordinates in cm (x right, y up, the camera
//                   at the origin looking down -z), with the model's (u,v)
//   face.glb        the same mesh as glTF 2.0, as shown (its eyes closed, its mouth's dark cavity:
//                   face_surface.h), with the person's texture when the model has one
// With --new-person NAME, the photo also becomes a new individual (retargeting from one photo):
//   NAME.json, NAME.field*.exr   a face model: the person's rest field, made from the detected 3D
//                   landmarks with the fitted expression taken out, followed by the face's muscles
//   NAME.png        the photo unwrapped into the canonical (u,v) (512 x 512, black off the face)
//   NAME.base.obj   the face's base mesh in (u,v), which NAME.json names as its "base" (so
//                   adm refine and adm serve need no --base)
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>

#include "adm/adapt/criteria.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/core/check.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"
#include "adm/face/face_surface.h"
#include "adm/io/atomic_file.h"
#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/render/image.h"
#include "adm/render/render.h"
#include "adm/vision/detector.h"
#include "adm/vision/fit.h"
#include "adm/vision/fit_io.h"
#include "commands.h"
#include "vision_common.h"

namespace adm::cli {

namespace {

struct Options {
  std::string image, landmarks, model = "pca", free = "pose,camera,expression,identity", loss = "huber", solver = "auto", out;
  std::string new_person;
  double focal = 0;
  bool json = false;
};

// ---- the parts -------------------------------------------------------------------------------

vision::FitOptions fit_options(const Options& o) {
  vision::FitOptions f;
  try {
    vision::set_free_groups(f, o.free);
  } catch (const InvalidInput& e) {
    throw InvalidInput(detail::concat("--free: ", e.what()));
  }
  ADM_CHECK(f.free_pose, "--free must include pose: a photo's pose is unknown");
  if (o.focal != 0) {
    ADM_CHECK(std::isfinite(o.focal) && o.focal > 0, "--focal ", o.focal, " must be a positive number of pixels");
    f.focal = o.focal;
  }
  if (o.loss == "huber")
    f.loss = vision::RobustLoss::kHuber;
  else if (o.loss == "cauchy")
    f.loss = vision::RobustLoss::kCauchy;
  else if (o.loss == "none")
    f.loss = vision::RobustLoss::kNone;
  else
    throw InvalidInput(detail::concat("--loss ", o.loss, ": expected huber, cauchy or none"));
  if (o.solver == "auto")
    f.solver = vision::FitSolver::kAuto;
  else if (o.solver == "ceres")
    f.solver = vision::FitSolver::kCeres;
  else if (o.solver == "dense")
    f.solver = vision::FitSolver::kDense;
  else
    throw InvalidInput(detail::concat("--solver ", o.solver, ": expected auto, ceres or dense"));
  return f;
}

// ---- a new person from the photo -------------------------------------------------------------

// The detected landmarks in the model's frame: each landmark's ray through its pixel, at the
// depth the detector gives it (its relative z through the fitted depth scale and offset), or
// the fitted model's depth where the fit did not use depth; then back through the fitted pose.
std::vector<Vec3> detected_points(const vision::Landmarks& l, const vision::FitResult& r) {
  std::vector<Vec3> out(l.points.size());
  const bool depth = r.depth_scale > 0;
  for (std::size_t i = 0; i < l.points.size(); ++i) {
    const vision::Landmark& m = l.points[i];
    const double fitted_d = -r.fitted_3d[i].z();
    double d = fitted_d;
    if (m.present && m.has_z && depth) d = (m.position.z() - r.depth_offset) / r.depth_scale;
    if (!(d > 0.1 * fitted_d)) d = fitted_d;  // a depth behind or at the camera: the model's
    const Vec2 x = m.present ? Vec2(m.position.head<2>()) : r.fitted[i];
    const Vec3 X((x.x() - r.camera.cx) * d / r.camera.focal, -(x.y() - r.camera.cy) * d / r.camera.focal, -d);
    out[i] = r.pose.rotation.transpose() * (X - r.pose.translation) / r.scale;
  }
  return out;
}

void write_new_person(const std::string& name, const std::filesystem::path& out, const face::FaceData& data,
                      const vision::LandmarkModel& lm, const vision::Landmarks& landmarks, const vision::FitResult& r,
                      const render::Image& photo) {
  ADM_CHECK(!name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
              return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
            }), "--new-person ", name, ": use letters, digits, '_' and '-' only");
  // Neutral: the detected points less the fitted expression's displacement at each landmark.
  const Model& fitted = lm.model();
  std::vector<double> neutral_q = r.q;
  const std::vector<double> defaults = fitted.defaults();
  for (std::size_t k : lm.expression_parameters()) neutral_q[k] = defaults[k];
  std::vector<Vec3> rest = detected_points(landmarks, r);
  for (std::size_t i = 0; i < rest.size(); ++i)
    rest[i] -= fitted.eval(r.q, lm.uv()[i]) - fitted.eval(neutral_q, lm.uv()[i]);

  auto model = std::make_shared<Model>();
  face::add_muscles(*model, model->add_constant(face::rest_field(data, rest)), face::face_muscles(data));

  // The texture: each texel's point of the new face at the photo's expression and pose, seen by
  // the fitted camera; bilinear in the photo. Inside the eyes and the mouth (holes of the model,
  // where its rest field only repeats the rims) the photo's own eyes and lips: the texel's
  // barycentric coordinates in the triangle of the closed mesh that covers it, applied to the
  // detected landmarks. Texels off the face (the rest field is masked there) and points that
  // project outside the photo stay black, as in the shipped textures.
  std::vector<std::array<std::uint32_t, 3>> holes;
  {
    const auto key = [](std::array<std::uint32_t, 3> t) {
      std::sort(t.begin(), t.end());
      return t;
    };
    std::vector<std::array<std::uint32_t, 3>> open;
    for (const auto& t : data.open_triangles) open.push_back(key(t));
    std::sort(open.begin(), open.end());
    for (const auto& t : data.triangles)
      if (!std::binary_search(open.begin(), open.end(), key(t))) holes.push_back(t);
  }
  const auto landmark_pixel = [&](std::uint32_t i) {
    return landmarks.points[i].present ? Vec2(landmarks.points[i].position.head<2>()) : r.fitted[i];
  };
  // The photo pixel of a texel inside a hole, if it is in one.
  const auto hole_pixel = [&](const Vec2& uv) -> std::optional<Vec2> {
    for (const auto& t : holes) {
      const Vec2 &a = data.uv[t[0]], &b = data.uv[t[1]], &c = data.uv[t[2]];
      const double det = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
      if (det == 0) continue;
      const double l1 = ((uv - a).x() * (c - a).y() - (uv - a).y() * (c - a).x()) / det;
      const double l2 = ((b - a).x() * (uv - a).y() - (b - a).y() * (uv - a).x()) / det;
      if (l1 < 0 || l2 < 0 || l1 + l2 > 1) continue;
      return (1 - l1 - l2) * landmark_pixel(t[0]) + l1 * landmark_pixel(t[1]) + l2 * landmark_pixel(t[2]);
    }
    return std::nullopt;
  };
  constexpr int kSide = 512;
  std::vector<double> q = model->defaults();
  for (std::size_t k = 0; k < q.size(); ++k) {
    const std::string& pname = model->parameters()[k].name;
    for (std::size_t j = 0; j < r.names.size(); ++j)
      if (r.names[j] == pname) q[k] = r.q[j];
  }
  render::Image tex;
  tex.width = tex.height = kSide;
  tex.rgba.assign(4 * kSide * kSide, 0);
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x) {
      std::uint8_t* t = tex.rgba.data() + 4 * (static_cast<std::size_t>(y) * kSide + static_cast<std::size_t>(x));
      t[3] = 255;
      const Vec2 uv((x + 0.5) / kSide, 1 - (y + 0.5) / kSide);
      Vec2 px;
      if (const auto h = hole_pixel(uv)) {
        px = *h;
      } else {
        Vec3 p;
        try {
          p = model->eval(q, uv);
        } catch (const InvalidInput&) {  // off the face
          continue;
        }
        const Vec3 X = r.scale * (r.pose.rotation * p) + r.pose.translation;
        if (!(X.z() < 0)) continue;
        px = vision::project(r.camera, X);
      }
      px -= Vec2(0.5, 0.5);  // to pixel-centre coordinates
      const int x0 = static_cast<int>(std::floor(px.x())), y0 = static_cast<int>(std::floor(px.y()));
      if (x0 < 0 || y0 < 0 || x0 + 1 >= photo.width || y0 + 1 >= photo.height) continue;
      const double fx = px.x() - x0, fy = px.y() - y0;
      for (int c = 0; c < 3; ++c) {
        const auto at = [&](int xx, int yy) { return double(photo.pixel(xx, yy)[static_cast<std::size_t>(c)]); };
        const double v = (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
                         fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
        t[c] = static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 255.0)));
      }
    }

  // The base first and the model last, so a model on disk always finds the base it names.
  model->set_base(out / (name + ".base.obj"));
  io::write_mesh(face::face_base_mesh(data).rbmt, model->base());
  render::write_png(out / (name + ".png"), tex);
  io::save_model(*model, out / (name + ".json"));
}

int run(const Options& o) {
  ADM_CHECK(o.image.empty() != o.landmarks.empty(), "give an IMAGE or --landmarks FILE (one of them)");
  const vision::FitOptions options = fit_options(o);
  const face::FaceData data = face::load_face_data(face_data_dir());
  const LoadedModel loaded = load_fit_model(o.model, data);
  const vision::LandmarkModel lm(loaded.model, data);

  vision::Landmarks landmarks;
  std::optional<render::Image> photo;
  if (!o.image.empty()) {
    photo = render::read_image(o.image);
    vision::Detector detector;
    const vision::Detection d =
        detector.detect({photo->width, photo->height, photo->rgba}, std::filesystem::path(o.image).filename().string());
    landmarks = d.landmarks;
    landmarks.image_file = std::filesystem::absolute(o.image).string();
    if (d.faces > 1)
      std::cerr << "adm fit: " << d.faces << " faces found in " << o.image << "; fitting the largest\n";
  } else {
    try {
      landmarks = vision::read_landmarks(o.landmarks);
    } catch (const IOError& e) {
      throw InvalidInput(e.what());
    }
    if (!landmarks.image_file.empty()) {  // the photo, relative to the landmarks file
      std::filesystem::path p = landmarks.image_file;
      if (p.is_relative()) p = std::filesystem::path(o.landmarks).parent_path() / p;
      std::error_code ec;
      if (std::filesystem::is_regular_file(p, ec)) photo = render::read_image(p);
    }
  }
  if (landmarks.units == vision::LandmarkUnits::kPixels && photo &&
      (photo->width != landmarks.image_width || photo->height != landmarks.image_height))
    throw InvalidInput(detail::concat("the landmarks are for a ", landmarks.image_width, " x ", landmarks.image_height,
                                      " image, the photo is ", photo->width, " x ", photo->height));

  if (!o.new_person.empty()) {
    ADM_CHECK(landmarks.units == vision::LandmarkUnits::kPixels && photo.has_value(),
              "--new-person needs the photo (an IMAGE, or a landmarks file whose image.file names it)");
  }
  const vision::FitResult r = vision::fit(lm, landmarks, options);

  // The model refined at the fitted parameters (contour error), posed as in the photo.
  face::BaseMesh base = face::face_base_mesh(data);
  AdaptOptions adapt;
  adapt.max_level = Level(6);
  AdaptiveModel am(loaded.model, std::move(base.rbmt), contour_criterion({1e-3, 0, 0.1, 2}), adapt, r.q);
  am.adapt();
  Mesh posed = am.mesh();
  for (Vertex v : posed.vertices()) posed.point(v) = r.scale * (r.pose.rotation * posed.point(v)) + r.pose.translation;

  const std::filesystem::path out = o.out;
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw IOError(detail::concat(out.string(), ": cannot create the directory: ", ec.message()));
  const std::string json = vision::format_fit(r);
  io::write_atomically(out / "fit.json", [&](std::ostream& os) { os << json; });
  if (!o.image.empty()) vision::write_landmarks(out / "landmarks.json", landmarks);
  if (landmarks.units == vision::LandmarkUnits::kPixels) {
    render::Image canvas;
    if (photo) {
      canvas = *photo;
    } else {  // no photo: a white canvas of the image's size
      canvas.width = landmarks.image_width;
      canvas.height = landmarks.image_height;
      canvas.rgba.assign(4 * static_cast<std::size_t>(canvas.width) * static_cast<std::size_t>(canvas.height), 255);
    }
    render::write_png(out / "overlay.png", overlay(std::move(canvas), landmarks, r, posed));
  }
  io::write_mesh(posed, out / "mesh.obj");
  if (!o.new_person.empty()) write_new_person(o.new_person, out, data, lm, landmarks, r, *photo);
  {
    // The face as shown (face_surface.h: the eyes closed, the mouth's dark cavity), made in the
    // model's frame, where the cavity goes back along -z, then posed as in the photo.
    const face::FaceSurface shown = face::face_surface(am.mesh(), face::face_openings(data));
    io::GltfMesh g;
    g.name = "adm fit";
    for (std::size_t k = 0; k < shown.positions.size(); ++k) {
      g.positions.push_back((r.scale * (r.pose.rotation * shown.positions[k]) + r.pose.translation).cast<float>());
      g.uv.push_back(shown.uv[k].cast<float>());
      g.colors.push_back(shown.colours[k].cast<float>());
    }
    g.triangles = shown.triangles;
    render::TriangleMesh tm;
    tm.positions = g.positions;
    tm.triangles = g.triangles;
    g.normals = render::vertex_normals(tm);
    if (!loaded.texture.empty()) {
      std::ifstream in(loaded.texture, std::ios::binary);
      g.texture_png.assign(std::istreambuf_iterator<char>(in), {});
    }
    io::write_gltf(out / "face.glb", g);
  }

  if (o.json) {
    std::cout << json;
  } else {
    std::printf("fit: %zu landmarks, RMS %.3f px, NME %.2f %% of the inter-ocular distance (%.1f px)\n", r.n_used,
                r.rms, 100 * r.nme, r.iod);
    std::printf("pose: yaw %.1f°, pitch %.1f°, roll %.1f°; focal %.1f px (%s)\n", r.angles.yaw, r.angles.pitch,
                r.angles.roll, r.camera.focal, r.focal_free ? "estimated" : "given");
    for (std::size_t k = 0; k < r.names.size(); ++k)
      std::printf("  %-18s %7.3f ± %.3f\n", r.names[k].c_str(), r.q[k], r.q_std[k]);
    std::printf("%d iterations, %.1f ms, %s\nwrote %s/{fit.json,overlay.png,mesh.obj,face.glb}\n", r.iterations,
                1e3 * r.seconds, r.converged ? "converged" : r.termination.c_str(), out.string().c_str());
  }
  return r.converged ? kSuccess : kRuntimeFailure;
}

}  // namespace

Command add_fit(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("fit", "fit the face model to a photo's landmarks (pose, camera, expression, identity)");
  sub->footer(
      "Examples:\n"
      "  adm fit data/face/photos/grace_hopper.jpg --out fit-hopper\n"
      "  adm fit --landmarks photo.landmarks.json --model canonical --free pose,expression --out fit\n"
      "  adm fit photo.jpg --new-person ada --out ada   then: adm serve --person ada/ada.json\n"
      "Writes fit.json, overlay.png, mesh.obj and face.glb in --out. Exit 1 if the solver did not converge.");
  auto* image = sub->add_option("image", o->image, "a PNG or JPEG photo (landmarks by adm detect's detector)");
  auto* lmk = sub->add_option("--landmarks", o->landmarks, "an adm-landmarks v1 file instead of a photo");
  image->excludes(lmk);
  sub->add_option("--model", o->model, "canonical, astronaut, hopper, pca (default) or a model file (.json)");
  sub->add_option("--free", o->free, "the groups estimated, comma-separated (default: all)");
  sub->add_option("--focal", o->focal, "a known focal length in pixels (default: estimated)");
  sub->add_option("--loss", o->loss, "robust loss: huber (default), cauchy or none");
  sub->add_option("--solver", o->solver,
                  "ceres (Ceres Solver), dense (adm's dense Levenberg-Marquardt) or auto (default: ceres)");
  sub->add_option("--out", o->out, "output directory")->required();
  sub->add_option("--new-person", o->new_person,
                  "also make the photo a new individual NAME: NAME.json (the face model), NAME.png, NAME.base.obj");
  sub->add_flag("--json", o->json, "print fit.json on stdout");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
