// adm demo [--out DIR]: the face case study end to end [GVV §3.4, §5.1, §6], reproducing and
// extending the paper's Figures 2 and 3 from the shipped data (data/face/):
//   report.html       Figure 2 (base, RBMT, uniform, normals, contour: counts, cold and warm
//                     times, and the mesh in (u,v), the polygonal mesh and the textured face for
//                     each row), Figure 3 (every person under the same expressions), the
//                     animation strip
//   report.json       every number of the report
//   images/*.png      the renders (Figures 2 and 3 at --size, 768 px; the frames a third), of
//                     the face as shown: its eyes closed, its mouth's dark cavity (face_surface.h)
//   meshes/*.obj      the adapted meshes, and the base in both forms
//   model/face.json   the model of the Figure 2 person (loadable by `adm refine`), naming its
//                     base polyhedron model/face.base.obj (the RBMT base)
//   face.glb          the adapted face as shown with its texture and one morph target per muscle
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <numbers>
#include <sstream>
#include <unistd.h>

#include "adm/adapt/criteria.h"
#include "adm/core/check.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"
#include "adm/face/face_surface.h"
#include "adm/io/atomic_file.h"
#include "adm/io/gltf.h"
#include "adm/io/model_io.h"
#include "adm/render/render.h"
#include "commands.h"
#include "progress.h"

namespace adm::cli {

namespace {

struct DemoCmd {
  std::string out = "demo";
  std::string data;
  int size = 768;  // Figure 2 and Figure 3; the animation frames a third of it
  int frames = 24;
  double angle = 25;         // normals: degrees
  double avg_error = 1e-3;   // contour: fraction of the diagonal
  int depth = 4;             // uniform
  int max_level = 6;         // normals, contour
  bool json = false;
};

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The demo's steps on a progress bar (stderr, when it is a terminal; see progress.h).
class Progress {
 public:
  explicit Progress(int steps) : steps_(steps), bar_("adm demo", steps), t0_(Clock::now()) {}
  void step(const std::string& what) { bar_.update(done_++, what); }
  void done() { bar_.update(steps_, "done"); bar_.finish(); }
  [[nodiscard]] double seconds() const { return since(t0_); }

 private:
  int steps_, done_ = 0;
  ProgressBar bar_;
  Clock::time_point t0_;
};

render::TriangleMesh to_render(const face::FaceSurface& s) {
  render::TriangleMesh out;
  for (const Vec3& p : s.positions) out.positions.push_back(p.cast<float>());
  for (const Vec2& t : s.uv) out.uv.push_back(t.cast<float>());
  for (const Vec3& c : s.colours) out.colors.push_back(c.cast<float>());
  out.triangles = s.triangles;
  return out;
}

// A posed face mesh as it is shown: the eyes closed, the mouth's cavity behind the lips
// (face_surface.h); `bare` leaves the mesh as it is (its (u,v) domain, with the holes).
struct Shown {
  render::TriangleMesh mesh;
  std::size_t mesh_triangles = 0;  // the mesh's own: the wireframe draws these
};
Shown shown(const Mesh& mesh, const face::FaceOpenings& openings, bool bare = false) {
  const face::FaceSurface s =
      face::face_surface(mesh, openings, bare ? face::FaceSurfaceOptions{.close_eyes = false, .mouth_cavity = false}
                                              : face::FaceSurfaceOptions{});
  return {to_render(s), s.mesh_triangles};
}

// A copy of `mesh` with every vertex at the model's position for q.
Mesh posed(const Mesh& mesh, const Model& model, std::span<const double> q) {
  Mesh out = mesh;
  const auto uv = *out.find_attribute<Vertex, Vec2>("v:uv");
  for (Vertex v : out.vertices()) out.point(v) = model.eval(q, uv[v]);
  return out;
}

struct Expression {
  std::string name;
  std::vector<std::pair<const char*, double>> values;
};

const std::vector<Expression>& expressions() {
  static const std::vector<Expression> e = {
      {"neutral", {}},
      {"smile", {{"smile_left", 0.9}, {"smile_right", 0.9}, {"stretch_left", 0.3}, {"stretch_right", 0.3}}},
      {"brow raise", {{"brow_raise_left", 1}, {"brow_raise_right", 1}}},
      {"jaw open", {{"jaw_open", 0.7}}},
      {"asymmetric", {{"smile_left", 1}, {"brow_raise_right", 1}, {"stretch_right", 0.6}, {"jaw_open", 0.25}}}};
  return e;
}

std::vector<double> expression_q(const Model& m, const Expression& e) {
  std::vector<double> q = m.defaults();
  for (const auto& [name, value] : e.values) q[m.parameter(name)] = value;
  return q;
}

std::string slug(std::string s) {
  for (char& c : s)
    if (c == ' ') c = '-';
  return s;
}

// Renders into `dir` and returns the file name.
class Renderer {
 public:
  Renderer(std::filesystem::path dir, int size, Eigen::AlignedBox3f box)
      : dir_(std::move(dir)), size_(size), box_(box) {}

  std::string draw(const Shown& mesh, const std::string& name, render::Style style,
                   render::View view = render::kFrontView, const render::Image* texture = nullptr, int size = 0) {
    render::RenderOptions o;
    o.width = o.height = size ? size : size_;
    o.style = style;
    o.view = view;
    o.texture = texture;
    o.fit_box = box_;  // the margins and the box: the same framing at any size
    // Edges as wide, relative to the picture, as 1 px at 384 px (at least 1 px).
    o.line_width = std::max(1.0f, float(o.width) / 384);
    o.wire_triangles = mesh.mesh_triangles;
    o.surface = {0.85f, 0.78f, 0.70f, 1};
    if (style == render::Style::kUV) o.surface = {0.93f, 0.93f, 0.96f, 1};
    last_ = render::render(mesh.mesh, o);
    const std::string file = name + ".png";
    render::write_png(dir_ / file, last_);
    ++count_;
    return file;
  }
  [[nodiscard]] const render::Image& last() const { return last_; }
  [[nodiscard]] int count() const { return count_; }

 private:
  std::filesystem::path dir_;
  int size_;
  Eigen::AlignedBox3f box_;
  render::Image last_;
  int count_ = 0;
};

// Side by side, on white.
render::Image strip(const std::vector<render::Image>& images) {
  render::Image out;
  for (const auto& i : images) {
    out.width += i.width;
    out.height = std::max(out.height, i.height);
  }
  out.rgba.assign(4 * static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height), 255);
  int x0 = 0;
  for (const auto& i : images) {
    for (int y = 0; y < i.height; ++y)
      std::copy_n(i.rgba.begin() + 4 * std::ptrdiff_t{y} * i.width, 4 * i.width,
                  out.rgba.begin() + 4 * (std::ptrdiff_t{y} * out.width + x0));
    x0 += i.width;
  }
  return out;
}

std::string html_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else out += c;
  }
  return out;
}

std::string fixed(double x, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << x;
  return s.str();
}

struct Row {
  std::string name, what;
  std::size_t vertices = 0, faces = 0;
  double cold_seconds = 0;  // the run's first adapt() of this strategy
  double warm_seconds = 0;  // the median of kWarmRuns more, each on a fresh model
  std::size_t field_evaluations = 0;
  int max_level = 0;
  std::vector<std::string> images;  // uv, mesh, textured, three-quarter
};

// Warm adapt() runs per strategy, after the cold one (their median is reported).
constexpr int kWarmRuns = 5;
// The width at which report.html shows a render (each links to its full size).
constexpr int kCellPixels = 300;

int max_level_of(const AdaptiveModel& am) {
  int level = 0;
  for (Vertex v : am.mesh().vertices()) level = std::max(level, int(am.hierarchy().level(v)));
  return level;
}

// The adapted face as shown (its eyes closed, its mouth's cavity), per-vertex positions and
// colours, and one morph target per muscle (the displacement at parameter 1; the jaw's
// rotation linearised there), for the glTF file.
io::GltfMesh gltf_of(const Mesh& mesh, const Model& model, const std::vector<std::string>& muscles,
                     const face::FaceOpenings& openings, const std::filesystem::path& texture) {
  const std::vector<double> q0 = model.defaults();
  const render::TriangleMesh base = shown(posed(mesh, model, q0), openings).mesh;
  io::GltfMesh g;
  g.name = "adm face";
  g.positions = base.positions;
  g.uv = base.uv;
  g.colors = base.colors;
  g.triangles = base.triangles;
  g.normals = render::vertex_normals(base);
  for (const std::string& name : muscles) {
    std::vector<double> q = q0;
    q[model.parameter(name)] = 1;
    // The same connectivity and (u,v): the same vertices and triangles, moved.
    const render::TriangleMesh moved = shown(posed(mesh, model, q), openings).mesh;
    ADM_ASSERT(moved.positions.size() == base.positions.size() && moved.triangles == base.triangles);
    const auto normals = render::vertex_normals(moved);
    io::GltfMorphTarget t{name, {}, {}};
    for (std::size_t k = 0; k < moved.positions.size(); ++k) {
      t.position_deltas.push_back(moved.positions[k] - base.positions[k]);
      t.normal_deltas.push_back(normals[k] - g.normals[k]);
    }
    g.morph_targets.push_back(std::move(t));
  }
  if (!texture.empty()) {
    std::ifstream in(texture, std::ios::binary);
    g.texture_png.assign(std::istreambuf_iterator<char>(in), {});
  }
  return g;
}

int run_demo(const DemoCmd& o) {
  const std::filesystem::path out = o.out;
  const std::filesystem::path images = out / "images", meshes = out / "meshes", model_dir = out / "model";
  Progress progress(10);
  progress.step("creating " + out.string());
  for (const auto& d : {out, images, meshes, model_dir}) {
    std::error_code ec;
    std::filesystem::create_directories(d, ec);
    if (ec) throw IOError(detail::concat(d.string(), ": cannot create the directory: ", ec.message()));
  }
  nlohmann::json report;

  progress.step("reading the face data");
  const face::FaceData data = face::load_face_data(o.data.empty() ? face_data_dir() : std::filesystem::path(o.data));

  progress.step("building the models: rest geometry images, muscles, PCA face");
  const face::FaceModels models = face::build_face_models(data);
  const face::FaceOpenings openings = face::face_openings(data);
  const std::vector<std::string> muscles = face::muscle_parameters(models.muscles);
  const face::FaceVariant& star = models.variant("hopper");  // the person of Figure 2
  const Model& model = *star.model;

  progress.step("base mesh: constrained Delaunay triangulation in (u,v), RBMT conversion");
  const face::BaseMesh base = face::face_base_mesh(data, {.method = RbmtMethod::kGreedy});
  RbmtReport matched;  // the other conversion of the same triangulation, for the report
  (void)to_rbmt(base.triangulation, {.method = RbmtMethod::kMatching}, &matched);
  const Mesh base_mesh = posed(base.triangulation, model, model.defaults());
  const Mesh rbmt_mesh = posed(base.rbmt, model, model.defaults());
  io::write_mesh(base_mesh, meshes / "base.obj");
  io::write_mesh(rbmt_mesh, meshes / "base-rbmt.obj");

  // One camera for every render: the rest face's box, grown for the open jaw.
  Eigen::AlignedBox3f box;
  for (Vertex v : rbmt_mesh.vertices()) box.extend(rbmt_mesh.point(v).cast<float>());
  box.extend(box.min() - Eigen::Vector3f(0.5f, 2.5f, 0.5f));
  box.extend(box.max() + Eigen::Vector3f(0.5f, 0.5f, 0.5f));
  Renderer renderer(images, o.size, box);
  const int figure3_size = o.size, frame_size = std::max(1, o.size / 3);
  report["render_sizes"] = {{"figure2", o.size}, {"figure3", figure3_size}, {"animation", frame_size}};
  const render::Image hopper_texture = render::read_png(star.texture);
  const render::Image astronaut_texture = render::read_png(models.variant("astronaut").texture);

  progress.step("figure 2: uniform, normals-based and contour-error refinement");
  std::vector<Row> rows;
  const auto row_images = [&](Row& r, const Mesh& m) {
    const Shown rm = shown(m, openings);
    const std::string n = "fig2-" + r.name;
    r.images = {renderer.draw(shown(m, openings, /*bare=*/true), n + "-uv", render::Style::kUV),
                renderer.draw(rm, n + "-mesh", render::Style::kShadedWireframe),
                renderer.draw(rm, n + "-textured", render::Style::kTextured, render::kFrontView, &hopper_texture),
                renderer.draw(rm, n + "-textured-34", render::Style::kTextured, render::kThreeQuarterView,
                              &hopper_texture)};
  };
  rows.push_back({"base", "constrained Delaunay triangulation in (u,v)", base_mesh.n_vertices(),
                  base_mesh.n_faces(), 0, 0, 0, 0, {}});
  row_images(rows.back(), base_mesh);
  rows.push_back({"rbmt", "RBMT form (greedy conversion, as the paper's library)", rbmt_mesh.n_vertices(),
                  rbmt_mesh.n_faces(), 0, 0, 0, 0, {}});
  row_images(rows.back(), rbmt_mesh);
  struct Strategy {
    std::string name, what;
    std::function<std::unique_ptr<Criterion>()> criterion;
  };
  const double angle = o.angle * std::numbers::pi / 180;
  const std::vector<Strategy> strategies = {
      {"uniform", detail::concat("uniform, depth ", o.depth), [&] { return uniform_criterion(Level(o.depth)); }},
      {"normals", detail::concat("normals-based, angle ", o.angle, "°"),
       [&] { return normals_criterion({angle, angle, 0.1}); }},
      {"contour", detail::concat("contour error, average ", o.avg_error, " of the diagonal"),
       [&] { return contour_criterion({o.avg_error, 0, 0.1, 2}); }}};
  AdaptOptions adapt_options;
  adapt_options.max_level = Level(o.max_level);
  adapt_options.max_faces = 400'000;
  std::unique_ptr<AdaptiveModel> contour_model;
  for (const Strategy& s : strategies) {
    auto am = std::make_unique<AdaptiveModel>(star.model, base.rbmt, s.criterion(), adapt_options);
    const AdaptiveStats st = am->adapt();  // cold: the run's first adapt() with this criterion
    // Warm: the same adapt() again, each on a fresh model from the same base (built outside
    // the timing, as the benchmark does), with the process's caches, allocator and code warm.
    std::vector<double> warm;
    for (int k = 0; k < kWarmRuns; ++k)
      warm.push_back(AdaptiveModel(star.model, base.rbmt, s.criterion(), adapt_options).adapt().seconds);
    std::sort(warm.begin(), warm.end());
    Row r{s.name, s.what, am->mesh().n_vertices(), am->mesh().n_faces(), st.seconds, warm[warm.size() / 2],
          st.field_evaluations, max_level_of(*am), {}};
    io::write_mesh(am->mesh(), meshes / (s.name + ".obj"));
    row_images(r, am->mesh());
    rows.push_back(std::move(r));
    if (s.name == "contour") contour_model = std::move(am);
  }
  nlohmann::json fig2 = nlohmann::json::array();
  for (const Row& r : rows)
    fig2.push_back({{"row", r.name}, {"description", r.what}, {"vertices", r.vertices}, {"triangles", r.faces},
                    {"cold_seconds", r.cold_seconds}, {"warm_seconds", r.warm_seconds}, {"warm_runs", kWarmRuns},
                    {"field_evaluations", r.field_evaluations}, {"max_level", r.max_level}, {"images", r.images}});
  report["figure2"] = fig2;
  report["base_mesh"] = {{"feature_points", base.report.feature_points},
                         {"fill_points", base.report.fill_points},
                         {"constraint_edges", base.report.constraint_edges},
                         {"holes", base.report.holes},
                         {"greedy", conversion_json(base.report.rbmt)},
                         {"matching", conversion_json(matched)}};

  progress.step("figure 3: every person under the same expressions");
  nlohmann::json fig3 = nlohmann::json::array();
  for (const face::FaceVariant& v : models.variants) {
    const render::Image* texture = v.name == "hopper"      ? &hopper_texture
                                   : v.name == "astronaut" ? &astronaut_texture
                                                           : nullptr;
    AdaptiveModel am(v.model, base.rbmt, contour_criterion({o.avg_error, 0, 0.1, 2}), adapt_options);
    nlohmann::json cells = nlohmann::json::array();
    for (const Expression& e : expressions()) {
      const AdaptiveStats st = am.set_parameters(expression_q(*v.model, e));
      const std::string file = renderer.draw(shown(am.mesh(), openings), "fig3-" + v.name + "-" + slug(e.name),
                                             texture ? render::Style::kTextured : render::Style::kShaded,
                                             render::kThreeQuarterView, texture, figure3_size);
      cells.push_back({{"expression", e.name}, {"image", file}, {"triangles", am.mesh().n_faces()},
                       {"seconds", st.seconds}});
    }
    fig3.push_back({{"variant", v.name}, {"description", v.description}, {"cells", std::move(cells)}});
  }
  report["figure3"] = fig3;
  report["pca"] = {{"coefficients", models.coefficients},
                   {"variance_ratio", std::vector<double>(models.pca.spectrum.variance_ratio.data(),
                                                          models.pca.spectrum.variance_ratio.data() +
                                                              models.pca.spectrum.variance_ratio.size())}};

  progress.step(detail::concat("animation: ", o.frames, " frames, the muscles sweeping, the mesh re-adapting"));
  nlohmann::json frames = nlohmann::json::array();
  std::vector<render::Image> strip_images;
  {
    AdaptiveModel am(star.model, base.rbmt, contour_criterion({o.avg_error, 0, 0.1, 2}), adapt_options);
    const std::vector<std::vector<std::pair<const char*, double>>> phases = {
        {{"jaw_open", 0.8}},
        {{"smile_left", 1}, {"smile_right", 1}},
        {{"brow_raise_left", 1}, {"brow_raise_right", 1}},
        {{"stretch_left", 1}, {"stretch_right", 1}},
        {{"smile_left", 1}, {"brow_raise_right", 1}, {"jaw_open", 0.3}}};
    for (int f = 0; f < o.frames; ++f) {
      const double t = o.frames > 1 ? double(f) / (o.frames - 1) : 0;
      const double x = t * double(phases.size());
      const std::size_t p = std::min(phases.size() - 1, static_cast<std::size_t>(x));
      const double s = std::sin(std::numbers::pi * (x - double(p)));
      std::vector<double> q = model.defaults();
      for (const auto& [name, value] : phases[p]) q[model.parameter(name)] = value * s * s;
      const AdaptiveStats st = am.set_parameters(q);
      const std::string file = renderer.draw(shown(am.mesh(), openings), detail::concat("anim-", f),
                                             render::Style::kTexturedWireframe, render::kFrontView,
                                             &hopper_texture, frame_size);
      strip_images.push_back(renderer.last());
      nlohmann::json qj;
      for (std::size_t k = 0; k < q.size(); ++k)
        if (q[k] != 0) qj[model.parameters()[k].name] = q[k];
      frames.push_back({{"frame", f}, {"parameters", qj}, {"vertices", am.mesh().n_vertices()},
                        {"triangles", am.mesh().n_faces()}, {"splits", st.adapt.splits}, {"welds", st.adapt.welds},
                        {"milliseconds", 1e3 * st.seconds}, {"image", file}});
    }
  }
  // Two rows of frames.
  const std::size_t half = (strip_images.size() + 1) / 2;
  render::write_png(images / "animation-strip-1.png",
                    strip(std::vector<render::Image>(strip_images.begin(), strip_images.begin() + std::ptrdiff_t(half))));
  render::write_png(images / "animation-strip-2.png",
                    strip(std::vector<render::Image>(strip_images.begin() + std::ptrdiff_t(half), strip_images.end())));
  report["animation"] = frames;

  progress.step("the model as JSON, loadable by adm refine");
  {
    Model saved = model;  // with its base polyhedron, so adm refine needs no --base
    saved.set_base(model_dir / "face.base.obj");
    io::write_mesh(rbmt_mesh, saved.base());
    io::save_model(saved, model_dir / "face.json");
  }

  progress.step("glTF 2.0: the adapted face, its texture and a morph target per muscle");
  contour_model->set_parameters(model.defaults());
  io::write_gltf(out / "face.glb", gltf_of(contour_model->mesh(), model, muscles, openings, star.texture));
  {
    const face::FaceSurface s = face::face_surface(contour_model->mesh(), openings);
    report["gltf"] = {{"file", "face.glb"},
                      {"morph_targets", muscles},
                      {"vertices", s.positions.size()},
                      {"triangles", s.triangles.size()},
                      {"mesh_vertices", s.mesh_vertices},
                      {"mesh_triangles", s.mesh_triangles},
                      {"eye_triangles", s.eye_triangles},
                      {"cavity_triangles", s.cavity_triangles}};
  }

  progress.step("the report");
  report["renders"] = renderer.count();
  report["seconds"] = progress.seconds();
  report["muscles"] = nlohmann::json::array();
  for (const face::Muscle& m : models.muscles.muscles)
    report["muscles"].push_back({{"parameter", m.parameter}, {"description", m.description}});
  report["muscles"].push_back({{"parameter", "jaw_open"}, {"description", "jaw rotation about the hinge axis"}});
  write_stats((out / "report.json").string(), report);

  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>adm demo: the adaptive "
       "deformable face</title>\n<style>body{font-family:sans-serif;max-width:1400px;margin:2em auto;color:#222}"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
       "th{background:#f3f3f3}td.l{text-align:left}img{display:block}.grid td{padding:2px}"
       "</style></head><body>\n<h1>Adaptive deformable models: the face</h1>\n"
       "<p>Goldenstein, Vogler &amp; Velho, <i>Adaptive Deformable Models for Graphics and Vision</i>, "
       "Figures 2 and 3, made by <code>adm demo</code> from the shipped face data (<code>data/face/NOTICE.md</code>). "
       "Figure 2's person is Grace Hopper; the model is a rest geometry image plus muscle fields defined once in "
       "(u,v).</p>\n";
  h << "<h2>Figure 2: the base mesh and the three refinement strategies</h2>\n<p>Base: "
    << base.report.feature_points << " points from the annotated regions and " << base.report.fill_points
    << " fill points, " << base.report.constraint_edges << " constraint edges, " << base.report.holes
    << " holes (mouth, eyes). RBMT conversion (greedy): k = " << base.report.rbmt.interior_splits
    << " interior, b = " << base.report.rbmt.boundary_splits << " boundary, u = " << base.report.rbmt.face_splits
    << " face splits; by matching: " << matched.vertices_out << " V / "
    << matched.faces_out << " T. Times are of one adapt() from the RBMT base: <b>cold</b> is the run's first "
    << "(caches, allocator and code cold, the criterion's first use), <b>warm</b> the median of " << kWarmRuns
    << " more, each on a fresh model from the same base, timed the same way (the benchmark's measure). The renders "
       "close the eyes and line the mouth with a dark cavity; the mesh in (u,v) is the domain, with its holes; "
       "click a render for its full size.</p>\n"
    << "<table><tr><th>row</th><th>vertices</th><th>triangles</th><th>max level</th><th>field evaluations</th>"
       "<th>time, cold: first run (ms)</th><th>time, warm: median of "
    << kWarmRuns
    << " (ms)</th><th>mesh in (u,v)</th><th>polygonal mesh</th><th>textured face</th><th>three-quarter</th></tr>\n";
  for (const Row& r : rows) {
    h << "<tr><td class=l><b>" << r.name << "</b><br>" << html_escape(r.what) << "</td><td>" << r.vertices
      << "</td><td>" << r.faces << "</td><td>" << r.max_level << "</td><td>" << r.field_evaluations << "</td><td>"
      << (r.cold_seconds > 0 ? fixed(1e3 * r.cold_seconds, 2) : "") << "</td><td>"
      << (r.warm_seconds > 0 ? fixed(1e3 * r.warm_seconds, 2) : "") << "</td>";
    for (const std::string& img : r.images)
      h << "<td><a href=\"images/" << img << "\"><img src=\"images/" << img << "\" width=\"" << kCellPixels
        << "\" alt=\"" << img << "\"></a></td>";
    h << "</tr>\n";
  }
  h << "</table>\n<p>The paper: 113 V / 195 T → 233 / 414 → uniform 3416 / 6624 → normals 1917 / 3674 → "
       "contour 1351 / 2567.</p>\n";
  h << "<h2>Figure 3: one set of deformations drives every person</h2>\n<table class=grid><tr><th></th>";
  for (const Expression& e : expressions()) h << "<th>" << e.name << "</th>";
  h << "</tr>\n";
  for (const auto& v : fig3) {
    h << "<tr><td class=l><b>" << v["variant"].get<std::string>() << "</b><br>"
      << html_escape(v["description"].get<std::string>()) << "</td>";
    for (const auto& c : v["cells"])
      h << "<td><a href=\"images/" << c["image"].get<std::string>() << "\"><img src=\"images/"
        << c["image"].get<std::string>() << "\" width=\"" << kCellPixels << "\" alt=\""
        << c["expression"].get<std::string>() << "\"></a>" << c["triangles"].get<std::size_t>() << " T</td>";
    h << "</tr>\n";
  }
  h << "</table>\n<h2>Animation: the muscles sweep their ranges, the mesh re-adapts every frame</h2>\n"
       "<img src=\"images/animation-strip-1.png\" alt=\"frames\" style=\"max-width:100%\">"
       "<img src=\"images/animation-strip-2.png\" alt=\"frames\" style=\"max-width:100%\">\n"
       "<table><tr><th>frame</th><th>parameters</th><th>vertices</th><th>triangles</th><th>splits</th>"
       "<th>welds</th><th>time (ms)</th><th>render</th></tr>\n";
  for (const auto& f : frames) {
    std::string p;
    for (const auto& [k, v] : f["parameters"].items()) p += k + " " + fixed(v.get<double>(), 2) + " ";
    h << "<tr><td>" << f["frame"] << "</td><td class=l>" << p << "</td><td>" << f["vertices"] << "</td><td>"
      << f["triangles"] << "</td><td>" << f["splits"] << "</td><td>" << f["welds"] << "</td><td>"
      << fixed(f["milliseconds"].get<double>(), 2) << "</td><td><a href=\"images/" << f["image"].get<std::string>()
      << "\">frame " << f["frame"] << "</a></td></tr>\n";
  }
  h << "</table>\n<h2>Files</h2><ul><li><code>model/face.json</code>: the model, over its base "
       "<code>model/face.base.obj</code> (try <code>adm refine model/face.json --strategy contour --avg-error 1e-3 "
       "--max-level 6 --param jaw_open=0.5 --out open.obj</code>)</li><li><code>meshes/</code>: the meshes of Figure 2</li><li><code>face.glb</code>: "
       "glTF 2.0, the contour-adapted face with its texture and the morph targets "
    << html_escape(nlohmann::json(muscles).dump()) << "</li><li><code>report.json</code>: every number above</li></ul>\n"
    << "<p>" << renderer.count() << " renders, " << fixed(progress.seconds(), 1) << " s in all.</p></body></html>\n";
  io::write_atomically(out / "report.html", [&](std::ostream& s) { s << h.str(); });

  progress.done();
  if (o.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    std::cout << "adm demo: wrote " << (out / "report.html").string() << " (" << renderer.count() << " renders, "
              << fixed(progress.seconds(), 1) << " s)\n";
    for (const Row& r : rows) {
      std::cout << "  " << std::left << std::setw(8) << r.name << std::right << std::setw(7) << r.vertices << " V "
                << std::setw(7) << r.faces << " T";
      if (r.cold_seconds > 0)
        std::cout << "  " << fixed(1e3 * r.cold_seconds, 2) << " ms cold (first run), " << fixed(1e3 * r.warm_seconds, 2)
                  << " ms warm (median of " << kWarmRuns << ")";
      std::cout << "\n";
    }
  }
  return kSuccess;
}

}  // namespace

Command add_demo(CLI::App& app) {
  auto o = std::make_shared<DemoCmd>();
  CLI::App* sub = app.add_subcommand("demo", "The face case study: reproduce the paper's Figures 2 and 3");
  sub->footer(
      "Builds the face model from the shipped data (data/face/) and writes into DIR a report\n"
      "(report.html, readable offline) with the Figure 2 table and renders, the Figure 3 grid,\n"
      "an animation strip, the model as JSON, the adapted meshes as OBJ and face.glb (glTF 2.0\n"
      "with the texture and a morph target per muscle).\nExamples:\n"
      "  adm demo\n  adm demo --out /tmp/face --size 512 --frames 32");
  sub->add_option("--out,-o", o->out, "Output directory (created)")->default_val("demo");
  sub->add_option("--data", o->data, "Face data directory (default: $ADM_FACE_DATA, else the installed or source data/face/)");
  sub->add_option("--size", o->size, "Render size in pixels: Figures 2 and 3 (the animation frames a third of it)")
      ->check(CLI::Range(64, 2048))
      ->default_val(768);
  sub->add_option("--frames", o->frames, "Animation frames")->check(CLI::Range(1, 1000))->default_val(24);
  sub->add_option("--angle", o->angle, "normals strategy: angle, degrees")->check(CLI::Range(0.1, 90.0))->default_val(25);
  sub->add_option("--avg-error", o->avg_error, "contour strategy: average error, fraction of the diagonal")
      ->check(CLI::Range(1e-6, 0.1))
      ->default_val(1e-3);
  sub->add_option("--depth", o->depth, "uniform strategy: depth")->check(CLI::Range(0, 8))->default_val(4);
  sub->add_option("--max-level", o->max_level, "normals and contour: no vertex above this level")
      ->check(CLI::Range(0, 16))
      ->default_val(6);
  sub->add_flag("--json", o->json, "Print report.json's contents on stdout");
  return [o] { return run_demo(*o); };
}

}  // namespace adm::cli
