// adm refine IN.(obj|ply) --uniform DEPTH --out OUT [--method M] [--stats S.json]
//   uniform 4-8 refinement of a plain mesh (converted first unless it already is RBMT as
//   listed); new vertices interpolate the parent edge's positions and (u,v).
// adm refine MODEL.json --strategy S[+S...] [thresholds] [--camera CAMERA.json] [--budget N]
//   [--param NAME=VALUE] --out OUT [--stats S.json]
//   adaptive refinement of a deformable model [GVV §5.2] over its base polyhedron in (u,v):
//   --base, else the model file's "base", else the unit square. S is uniform, normals,
//   contour, view (screen-space error through --camera) or texture (the gradient energy of
//   --texture IMG over each face's (u,v) triangle); several joined by '+' combine
//   (combined_criterion: refine what any asks for, weld what all allow); --budget N keeps
//   N faces, the highest-ranked detail (ROAM's fixed budget) instead of the thresholds.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <numbers>

#include "adm/adapt/criteria.h"
#include "adm/adapt/texture_criterion.h"
#include "adm/adapt/view_criterion.h"
#include "adm/hierarchy/adaptive_mesh.h"
#include "adm/io/model_io.h"
#include "adm/mesh/build.h"
#include "adm/render/image.h"
#include "adm/vision/camera_io.h"
#include "commands.h"
#include "progress.h"

namespace adm::cli {

namespace {

enum class Strategy { kUniform, kNormals, kContour, kView, kTexture };
const std::map<std::string, Strategy> kStrategies{{"uniform", Strategy::kUniform},
                                                  {"normals", Strategy::kNormals},
                                                  {"contour", Strategy::kContour},
                                                  {"view", Strategy::kView},
                                                  {"texture", Strategy::kTexture}};

std::string strategy_names() {
  std::string names;
  for (const auto& [name, s] : kStrategies) {
    if (!names.empty()) names += ", ";
    names += name;
  }
  return names;
}

// "contour+view" -> {kContour, kView}: each known, none twice.
std::vector<Strategy> parse_strategies(const std::string& text) {
  std::vector<Strategy> out;
  std::size_t begin = 0;
  while (true) {
    const std::size_t end = text.find('+', begin);
    std::string name = text.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    const auto it = kStrategies.find(name);
    if (it == kStrategies.end())
      throw InvalidInput(detail::concat("--strategy '", text, "': unknown strategy '", name, "' (known: ",
                                        strategy_names(), "; several joined by '+' combine)"));
    if (std::find(out.begin(), out.end(), it->second) != out.end())
      throw InvalidInput(detail::concat("--strategy '", text, "': '", name, "' is named twice"));
    out.push_back(it->second);
    if (end == std::string::npos) break;
    begin = end + 1;
  }
  return out;
}

struct RefineCmd {
  std::string in, out, stats, base;
  RbmtMethod method = RbmtMethod::kMatching;
  int uniform = -1;  // plain meshes
  // models
  std::string strategy = "contour";
  bool strategy_given = false;
  std::string camera;                   // view
  double pixels = 1, silhouette = 5.0;  // view: τ (px), δ (degrees)
  std::string texture;                  // texture
  double texture_threshold = 0.3;
  std::size_t budget = 0;
  int depth = 4, max_level = 24;
  double angle = 20, boundary_angle = -1, avg_error = 1e-3, max_error = 0, hysteresis = 0.1;
  std::size_t max_faces = 1'000'000;
  std::vector<std::string> params;
  bool json = false;
};

bool is_model(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".json" || ext == ".JSON";
}

int refine_mesh(const RefineCmd& o) {
  if (o.uniform < 0)
    throw InvalidInput(detail::concat(o.in, ": a mesh is refined uniformly: give --uniform DEPTH (adaptive "
                                      "strategies need a model, MODEL.json)"));
  if (o.strategy_given) throw InvalidInput(detail::concat(o.in, ": --strategy applies to models (MODEL.json)"));
  if (!o.camera.empty() || !o.texture.empty() || o.budget > 0)
    throw InvalidInput(detail::concat(o.in, ": --camera, --texture and --budget apply to models (MODEL.json)"));
  ProgressBar bar("adm refine", 4);
  bar.update(0, "reading " + o.in);
  Mesh mesh = load_mesh(o.in);
  bar.update(1, "RBMT form");
  RbmtOptions options;
  options.method = o.method;
  RbmtReport r;
  Hierarchy h(to_rbmt(std::move(mesh), options, &r));
  bar.update(2, "uniform refinement");
  const auto t0 = std::chrono::steady_clock::now();
  h.reserve_faces(r.faces_out << o.uniform);
  const std::size_t splits = refine_uniform(h, o.uniform);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  h.validate_hierarchy();
  bar.update(3, "writing " + o.out);
  io::write_mesh(h.mesh(), o.out);
  bar.update(4, "done");
  bar.finish();
  nlohmann::json j{{"vertices", h.mesh().n_vertices()}, {"faces", h.mesh().n_faces()}, {"max_level", h.max_level()},
                   {"splits", splits}, {"depth", o.uniform}, {"seconds", seconds},
                   {"converted", !r.already_rbmt}, {"conversion", conversion_json(r)}};
  write_stats(o.stats, j);
  if (o.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: base %zu F (%s) -> depth %d: %zu V / %zu F, %zu splits (%.3f ms) -> %s\n", o.in.c_str(),
                r.faces_out, r.already_rbmt ? "used as it is" : "converted", o.uniform, h.mesh().n_vertices(),
                h.mesh().n_faces(), splits, seconds * 1e3, o.out.c_str());
  }
  return kSuccess;
}

std::vector<double> parameters(const Model& model, const std::vector<std::string>& assignments) {
  std::vector<double> q = model.defaults();
  for (const std::string& a : assignments) {
    const std::size_t eq = a.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InvalidInput(detail::concat("--param '", a, "': expected NAME=VALUE"));
    const std::string name = a.substr(0, eq), text = a.substr(eq + 1);
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(value))
      throw InvalidInput(detail::concat("--param '", a, "': '", text, "' is not a finite number"));
    q[model.parameter(name)] = value;  // throws for an unknown name, listing none
  }
  model.check_q(q);  // ranges, naming the parameter
  return q;
}

// The texture's pyramid, its texels beyond the base's (u,v) domain left out (the black around
// a face's texture is not detail).
std::shared_ptr<const TexturePyramid> texture_pyramid(const RefineCmd& o, const Mesh& base) {
  render::Image image;
  try {
    image = render::read_image(o.texture);
  } catch (const IOError& e) {
    throw InvalidInput(e.what());  // a missing texture is the user's input
  }
  const std::vector<std::uint8_t> inside = texture_domain_mask(base, image.width, image.height);
  return std::make_shared<const TexturePyramid>(TexturePyramid::from_rgba(image.rgba, image.width, image.height, inside));
}

std::unique_ptr<Criterion> make_criterion(const RefineCmd& o, Strategy strategy, const Mesh& base) {
  switch (strategy) {
    case Strategy::kUniform: return uniform_criterion(o.depth);
    case Strategy::kNormals: {
      NormalsOptions n;
      n.ridge_angle = o.angle * std::numbers::pi / 180;
      n.boundary_angle = (o.boundary_angle < 0 ? o.angle : o.boundary_angle) * std::numbers::pi / 180;
      n.hysteresis = o.hysteresis;
      return normals_criterion(n);
    }
    case Strategy::kContour: {
      ContourOptions c;
      c.avg_error = o.avg_error;
      c.max_error = o.max_error;
      c.hysteresis = o.hysteresis;
      return contour_criterion(c);
    }
    case Strategy::kView: {
      if (o.camera.empty())
        throw InvalidInput(detail::concat("--strategy ", o.strategy, ": the view criterion needs a camera: --camera "
                                          "CAMERA.json (an adm-camera file, or the fit.json adm fit writes)"));
      ViewOptions v;
      v.pixels = o.pixels;
      v.silhouette_margin = o.silhouette * std::numbers::pi / 180;
      v.hysteresis = o.hysteresis;
      ViewCamera camera;
      try {
        camera = vision::read_camera(o.camera);
      } catch (const IOError& e) {
        throw InvalidInput(e.what());  // a missing camera file is the user's input
      }
      return view_criterion(camera, v);
    }
    case Strategy::kTexture: {
      if (o.texture.empty())
        throw InvalidInput(detail::concat("--strategy ", o.strategy, ": the texture criterion needs an image: --texture "
                                          "IMG (PNG or JPEG, mapped on the model's (u,v))"));
      TextureOptions t;
      t.threshold = o.texture_threshold;
      t.hysteresis = o.hysteresis;
      return texture_criterion(texture_pyramid(o, base), t);
    }
  }
  throw InvalidInput("unknown strategy");
}

std::unique_ptr<Criterion> make_criterion(const RefineCmd& o, const Mesh& base) {
  const std::vector<Strategy> strategies = parse_strategies(o.strategy);
  const auto has = [&](Strategy s) { return std::find(strategies.begin(), strategies.end(), s) != strategies.end(); };
  if (!o.camera.empty() && !has(Strategy::kView))
    throw InvalidInput(detail::concat("--camera applies to the view strategy (--strategy view, or e.g. contour+view); "
                                      "--strategy is ", o.strategy));
  if (!o.texture.empty() && !has(Strategy::kTexture))
    throw InvalidInput(detail::concat("--texture applies to the texture strategy (--strategy texture, or e.g. "
                                      "contour+texture); --strategy is ", o.strategy));
  if (strategies.size() == 1) return make_criterion(o, strategies.front(), base);
  std::vector<std::unique_ptr<Criterion>> parts;
  for (Strategy s : strategies) parts.push_back(make_criterion(o, s, base));
  return combined_criterion(std::move(parts));
}

int refine_model(const RefineCmd& o) {
  if (o.uniform >= 0) throw InvalidInput(detail::concat(o.in, ": for a model use --strategy uniform --depth N"));
  ProgressBar bar("adm refine", 4);
  bar.update(0, "reading " + o.in);
  std::shared_ptr<const Model> model;
  try {
    model = std::make_shared<const Model>(io::load_model(o.in));
  } catch (const IOError& e) {
    throw InvalidInput(e.what());  // a missing or unreadable file is the user's input
  }
  const std::vector<double> q = parameters(*model, o.params);
  Mesh base = model_base(*model, q, o.in, o.base);
  AdaptOptions limits;
  limits.max_level = o.max_level;
  limits.max_faces = o.max_faces;
  bar.update(1, "sampling the base");
  std::unique_ptr<Criterion> criterion = make_criterion(o, base);  // before sampling: its errors are quick
  AdaptiveModel am(model, std::move(base), std::move(criterion), limits, q);
  if (o.budget > 0) {
    if (o.budget > o.max_faces)
      throw InvalidInput(detail::concat("--budget ", o.budget, " exceeds --max-faces ", o.max_faces));
    try {
      am.set_budget(o.budget);
    } catch (const InvalidInput& e) {
      throw InvalidInput(detail::concat("--budget ", o.budget, ": ", e.what()));
    }
  }
  bar.update(2, "adapting");
  const AdaptiveStats s = am.adapt();
  bar.update(3, "writing " + o.out);
  am.adaptive_mesh().validate();
  io::write_mesh(am.mesh(), o.out);
  bar.update(4, "done");
  bar.finish();
  nlohmann::json params = nlohmann::json::object();
  for (std::size_t k = 0; k < q.size(); ++k) params[model->parameters()[k].name] = q[k];
  const RbmtReport& r = am.adaptive_mesh().conversion();
  nlohmann::json j{{"vertices", am.mesh().n_vertices()},
                   {"faces", am.mesh().n_faces()},
                   {"max_level", am.hierarchy().max_level()},
                   {"field_evaluations", s.field_evaluations},
                   {"seconds", s.seconds},
                   {"stop", s.adapt.stop_reason()},
                   {"strategy", am.surface().criterion().name()},
                   {"splits", s.adapt.splits},
                   {"welds", s.adapt.welds},
                   {"base_faces", r.faces_out},
                   {"budget", o.budget},
                   {"diagonal", am.surface().diagonal()},
                   {"parameters", params},
                   {"conversion", conversion_json(r)}};
  write_stats(o.stats, j);
  if (o.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: %s, base %zu F -> %zu V / %zu F, max level %d, %zu field evaluations, %.3f ms (%s) -> %s\n",
                o.in.c_str(), am.surface().criterion().name().c_str(), r.faces_out, am.mesh().n_vertices(),
                am.mesh().n_faces(), am.hierarchy().max_level(), s.field_evaluations, s.seconds * 1e3,
                s.adapt.stop_reason().c_str(), o.out.c_str());
  }
  return kSuccess;
}

}  // namespace

Mesh unit_square_base() { return unit_square_mesh(4); }

Mesh model_base(const Model& model, std::span<const double> q, const std::string& model_file,
                const std::string& base_option) {
  Mesh base;
  std::string which;  // the base, as the messages name it
  if (!base_option.empty()) {
    base = load_mesh(base_option);
    which = detail::concat("the base '", base_option, "' (--base)");
  } else if (!model.base().empty()) {
    const std::string file = model.base().string();
    try {
      base = io::read_mesh(model.base());
    } catch (const std::exception& e) {  // IOError or InvalidInput: either way the model file's defect
      throw InvalidInput(detail::concat(model_file, ": its base polyhedron (\"base\"): ", e.what()));
    }
    which = detail::concat("its base '", file, "' (\"base\" in the model file)");
  } else {
    base = unit_square_base();
    which = "the default base (the unit square; the model file names no \"base\")";
  }
  const auto uv = base.find_attribute<Vertex, Vec2>("v:uv");
  if (!uv) throw InvalidInput(detail::concat(model_file, ": ", which, " has no (u,v) coordinates"));
  for (Vertex v : base.vertices()) {
    try {
      (void)model.eval(q, (*uv)[v]);
    } catch (const InvalidInput& e) {
      const Vec2 p = (*uv)[v];
      std::string what = detail::concat(model_file, ": the model is undefined at (u,v) = (", p.x(), ", ", p.y(),
                                        "), vertex ", v.idx(), " of ", which, ": ", e.what());
      if (base_option.empty() && model.base().empty())
        what += "; give the base polyhedron the model is made for, a mesh with (u,v): --base MESH, or "
                "\"base\": \"MESH\" in the model file";
      throw InvalidInput(what);
    }
  }
  return base;
}

Command add_refine(CLI::App& app) {
  auto o = std::make_shared<RefineCmd>();
  CLI::App* sub = app.add_subcommand("refine", "Refine a mesh uniformly, or a deformable model adaptively");
  sub->footer(
      "A mesh whose faces are listed from their subdivision edges and form blocks is used as it is;\n"
      "any other is converted first (--method). A model is refined over its base polyhedron in (u,v):\n"
      "--base, else the one its file names (\"base\"), else the unit square as 4 x 4 cells.\n"
      "Thresholds --avg-error/--max-error are fractions of the surface's bounding-box diagonal,\n"
      "angles are in degrees.\nExamples:\n"
      "  adm refine face-rbmt.obj --uniform 4 --out face-r4.obj --stats s.json\n"
      "  adm refine examples/models/bumps.json --strategy contour --avg-error 5e-4 --param bump=0.8 --out b.obj\n"
      "  adm fit photo.png --out fit && adm refine face.json --strategy contour+view --camera fit/fit.json "
      "--pixels 0.5 --out seen.obj\n"
      "  adm refine face.json --strategy contour --budget 20000 --out f20k.obj");
  sub->add_option("IN", o->in, "A mesh (.obj, .ply) or a model (.json)")->required();
  sub->add_option("--out,-o", o->out, "Output mesh, written atomically")->required();
  sub->add_option("--uniform", o->uniform, "Mesh: refine every face to this level (x2 faces per level)")
      ->check(CLI::Range(0, 16));
  sub->add_option("--method", o->method, "Conversion if needed: greedy or matching")
      ->transform(CLI::CheckedTransformer(kMethods, CLI::ignore_case))
      ->default_str("matching");
  sub->add_option("--strategy", o->strategy,
                  "Model: uniform, normals, contour, view or texture; several joined by '+' combine (e.g. contour+view)")
      ->each([o](const std::string&) { o->strategy_given = true; })
      ->default_str("contour");
  sub->add_option("--depth", o->depth, "uniform: the depth")->check(CLI::Range(0, 24))->default_val(4);
  sub->add_option("--angle", o->angle, "normals: ridge angle, degrees")->check(CLI::Range(0.001, 180.0))->default_val(20);
  sub->add_option("--boundary-angle", o->boundary_angle, "normals: boundary angle, degrees (default: --angle)")
      ->check(CLI::Range(0.001, 180.0));
  sub->add_option("--avg-error", o->avg_error, "contour: average error, fraction of the diagonal (0: off)")
      ->check(CLI::Range(0.0, 1.0))
      ->default_val(1e-3);
  sub->add_option("--max-error", o->max_error, "contour: maximum error, fraction of the diagonal (0: off)")
      ->check(CLI::Range(0.0, 1.0))
      ->default_val(0);
  sub->add_option("--hysteresis", o->hysteresis, "normals/contour/view/texture: weld margin h in [0, 1)")
      ->check(CLI::Range(0.0, 0.99))
      ->default_val(0.1);
  sub->add_option("--camera", o->camera,
                  "view: the camera, an adm-camera file or adm fit's fit.json (docs/vision.md, camera files)");
  sub->add_option("--pixels", o->pixels, "view: the largest projected error of a visible face, pixels")
      ->check(CLI::Range(1e-3, 1e3))
      ->default_val(1);
  sub->add_option("--silhouette-margin", o->silhouette, "view: the band around edge-on kept visible, degrees")
      ->check(CLI::Range(0.0, 89.0))
      ->default_val(5.0);
  sub->add_option("--texture", o->texture,
                  "texture: the image mapped on the model's (u,v) (PNG or JPEG; row 0 at v = 1), refined where it "
                  "has detail");
  sub->add_option("--texture-threshold", o->texture_threshold,
                  "texture: tau, the RMS intensity variation (0..1) a face may span")
      ->check(CLI::Range(1e-4, 10.0))
      ->default_val(0.3);
  sub->add_option("--budget", o->budget,
                  "Model: keep this many faces (N-1 or N), the criterion's highest-ranked detail, instead of its "
                  "thresholds (ROAM's fixed budget; at least the base's faces)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{50'000'000}));
  sub->add_option("--max-level", o->max_level, "No vertex above this level")->check(CLI::Range(0, int(kMaxLevel)))->default_val(24);
  sub->add_option("--max-faces", o->max_faces, "Stop before the mesh exceeds this many faces")
      ->check(CLI::Range(std::size_t{1}, std::size_t{50'000'000}))
      ->default_val(1'000'000);
  sub->add_option("--param", o->params, "Model: NAME=VALUE (repeatable; defaults from the model)");
  sub->add_option("--base", o->base, "Model: the base polyhedron, a mesh with (u,v) (default: the model's own)");
  sub->add_option("--stats", o->stats, "Write vertices, faces, max_level, ... as JSON");
  sub->add_flag("--json", o->json, "Print the statistics as JSON");
  return [o] { return is_model(o->in) ? refine_model(*o) : refine_mesh(*o); };
}

}  // namespace adm::cli
