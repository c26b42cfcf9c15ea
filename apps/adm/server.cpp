#include "server.h"

#include <httplib.h>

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
#include "adm/adapt/deformable_surface.h"
#include "adm/core/check.h"
#include "adm/face/face_surface.h"
#include "adm/vision/fit.h"
#include "adm/vision/fit_io.h"
#include "adm/vision/landmarks.h"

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
        {"quadrature", 1, 3, 1, true, 0, "", "quadrature level k: 4^k sub-triangles per error"}}},
      {"normals",
       "ridges and valleys: angles between neighbouring normals [GVV §5.2.2]",
       {{"angle", 0.5, 180, 20, false, 0, "degrees", "ridge angle"},
        {"boundary_angle", 0.5, 180, 20, false, 0, "degrees", "boundary angle (default: the ridge angle)"},
        {"hysteresis", 0, 0.9, 0.1, false, 0, "", "weld margin h"}}},
      {"uniform", "every face to a fixed depth [GVV §5.2.1]", {{"depth", 0, 16, 4, true, 0, "levels", "depth"}}},
  };
  return specs;
}

const StrategySpec* find_strategy(std::string_view name) {
  for (const StrategySpec& s : strategies())
    if (name == s.name) return &s;
  return nullptr;
}

std::unique_ptr<Criterion> make_criterion(const StrategySpec& spec, const std::vector<double>& t) {
  const std::string_view name = spec.name;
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
  std::uint64_t last_used = 0;  // under Viewer::states_mutex_
};

struct Viewer::Request {
  std::size_t variant = 0;
  std::vector<double> q;
  const StrategySpec* strategy = nullptr;
  std::vector<double> thresholds;  // in the spec's order
  Level max_level = 0;
  std::size_t max_faces = 0;
  std::string key;  // the adaptation setting: everything but q
};

Viewer::Viewer(std::vector<Variant> variants, const ViewerLimits& limits)
    : variants_(std::move(variants)), limits_(limits) {
  ADM_CHECK(!variants_.empty(), "adm serve: no model to serve");
  ADM_CHECK(limits_.max_faces >= 1, "adm serve: max_faces must be at least 1");
  ADM_CHECK(limits_.max_level >= 0 && limits_.max_level <= kMaxLevel, "adm serve: max_level must be in [0, ",
            kMaxLevel, "]");
  ADM_CHECK(limits_.max_states >= 1, "adm serve: max_states must be at least 1");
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
    strategy_list.push_back({{"name", s.name}, {"description", s.description}, {"thresholds", thresholds}});
  }
  return {{"format", "adm-viewer"},
          {"version", 1},
          {"variants", variants},
          {"parameters", variants[0]["parameters"]},
          {"strategies", strategy_list},
          {"default_strategy", "contour"},
          {"caps", {{"max_faces", limits_.max_faces}, {"max_level", limits_.max_level}}},
          {"mesh_format", {{"magic", "ADMM"}, {"version", kMeshFormatVersion}}}};
}

Viewer::Request Viewer::parse(std::string_view body) const {
  Json j;
  try {
    j = Json::parse(body.begin(), body.end());
  } catch (const Json::exception& e) {  // a syntax error, or a number too large for a double
    throw RequestError(400, "body", std::string("body: not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object()) bad("body", "expected a JSON object, got " + std::string(j.type_name()));
  static const std::set<std::string> kKeys{"variant", "params", "strategy", "thresholds", "max_level", "max_faces"};
  for (const auto& [key, value] : j.items())
    if (!kKeys.contains(key)) bad(key, "unknown field (expected variant, params, strategy, thresholds, max_level, max_faces)");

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

std::shared_ptr<Viewer::State> Viewer::state_for(const std::string& key) {
  const std::lock_guard lock(states_mutex_);
  auto& slot = states_[key];
  if (!slot) slot = std::make_shared<State>();
  slot->last_used = ++clock_;
  std::shared_ptr<State> state = slot;
  while (states_.size() > limits_.max_states) {
    auto oldest = states_.end();
    for (auto it = states_.begin(); it != states_.end(); ++it)
      if (it->second != state && (oldest == states_.end() || it->second->last_used < oldest->second->last_used))
        oldest = it;
    states_.erase(oldest);
  }
  return state;
}

std::size_t Viewer::n_states() const {
  const std::lock_guard lock(states_mutex_);
  return states_.size();
}

std::string Viewer::adapt(std::string_view body) {
  const auto t0 = Clock::now();
  const Request r = parse(body);
  const Variant& variant = variants_[r.variant];
  const std::shared_ptr<State> state = state_for(r.key);
  const std::lock_guard lock(state->mutex);
  AdaptiveStats s;
  const bool incremental = state->model != nullptr;
  try {
    if (!incremental) {
      AdaptOptions options;
      options.max_level = r.max_level;
      options.max_faces = r.max_faces;
      state->model = std::make_unique<AdaptiveModel>(variant.model, variant.base,
                                                     make_criterion(*r.strategy, r.thresholds), options, r.q);
      s = state->model->adapt();
    } else if (state->q != r.q) {
      s = state->model->set_parameters(r.q);
    } else {
      s = state->model->adapt();
    }
    state->q = r.q;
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
             {"caps", {{"max_faces", r.max_faces}, {"max_level", r.max_level}}}};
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

// ---- HTTP -----------------------------------------------------------------------------------

namespace {

std::string error_json(const std::string& message, const std::string& field) {
  Json j{{"error", message}};
  if (!field.empty()) j["field"] = field;
  return j.dump();
}

void send_error(httplib::Response& res, int status, const std::string& message, const std::string& field = "") {
  res.status = status;
  res.set_content(error_json(message, field), "application/json");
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

}  // namespace

struct HttpServer::Impl {
  Viewer& viewer;
  ServeOptions options;
  std::filesystem::path root;
  std::map<std::string, std::filesystem::path> photos;  // ServeOptions::photos_dir's, by name
  httplib::Server server;

  Impl(Viewer& v, const ServeOptions& o) : viewer(v), options(o), photos(list_photos(o.photos_dir)) {
    std::error_code ec;
    root = std::filesystem::canonical(o.web_root, ec);
    ADM_CHECK(!ec && std::filesystem::is_directory(root, ec), "adm serve: the web root ", o.web_root.string(),
              " is not a directory");
    routes();
  }

  /// The request body, read here rather than by cpp-httplib, which applies its payload limit
  /// only to bodies with a Content-Length: a chunked body is capped too, the rest of it drained
  /// unkept. nullopt after answering 413 or 400.
  std::optional<std::string> read_body(const httplib::Request& req, httplib::Response& res,
                                       const httplib::ContentReader& reader) const {
    std::string body;
    // A Content-Length over the limit makes cpp-httplib's reader fail without reading.
    bool too_large = req.get_header_value<std::uint64_t>("Content-Length") > options.max_body_bytes;
    const bool read = reader([&](const char* data, std::size_t n) {
      if (too_large || body.size() + n > options.max_body_bytes) {
        too_large = true;
        return true;
      }
      body.append(data, n);
      return true;
    });
    if (too_large) {
      send_error(res, 413, detail::concat("request body larger than ", options.max_body_bytes, " bytes"), "body");
      return std::nullopt;
    }
    if (!read) {
      send_error(res, 400, "could not read the request body", "body");
      return std::nullopt;
    }
    return body;
  }

  Json photos_json() const {
    Json list = Json::array();
    for (const auto& [name, path] : photos) list.push_back({{"name", name}, {"url", "api/photos/" + name}});
    return list;
  }

  void routes() {
    server.set_payload_max_length(options.max_body_bytes);
    server.set_default_headers({{"Cache-Control", "no-store"}, {"X-Content-Type-Options", "nosniff"}});
    server.Get("/api/model", [this](const httplib::Request&, httplib::Response& res) {
      Json j = viewer.describe();
      j["caps"]["max_body_bytes"] = options.max_body_bytes;
      j["can_fit"] = viewer.can_fit();
      j["photos"] = photos_json();
      res.set_content(j.dump(), "application/json");
    });
    server.Post("/api/adapt", [this](const httplib::Request& req, httplib::Response& res,
                                     const httplib::ContentReader& reader) {
      const auto body = read_body(req, res, reader);
      if (!body) return;
      try {
        res.set_content(viewer.adapt(*body), "application/octet-stream");
      } catch (const RequestError& e) {
        send_error(res, e.status(), e.what(), e.field());
      } catch (const InvalidInput& e) {
        send_error(res, 400, e.what());
      } catch (const std::exception& e) {
        send_error(res, 500, std::string("adaptation failed: ") + e.what());
      }
    });
    server.Post("/api/fit", [this](const httplib::Request& req, httplib::Response& res,
                                   const httplib::ContentReader& reader) {
      const auto body = read_body(req, res, reader);
      if (!body) return;
      try {
        // With a charset: cpp-httplib compresses exactly "application/json" with its slowest
        // brotli, which is slower than sending the answer's tens of kilobytes on a local link.
        res.set_content(viewer.fit(*body, req.params), "application/json; charset=utf-8");
      } catch (const RequestError& e) {
        send_error(res, e.status(), e.what(), e.field());
      } catch (const InvalidInput& e) {
        send_error(res, 400, e.what());
      } catch (const std::exception& e) {
        send_error(res, 500, std::string("fit failed: ") + e.what());
      }
    });
    server.Get("/api/fit", [](const httplib::Request&, httplib::Response& res) {
      res.set_header("Allow", "POST");
      send_error(res, 405, "POST /api/fit with an adm-landmarks JSON body", "method");
    });
    server.Get("/api/photos", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(Json{{"photos", photos_json()}}.dump(), "application/json");
    });
    server.Get(R"(/api/photos/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string name = req.matches[1];
      const auto it = photos.find(name);
      if (it == photos.end()) return send_error(res, 404, "no photo named '" + name + "'", "photo");
      auto bytes = read_file(it->second);
      if (!bytes) return send_error(res, 500, "cannot read the photo '" + name + "'");
      res.set_content(std::move(*bytes), content_type(it->second));
    });
    server.Get("/api/adapt", [](const httplib::Request&, httplib::Response& res) {
      res.set_header("Allow", "POST");
      send_error(res, 405, "POST /api/adapt with a JSON body", "method");
    });
    server.Get(R"(/api/texture/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string name = req.matches[1];
      const auto path = viewer.texture(name);
      if (!path) return send_error(res, 404, "no texture for variant '" + name + "'", "variant");
      auto bytes = read_file(*path);
      if (!bytes) return send_error(res, 500, "cannot read the texture of '" + name + "'");
      res.set_content(std::move(*bytes), "image/png");
    });
    server.Get(R"(/api(/.*)?)", [](const httplib::Request& req, httplib::Response& res) {
      send_error(res, 404, "no such API endpoint: " + req.path, "path");
    });
    server.Get(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) {
      const auto path = resolve_static(root, req.path);
      if (!path) return send_error(res, 404, "not found: " + req.path, "path");
      auto bytes = read_file(*path);
      if (!bytes) return send_error(res, 404, "not found: " + req.path, "path");
      res.set_content(std::move(*bytes), content_type(*path));
    });
    server.set_error_handler(httplib::Server::HandlerWithResponse(
        [this](const httplib::Request& req, httplib::Response& res) -> httplib::Server::HandlerResponse {
      if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;  // ours, already JSON
      if (res.status == 413)
        res.set_content(error_json(detail::concat("request body larger than ", options.max_body_bytes, " bytes"), "body"),
                        "application/json");
      else if (res.status == 400)  // cpp-httplib's own: a malformed request, or a chunked body over the limit
        res.set_content(error_json(detail::concat("malformed request, or a body larger than ", options.max_body_bytes,
                                                  " bytes"),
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
  const ServeOptions& o = impl_->options;
  if (o.port == 0) {
    const int port = impl_->server.bind_to_any_port(o.host);
    if (port <= 0) throw IOError(detail::concat("adm serve: cannot bind ", o.host, " to a free port"));
    return port;
  }
  if (!impl_->server.bind_to_port(o.host, o.port))
    throw IOError(detail::concat("adm serve: cannot bind ", o.host, ":", o.port, " (in use, or not an address here?)"));
  return o.port;
}

bool HttpServer::listen() { return impl_->server.listen_after_bind(); }

void HttpServer::stop() { impl_->server.stop(); }

}  // namespace adm::serve
