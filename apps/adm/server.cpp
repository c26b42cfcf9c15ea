#include "server.h"

#include <arpa/inet.h>
#include <httplib.h>
#include <netdb.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <charconv>
#include <condition_variable>
#include <thread>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <set>
#include <sstream>

#include "adm/adapt/criteria.h"
#include "adm/adapt/view_criterion.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/core/check.h"
#include "adm/face/face_surface.h"
#include "adm/vision/fit.h"
#include "adm/vision/fit_io.h"
#include "adm/vision/landmarks.h"
#include "adm/vision/tracker.h"

namespace adm::serve {

namespace {

static_assert(std::endian::native == std::endian::little, "the mesh format is little-endian, written as is");

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// ---- strategies and their thresholds ----------------------------------------------------

struct ThresholdSpec {
  const char* name;
  double min, max, default_value;
  bool integer;
  double log_min;  // > 0: a log-scale slider from log_min to max (its leftmost stop is min)
  const char* unit;
  const char* description;
};

struct StrategySpec {
  const char* name;
  const char* description;
  std::vector<ThresholdSpec> thresholds;
  bool needs_camera;  // view-dependent: its requests must carry the camera
};

const std::vector<StrategySpec>& strategies() {
  static const std::vector<StrategySpec> specs{
      {"contour",
       "surface-contour error: distance between the surface and each triangle [GVV §5.2.3]",
       {{"avg_error", 0, 0.05, 1e-3, false, 1e-5, "diagonal", "average error, fraction of the diagonal (0: off)"},
        {"max_error", 0, 0.2, 0, false, 1e-5, "diagonal", "maximum error, fraction of the diagonal (0: off)"},
        {"hysteresis", 0, 0.9, 0.1, false, 0, "", "weld margin h"},
        // k = 1 (4 + 3 evaluations of the model per triangle) rather than the library's 2
        // (16 + 12): re-adaptation after a slider move re-measures every triangle.
        {"quadrature", 1, 3, 1, true, 0, "", "quadrature level k: 4^k sub-triangles per error"}},
       false},
      {"normals",
       "ridges and valleys: angles between neighbouring normals [GVV §5.2.2]",
       {{"angle", 0.5, 180, 20, false, 0, "degrees", "ridge angle"},
        {"boundary_angle", 0.5, 180, 20, false, 0, "degrees", "boundary angle (default: the ridge angle)"},
        {"hysteresis", 0, 0.9, 0.1, false, 0, "", "weld margin h"}},
       false},
      {"uniform", "every face to a fixed depth [GVV §5.2.1]", {{"depth", 0, 16, 4, true, 0, "levels", "depth"}}, false},
      // View-dependent (adm/adapt/view_criterion.h): needs the request's pose and camera. k = 1
      // (10 samples per triangle) rather than the library's 2 (31), as for the contour.
      {"view",
       "view-dependent: the surface-contour error projected to the screen, in pixels; faces outside the view or "
       "facing away go back to the base (after ROAM)",
       {{"pixels", 0.05, 50, 1, false, 0.05, "px", "screen-space error tau, pixels"},
        {"hysteresis", 0, 0.9, 0.1, false, 0, "", "weld margin h"},
        {"quadrature", 1, 4, 1, true, 0, "", "quadrature level k: a 2^k lattice per triangle"}},
       true},
      // Both: refined where either asks, welded where both allow (combined_criterion): the
      // contour's detail everywhere, and more where the camera looks closely.
      {"contour+view",
       "the surface-contour error everywhere and the projected error where seen: refined where either asks",
       {{"avg_error", 0, 0.05, 1e-3, false, 1e-5, "diagonal", "average error, fraction of the diagonal (0: off)"},
        {"max_error", 0, 0.2, 0, false, 1e-5, "diagonal", "maximum error, fraction of the diagonal (0: off)"},
        {"pixels", 0.05, 50, 1, false, 0.05, "px", "screen-space error tau, pixels"},
        {"hysteresis", 0, 0.9, 0.1, false, 0, "", "weld margin h (both)"},
        {"quadrature", 1, 3, 1, true, 0, "", "quadrature level k (both)"}},
       true},
  };
  return specs;
}

const StrategySpec* find_strategy(std::string_view name) {
  for (const StrategySpec& s : strategies())
    if (name == s.name) return &s;
  return nullptr;
}

std::unique_ptr<Criterion> make_criterion(const StrategySpec& spec, const std::vector<double>& t,
                                          const std::optional<ViewCamera>& camera) {
  const std::string_view name = spec.name;
  if (name == "view") {
    ViewOptions v;
    v.pixels = t[0];
    v.hysteresis = t[1];
    v.quadrature_level = static_cast<int>(t[2]);
    return view_criterion(camera.value(), v);
  }
  if (name == "contour+view") {
    ContourOptions c;
    c.avg_error = t[0];
    c.max_error = t[1];
    c.hysteresis = t[3];
    c.quadrature_level = static_cast<int>(t[4]);
    ViewOptions v;
    v.pixels = t[2];
    v.hysteresis = t[3];
    v.quadrature_level = static_cast<int>(t[4]);
    std::vector<std::unique_ptr<Criterion>> parts;
    parts.push_back(contour_criterion(c));
    parts.push_back(view_criterion(camera.value(), v));
    return combined_criterion(std::move(parts));
  }
  if (name == "contour") {
    ContourOptions c;
    c.avg_error = t[0];
    c.max_error = t[1];
    c.hysteresis = t[2];
    c.quadrature_level = static_cast<int>(t[3]);
    return contour_criterion(c);
  }
  if (name == "normals") {
    NormalsOptions n;
    n.ridge_angle = t[0] * std::numbers::pi / 180;
    n.boundary_angle = t[1] * std::numbers::pi / 180;
    n.hysteresis = t[2];
    return normals_criterion(n);
  }
  return uniform_criterion(static_cast<Level>(t[0]));
}

std::string names_of(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

/// The deepest JSON nesting of a request body (a request is at most 4 deep).
constexpr int kMaxRequestDepth = 8;

[[noreturn]] void bad(const std::string& field, const std::string& message) {
  throw RequestError(400, field, field + ": " + message);
}

/// A finite number in [min, max] (an integer if asked) from j, else a RequestError naming field.
double number_in(const Json& j, const std::string& field, double min, double max, bool integer) {
  if (!j.is_number()) bad(field, "expected a number, got " + j.dump());
  const double x = j.get<double>();
  if (!std::isfinite(x)) bad(field, "not a finite number");
  if (integer && std::floor(x) != x) bad(field, detail::concat("expected an integer, got ", x));
  if (x < min || x > max) bad(field, detail::concat(x, " is outside [", min, ", ", max, "]"));
  return x;
}

/// The members of object j: each of `required` must be there; the others must be in `optional`
/// (read if present) or `ignored` (informational), or they are refused, naming them.
void check_members(const Json& j, const std::string& field, const std::set<std::string>& required,
                   const std::set<std::string>& optional, const std::set<std::string>& ignored) {
  if (!j.is_object()) bad(field, "expected an object, got " + std::string(j.type_name()));
  for (const auto& [key, value] : j.items())
    if (!required.contains(key) && !optional.contains(key) && !ignored.contains(key)) {
      std::vector<std::string> names(required.begin(), required.end());
      names.insert(names.end(), optional.begin(), optional.end());
      std::sort(names.begin(), names.end());
      bad(field + "." + key, "unknown member (expected " + names_of(names) + ")");
    }
  for (const std::string& key : required)
    if (!j.contains(key)) bad(field + "." + key, "missing");
}

/// The largest coordinate, pixel position or focal length a camera may have.
constexpr double kMaxCameraValue = 1e6;
/// The largest viewport side, pixels (as an image's in POST /api/fit).
constexpr double kMaxViewportPixels = 8192;

/// The camera of a request: its "pose" {rotation, translation, scale?} and "camera" {focal, cx,
/// cy, width, height, near?} — fit.json's members (include/adm/vision/fit_io.h), whose other,
/// informational members (yaw, focal_std, vertical_fov_degrees, ...) are accepted and ignored.
/// A scale s (X = s R p + t) is folded into the translation, t / s, as vision::read_camera does.
ViewCamera parse_camera(const Json& pose, const Json& camera) {
  static const std::set<std::string> kPose{"rotation", "translation"}, kPoseOptional{"scale"};
  static const std::set<std::string> kPoseIgnored{"yaw",      "pitch",     "roll",         "yaw_std",
                                                  "pitch_std", "roll_std", "rotation_std", "translation_std",
                                                  "scale_std"};
  static const std::set<std::string> kCamera{"focal", "cx", "cy", "width", "height"}, kCameraOptional{"near"};
  static const std::set<std::string> kCameraIgnored{"focal_std", "estimated", "vertical_fov_degrees"};
  check_members(pose, "pose", kPose, kPoseOptional, kPoseIgnored);
  check_members(camera, "camera", kCamera, kCameraOptional, kCameraIgnored);
  ViewCamera c;
  const Json& rotation = pose["rotation"];
  if (!rotation.is_array() || rotation.size() != 3) bad("pose.rotation", "expected 3 rows of 3 numbers");
  for (std::size_t i = 0; i < 3; ++i) {
    std::string row = "pose.rotation[";
    row += std::to_string(i);
    row += ']';
    if (!rotation[i].is_array() || rotation[i].size() != 3) bad(row, "expected a row of 3 numbers");
    for (std::size_t k = 0; k < 3; ++k) {
      std::string field = row;
      field += '[';
      field += std::to_string(k);
      field += ']';
      c.rotation(Eigen::Index(i), Eigen::Index(k)) = number_in(rotation[i][k], field, -2, 2, false);
    }
  }
  const Json& translation = pose["translation"];
  if (!translation.is_array() || translation.size() != 3) bad("pose.translation", "expected 3 numbers");
  for (std::size_t k = 0; k < 3; ++k) {
    std::string field = "pose.translation[";
    field += std::to_string(k);
    field += ']';
    c.translation[Eigen::Index(k)] = number_in(translation[k], field, -kMaxCameraValue, kMaxCameraValue, false);
  }
  if (pose.contains("scale") && !pose["scale"].is_null()) {
    // fit.json's X = s R p + t: R p + t / s projects to the same pixels (as read_camera does,
    // adm/vision/camera_io.h, so a fit's file means the same camera to adm refine and here).
    const double scale = number_in(pose["scale"], "pose.scale", 0, kMaxCameraValue, false);
    if (!(scale > 0)) bad("pose.scale", "must be above 0");
    c.translation /= scale;
  }
  c.focal = number_in(camera["focal"], "camera.focal", 0, kMaxCameraValue, false);
  if (!(c.focal > 0)) bad("camera.focal", "must be above 0");
  c.cx = number_in(camera["cx"], "camera.cx", -kMaxCameraValue, kMaxCameraValue, false);
  c.cy = number_in(camera["cy"], "camera.cy", -kMaxCameraValue, kMaxCameraValue, false);
  c.width = static_cast<int>(number_in(camera["width"], "camera.width", 1, kMaxViewportPixels, true));
  c.height = static_cast<int>(number_in(camera["height"], "camera.height", 1, kMaxViewportPixels, true));
  if (camera.contains("near")) {
    c.near = number_in(camera["near"], "camera.near", 0, kMaxCameraValue, false);
    if (!(c.near > 0)) bad("camera.near", "must be above 0");
  }
  try {
    check_view_camera(c);
  } catch (const InvalidInput& e) {  // the one thing left to check: R is a rotation
    bad("pose.rotation", std::string("not a rotation (") + e.what() + ")");
  }
  return c;
}

/// A request's JSON body. A request is at most 4 deep (POST /api/track's landmarks: {"landmarks":
/// {"points": [[x, y]]}}): deeper nesting is refused as the parser meets it, before a hostile
/// body is built (or printed, recursively, in a message).
Json parse_body(std::string_view body) {
  try {
    const Json::parser_callback_t depth_cap = [](int depth, Json::parse_event_t, Json&) {
      if (depth > kMaxRequestDepth)
        throw RequestError(400, "body", detail::concat("body: JSON nested deeper than ", kMaxRequestDepth, " levels"));
      return true;
    };
    return Json::parse(body.begin(), body.end(), depth_cap);
  } catch (const Json::exception& e) {  // a syntax error, or a number too large for a double
    throw RequestError(400, "body", std::string("body: not valid JSON (") + e.what() + ")");
  }
}

std::string key_number(double x) {
  std::array<char, 32> buf{};
  std::snprintf(buf.data(), buf.size(), "%.17g", x);
  return buf.data();
}

Json parameters_json(const Model& model, std::span<const double> q) {
  Json params = Json::array();
  for (std::size_t k = 0; k < model.parameters().size(); ++k) {
    const Parameter& p = model.parameters()[k];
    params.push_back({{"name", p.name}, {"min", p.min}, {"max", p.max}, {"default", q[k]},
                      {"description", p.description}});
  }
  return params;
}

}  // namespace

// ---- the mesh -------------------------------------------------------------------------------

std::string encode_mesh(const Mesh& mesh, Json stats, const face::FaceOpenings* openings) {
  const bool has_uv = mesh.find_attribute<Vertex, Vec2>("v:uv").has_value();
  ADM_CHECK(has_uv, "encode_mesh: the mesh has no (u,v) ('v:uv')");
  const face::FaceSurface surface =
      openings ? face::face_surface(mesh, *openings)
               : face::face_surface(mesh, {}, face::FaceSurfaceOptions{.close_eyes = false, .mouth_cavity = false});
  ADM_CHECK(surface.positions.size() < std::numeric_limits<std::uint32_t>::max() &&
                surface.triangles.size() < std::numeric_limits<std::uint32_t>::max() / 3,
            "encode_mesh: the mesh is too large for 32-bit indices");
  const std::size_t nv = surface.positions.size(), nf = surface.triangles.size();
  std::vector<float> positions(3 * nv), normals(3 * nv), uvs(2 * nv), colours(3 * nv);
  std::vector<Vec3> normal_sum(nv, Vec3::Zero());
  std::vector<std::uint32_t> indices(3 * nf);
  for (std::size_t k = 0; k < nv; ++k) {
    for (std::size_t c = 0; c < 3; ++c) {
      positions[3 * k + c] = static_cast<float>(surface.positions[k][Eigen::Index(c)]);
      colours[3 * k + c] = static_cast<float>(surface.colours[k][Eigen::Index(c)]);
    }
    uvs[2 * k] = static_cast<float>(surface.uv[k].x());
    uvs[2 * k + 1] = static_cast<float>(surface.uv[k].y());
  }
  std::size_t i = 0;
  for (const auto& t : surface.triangles) {
    const Vec3 &a = surface.positions[t[0]], &b = surface.positions[t[1]], &c = surface.positions[t[2]];
    // The cross product's length is twice the area: an area-weighted vertex normal.
    const Vec3 fn = (b - a).cross(c - a);
    for (std::uint32_t k : t) {
      normal_sum[k] += fn;
      indices[i++] = k;
    }
  }
  for (std::size_t k = 0; k < nv; ++k) {
    const double len = normal_sum[k].norm();
    const Vec3 u = len > 0 ? Vec3(normal_sum[k] / len) : Vec3(Vec3::UnitZ());
    for (int c = 0; c < 3; ++c) normals[3 * k + std::size_t(c)] = static_cast<float>(u[c]);
  }

  stats["surface_vertices"] = nv;
  stats["surface_faces"] = nf;
  stats["eye_triangles"] = surface.eye_triangles;
  stats["cavity_triangles"] = surface.cavity_triangles;
  std::string text = stats.dump();
  text.append((4 - text.size() % 4) % 4, ' ');  // keep the arrays 4-byte aligned
  const auto u32 = [](std::size_t x) { return static_cast<std::uint32_t>(x); };
  const std::array<std::uint32_t, 4> header{kMeshFormatVersion, u32(nv), u32(nf), u32(text.size())};
  std::string out;
  out.reserve(kMeshHeaderBytes + text.size() +
              4 * (positions.size() + normals.size() + uvs.size() + colours.size() + indices.size()));
  out.append("ADMM", 4);
  const auto append = [&out](const void* data, std::size_t bytes) {
    out.append(static_cast<const char*>(data), bytes);
  };
  append(header.data(), sizeof header);
  out += text;
  append(positions.data(), positions.size() * sizeof(float));
  append(normals.data(), normals.size() * sizeof(float));
  append(uvs.data(), uvs.size() * sizeof(float));
  append(colours.data(), colours.size() * sizeof(float));
  append(indices.data(), indices.size() * sizeof(std::uint32_t));
  return out;
}

// ---- the viewer -----------------------------------------------------------------------------

struct Viewer::State {
  std::mutex mutex;
  std::unique_ptr<AdaptiveModel> model;  // null until the first request builds it
  std::vector<double> q;
  std::optional<ViewCamera> camera;  // the camera the mesh was adapted for (view strategies)
  std::uint64_t last_used = 0;  // under Viewer::states_mutex_
};

struct Viewer::Session {
  std::mutex mutex;  // held while one frame is served; a second frame meanwhile gets 429
  std::unique_ptr<vision::Tracker> tracker;
  std::optional<double> last_time;
  std::size_t frames = 0, tracked = 0;
  std::uint64_t last_used = 0;  // under Viewer::sessions_mutex_
};

struct Viewer::Request {
  std::size_t variant = 0;
  std::vector<double> q;
  const StrategySpec* strategy = nullptr;
  std::vector<double> thresholds;  // in the spec's order
  Level max_level = 0;
  std::size_t max_faces = 0;
  std::size_t budget = 0;            // faces (0: the thresholds)
  std::optional<ViewCamera> camera;  // the request's pose and camera, if given
  std::string key;  // the adaptation setting: everything but q, the budget and the camera
};

Viewer::Viewer(std::vector<Variant> variants, const ViewerLimits& limits)
    : variants_(std::move(variants)), limits_(limits) {
  ADM_CHECK(!variants_.empty(), "adm serve: no model to serve");
  ADM_CHECK(limits_.max_faces >= 1, "adm serve: max_faces must be at least 1");
  ADM_CHECK(limits_.max_level >= 0 && limits_.max_level <= kMaxLevel, "adm serve: max_level must be in [0, ",
            kMaxLevel, "]");
  ADM_CHECK(limits_.max_states >= 1, "adm serve: max_states must be at least 1");
  ADM_CHECK(limits_.max_sessions >= 1, "adm serve: max_sessions must be at least 1");
  std::set<std::string> names;
  for (Variant& v : variants_) {
    ADM_CHECK(!v.name.empty() && v.name.find('/') == std::string::npos, "adm serve: variant name '", v.name,
              "' must be non-empty and have no '/'");
    ADM_CHECK(names.insert(v.name).second, "adm serve: two variants are named '", v.name, "'");
    ADM_CHECK(v.model != nullptr, "adm serve: variant '", v.name, "' has no model");
    ADM_CHECK(v.base.has_attribute<Vertex>("v:uv"), "adm serve: the base of variant '", v.name, "' has no (u,v)");
    if (v.q.empty()) v.q = v.model->defaults();
    v.model->check_q(v.q);
    if (!v.texture.empty()) {
      std::error_code ec;
      ADM_CHECK(std::filesystem::is_regular_file(v.texture, ec) && std::ifstream(v.texture).good(),
                "adm serve: the texture of variant '", v.name, "', ", v.texture.string(), ", is not a readable file");
    }
    if (v.fit) {
      ADM_CHECK(v.fit->landmarks != nullptr && v.fit->landmarks->model_ptr() == v.model, "adm serve: the landmarks of ",
                "variant '", v.name, "' are not on its model");
      for (const auto& t : v.fit->triangles)
        for (std::uint32_t i : t)
          ADM_CHECK(i < v.fit->landmarks->size(), "adm serve: a landmark triangle of variant '", v.name,
                    "' names landmark ", i, " of ", v.fit->landmarks->size());
    }
  }
  // The tracker fits the first face variant that has an identity (anyone's face), else the
  // first face variant.
  bool found = false;
  for (std::size_t i = 0; i < variants_.size() && !found; ++i)
    if (variants_[i].fit && !variants_[i].fit->landmarks->identity_parameters().empty()) track_variant_ = i, found = true;
  for (std::size_t i = 0; i < variants_.size() && !found; ++i)
    if (variants_[i].fit) track_variant_ = i, found = true;
}

Viewer::~Viewer() = default;

Json Viewer::describe() const {
  Json variants = Json::array();
  for (const Variant& v : variants_)
    variants.push_back({{"name", v.name},
                        {"has_texture", !v.texture.empty()},
                        {"can_fit", v.fit != nullptr},
                        {"parameters", parameters_json(*v.model, v.q)}});
  Json strategy_list = Json::array();
  for (const StrategySpec& s : strategies()) {
    Json thresholds = Json::array();
    for (const ThresholdSpec& t : s.thresholds) {
      Json j{{"name", t.name}, {"min", t.min}, {"max", t.max}, {"default", t.default_value},
             {"integer", t.integer}, {"unit", t.unit}, {"description", t.description}};
      if (t.log_min > 0) j["log_min"] = t.log_min;
      thresholds.push_back(std::move(j));
    }
    strategy_list.push_back({{"name", s.name},
                             {"description", s.description},
                             {"thresholds", thresholds},
                             {"needs_camera", s.needs_camera}});
  }
  return {{"format", "adm-viewer"},
          {"version", 1},
          {"variants", variants},
          {"parameters", variants[0]["parameters"]},
          {"strategies", strategy_list},
          {"default_strategy", "contour"},
          {"track_variant", can_fit() ? Json(variants_[track_variant_].name) : Json(nullptr)},
          {"caps", {{"max_faces", limits_.max_faces}, {"max_level", limits_.max_level}}},
          {"mesh_format", {{"magic", "ADMM"}, {"version", kMeshFormatVersion}}}};
}

Viewer::Request Viewer::parse(std::string_view body) const { return parse(parse_body(body), false); }

Viewer::Request Viewer::parse(const Json& j, bool tracking) const {
  if (!j.is_object()) bad("body", "expected a JSON object, got " + std::string(j.type_name()));
  static const std::set<std::string> kKeys{"variant",   "params",    "strategy", "thresholds", "max_level",
                                           "max_faces", "budget", "pose", "camera"};
  static const std::set<std::string> kTrackKeys{"session", "time", "landmarks", "reset"};
  for (const auto& [key, value] : j.items())
    if (!kKeys.contains(key) && !(tracking && kTrackKeys.contains(key)))
      bad(key, tracking ? "unknown field (expected session, time, landmarks, reset, variant, params, strategy, "
                          "thresholds, max_level, max_faces, budget, pose, camera)"
                        : "unknown field (expected variant, params, strategy, thresholds, max_level, max_faces, "
                          "budget, pose, camera)");

  Request r;
  if (j.contains("variant")) {
    const Json& v = j["variant"];
    if (!v.is_string()) bad("variant", "expected a string");
    r.variant = find_variant(v.get<std::string>(), "variant");
  }
  const Variant& variant = variants_[r.variant];
  const Model& model = *variant.model;
  r.q = variant.q;
  if (j.contains("params")) {
    const Json& p = j["params"];
    if (!p.is_object()) bad("params", "expected an object {name: value}");
    for (const auto& [name, value] : p.items()) {
      const auto& ps = model.parameters();
      const auto it = std::find_if(ps.begin(), ps.end(), [&](const Parameter& x) { return x.name == name; });
      if (it == ps.end()) {
        std::vector<std::string> names;
        for (const Parameter& x : ps) names.push_back(x.name);
        bad("params." + name, "unknown parameter (known: " + names_of(names) + ")");
      }
      r.q[static_cast<std::size_t>(it - ps.begin())] = number_in(value, "params." + name, it->min, it->max, false);
    }
  }
  r.strategy = find_strategy("contour");
  if (j.contains("strategy")) {
    const Json& s = j["strategy"];
    if (!s.is_string()) bad("strategy", "expected a string");
    r.strategy = find_strategy(s.get<std::string>());
    if (r.strategy == nullptr) {
      std::vector<std::string> names;
      for (const StrategySpec& x : strategies()) names.emplace_back(x.name);
      bad("strategy", "unknown strategy '" + s.get<std::string>() + "' (known: " + names_of(names) + ")");
    }
  }
  const auto& specs = r.strategy->thresholds;
  for (const ThresholdSpec& t : specs) r.thresholds.push_back(t.default_value);
  bool boundary_given = false;
  if (j.contains("thresholds")) {
    const Json& t = j["thresholds"];
    if (!t.is_object()) bad("thresholds", "expected an object {name: value}");
    for (const auto& [name, value] : t.items()) {
      const auto it = std::find_if(specs.begin(), specs.end(), [&](const ThresholdSpec& x) { return name == x.name; });
      if (it == specs.end()) {
        std::vector<std::string> names;
        for (const ThresholdSpec& x : specs) names.emplace_back(x.name);
        bad("thresholds." + name, std::string("not a threshold of ") + r.strategy->name + " (its thresholds: " +
                                      names_of(names) + ")");
      }
      r.thresholds[static_cast<std::size_t>(it - specs.begin())] =
          number_in(value, "thresholds." + name, it->min, it->max, it->integer);
      boundary_given = boundary_given || name == "boundary_angle";
    }
  }
  const std::string_view strategy = r.strategy->name;
  if (strategy == "normals" && !boundary_given) r.thresholds[1] = r.thresholds[0];
  if (strategy == "contour" && r.thresholds[0] == 0 && r.thresholds[1] == 0)
    bad("thresholds", "contour needs avg_error or max_error above 0");
  r.max_level = limits_.max_level;
  if (j.contains("max_level"))
    r.max_level = static_cast<Level>(number_in(j["max_level"], "max_level", 0, limits_.max_level, true));
  r.max_faces = limits_.max_faces;
  if (j.contains("max_faces"))
    r.max_faces = static_cast<std::size_t>(
        number_in(j["max_faces"], "max_faces", 1, static_cast<double>(limits_.max_faces), true));

  if (j.contains("budget")) {
    const double b = number_in(j["budget"], "budget", 0, static_cast<double>(r.max_faces), true);
    r.budget = static_cast<std::size_t>(b);
  }
  if (j.contains("pose") || j.contains("camera")) {
    if (!j.contains("pose")) bad("pose", "missing: a camera needs its pose (rotation, translation)");
    if (!j.contains("camera")) bad("camera", "missing: a pose needs its camera (focal, cx, cy, width, height)");
    r.camera = parse_camera(j["pose"], j["camera"]);
  }
  if (r.strategy->needs_camera && !r.camera)
    bad("camera", std::string("the strategy '") + r.strategy->name +
                      "' needs the camera: \"pose\": {rotation, translation} and \"camera\": {focal, cx, cy, width, "
                      "height}");

  // The camera and the budget are inputs like q, not part of the setting: a moving camera
  // re-adapts one mesh incrementally.
  r.key = variant.name + '\n' + r.strategy->name;
  for (double t : r.thresholds) r.key += '\n' + key_number(t);
  r.key += '\n' + std::to_string(r.max_level) + '\n' + std::to_string(r.max_faces);
  return r;
}

std::size_t Viewer::find_variant(const std::string& name, const std::string& field) const {
  const auto it = std::find_if(variants_.begin(), variants_.end(), [&](const Variant& x) { return x.name == name; });
  if (it == variants_.end()) {
    std::vector<std::string> names;
    for (const Variant& x : variants_) names.push_back(x.name);
    bad(field, "unknown variant '" + name + "' (known: " + names_of(names) + ")");
  }
  return static_cast<std::size_t>(it - variants_.begin());
}

namespace {

/// The entry of `key` in an LRU map of shared entries (created if absent, stamped as the most
/// recently used), the least recently used others dropped beyond `cap`; an entry dropped while
/// in use lives until its user lets it go. The caller holds the map's mutex.
template <class Entry>
std::shared_ptr<Entry> lru_entry(std::unordered_map<std::string, std::shared_ptr<Entry>>& map, const std::string& key,
                                 std::uint64_t& clock, std::size_t cap) {
  auto& slot = map[key];
  if (!slot) slot = std::make_shared<Entry>();
  slot->last_used = ++clock;
  std::shared_ptr<Entry> entry = slot;
  while (map.size() > cap) {
    auto oldest = map.end();
    for (auto it = map.begin(); it != map.end(); ++it)
      if (it->second != entry && (oldest == map.end() || it->second->last_used < oldest->second->last_used))
        oldest = it;
    map.erase(oldest);
  }
  return entry;
}

}  // namespace

std::shared_ptr<Viewer::State> Viewer::state_for(const std::string& key) {
  const std::lock_guard lock(states_mutex_);
  return lru_entry(states_, key, clock_, limits_.max_states);
}

std::size_t Viewer::n_states() const {
  const std::lock_guard lock(states_mutex_);
  return states_.size();
}

std::string Viewer::adapt(std::string_view body) {
  const auto t0 = Clock::now();
  return adapt(parse(body), Json::object(), t0);
}

std::string Viewer::adapt(const Request& r, Json extra, Clock::time_point t0) {
  const Variant& variant = variants_[r.variant];
  const std::shared_ptr<State> state = state_for(r.key);
  const std::lock_guard lock(state->mutex);
  AdaptiveStats s, view;  // view: set_view's, when the camera moved
  const bool incremental = state->model != nullptr;
  const bool view_dependent = r.strategy->needs_camera;
  bool moved = false;
  const auto same_camera = [](const ViewCamera& a, const ViewCamera& b) {
    return a.rotation == b.rotation && a.translation == b.translation && a.focal == b.focal && a.cx == b.cx &&
           a.cy == b.cy && a.width == b.width && a.height == b.height && a.near == b.near;
  };
  const auto add = [](AdaptiveStats& total, const AdaptiveStats& x) {
    total.seconds += x.seconds;
    total.field_evaluations += x.field_evaluations;
    total.adapt.splits += x.adapt.splits;
    total.adapt.welds += x.adapt.welds;
  };
  try {
    if (!incremental) {
      AdaptOptions options;
      options.max_level = r.max_level;
      options.max_faces = r.max_faces;
      auto model = std::make_unique<AdaptiveModel>(variant.model, variant.base,
                                                   make_criterion(*r.strategy, r.thresholds, r.camera), options, r.q);
      try {
        model->set_budget(r.budget);
      } catch (const InvalidInput& e) {
        throw RequestError(400, "budget", e.what());  // "budget: 10 faces is below the base's 32 ..."
      }
      state->model = std::move(model);
      s = state->model->adapt();
    } else {
      AdaptiveModel& am = *state->model;
      if (r.budget != am.budget()) {
        try {
          am.set_budget(r.budget);
        } catch (const InvalidInput& e) {
          throw RequestError(400, "budget", e.what());  // the state is unchanged
        }
      }
      // The camera first (re-ranking the fronts, re-projecting the cached samples), then q.
      if (view_dependent && !(state->camera && same_camera(*state->camera, *r.camera))) {
        view = am.set_view(*r.camera);
        moved = true;
      }
      s = state->q != r.q ? am.set_parameters(r.q) : am.adapt();
      if (moved) add(s, view);
    }
    state->q = r.q;
    if (view_dependent) state->camera = r.camera;
  } catch (const RequestError&) {
    throw;  // a budget below the base's faces: nothing changed
  } catch (...) {
    state->model.reset();  // a half-adapted state is not re-used
    throw;
  }
  const AdaptiveModel& am = *state->model;
  Json params = Json::object();
  for (std::size_t k = 0; k < r.q.size(); ++k) params[variant.model->parameters()[k].name] = r.q[k];
  Json thresholds = Json::object();
  for (std::size_t k = 0; k < r.thresholds.size(); ++k) thresholds[r.strategy->thresholds[k].name] = r.thresholds[k];
  Json stats{{"variant", variant.name},
             {"strategy", r.strategy->name},
             {"parameters", params},
             {"thresholds", thresholds},
             {"vertices", am.mesh().n_vertices()},
             {"faces", am.mesh().n_faces()},
             {"max_level", am.hierarchy().max_level()},
             {"seconds", s.seconds},
             {"splits", s.adapt.splits},
             {"welds", s.adapt.welds},
             {"field_evaluations", s.field_evaluations},
             {"stop", s.adapt.stop_reason()},
             {"incremental", incremental},
             {"budget", am.budget()},
             {"base_faces", am.adaptive_mesh().base_faces()},
             {"caps", {{"max_faces", r.max_faces}, {"max_level", r.max_level}}}};
  if (view_dependent)
    stats["view"] = {{"moved", moved},
                     {"splits", view.adapt.splits},
                     {"welds", view.adapt.welds},
                     {"seconds", view.seconds},
                     {"field_evaluations", view.field_evaluations}};
  for (auto& [key, value] : extra.items()) stats[key] = std::move(value);
  stats["server_seconds"] = seconds_since(t0);  // up to the encoding
  return encode_mesh(am.mesh(), std::move(stats), variant.openings.get());
}

// ---- fitting --------------------------------------------------------------------------------

namespace {

/// The field of a parse_landmarks message "request: $.points[3][0]: what": "body.points[3][0]"
/// ("body" for "$"); "body" when the message has no JSON path.
std::string landmarks_field(const std::string& message, const std::string& source) {
  const std::string prefix = source + ": $";
  if (message.rfind(prefix, 0) != 0) return "body";
  const std::size_t end = message.find(": ", prefix.size());
  return "body" + message.substr(prefix.size(), end == std::string::npos ? std::string::npos : end - prefix.size());
}

}  // namespace

bool Viewer::can_fit() const noexcept {
  return std::any_of(variants_.begin(), variants_.end(), [](const Variant& v) { return v.fit != nullptr; });
}

std::string Viewer::fit(std::string_view body, const std::multimap<std::string, std::string>& query) const {
  const auto t0 = Clock::now();
  std::size_t index = 0;
  vision::FitOptions options;
  bool partial = false;  // some group held
  for (const auto& [key, value] : query) {
    if (query.count(key) > 1) bad(key, "given more than once");
    if (key == "variant") {
      index = find_variant(value, "variant");
    } else if (key == "free") {
      try {
        vision::set_free_groups(options, value);
      } catch (const InvalidInput& e) {
        bad("free", e.what());
      }
      partial = !(options.free_pose && options.free_camera && options.free_expression && options.free_identity);
    } else {
      bad(key, "unknown query parameter (expected variant, free)");
    }
  }
  const Variant& variant = variants_[index];
  if (!variant.fit)
    throw RequestError(409, "variant",
                       "variant: '" + variant.name + "' is not a face model: POST /api/fit fits the face's 468 " +
                           "MediaPipe landmarks, so it needs the face (adm serve without a MODEL)");
  const std::string source = "request";
  vision::Landmarks landmarks;
  try {
    landmarks = vision::parse_landmarks(body, source);
  } catch (const InvalidInput& e) {
    throw RequestError(400, landmarks_field(e.what(), source), e.what());
  }
  vision::FitResult result;
  try {
    result = vision::fit(*variant.fit->landmarks, landmarks, options);
  } catch (const InvalidInput& e) {  // too few landmarks for the unknowns, a pose held without one
    throw RequestError(400, partial ? "free" : "body", e.what());
  }
  Json j = Json::parse(vision::format_fit(result));
  j["variant"] = variant.name;
  j["landmarks_used"] = landmarks.n_present();
  j["triangles"] = variant.fit->triangles;
  j["server_seconds"] = seconds_since(t0);
  return j.dump();
}

// ---- webcam tracking ------------------------------------------------------------------------

std::shared_ptr<Viewer::Session> Viewer::session_for(const std::string& id) {
  const std::lock_guard lock(sessions_mutex_);
  return lru_entry(sessions_, id, session_clock_, limits_.max_sessions);
}

std::size_t Viewer::n_sessions() const {
  const std::lock_guard lock(sessions_mutex_);
  return sessions_.size();
}

std::string Viewer::track(std::string_view body) {
  const auto t0 = Clock::now();
  const Json j = parse_body(body);
  const Request r = parse(j, true);
  for (const char* key : {"session", "time", "landmarks"})
    if (!j.contains(key)) bad(key, "missing (POST /api/track needs session, time and landmarks)");
  const Json& sid = j["session"];
  if (!sid.is_string()) bad("session", "expected a string");
  const std::string id = sid.get<std::string>();
  if (id.empty() || id.size() > 64 || !std::all_of(id.begin(), id.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
      }))
    bad("session", "expected 1 to 64 characters among A-Z a-z 0-9 _ -");
  const double time = number_in(j["time"], "time", -1e9, 1e9, false);
  bool reset = false;
  if (j.contains("reset")) {
    if (!j["reset"].is_boolean()) bad("reset", "expected true or false");
    reset = j["reset"].get<bool>();
  }
  std::optional<vision::Landmarks> landmarks;
  if (!j["landmarks"].is_null()) {
    const std::string source = "landmarks";
    try {
      landmarks = vision::parse_landmarks(j["landmarks"].dump(), source);
    } catch (const InvalidInput& e) {
      // "landmarks: $.points[3][0]: what" names the field "landmarks.points[3][0]"
      std::string field = landmarks_field(e.what(), source);
      field.replace(0, 4, "landmarks");
      throw RequestError(400, field, e.what());
    }
  }

  if (!can_fit())
    throw RequestError(409, "variant",
                       "POST /api/track tracks the face's 468 MediaPipe landmarks, so it needs the face (adm serve "
                       "without a MODEL)");
  const Variant& tracked_variant = variants_[track_variant_];
  const vision::LandmarkModel& lm = *tracked_variant.fit->landmarks;
  const std::shared_ptr<Session> session = session_for(id);
  const std::unique_lock lock(session->mutex, std::try_to_lock);
  if (!lock.owns_lock())
    throw RequestError(429, "session",
                       "session: '" + id + "' is still being served its previous frame: send one frame at a time "
                       "(drop frames while a request is in flight)");
  if (reset || !session->tracker) {
    session->tracker = std::make_unique<vision::Tracker>(lm);
    session->last_time.reset();
    session->frames = session->tracked = 0;
  }
  if (session->last_time && !(time > *session->last_time))
    bad("time", detail::concat(time, " s does not follow the session's previous frame at ", *session->last_time,
                               " s (times must increase; send \"reset\": true to start over)"));
  const auto t_fit = Clock::now();
  vision::TrackedFrame f;
  try {
    f = session->tracker->track(landmarks ? &*landmarks : nullptr, time);
  } catch (const InvalidInput& e) {  // landmarks the fit cannot use (too few, a size of 0)
    throw RequestError(400, "landmarks", e.what());
  }
  const double fit_seconds = seconds_since(t_fit);
  session->last_time = time;
  ++session->frames;
  if (f.tracked) ++session->tracked;

  // Retargeting: the filtered parameters the requested variant shares by name replace its own.
  Request adapted = r;
  Json filtered = Json::object(), applied = Json::object();
  const auto& tracked_params = lm.model().parameters();
  const auto& params = variants_[r.variant].model->parameters();
  if (!f.q.empty()) {
    for (std::size_t k = 0; k < tracked_params.size(); ++k) {
      filtered[tracked_params[k].name] = f.q[k];
      const auto it = std::find_if(params.begin(), params.end(),
                                   [&](const Parameter& p) { return p.name == tracked_params[k].name; });
      if (it == params.end()) continue;
      const double x = std::clamp(f.q[k], it->min, it->max);
      adapted.q[static_cast<std::size_t>(it - params.begin())] = x;
      applied[it->name] = x;
    }
  }
  Json track{{"session", id},
             {"time", time},
             {"status", f.status},
             {"tracked", f.tracked},
             {"started", !f.q.empty()},
             {"frames", session->frames},
             {"frames_tracked", session->tracked},
             {"tracking_variant", tracked_variant.name},
             {"parameters", filtered},
             {"applied", applied},
             {"identity_held", f.identity_held},
             {"fit_seconds", fit_seconds}};
  if (!f.q.empty()) {
    track["pose"] = {{"yaw", f.angles.yaw},
                     {"pitch", f.angles.pitch},
                     {"roll", f.angles.roll},
                     {"translation", {f.pose.translation.x(), f.pose.translation.y(), f.pose.translation.z()}}};
  }
  if (f.has_fit) {
    track["residual_rms"] = f.fit.rms;
    track["focal"] = f.fit.camera.focal;
  }
  return adapt(adapted, Json{{"track", std::move(track)}}, t0);
}

std::optional<std::filesystem::path> Viewer::texture(std::string_view variant) const {
  for (const Variant& v : variants_)
    if (v.name == variant && !v.texture.empty()) return v.texture;
  return std::nullopt;
}

// ---- static files ---------------------------------------------------------------------------

std::optional<std::filesystem::path> resolve_static(const std::filesystem::path& root, std::string_view path) {
  if (path.empty() || path.front() != '/') return std::nullopt;
  if (path.find('\0') != std::string_view::npos || path.find('\\') != std::string_view::npos) return std::nullopt;
  std::string rel(path.substr(1));
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  std::filesystem::path joined = root;
  for (std::size_t start = 0; start <= rel.size();) {
    const std::size_t end = std::min(rel.find('/', start), rel.size());
    const std::string_view segment = std::string_view(rel).substr(start, end - start);
    // Empty, "." and ".." segments and dot files never name a file to serve.
    if (segment.empty() || segment.front() == '.') return std::nullopt;
    joined /= segment;
    start = end + 1;
  }
  std::error_code ec;
  const std::filesystem::path real_root = std::filesystem::canonical(root, ec);
  if (ec) return std::nullopt;
  const std::filesystem::path real = std::filesystem::canonical(joined, ec);  // follows symlinks
  if (ec) return std::nullopt;
  const auto [r, p] = std::mismatch(real_root.begin(), real_root.end(), real.begin(), real.end());
  if (r != real_root.end() || p == real.end()) return std::nullopt;  // not strictly inside the root
  if (!std::filesystem::is_regular_file(real, ec)) return std::nullopt;
  return real;
}

// ---- photos ---------------------------------------------------------------------------------

std::map<std::string, std::filesystem::path> list_photos(const std::filesystem::path& dir) {
  std::map<std::string, std::filesystem::path> out;
  std::error_code ec;
  if (dir.empty() || !std::filesystem::is_directory(dir, ec)) return out;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const bool ok_chars = !name.empty() && name.front() != '.' && std::all_of(name.begin(), name.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
    });
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ok_chars && (ext == ".png" || ext == ".jpg" || ext == ".jpeg") && entry.is_regular_file(ec))
      out.emplace(name, entry.path());
  }
  return out;
}

// ---- the API, without HTTP --------------------------------------------------------------------

namespace {

std::string error_json(const std::string& message, const std::string& field) {
  Json j{{"error", message}};
  if (!field.empty()) j["field"] = field;
  // Messages quote what the client sent (a Host, a path, a query value), which need not be
  // UTF-8: replaced (U+FFFD), never thrown about (found by fuzz_serve).
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

ApiResponse error_response(int status, const std::string& message, const std::string& field = "") {
  return {status, "application/json", error_json(message, field), {}};
}

std::optional<std::string> read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) return std::nullopt;
  return std::move(os).str();
}

const char* content_type(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".html") return "text/html; charset=utf-8";
  // Not text/javascript: cpp-httplib compresses text/* (and exactly "application/javascript")
  // for clients that accept it, with brotli at its slowest quality, which takes seconds for
  // three.js's megabyte; a local viewer gains nothing from it.
  if (ext == ".js" || ext == ".mjs") return "application/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".wasm") return "application/wasm";  // WebAssembly.instantiateStreaming needs it
  if (ext == ".txt" || ext == ".md" || ext == ".LICENSE") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

struct HostPort {
  std::string name;  // lower case, without an IPv6 literal's brackets
  int port = -1;     // -1: none given
  bool ok = false;
};

/// "name", "name:port", "[v6]" or "[v6]:port", as a Host header gives them.
HostPort split_host(std::string_view host) {
  HostPort out;
  std::string_view name = host, port;
  if (!host.empty() && host.front() == '[') {
    const std::size_t close = host.find(']');
    if (close == std::string_view::npos) return out;
    name = host.substr(1, close - 1);
    const std::string_view rest = host.substr(close + 1);
    if (!rest.empty()) {
      if (rest.front() != ':') return out;
      port = rest.substr(1);
      if (port.empty()) return out;
    }
  } else if (const std::size_t colon = host.find(':'); colon != std::string_view::npos) {
    name = host.substr(0, colon);
    port = host.substr(colon + 1);
    if (port.empty() || port.find(':') != std::string_view::npos) return out;
  }
  if (name.empty()) return out;
  if (!port.empty()) {
    if (port.size() > 5 || !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return out;
    out.port = std::stoi(std::string(port));
    if (out.port > 65535) return out;
  }
  out.name = lower(name);
  out.ok = true;
  return out;
}

bool is_ip_literal(const std::string& name) {
  std::array<unsigned char, 16> buf{};
  return ::inet_pton(AF_INET, name.c_str(), buf.data()) == 1 || ::inet_pton(AF_INET6, name.c_str(), buf.data()) == 1;
}

bool is_wildcard(const std::string& host) { return host.empty() || host == "0.0.0.0" || host == "::"; }

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

/// The bound address as a Host header names it: lower case, without brackets.
std::string bound_name(const std::string& host) {
  std::string h = lower(host);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  return h;
}

}  // namespace

Api::Api(Viewer& viewer, const ServeOptions& options)
    : viewer_(viewer), options_(options), photos_(list_photos(options.photos_dir)), port_(options.port) {
  std::error_code ec;
  root_ = std::filesystem::canonical(options.web_root, ec);
  ADM_CHECK(!ec && std::filesystem::is_directory(root_, ec), "adm serve: the web root ", options.web_root.string(),
            " is not a directory");
  for (std::string& h : options_.allowed_hosts) h = bound_name(h);
}

void Api::set_port(int port) { port_ = port; }

bool Api::host_allowed(std::string_view host) const {
  const HostPort hp = split_host(host);
  if (!hp.ok) return false;
  if (hp.port != (hp.port == -1 ? -1 : port_) || (hp.port == -1 && port_ != 80)) return false;
  const std::string bound = bound_name(options_.host);
  if (hp.name == bound) return true;
  if (hp.name == "localhost" && (is_loopback(bound) || is_wildcard(bound))) return true;
  // Bound to every interface: any address of the machine. A rebinding attack needs a name.
  if (is_wildcard(bound) && is_ip_literal(hp.name)) return true;
  return std::find(options_.allowed_hosts.begin(), options_.allowed_hosts.end(), hp.name) !=
         options_.allowed_hosts.end();
}

std::optional<ApiResponse> Api::screen(const ApiRequest& request) const {
  if (request.host.empty())
    return error_response(403, "no Host header: adm serve answers requests for its own address only", "host");
  if (!host_allowed(request.host))
    return error_response(403,
                          "Host '" + request.host + "' is not this server's address (" + options_.host + ":" +
                              std::to_string(port_) + "); see adm serve --allow-host",
                          "host");
  const bool post = request.method == "POST", preflight = request.method == "OPTIONS";
  if ((post || preflight) && !request.origin.empty()) {
    const std::string origin = lower(request.origin);
    const bool same = origin == "http://" + lower(request.host);
    const bool allowed = !options_.allow_origin.empty() && origin == lower(options_.allow_origin);
    if (!same && !allowed)
      return error_response(403, "cross-origin requests from '" + request.origin + "' are not allowed (see adm serve --allow-origin)",
                            "origin");
  }
  if (post) {
    const std::string_view ct = request.content_type;
    const std::string media = lower(trim(ct.substr(0, std::min(ct.find(';'), ct.size()))));
    if (media != "application/json")
      return error_response(415,
                            "POST " + request.path + " takes Content-Type: application/json, not '" +
                                request.content_type + "'",
                            "content-type");
  }
  return std::nullopt;
}

void Api::add_cors(const ApiRequest& request, ApiResponse& response) const {
  if (options_.allow_origin.empty() || request.origin.empty() || lower(request.origin) != lower(options_.allow_origin))
    return;
  response.headers.emplace_back("Access-Control-Allow-Origin", options_.allow_origin);
  response.headers.emplace_back("Vary", "Origin");
}

Json Api::photos_json() const {
  Json list = Json::array();
  for (const auto& [name, path] : photos_) list.push_back({{"name", name}, {"url", "api/photos/" + name}});
  return list;
}

ApiResponse Api::handle(const ApiRequest& request) {
  ApiResponse response;
  if (auto refused = screen(request)) {
    response = std::move(*refused);
  } else {
    try {
      response = route(request);
    } catch (const RequestError& e) {
      response = error_response(e.status(), e.what(), e.field());
    } catch (const InvalidInput& e) {
      response = error_response(400, e.what());
    } catch (const std::exception& e) {
      response = error_response(500, std::string("internal error: ") + e.what());
    }
  }
  add_cors(request, response);
  return response;
}

ApiResponse Api::route(const ApiRequest& request) {
  const std::string& path = request.path;
  const bool get = request.method == "GET" || request.method == "HEAD";
  const auto under = [&](std::string_view prefix) -> std::optional<std::string> {
    if (path.size() <= prefix.size() || path.compare(0, prefix.size(), prefix) != 0) return std::nullopt;
    std::string rest = path.substr(prefix.size());
    if (rest.find('/') != std::string::npos) return std::nullopt;
    return rest;
  };
  if (request.method == "OPTIONS") {
    ApiResponse r{204, "", "", {{"Allow", "GET, HEAD, POST, OPTIONS"}}};
    if (!options_.allow_origin.empty() && lower(request.origin) == lower(options_.allow_origin)) {
      r.headers.emplace_back("Access-Control-Allow-Methods", "GET, POST");
      r.headers.emplace_back("Access-Control-Allow-Headers", "Content-Type");
      r.headers.emplace_back("Access-Control-Max-Age", "600");
    }
    return r;
  }
  if (request.method == "POST") {
    if (path == "/api/adapt") return {200, "application/octet-stream", viewer_.adapt(request.body), {}};
    // With a charset: cpp-httplib compresses exactly "application/json" with its slowest
    // brotli, which is slower than sending the answer's tens of kilobytes on a local link.
    if (path == "/api/fit") return {200, "application/json; charset=utf-8", viewer_.fit(request.body, request.query), {}};
    if (path == "/api/track") return {200, "application/octet-stream", viewer_.track(request.body), {}};
    return error_response(404, "POST " + path + ": not found", "path");
  }
  if (!get) {
    ApiResponse r = error_response(405, request.method + " " + path + ": adm serve answers GET and POST", "method");
    r.headers.emplace_back("Allow", "GET, HEAD, POST, OPTIONS");
    return r;
  }
  if (path == "/api/model") {
    Json j = viewer_.describe();
    j["caps"]["max_body_bytes"] = options_.max_body_bytes;
    j["can_fit"] = viewer_.can_fit();
    j["photos"] = photos_json();
    return {200, "application/json", j.dump(), {}};
  }
  if (path == "/api/adapt" || path == "/api/fit" || path == "/api/track") {
    ApiResponse r = error_response(405,
                                   path == "/api/fit"     ? "POST /api/fit with an adm-landmarks JSON body"
                                   : path == "/api/track" ? "POST /api/track with a JSON body"
                                                          : "POST /api/adapt with a JSON body",
                                   "method");
    r.headers.emplace_back("Allow", "POST");
    return r;
  }
  if (path == "/api/photos") return {200, "application/json", Json{{"photos", photos_json()}}.dump(), {}};
  if (const auto name = under("/api/photos/")) {
    const auto it = photos_.find(*name);
    if (it == photos_.end()) return error_response(404, "no photo named '" + *name + "'", "photo");
    auto bytes = read_file(it->second);
    if (!bytes) return error_response(500, "cannot read the photo '" + *name + "'");
    return {200, content_type(it->second), std::move(*bytes), {}};
  }
  if (const auto name = under("/api/texture/")) {
    const auto file = viewer_.texture(*name);
    if (!file) return error_response(404, "no texture for variant '" + *name + "'", "variant");
    auto bytes = read_file(*file);
    if (!bytes) return error_response(500, "cannot read the texture of '" + *name + "'");
    return {200, "image/png", std::move(*bytes), {}};
  }
  if (path == "/api" || path.rfind("/api/", 0) == 0) return error_response(404, "no such API endpoint: " + path, "path");
  const auto file = resolve_static(root_, path);
  if (!file) return error_response(404, "not found: " + path, "path");
  auto bytes = read_file(*file);
  if (!bytes) return error_response(404, "not found: " + path, "path");
  return {200, content_type(*file), std::move(*bytes), {}};
}

// ---- HTTP -----------------------------------------------------------------------------------

namespace {

void send(httplib::Response& res, ApiResponse&& r) {
  res.status = r.status;
  for (const auto& [name, value] : r.headers) res.set_header(name.c_str(), value);
  if (!r.content_type.empty()) res.set_content(std::move(r.body), r.content_type.c_str());
}

void send_error(httplib::Response& res, int status, const std::string& message, const std::string& field = "") {
  send(res, error_response(status, message, field));
}

/// "address port" of a socket's peer, as cpp-httplib writes Request::remote_addr and
/// remote_port (numeric host); empty if the socket has none.
std::string peer_key(int fd) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  if (::getpeername(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return {};
  std::array<char, NI_MAXHOST> host{};
  std::array<char, NI_MAXSERV> serv{};
  if (::getnameinfo(reinterpret_cast<sockaddr*>(&addr), len, host.data(), host.size(), serv.data(), serv.size(),
                    NI_NUMERICHOST | NI_NUMERICSERV) != 0)
    return {};
  return std::string(host.data()) + ' ' + serv.data();
}

int local_port(int fd) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return -1;
  if (addr.ss_family == AF_INET) return ntohs(reinterpret_cast<const sockaddr_in*>(&addr)->sin_port);
  if (addr.ss_family == AF_INET6) return ntohs(reinterpret_cast<const sockaddr_in6*>(&addr)->sin6_port);
  return -1;
}

}  // namespace

/// The server's connections, watched against slow clients. cpp-httplib's read timeout bounds
/// one read, so a client sending a byte a second would hold a thread for ever; this bounds the
/// time a connection takes to send a whole request. A thread looks at the process's sockets
/// on the bound port every 100 ms and shuts down (shutdown(2): the serving thread's read
/// returns and cpp-httplib closes it) each connection that has been receiving a request for
/// longer than request_timeout_seconds, and the newest connections beyond max_connections.
/// A connection is "receiving" from when it is first seen, or its previous answer was sent
/// (the logger), until its request is read in full (the handlers); its handler and the
/// writing of the answer (bounded by the write timeout) are not counted.
class ConnectionWatch {
 public:
  ConnectionWatch(double timeout_seconds, std::size_t max_connections)
      : timeout_(timeout_seconds), max_(max_connections) {}
  ~ConnectionWatch() { stop(); }
  ConnectionWatch(const ConnectionWatch&) = delete;
  ConnectionWatch& operator=(const ConnectionWatch&) = delete;

  void start(int port) {
    port_ = port;
    thread_ = std::thread([this] { run(); });
  }
  void stop() {
    {
      const std::lock_guard lock(mutex_);
      done_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  /// The request of peer (remote_addr, remote_port) has been read: its handler runs.
  void handling(const std::string& addr, int port) { mark(addr + ' ' + std::to_string(port), false); }
  /// Its answer has been sent: it may send another request.
  void answered(const std::string& addr, int port) { mark(addr + ' ' + std::to_string(port), true); }

 private:
  struct Connection {
    int fd = -1;
    bool receiving = true;
    Clock::time_point since = Clock::now();
    std::uint64_t order = 0;  // when first seen
    bool cut = false;
  };

  void mark(const std::string& key, bool receiving) {
    const std::lock_guard lock(mutex_);
    Connection& c = connections_[key];
    if (c.order == 0) c.order = ++seen_;
    c.receiving = receiving;
    c.since = Clock::now();
  }

  void cut(Connection& c, const std::string& key) {
    // The fd may have been closed and reused since the scan: shut it down only if it is still
    // this peer's connection to this port.
    if (c.fd >= 0 && local_port(c.fd) == port_ && peer_key(c.fd) == key) ::shutdown(c.fd, SHUT_RDWR);
    c.cut = true;
  }

  void scan() {
    std::map<std::string, int> now_open;  // peer -> fd
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
      const std::string name = entry.path().filename().string();
      int fd = -1;
      if (std::from_chars(name.data(), name.data() + name.size(), fd).ec != std::errc() || fd < 0) continue;
      struct stat st{};
      if (::fstat(fd, &st) != 0 || !S_ISSOCK(st.st_mode) || local_port(fd) != port_) continue;
      std::string key = peer_key(fd);
      if (!key.empty()) now_open.emplace(std::move(key), fd);
    }
    const auto t = Clock::now();
    const std::lock_guard lock(mutex_);
    for (auto it = connections_.begin(); it != connections_.end();)
      it = now_open.contains(it->first) ? std::next(it) : connections_.erase(it);
    for (const auto& [key, fd] : now_open) {
      Connection& c = connections_[key];
      if (c.order == 0) c.order = ++seen_;
      c.fd = fd;
    }
    std::vector<std::pair<std::uint64_t, std::string>> open;
    for (auto& [key, c] : connections_) {
      if (c.cut) continue;
      if (c.receiving && std::chrono::duration<double>(t - c.since).count() > timeout_) cut(c, key);
      else open.emplace_back(c.order, key);
    }
    if (open.size() > max_) {
      std::sort(open.begin(), open.end());
      for (std::size_t k = max_; k < open.size(); ++k) cut(connections_[open[k].second], open[k].second);
    }
  }

  void run() {
    std::unique_lock lock(mutex_);
    while (!done_) {
      lock.unlock();
      scan();
      lock.lock();
      wake_.wait_for(lock, std::chrono::milliseconds(100), [this] { return done_; });
    }
  }

  double timeout_;
  std::size_t max_;
  int port_ = -1;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool done_ = false;
  std::map<std::string, Connection> connections_;
  std::uint64_t seen_ = 0;
  std::thread thread_;
};

struct HttpServer::Impl {
  Api api;
  httplib::Server server;
  ConnectionWatch watch;
  int port = -1;  // once bound

  Impl(Viewer& v, const ServeOptions& o)
      : api(v, o), watch(o.request_timeout_seconds, o.max_connections) {
    ADM_CHECK(o.request_timeout_seconds > 0 && o.io_timeout_seconds > 0, "adm serve: timeouts must be positive");
    ADM_CHECK(o.max_connections >= 1, "adm serve: max_connections must be at least 1");
    routes();
  }

  const ServeOptions& options() const { return api.options(); }

  /// The request body, read here rather than by cpp-httplib, which applies its payload limit
  /// only to bodies with a Content-Length: a chunked body is capped too, the rest of it drained
  /// unkept. nullopt after answering 413 or 400.
  std::optional<std::string> read_body(const httplib::Request& req, httplib::Response& res,
                                       const httplib::ContentReader& reader) const {
    const std::size_t max_bytes = options().max_body_bytes;
    std::string body;
    // A Content-Length over the limit makes cpp-httplib's reader fail without reading.
    bool too_large = req.get_header_value<std::uint64_t>("Content-Length") > max_bytes;
    const bool read = reader([&](const char* data, std::size_t n) {
      if (too_large || body.size() + n > max_bytes) {
        too_large = true;
        return true;
      }
      body.append(data, n);
      return true;
    });
    if (too_large) {
      send_error(res, 413, detail::concat("request body larger than ", max_bytes, " bytes"), "body");
      return std::nullopt;
    }
    if (!read) {
      send_error(res, 400, "could not read the request body", "body");
      return std::nullopt;
    }
    return body;
  }

  static ApiRequest api_request(const httplib::Request& req) {
    ApiRequest r;
    r.method = req.method;
    r.path = req.path;
    r.query = req.params;
    r.host = req.get_header_value("Host");
    r.origin = req.get_header_value("Origin");
    r.content_type = req.get_header_value("Content-Type");
    return r;
  }

  void serve(const httplib::Request& req, httplib::Response& res) {
    watch.handling(req.remote_addr, req.remote_port);
    send(res, api.handle(api_request(req)));
  }

  void routes() {
    const ServeOptions& o = options();
    server.set_payload_max_length(o.max_body_bytes);
    server.set_default_headers({{"Cache-Control", "no-store"}, {"X-Content-Type-Options", "nosniff"}});
    const auto usec = [](double s) { return std::chrono::microseconds(static_cast<std::int64_t>(s * 1e6)); };
    server.set_read_timeout(usec(o.io_timeout_seconds));
    server.set_write_timeout(usec(o.io_timeout_seconds));
    server.set_keep_alive_timeout(static_cast<time_t>(std::max(1.0, std::min(5.0, o.request_timeout_seconds))));
    // One thread per connection served at once, and a spare: the watch cuts those beyond.
    const std::size_t threads = o.max_connections + 1;
    server.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    const auto plain = [this](const httplib::Request& req, httplib::Response& res) { serve(req, res); };
    server.Get(".*", plain);
    server.Options(".*", plain);
    server.Put(".*", plain);
    server.Delete(".*", plain);
    server.Patch(".*", plain);
    server.Post(".*", [this](const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader) {
      // Screened before the body is read: a refused post costs no more than its headers.
      ApiRequest r = api_request(req);
      if (auto refused = api.screen(r)) {
        watch.handling(req.remote_addr, req.remote_port);
        res.set_header("Connection", "close");  // its body is left unread
        return send(res, std::move(*refused));
      }
      auto body = read_body(req, res, reader);
      watch.handling(req.remote_addr, req.remote_port);
      if (!body) return;
      r.body = std::move(*body);
      send(res, api.handle(r));
    });
    server.set_logger([this](const httplib::Request& req, const httplib::Response&) {
      watch.answered(req.remote_addr, req.remote_port);
    });
    server.set_error_handler(httplib::Server::HandlerWithResponse(
        [this](const httplib::Request& req, httplib::Response& res) -> httplib::Server::HandlerResponse {
      if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;  // ours, already JSON
      const std::size_t max_bytes = options().max_body_bytes;
      if (res.status == 413)
        res.set_content(error_json(detail::concat("request body larger than ", max_bytes, " bytes"), "body"),
                        "application/json");
      else if (res.status == 400)  // cpp-httplib's own: a malformed request, or a chunked body over the limit
        res.set_content(error_json(detail::concat("malformed request, a header line over 8 KiB, or a body larger than ",
                                                  max_bytes, " bytes"),
                                   "body"),
                        "application/json");
      else if (res.status == 404)
        res.set_content(error_json(req.method + " " + req.path + ": not found", "path"), "application/json");
      else
        res.set_content(error_json(detail::concat("HTTP ", res.status), ""), "application/json");
      return httplib::Server::HandlerResponse::Handled;
    }));
    server.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
      std::string what = "unknown error";
      try {
        std::rethrow_exception(ep);
      } catch (const std::exception& e) {
        what = e.what();
      } catch (...) {
      }
      send_error(res, 500, "internal error: " + what);
    });
  }
};

HttpServer::HttpServer(Viewer& viewer, const ServeOptions& options) : impl_(std::make_unique<Impl>(viewer, options)) {}

HttpServer::~HttpServer() = default;

int HttpServer::bind() {
  const ServeOptions& o = impl_->options();
  int port = o.port;
  if (o.port == 0) {
    port = impl_->server.bind_to_any_port(o.host);
    if (port <= 0) throw IOError(detail::concat("adm serve: cannot bind ", o.host, " to a free port"));
  } else if (!impl_->server.bind_to_port(o.host, o.port)) {
    throw IOError(detail::concat("adm serve: cannot bind ", o.host, ":", o.port, " (in use, or not an address here?)"));
  }
  impl_->api.set_port(port);
  impl_->port = port;
  return port;
}

bool HttpServer::listen() {
  impl_->watch.start(impl_->port);
  const bool ok = impl_->server.listen_after_bind();
  impl_->watch.stop();
  return ok;
}

void HttpServer::stop() { impl_->server.stop(); }

}  // namespace adm::serve
