// adm track VIDEO|DIR [--model pca|canonical|astronaut|hopper|MODEL.json] [--strategy S[+S...]] [--budget N]
//           [--filter imm|kalman|one-euro|none] [--focal PX] [--redetect N] [--max-frames N]
//           [--appearance auto|on|off] [--threads N] [--no-overlay] --out DIR [--json]
// Tracks a face through a video (adm::vision::Tracker, docs/vision.md "Tracking"): per frame the
// landmark detector (cropping around the previous frame's landmarks; the full detector on the
// first frame, after a loss and every --redetect frames), a fit warm-started from the previous
// one and refined against the image by the model's texture (adm::vision::AppearanceModel, when the
// model has one), the temporal filter, and the adaptive mesh re-adapted at the filtered parameters.
// Writes, in DIR:
//   track.json    per frame: time, status, parameters and pose with their standard deviations,
//                 the fit's residual, the mesh's size and the time of each stage (adm-track v1,
//                 docs/vision.md "track.json")
//   track.glb     the tracked face as a glTF 2.0 animation: morph-target weights (one target per
//                 expression parameter) and the head's rotation and translation over time, with
//                 the texture
//   overlay.mp4   the video with the tracked model's wireframe and the landmarks drawn over it
//   report.html   parameter curves, the time of each stage per frame, a strip of overlay frames
//                 (strip/*.png beside it); offline
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <sstream>

#include <omp.h>

#include "adm/adapt/criteria.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/adapt/texture_criterion.h"
#include "adm/core/check.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_surface.h"
#include "adm/io/atomic_file.h"
#include "adm/io/gltf.h"
#include "adm/render/image.h"
#include "adm/render/render.h"
#include "adm/video/video.h"
#include "adm/vision/detector.h"
#include "adm/vision/tracker.h"
#include "commands.h"
#include "vision_common.h"

namespace adm::cli {

namespace {

using Json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string input, model = "pca", strategy = "contour", filter = "imm", appearance = "auto", out;
  double focal = 0;
  std::size_t budget = 0;
  int redetect = 30;
  int threads = 1;
  long max_frames = -1;
  bool overlay = true;
  bool measure_mesh = false;
  bool json = false;
};

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// This process's CPU time (all its threads), seconds: against the wall clock it tells the work
// from the time the process waited for a core.
double cpu_seconds() {
  timespec ts{};
  if (::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts) != 0) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

Json number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

// "contour+texture" -> {"contour", "texture"}, each known, none twice.
std::vector<std::string> strategy_parts(const std::string& strategy) {
  std::vector<std::string> parts;
  std::size_t begin = 0;
  for (;;) {
    const std::size_t end = strategy.find('+', begin);
    std::string part = strategy.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    if (part != "contour" && part != "normals" && part != "uniform" && part != "texture")
      throw InvalidInput(detail::concat("--strategy ", strategy, ": unknown strategy '", part,
                                        "' (expected contour, normals, uniform or texture, several joined by '+')"));
    if (std::find(parts.begin(), parts.end(), part) != parts.end())
      throw InvalidInput(detail::concat("--strategy ", strategy, ": '", part, "' is named twice"));
    parts.push_back(std::move(part));
    if (end == std::string::npos) return parts;
    begin = end + 1;
  }
}

bool uses_texture(const std::string& strategy) {
  const auto parts = strategy_parts(strategy);
  return std::find(parts.begin(), parts.end(), "texture") != parts.end();
}

/// The texture criterion's pyramid of the model's texture (the person's photo unwrapped into
/// the canonical (u,v)), texels beyond the base's (u,v) domain left out.
std::shared_ptr<const TexturePyramid> texture_pyramid(const LoadedModel& loaded, const Mesh& base,
                                                      const std::string& strategy) {
  if (loaded.texture.empty())
    throw InvalidInput(detail::concat("--strategy ", strategy, ": the model has no texture (the canonical face has "
                                      "none; use --model pca, hopper, astronaut or a person of adm fit --new-person)"));
  const render::Image image = render::read_image(loaded.texture);
  const std::vector<std::uint8_t> inside = texture_domain_mask(base, image.width, image.height);
  return std::make_shared<const TexturePyramid>(TexturePyramid::from_rgba(image.rgba, image.width, image.height, inside));
}

/// adm demo's thresholds (Figure 2); the texture's tau 0.3 (docs/adapt.md).
std::unique_ptr<Criterion> make_criterion(const std::string& strategy,
                                          const std::shared_ptr<const TexturePyramid>& texture = nullptr) {
  std::vector<std::unique_ptr<Criterion>> parts;
  for (const std::string& part : strategy_parts(strategy)) {
    if (part == "contour") {
      parts.push_back(contour_criterion({1e-3, 0, 0.1, 2}));
    } else if (part == "normals") {
      const double angle = 25 * std::numbers::pi / 180;
      parts.push_back(normals_criterion({angle, angle, 0.1}));
    } else if (part == "uniform") {
      parts.push_back(uniform_criterion(Level(4)));
    } else {
      ADM_CHECK(texture != nullptr, "--strategy ", strategy, ": no texture");
      TextureOptions t;
      t.threshold = 0.3;
      parts.push_back(texture_criterion(texture, t));
    }
  }
  if (parts.size() == 1) return std::move(parts.front());
  return combined_criterion(std::move(parts));
}

/// How far the adapted mesh is from the model where the image has detail (--measure-mesh).
struct MeshError {
  double landmark_px = std::numeric_limits<double>::quiet_NaN();
  double texture_px = std::numeric_limits<double>::quiet_NaN();
};

/// The adapted mesh against the model seen through the fitted camera: at a (u,v) point, the
/// distance in pixels between pi(R M(u,v) + t) and pi(R S(u,v) + t), M the mesh's
/// piecewise-linear surface (the face holding (u,v), barycentric), S the model at the mesh's q.
///   landmark_px  its RMS over the 468 landmarks' (u,v): the mesh the tracker outputs (the
///                overlay, the glTF) against the fit where the landmarks are;
///   texture_px   its RMS over a 96 x 96 grid of (u,v), each point weighted by the texture's
///                gradient energy density there (TexturePyramid::density): how far the
///                texture's features, mapped on the mesh, are drawn from where the model puts
///                them — the texture's visible swimming, where it matters.
/// NaN when no point lies in the mesh (or, for texture_px, the model has no texture).
MeshError mesh_error(const AdaptiveModel& am, const std::vector<Vec2>& landmarks, const TexturePyramid* texture,
                     const vision::Camera& camera, const vision::Pose& pose) {
  const Mesh& m = am.mesh();
  const Hierarchy& h = am.hierarchy();
  // A uniform grid over (u,v) of the faces' bounding boxes.
  constexpr int G = 64;
  std::vector<std::vector<Face>> cells(G * G);
  const auto cell = [](double x) { return std::clamp(static_cast<int>(x * G), 0, G - 1); };
  for (Face f : m.faces()) {
    Eigen::AlignedBox2d box;
    for (Vertex x : m.vertices(f)) box.extend(h.uv(x));
    for (int j = cell(box.min().y()); j <= cell(box.max().y()); ++j)
      for (int i = cell(box.min().x()); i <= cell(box.max().x()); ++i) cells[std::size_t(j * G + i)].push_back(f);
  }
  // The squared pixel distance at uv, or NaN outside the mesh.
  const auto error2 = [&](const Vec2& uv) {
    for (Face f : cells[std::size_t(cell(uv.y()) * G + cell(uv.x()))]) {
      const auto v = m.vertices(f);
      const Vec2 a = h.uv(v[0]), b = h.uv(v[1]), c = h.uv(v[2]);
      const double d = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
      if (d == 0) continue;
      const double l1 = ((uv - a).x() * (c - a).y() - (uv - a).y() * (c - a).x()) / d;
      const double l2 = ((b - a).x() * (uv - a).y() - (b - a).y() * (uv - a).x()) / d;
      const double l0 = 1 - l1 - l2;
      constexpr double eps = -1e-12;
      if (l0 < eps || l1 < eps || l2 < eps) continue;
      const Vec3 M = l0 * m.point(v[0]) + l1 * m.point(v[1]) + l2 * m.point(v[2]);
      const Vec3 S = am.surface().eval(uv);
      return (vision::project(camera, pose, M) - vision::project(camera, pose, S)).squaredNorm();
    }
    return std::numeric_limits<double>::quiet_NaN();
  };
  MeshError out;
  double sum = 0, weight = 0;
  for (const Vec2& uv : landmarks)
    if (const double e = error2(uv); std::isfinite(e)) sum += e, weight += 1;
  if (weight > 0) out.landmark_px = std::sqrt(sum / weight);
  if (texture != nullptr) {
    constexpr int N = 96;
    sum = weight = 0;
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) {
        const Vec2 uv((i + 0.5) / N, (j + 0.5) / N);
        const double rho = texture->density(uv);
        if (!(rho > 0)) continue;
        if (const double e = error2(uv); std::isfinite(e)) sum += rho * e, weight += rho;
      }
    if (weight > 0) out.texture_px = std::sqrt(sum / weight);
  }
  return out;
}

// The image less its last column and row where they are odd.
render::Image even_crop(const render::Image& im) {
  render::Image out;
  out.width = im.width & ~1;
  out.height = im.height & ~1;
  out.rgba.resize(4 * static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height));
  const std::size_t row = 4 * static_cast<std::size_t>(out.width), stride = 4 * static_cast<std::size_t>(im.width);
  for (std::size_t y = 0; y < static_cast<std::size_t>(out.height); ++y)
    std::copy_n(im.rgba.begin() + static_cast<std::ptrdiff_t>(y * stride), row,
                out.rgba.begin() + static_cast<std::ptrdiff_t>(y * row));
  return out;
}

// One frame's record, kept for the outputs written at the end.
struct Record {
  vision::TrackedFrame frame;
  std::int64_t index = 0;
  bool detector_tracked = false;  // the crop came from the previous landmarks
  int faces = 0;
  std::size_t vertices = 0, faces_mesh = 0;
  MeshError mesh_error;  // with --measure-mesh
  double decode = 0, detect = 0, fit = 0, filter = 0, adapt = 0;
  double work_cpu = 0;  // the process's CPU time over fit, filter and adapt
};

// The shown face (eyes closed, the mouth's cavity) at parameters q in the model's frame: the
// adapted mesh's (u,v) evaluated at q.
face::FaceSurface shown_at(const Mesh& mesh, const Model& model, std::span<const double> q,
                           const face::FaceOpenings& openings) {
  Mesh m = mesh;
  const auto uv = m.find_attribute<Vertex, Vec2>("v:uv");
  ADM_CHECK(uv.has_value(), "adm track: the adapted mesh has no (u,v)");
  for (Vertex v : m.vertices()) m.point(v) = model.eval(q, (*uv)[v]);
  return face::face_surface(m, openings);
}

std::vector<Eigen::Vector3f> floats(const std::vector<Vec3>& v) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(v.size());
  for (const Vec3& p : v) out.push_back(p.cast<float>());
  return out;
}

// track.glb: one mesh with a morph target per expression parameter, animated.
//   - The mesh: the face adapted (by the run's criterion) at each expression parameter's
//     largest tracked value, so every deformation the video shows has the resolution it
//     needs; its positions at the base parameters (the pooled identity, the expression at the
//     model's defaults).
//   - Target k: the displacement from the base to the base with parameter k at base + 1 (the
//     secant over one unit); weight at a frame: the parameter's offset from its default. A
//     glTF player sums the weighted targets, which is the model exactly where it is linear
//     in the expression parameters (a field scaled by a parameter) and its linearisation
//     elsewhere (docs/vision.md states the bound measured on the face).
//   - The animation: per tracked or predicted frame, the weights, the head's rotation and its
//     translation (camera coordinates: the camera at the origin looking down -z).
void write_track_glb(const std::filesystem::path& path, const LoadedModel& loaded, const vision::LandmarkModel& lm,
                     const face::FaceData& data, const std::string& strategy,
                     const std::shared_ptr<const TexturePyramid>& texture, const std::vector<Record>& records) {
  const Model& model = *loaded.model;
  std::vector<const Record*> shown;
  for (const Record& r : records)
    if (!r.frame.q.empty()) shown.push_back(&r);
  if (shown.empty()) return;
  std::vector<double> base = shown.back()->frame.q;  // the held identity is the last frame's
  std::vector<double> extreme = base;
  const std::vector<double> defaults = model.defaults();
  for (std::size_t k : lm.expression_parameters()) {
    base[k] = defaults[k];
    extreme[k] = defaults[k];
    for (const Record* r : shown) extreme[k] = std::max(extreme[k], r->frame.q[k]);
  }
  face::BaseMesh b = face::face_base_mesh(data);
  AdaptOptions adapt;
  adapt.max_level = Level(6);
  AdaptiveModel am(loaded.model, std::move(b.rbmt), make_criterion(strategy, texture), adapt, extreme);
  am.adapt();
  const face::FaceOpenings openings = face::face_openings(data);
  const face::FaceSurface at_base = shown_at(am.mesh(), model, base, openings);

  io::GltfMesh g;
  g.name = "adm track";
  g.positions = floats(at_base.positions);
  for (const Vec2& t : at_base.uv) g.uv.push_back(t.cast<float>());
  g.colors = floats(at_base.colours);
  g.triangles = at_base.triangles;
  render::TriangleMesh tm;
  tm.positions = g.positions;
  tm.triangles = g.triangles;
  g.normals = render::vertex_normals(tm);
  std::vector<std::size_t> targets;
  for (std::size_t k : lm.expression_parameters()) {
    std::vector<double> q = base;
    q[k] += 1;
    const face::FaceSurface moved = shown_at(am.mesh(), model, q, openings);
    ADM_CHECK(moved.positions.size() == at_base.positions.size(), "adm track: a morph target changed the topology");
    io::GltfMorphTarget t;
    t.name = model.parameters()[k].name;
    render::TriangleMesh mm;
    mm.positions = floats(moved.positions);
    mm.triangles = g.triangles;
    const std::vector<Eigen::Vector3f> normals = render::vertex_normals(mm);
    for (std::size_t i = 0; i < g.positions.size(); ++i) {
      t.position_deltas.push_back(mm.positions[i] - g.positions[i]);
      t.normal_deltas.push_back(normals[i] - g.normals[i]);
    }
    g.morph_targets.push_back(std::move(t));
    targets.push_back(k);
  }
  g.weights.assign(targets.size(), 0.0f);
  io::GltfAnimation a;
  a.name = "tracked";
  const double t0 = shown.front()->frame.time;
  for (const Record* r : shown) {
    a.times.push_back(static_cast<float>(r->frame.time - t0));
    for (std::size_t k : targets) a.weights.push_back(static_cast<float>(r->frame.q[k] - defaults[k]));
    const Eigen::Quaterniond q(r->frame.pose.rotation);
    a.rotations.emplace_back(Eigen::Vector4f(static_cast<float>(q.x()), static_cast<float>(q.y()),
                                             static_cast<float>(q.z()), static_cast<float>(q.w()))
                                 .normalized());
    a.translations.push_back(r->frame.pose.translation.cast<float>());
  }
  // Times as floats: frames closer than a float's resolution would not increase; keep the first.
  {
    io::GltfAnimation kept;
    kept.name = a.name;
    const std::size_t T = targets.size();
    for (std::size_t i = 0; i < a.times.size(); ++i) {
      if (!kept.times.empty() && !(a.times[i] > kept.times.back())) continue;
      kept.times.push_back(a.times[i]);
      kept.weights.insert(kept.weights.end(), a.weights.begin() + static_cast<std::ptrdiff_t>(i * T),
                          a.weights.begin() + static_cast<std::ptrdiff_t>((i + 1) * T));
      kept.rotations.push_back(a.rotations[i]);
      kept.translations.push_back(a.translations[i]);
    }
    if (T == 0) kept.weights.clear();
    a = std::move(kept);
  }
  g.animations.push_back(std::move(a));
  if (!loaded.texture.empty()) {
    std::ifstream in(loaded.texture, std::ios::binary);
    g.texture_png.assign(std::istreambuf_iterator<char>(in), {});
  }
  io::write_gltf(path, g);
}

// ---- report.html -------------------------------------------------------------------------------

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out.append("&lt;");
    else if (c == '>') out.append("&gt;");
    else if (c == '&') out.append("&amp;");
    else if (c == '"') out.append("&quot;");
    else out.push_back(c);
  }
  return out;
}

// An SVG line plot of several series over time (NaN: a gap), with its legend.
std::string plot(const std::string& title, const std::string& unit, const std::vector<double>& t,
                 const std::vector<std::pair<std::string, std::vector<double>>>& series) {
  constexpr double W = 900, H = 220, L = 60, R = 160, T = 24, B = 28;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& s : series)
    for (double v : s.second)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
  const double t0 = t.empty() ? 0 : t.front(), t1 = t.empty() || t.back() <= t0 ? t0 + 1 : t.back();
  const auto X = [&](double x) { return L + (x - t0) / (t1 - t0) * (W - L - R); };
  const auto Y = [&](double y) { return T + (hi - y) / (hi - lo) * (H - T - B); };
  static const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
                                  "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  std::ostringstream o;
  o.precision(5);
  o << "<h3>" << escape(title) << "</h3>\n<svg width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W << ' '
    << H << "\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"11\">\n";
  o << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\"" << H - T - B
    << "\" fill=\"none\" stroke=\"#999\"/>\n";
  o << "<text x=\"4\" y=\"" << T + 4 << "\">" << hi << "</text><text x=\"4\" y=\"" << H - B << "\">" << lo
    << "</text><text x=\"4\" y=\"" << (H - B + T) / 2 << "\">" << escape(unit) << "</text>\n";
  o << "<text x=\"" << L << "\" y=\"" << H - 8 << "\">" << t0 << " s</text><text x=\"" << W - R - 40 << "\" y=\""
    << H - 8 << "\">" << t1 << " s</text>\n";
  for (std::size_t s = 0; s < series.size(); ++s) {
    const char* c = colours[s % std::size(colours)];
    std::string path;
    bool pen = false;
    for (std::size_t i = 0; i < t.size() && i < series[s].second.size(); ++i) {
      const double v = series[s].second[i];
      if (!std::isfinite(v)) {
        pen = false;
        continue;
      }
      std::ostringstream p;
      p.precision(6);
      p << (pen ? 'L' : 'M') << X(t[i]) << ',' << Y(v) << ' ';
      path.append(p.str());
      pen = true;
    }
    o << "<path d=\"" << path << "\" fill=\"none\" stroke=\"" << c << "\" stroke-width=\"1.2\"/>\n";
    o << "<text x=\"" << W - R + 8 << "\" y=\"" << T + 12 + 13 * static_cast<double>(s) << "\" fill=\"" << c << "\">"
      << escape(series[s].first) << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

void write_report(const std::filesystem::path& path, const Json& summary, const Model& model,
                  const vision::LandmarkModel& lm, const std::vector<Record>& records,
                  const std::vector<std::string>& strip) {
  std::vector<double> t;
  for (const Record& r : records) t.push_back(r.frame.time);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto group = [&](const std::vector<std::size_t>& ks) {
    std::vector<std::pair<std::string, std::vector<double>>> s;
    for (std::size_t k : ks) {
      std::vector<double> v;
      for (const Record& r : records) v.push_back(r.frame.q.empty() ? nan : r.frame.q[k]);
      s.emplace_back(model.parameters()[k].name, std::move(v));
    }
    return s;
  };
  std::vector<std::pair<std::string, std::vector<double>>> angles(3), translation(3), stages(5), tracked(2);
  const char* angle_names[] = {"yaw", "pitch", "roll"};
  const char* axis[] = {"x", "y", "z"};
  const char* stage_names[] = {"decode", "detect", "fit", "filter", "adapt"};
  for (std::size_t i = 0; i < 3; ++i) angles[i].first = angle_names[i], translation[i].first = axis[i];
  for (std::size_t i = 0; i < 5; ++i) stages[i].first = stage_names[i];
  tracked[0].first = "residual RMS (px)";
  tracked[1].first = "lost (1)";
  for (const Record& r : records) {
    const bool has = !r.frame.q.empty();
    angles[0].second.push_back(has ? r.frame.angles.yaw : nan);
    angles[1].second.push_back(has ? r.frame.angles.pitch : nan);
    angles[2].second.push_back(has ? r.frame.angles.roll : nan);
    for (std::size_t i = 0; i < 3; ++i)
      translation[i].second.push_back(has ? r.frame.pose.translation(static_cast<Eigen::Index>(i)) : nan);
    const double st[] = {r.decode, r.detect, r.fit, r.filter, r.adapt};
    for (std::size_t i = 0; i < 5; ++i) stages[i].second.push_back(1e3 * st[i]);
    tracked[0].second.push_back(r.frame.has_fit ? r.frame.fit.rms : nan);
    tracked[1].second.push_back(r.frame.tracked ? nan : 1.0);
  }
  std::ostringstream o;
  o << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>adm track</title>\n"
       "<style>body{font-family:sans-serif;margin:24px;max-width:960px}pre{background:#f4f4f4;padding:8px}"
       "img{height:160px;margin:2px}</style></head><body>\n<h1>adm track</h1>\n<pre>"
    << escape(summary.dump(2)) << "</pre>\n";
  if (!lm.expression_parameters().empty())
    o << plot("Expression", "value", t, group(lm.expression_parameters()));
  if (!lm.identity_parameters().empty()) o << plot("Identity", "value", t, group(lm.identity_parameters()));
  o << plot("Head rotation", "degrees", t, angles) << plot("Head translation", "cm", t, translation)
    << plot("Residual and loss of track", "", t, tracked) << plot("Time per frame by stage", "ms", t, stages);
  o << "<h3>Overlay frames</h3>\n<div>";
  for (const std::string& s : strip) o << "<img src=\"" << escape(s) << "\" alt=\"" << escape(s) << "\">";
  o << "</div>\n</body></html>\n";
  const std::string html = o.str();
  io::write_atomically(path, [&](std::ostream& os) { os << html; });
}

// ---- the run -----------------------------------------------------------------------------------

int run(const Options& o) {
  ADM_CHECK(o.redetect >= 1, "--redetect ", o.redetect, " must be at least 1");
  ADM_CHECK(o.threads >= 0 && o.threads <= 1024, "--threads ", o.threads, " must be in 0 .. 1024 (0: OpenMP's default)");
  // The per-frame work (the re-adaptation's passes over the samples) on this many threads.
  // One by default: the detector's process keeps another core busy, and a fork-join whose
  // worker waits for a time slice on that core took 10 ms where the work takes 1 (on the
  // 2-core machine, a third of the frames; BENCHMARKS.md, "Tracking a video").
  if (o.threads > 0) omp_set_num_threads(o.threads);
  ADM_CHECK(o.max_frames == -1 || o.max_frames >= 1, "--max-frames ", o.max_frames, " must be at least 1");
  const bool textured = uses_texture(o.strategy);  // checks --strategy before anything is read
  vision::TrackerOptions topts;
  topts.filter = vision::track_filter_from_name(o.filter, "--filter");
  topts.fit.solver = vision::FitSolver::kDense;
  if (o.focal != 0) {
    ADM_CHECK(std::isfinite(o.focal) && o.focal > 0, "--focal ", o.focal, " must be a positive number of pixels");
    topts.fit.focal = o.focal;
  }
  const face::FaceData data = face::load_face_data(face_data_dir());
  const LoadedModel loaded = load_fit_model(o.model, data);
  const vision::LandmarkModel lm(loaded.model, data);
  const Model& model = *loaded.model;

  // A missing or unreadable input is bad input here, as a malformed one (exit 2).
  std::optional<video::VideoReader> opened;
  try {
    opened.emplace(o.input);
  } catch (const IOError& e) {
    throw InvalidInput(e.what());
  }
  video::VideoReader& reader = *opened;
  const video::VideoInfo info = reader.info();
  const std::filesystem::path out = o.out;
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw IOError(detail::concat(out.string(), ": cannot create the directory: ", ec.message()));

  // The texture cue: the model's texture compared with each frame where the model is drawn. It
  // needs the tracked person's own texture: the shipped people's, or a model file's (adm fit
  // --new-person writes the person's photo); the PCA face wears Hopper's photo only to be shown.
  std::unique_ptr<vision::AppearanceModel> appearance;
  const bool own_texture = !loaded.texture.empty() && o.model != "pca";
  if (o.appearance == "on" && !own_texture)
    throw InvalidInput(detail::concat("--appearance on: the model '", o.model, "' has no texture of its own (astronaut, ",
                                      "hopper and the models adm fit --new-person writes have one)"));
  if (o.appearance != "off" && own_texture) {
    const render::Image tex = render::read_image(loaded.texture);
    vision::AppearanceOptions ao;
    // Per level: 2 where each frame starts at the previous one's solution; without a filter each
    // frame is estimated alone, from its own landmark fit, to convergence.
    ao.iterations = topts.filter == vision::TrackFilter::kNone ? 10 : 2;
    appearance =
        std::make_unique<vision::AppearanceModel>(lm, data, vision::RgbaView{tex.width, tex.height, tex.rgba}, ao);
    topts.appearance = appearance.get();
  }
  vision::Detector detector;
  vision::Tracker tracker(lm, topts);
  face::BaseMesh base = face::face_base_mesh(data);
  const std::shared_ptr<const TexturePyramid> texture =
      textured ? texture_pyramid(loaded, base.rbmt, o.strategy) : nullptr;
  const std::shared_ptr<const TexturePyramid> measure_texture =
      texture || !o.measure_mesh || loaded.texture.empty() ? texture : texture_pyramid(loaded, base.rbmt, o.strategy);
  AdaptOptions adapt;
  adapt.max_level = Level(6);
  if (o.budget > 0) {
    const std::size_t base_faces = base.rbmt.n_faces();
    if (o.budget < base_faces)
      throw InvalidInput(detail::concat("--budget ", o.budget, ": below the base's ", base_faces, " faces"));
  }
  // The adaptive mesh, built at start-up at the model's rest parameters and re-adapted there
  // once: the first frame then re-adapts it like every later frame instead of paying its
  // construction and the first re-adaptation's allocations (18-25 ms together, BENCHMARKS.md).
  auto am = std::make_unique<AdaptiveModel>(loaded.model, base.rbmt, make_criterion(o.strategy, texture), adapt,
                                            model.defaults());
  if (o.budget > 0) am->set_budget(o.budget);
  am->adapt();
  am->set_parameters(model.defaults());  // the first re-adaptation's one-time cost (9 ms on the face), here
  std::optional<video::VideoWriter> writer;
  video::WriterOptions wo;
  wo.fps = info.fps > 0 ? info.fps : 30;
  std::vector<Record> records;
  std::optional<vision::Landmarks> previous;
  std::optional<vision::Camera> camera;  // the last accepted fit's
  std::vector<std::string> strip;
  const std::filesystem::path strip_dir = out / "strip";
  // About 8 overlay frames for the report's strip, evenly spread when the length is known.
  const std::int64_t strip_every = info.frames > 0 ? std::max<std::int64_t>(1, info.frames / 8) : 30;

  video::Frame frame;
  for (;;) {
    if (o.max_frames > 0 && static_cast<long>(records.size()) >= o.max_frames) break;
    Record rec;
    auto t0 = Clock::now();
    if (!reader.read(frame)) break;
    rec.decode = seconds_since(t0);
    rec.index = frame.index;
    const std::string name = detail::concat(o.input, " frame ", frame.index);

    t0 = Clock::now();
    std::optional<vision::Detection> det;
    try {
      vision::DetectRequest req;
      const bool full = !previous || frame.index % o.redetect == 0;
      if (!full) req.previous = &*previous;
      det = detector.detect({frame.image.width, frame.image.height, frame.image.rgba}, name, req);
    } catch (const InvalidInput&) {  // no face in this frame
      det.reset();
    }
    rec.detect = seconds_since(t0);
    if (det) {
      rec.detector_tracked = det->tracked;
      rec.faces = det->faces;
    }

    const double cpu0 = cpu_seconds();
    t0 = Clock::now();
    const vision::RgbaView view{frame.image.width, frame.image.height, frame.image.rgba};
    rec.frame = tracker.track(det ? &det->landmarks : nullptr, frame.time, &view);
    const double fit_filter = seconds_since(t0);
    // The fit's time includes its refinement against the image (the texture cue).
    const double refine = rec.frame.refined ? rec.frame.appearance.seconds : 0;
    rec.fit = rec.frame.has_fit ? std::min(rec.frame.fit.seconds + refine, fit_filter) : 0;
    rec.filter = fit_filter - rec.fit;
    if (rec.frame.tracked) {
      previous = det->landmarks;
      camera = rec.frame.fit.camera;
    } else {
      previous.reset();  // the next frame runs the full detector
    }

    Mesh posed;
    if (!rec.frame.q.empty()) {
      t0 = Clock::now();
      am->set_parameters(rec.frame.q);
      rec.adapt = seconds_since(t0);
    }
    rec.work_cpu = cpu_seconds() - cpu0;
    if (!rec.frame.q.empty()) {
      rec.vertices = am->mesh().n_vertices();
      rec.faces_mesh = am->mesh().n_faces();
      if (o.measure_mesh && camera)
        rec.mesh_error = mesh_error(*am, data.uv, measure_texture.get(), *camera, rec.frame.pose);
      if (o.overlay && camera) {
        posed = am->mesh();
        for (Vertex v : posed.vertices())
          posed.point(v) = rec.frame.pose.rotation * posed.point(v) + rec.frame.pose.translation;
      }
    }

    if (o.overlay) {
      render::Image im = frame.image;
      if (camera && !rec.frame.q.empty()) draw_wireframe(im, *camera, posed, 0.3);
      if (det)
        for (const vision::Landmark& l : det->landmarks.points)
          if (l.present) dot(im, l.position.head<2>(), {30, 90, 255}, 0.9);
      if (!rec.frame.tracked) line(im, {8, 8}, {40, 8}, {235, 40, 40}, 6);  // a red bar: lost
      if (!writer) writer.emplace(out / "overlay.mp4", im.width & ~1, im.height & ~1, wo);
      if ((im.width | im.height) & 1) im = even_crop(im);  // H.264's 4:2:0 needs an even size
      writer->write(im);
      if (frame.index % strip_every == 0 && strip.size() < 12) {
        std::filesystem::create_directories(strip_dir);
        const std::string file = detail::concat("strip/frame_", frame.index, ".png");
        render::write_png(out / file, im);
        strip.push_back(file);
      }
    }
    // Only the fit's summary is kept per frame (bounded memory on long videos).
    vision::FitResult& fr = rec.frame.fit;
    fr.residual = {};
    fr.fitted = {};
    fr.fitted_3d = {};
    records.push_back(std::move(rec));
  }
  if (!reader.warning().empty()) std::cerr << "adm track: " << reader.warning() << "\n";
  ADM_CHECK(!records.empty(), o.input, ": no frame could be read");
  if (writer) writer->close();

  // ---- track.json
  Json frames = Json::array();
  std::size_t n_tracked = 0;
  std::vector<double> stage[5];
  for (const Record& r : records) {
    const vision::TrackedFrame& f = r.frame;
    n_tracked += f.tracked ? 1 : 0;
    Json j;
    j["index"] = r.index;
    j["time"] = f.time;
    j["tracked"] = f.tracked;
    j["status"] = f.status;
    if (!f.q.empty()) {
      Json q, sd;
      for (std::size_t k = 0; k < f.q.size(); ++k) {
        q[model.parameters()[k].name] = f.q[k];
        sd[model.parameters()[k].name] = number(f.q_std[k]);
      }
      j["parameters"] = q;
      j["std"] = sd;
      j["pose"] = {{"yaw", f.angles.yaw},
                   {"pitch", f.angles.pitch},
                   {"roll", f.angles.roll},
                   {"yaw_std", number(f.angles_std.yaw)},
                   {"pitch_std", number(f.angles_std.pitch)},
                   {"roll_std", number(f.angles_std.roll)},
                   {"translation", {f.pose.translation.x(), f.pose.translation.y(), f.pose.translation.z()}},
                   {"translation_std",
                    {number(f.translation_std.x()), number(f.translation_std.y()), number(f.translation_std.z())}}};
    } else {
      j["parameters"] = nullptr;
      j["std"] = nullptr;
      j["pose"] = nullptr;
    }
    j["rms"] = f.has_fit ? number(f.fit.rms) : Json(nullptr);
    j["identity_held"] = f.identity_held;
    j["appearance"] = f.refined ? Json{{"points", f.appearance.points_used},
                                       {"sigma", number(f.appearance.sigma_intensity)},
                                       {"steps", f.appearance.steps}}
                                : Json(nullptr);
    j["detector"] = {{"faces", r.faces}, {"from_previous", r.detector_tracked}};
    j["mesh"] = {{"vertices", r.vertices}, {"faces", r.faces_mesh}};
    if (o.measure_mesh)
      j["mesh"]["error"] = {{"landmark_px", number(r.mesh_error.landmark_px)},
                            {"texture_px", number(r.mesh_error.texture_px)}};
    j["seconds"] = {{"decode", r.decode}, {"detect", r.detect}, {"fit", r.fit}, {"filter", r.filter}, {"adapt", r.adapt},
                      {"work_cpu", number(r.work_cpu)}};
    const double st[] = {r.decode, r.detect, r.fit, r.filter, r.adapt};
    for (int i = 0; i < 5; ++i) stage[i].push_back(st[i]);
    frames.push_back(std::move(j));
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  double total = 0;
  for (const auto& s : stage) total += std::accumulate(s.begin(), s.end(), 0.0);
  Json summary;
  summary["frames"] = records.size();
  summary["tracked"] = n_tracked;
  summary["lost"] = records.size() - n_tracked;
  summary["seconds_median"] = {{"decode", median(stage[0])}, {"detect", median(stage[1])}, {"fit", median(stage[2])},
                               {"filter", median(stage[3])}, {"adapt", median(stage[4])}};
  {
    std::vector<double> lpx, tpx, faces;
    for (const Record& r : records) {
      if (std::isfinite(r.mesh_error.landmark_px)) lpx.push_back(r.mesh_error.landmark_px);
      if (std::isfinite(r.mesh_error.texture_px)) tpx.push_back(r.mesh_error.texture_px);
      if (r.faces_mesh > 0) faces.push_back(static_cast<double>(r.faces_mesh));
    }
    const auto med = [&](const std::vector<double>& v) { return v.empty() ? Json(nullptr) : Json(median(v)); };
    summary["mesh"] = {{"faces_median", med(faces)}};
    if (o.measure_mesh)
      summary["mesh"]["error_median"] = {{"landmark_px", med(lpx)}, {"texture_px", med(tpx)}};
  }
  summary["frames_per_second"] = total > 0 ? static_cast<double>(records.size()) / total : 0.0;
  summary["detector_share"] = total > 0 ? std::accumulate(stage[1].begin(), stage[1].end(), 0.0) / total : 0.0;
  if (!reader.warning().empty()) summary["warning"] = reader.warning();

  Json doc;
  doc["format"] = "adm-track";
  doc["version"] = 1;
  doc["input"] = o.input;
  doc["video"] = {{"width", info.width}, {"height", info.height}, {"fps", info.fps}, {"frames", info.frames},
                  {"codec", info.codec}, {"container", info.container}};
  doc["model"] = o.model;
  doc["strategy"] = o.strategy;
  doc["filter"] = o.filter;
  doc["appearance"] = appearance != nullptr;
  doc["detector"] = vision::kDetectorName;
  doc["redetect"] = o.redetect;
  if (camera) {
    doc["camera"] = {{"focal", camera->focal}, {"cx", camera->cx},       {"cy", camera->cy},
                     {"width", camera->width}, {"height", camera->height}, {"estimated", !topts.fit.focal.has_value()}};
  } else {
    doc["camera"] = nullptr;
  }
  if (const auto& id = tracker.identity()) {
    Json j;
    for (std::size_t i = 0; i < lm.identity_parameters().size(); ++i)
      j[model.parameters()[lm.identity_parameters()[i]].name] = (*id)[i];
    doc["identity"] = j;
  } else {
    doc["identity"] = nullptr;
  }
  doc["summary"] = summary;
  doc["frames"] = std::move(frames);
  const std::string text = doc.dump(1) + "\n";
  io::write_atomically(out / "track.json", [&](std::ostream& os) { os << text; });

  write_track_glb(out / "track.glb", loaded, lm, data, o.strategy, texture, records);
  write_report(out / "report.html", summary, model, lm, records, strip);

  if (o.json) {
    std::cout << text;
  } else {
    std::printf("%zu frames, %zu tracked, %zu lost; %.1f frames per second (the detector %.0f %% of the time)\n",
                records.size(), n_tracked, records.size() - n_tracked, summary["frames_per_second"].get<double>(),
                100 * summary["detector_share"].get<double>());
    std::printf("median per frame: decode %.1f ms, detect %.1f ms, fit %.2f ms, filter %.3f ms, adapt %.2f ms\n",
                1e3 * median(stage[0]), 1e3 * median(stage[1]), 1e3 * median(stage[2]), 1e3 * median(stage[3]),
                1e3 * median(stage[4]));
    std::printf("wrote %s/{track.json,track.glb%s,report.html}\n", out.string().c_str(),
                o.overlay ? ",overlay.mp4" : "");
  }
  return kSuccess;
}

}  // namespace

Command add_track(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("track", "track a face through a video: fit, filter and re-adapt every frame");
  sub->footer(
      "Examples:\n"
      "  adm track face.mp4 --out track\n"
      "  adm track frames/ --model hopper --filter one-euro --out track\n"
      "Writes track.json, track.glb, overlay.mp4 and report.html in --out (docs/vision.md, \"Tracking\").");
  sub->add_option("input", o->input, "a video file (MP4, WebM, AVI, Y4M, ...) or a folder of PNG/JPEG frames")
      ->required();
  sub->add_option("--model", o->model, "pca (default), canonical, astronaut, hopper or a model file (.json)");
  sub->add_option("--strategy", o->strategy,
                  "the mesh's criterion: contour (default), normals, uniform or texture (the model's texture), several "
                  "joined by '+' (e.g. contour+texture)");
  sub->add_option("--budget", o->budget, "keep the mesh at N faces (ROAM's fixed budget) instead of the thresholds")
      ->check(CLI::Range(std::size_t{1}, std::size_t{2'000'000}));
  sub->add_option("--filter", o->filter, "imm (default), kalman, one-euro or none");
  sub->add_option("--focal", o->focal, "a known focal length in pixels (default: estimated, then held)");
  sub->add_option("--redetect", o->redetect, "run the full face detector every N frames (default 30)");
  sub->add_option("--max-frames", o->max_frames, "stop after N frames");
  sub->add_option("--appearance", o->appearance,
                  "refine each frame's fit against the image by the person's texture: auto (default: when the "
                  "model is a person with a texture: astronaut, hopper, a model file), on or off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  sub->add_option("--threads", o->threads,
                  "threads for the per-frame re-adaptation (default 1: the detector's process has another core; "
                  "0: all cores)");
  sub->add_flag("--measure-mesh", o->measure_mesh,
                "per frame, the mesh against the model through the fitted camera at the landmarks and where the "
                "texture has detail (pixels; track.json's mesh.error)");
  sub->add_flag("!--no-overlay", o->overlay, "do not write overlay.mp4 (nor the report's strip)");
  sub->add_option("--out", o->out, "output directory")->required();
  sub->add_flag("--json", o->json, "print track.json on stdout");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
