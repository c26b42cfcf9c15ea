#include "adm/video/animation.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "adm/core/check.h"
#include "adm/core/error.h"

namespace adm::video {

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& source, const std::string& where, const std::string& what) {
  std::string m = source;
  m.append(": ");
  if (!where.empty()) m.append(where).append(": ");
  m.append(what);
  throw InvalidInput(m);
}

std::string keyframe_name(std::size_t k) { return "keyframe " + std::to_string(k); }

double number(const json& j, const std::string& source, const std::string& where, const std::string& key) {
  if (!j.is_number()) fail(source, where, "\"" + key + "\" must be a number, not " + j.dump());
  const double x = j.get<double>();
  if (!std::isfinite(x)) fail(source, where, "\"" + key + "\" must be a finite number");
  return x;
}

void only_keys(const json& j, std::initializer_list<const char*> keys, const std::string& source, const std::string& where) {
  for (const auto& [k, v] : j.items()) {
    if (std::none_of(keys.begin(), keys.end(), [&](const char* a) { return k == a; })) {
      std::string list;
      for (const char* a : keys) list.append(list.empty() ? "" : ", ").append(a);
      fail(source, where, "unknown key \"" + k + "\" (expected " + list + ")");
    }
  }
}

double lerp(double a, double b, double s) { return s == 0 ? a : s == 1 ? b : a + (b - a) * s; }

}  // namespace

vision::Camera PathCamera::camera(int width, int height) const {
  vision::Camera c = vision::Camera::from_fov(width, height, vertical_fov_degrees);
  if (focal > 0) c.focal = focal;
  if (cx) c.cx = *cx;
  if (cy) c.cy = *cy;
  return c;
}

AnimationPath parse_path(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number beyond double's range
    fail(source, "", std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_object()) fail(source, "", "a path is a JSON object with \"keyframes\"");
  only_keys(j, {"format", "version", "description", "fps", "size", "camera", "keyframes"}, source, "");
  AnimationPath p;
  p.source = source;
  if (j.contains("format") && j["format"] != "adm-path") fail(source, "", "\"format\" must be \"adm-path\"");
  if (j.contains("version") && j["version"] != 1) fail(source, "", "\"version\" must be 1 (the only version)");
  if (j.contains("fps")) {
    const double fps = number(j["fps"], source, "", "fps");
    if (!(fps > 0 && fps <= 1000)) fail(source, "", "\"fps\" must be in (0, 1000]");
    p.fps = fps;
  }
  if (j.contains("size")) {
    const json& s = j["size"];
    if (!s.is_array() || s.size() != 2 || !s[0].is_number_integer() || !s[1].is_number_integer())
      fail(source, "", "\"size\" must be [width, height], two integers");
    const auto w = s[0].get<long long>(), h = s[1].get<long long>();
    if (w < 1 || h < 1 || w > 8192 || h > 8192) fail(source, "", "\"size\" must be within 1 .. 8192");
    p.size = std::array<int, 2>{static_cast<int>(w), static_cast<int>(h)};
  }
  if (j.contains("camera")) {
    const json& c = j["camera"];
    if (!c.is_object()) fail(source, "camera", "must be an object");
    only_keys(c, {"vertical_fov_degrees", "focal", "cx", "cy"}, source, "camera");
    if (c.contains("vertical_fov_degrees") && c.contains("focal"))
      fail(source, "camera", "give \"vertical_fov_degrees\" or \"focal\", not both");
    if (c.contains("vertical_fov_degrees")) {
      p.camera.vertical_fov_degrees = number(c["vertical_fov_degrees"], source, "camera", "vertical_fov_degrees");
      if (!(p.camera.vertical_fov_degrees > 0 && p.camera.vertical_fov_degrees < 180))
        fail(source, "camera", "\"vertical_fov_degrees\" must be in (0, 180)");
    }
    if (c.contains("focal")) {
      p.camera.focal = number(c["focal"], source, "camera", "focal");
      if (!(p.camera.focal > 0)) fail(source, "camera", "\"focal\" must be a positive number of pixels");
    }
    if (c.contains("cx")) p.camera.cx = number(c["cx"], source, "camera", "cx");
    if (c.contains("cy")) p.camera.cy = number(c["cy"], source, "camera", "cy");
  }
  if (!j.contains("keyframes") || !j["keyframes"].is_array() || j["keyframes"].empty())
    fail(source, "", "\"keyframes\" must be a non-empty array");
  const json& ks = j["keyframes"];
  for (std::size_t k = 0; k < ks.size(); ++k) {
    const std::string where = keyframe_name(k);
    const json& kj = ks[k];
    if (!kj.is_object()) fail(source, where, "must be an object with \"time\"");
    only_keys(kj, {"time", "parameters", "pose", "description"}, source, where);
    if (!kj.contains("time")) fail(source, where, "\"time\" is missing");
    Keyframe f;
    f.time = number(kj["time"], source, where, "time");
    if (f.time < 0 || f.time > kMaxPathSeconds)
      fail(source, where, "\"time\" must be within 0 .. " + std::to_string(static_cast<long>(kMaxPathSeconds)) + " s");
    if (!p.keyframes.empty() && !(f.time > p.keyframes.back().time)) {
      std::ostringstream m;
      m << "time " << f.time << " is not after keyframe " << k - 1 << "'s " << p.keyframes.back().time
        << " (times must increase strictly)";
      fail(source, where, m.str());
    }
    if (kj.contains("parameters")) {
      const json& pj = kj["parameters"];
      if (!pj.is_object()) fail(source, where, "\"parameters\" must be an object {name: value}");
      for (const auto& [name, v] : pj.items())
        f.parameters.emplace_back(name, number(v, source, where, "parameters." + name));
    }
    if (kj.contains("pose")) {
      const json& pj = kj["pose"];
      if (!pj.is_object()) fail(source, where, "\"pose\" must be an object");
      only_keys(pj, {"yaw", "pitch", "roll", "translation"}, source, where + ": pose");
      if (pj.contains("yaw")) f.yaw = number(pj["yaw"], source, where, "pose.yaw");
      if (pj.contains("pitch")) f.pitch = number(pj["pitch"], source, where, "pose.pitch");
      if (pj.contains("roll")) f.roll = number(pj["roll"], source, where, "pose.roll");
      for (const std::optional<double>* a : {&f.yaw, &f.pitch, &f.roll})
        if (*a && std::abs(**a) > 3600) fail(source, where, "pose angles must be within +-3600 degrees");
      if (pj.contains("translation")) {
        const json& t = pj["translation"];
        if (!t.is_array() || t.size() != 3) fail(source, where, "\"pose.translation\" must be [x, y, z] (cm)");
        Vec3 x;
        for (int c = 0; c < 3; ++c) x[c] = number(t[static_cast<std::size_t>(c)], source, where, "pose.translation");
        if (x.cwiseAbs().maxCoeff() > 1e6) fail(source, where, "\"pose.translation\" must be within +-1e6 cm");
        f.translation = x;
      }
    }
    p.keyframes.push_back(std::move(f));
  }
  return p;
}

AnimationPath read_path(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IOError(file.string() + ": cannot open the path file");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw IOError(file.string() + ": cannot read the path file");
  return parse_path(s.str(), file.string());
}

vision::Pose PathState::pose() const {
  vision::Pose p;
  p.rotation = vision::rotation_from_angles(angles);
  p.translation = translation;
  return p;
}

PathSampler::PathSampler(const AnimationPath& path, const Model& model) {
  ADM_CHECK(!path.keyframes.empty(), path.source, ": no keyframes");
  const std::vector<Parameter>& params = model.parameters();
  PathState s;
  s.q = model.defaults();
  for (std::size_t k = 0; k < path.keyframes.size(); ++k) {
    const Keyframe& f = path.keyframes[k];
    s.time = f.time;
    for (const auto& [name, value] : f.parameters) {
      const auto it = std::find_if(params.begin(), params.end(), [&](const Parameter& p) { return p.name == name; });
      if (it == params.end()) {
        std::string list;
        for (const Parameter& p : params) list.append(list.empty() ? "" : ", ").append(p.name);
        fail(path.source, keyframe_name(k), "unknown parameter \"" + name + "\" (the model's: " + list + ")");
      }
      if (value < it->min || value > it->max) {
        std::ostringstream m;
        m << "parameter \"" << name << "\" = " << value << " is outside its range [" << it->min << ", " << it->max << "]";
        fail(path.source, keyframe_name(k), m.str());
      }
      s.q[static_cast<std::size_t>(it - params.begin())] = value;
    }
    if (f.yaw) s.angles.yaw = *f.yaw;
    if (f.pitch) s.angles.pitch = *f.pitch;
    if (f.roll) s.angles.roll = *f.roll;
    if (f.translation) s.translation = *f.translation;
    keys_.push_back(s);
  }
}

PathState PathSampler::at(double t) const {
  if (!(t > keys_.front().time)) {
    PathState s = keys_.front();
    s.time = t;
    return s;
  }
  if (t >= keys_.back().time) {
    PathState s = keys_.back();
    s.time = t;
    return s;
  }
  // The segment [a, b] holding t: the first keyframe after t, and the one before it.
  const auto it = std::upper_bound(keys_.begin(), keys_.end(), t, [](double x, const PathState& k) { return x < k.time; });
  const PathState& b = *it;
  const PathState& a = *(it - 1);
  const double s = t == a.time ? 0 : (t - a.time) / (b.time - a.time);
  PathState out;
  out.time = t;
  out.q.resize(a.q.size());
  for (std::size_t k = 0; k < a.q.size(); ++k) out.q[k] = lerp(a.q[k], b.q[k], s);
  out.angles = {lerp(a.angles.yaw, b.angles.yaw, s), lerp(a.angles.pitch, b.angles.pitch, s),
                lerp(a.angles.roll, b.angles.roll, s)};
  for (int c = 0; c < 3; ++c) out.translation[c] = lerp(a.translation[c], b.translation[c], s);
  return out;
}

std::int64_t PathSampler::frame_count(double fps) const {
  ADM_CHECK(std::isfinite(fps) && fps > 0, "frame_count: fps ", fps, " must be positive");
  return static_cast<std::int64_t>(std::floor(duration() * fps + 1e-9)) + 1;
}

std::string format_truth(const AnimationTruth& t) {
  json j;
  j["format"] = "adm-animation-truth";
  j["version"] = 1;
  j["model"] = t.model;
  j["path"] = t.path;
  j["video"] = t.video;
  j["fps"] = t.fps;
  j["frames_count"] = t.frames.size();
  j["width"] = t.camera.width;
  j["height"] = t.camera.height;
  j["camera"] = {{"focal", t.camera.focal}, {"cx", t.camera.cx}, {"cy", t.camera.cy}, {"width", t.camera.width},
                 {"height", t.camera.height}, {"vertical_fov_degrees", t.camera.vertical_fov_degrees()}};
  j["noise"] = {{"sigma", t.noise_sigma}, {"seed", t.noise_seed}};
  j["parameters"] = t.names;
  json frames = json::array();
  for (const TruthFrame& f : t.frames) {
    json q = json::object();
    for (std::size_t k = 0; k < t.names.size() && k < f.q.size(); ++k) q[t.names[k]] = f.q[k];
    json R = json::array();
    for (int r = 0; r < 3; ++r) R.push_back({f.pose.rotation(r, 0), f.pose.rotation(r, 1), f.pose.rotation(r, 2)});
    frames.push_back({{"index", f.index},
                      {"time", f.time},
                      {"parameters", q},
                      {"pose",
                       {{"yaw", f.angles.yaw},
                        {"pitch", f.angles.pitch},
                        {"roll", f.angles.roll},
                        {"rotation", R},
                        {"translation", {f.pose.translation.x(), f.pose.translation.y(), f.pose.translation.z()}}}},
                      {"in_frame", f.in_frame}});
  }
  j["frames"] = std::move(frames);
  return j.dump(1) + "\n";
}

AnimationTruth read_truth(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IOError(file.string() + ": cannot open the truth file");
  const std::string source = file.string();
  AnimationTruth t;
  try {
    const json j = json::parse(in);
    if (!j.is_object() || j.value("format", "") != "adm-animation-truth" || j.value("version", 0) != 1)
      fail(source, "", "not an adm-animation-truth v1 file");
    t.model = j.value("model", "");
    t.path = j.value("path", "");
    t.video = j.value("video", "");
    t.fps = j.at("fps").get<double>();
    const json& c = j.at("camera");
    t.camera.focal = c.at("focal").get<double>();
    t.camera.cx = c.at("cx").get<double>();
    t.camera.cy = c.at("cy").get<double>();
    t.camera.width = c.at("width").get<int>();
    t.camera.height = c.at("height").get<int>();
    if (j.contains("noise")) {
      t.noise_sigma = j["noise"].value("sigma", 0.0);
      t.noise_seed = j["noise"].value("seed", std::uint64_t{0});
    }
    t.names = j.at("parameters").get<std::vector<std::string>>();
    const json& frames = j.at("frames");
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const json& f = frames[i];
      TruthFrame x;
      x.index = f.at("index").get<std::int64_t>();
      x.time = f.at("time").get<double>();
      const json& q = f.at("parameters");
      if (q.size() != t.names.size()) fail(source, "frame " + std::to_string(i), "its parameters are not the listed ones");
      for (const std::string& n : t.names) x.q.push_back(q.at(n).get<double>());
      const json& p = f.at("pose");
      x.angles = {p.at("yaw").get<double>(), p.at("pitch").get<double>(), p.at("roll").get<double>()};
      const json& R = p.at("rotation");
      if (!R.is_array() || R.size() != 3) fail(source, "frame " + std::to_string(i), "the rotation is not 3 x 3");
      for (int r = 0; r < 3; ++r) {
        const json& row = R[static_cast<std::size_t>(r)];
        if (!row.is_array() || row.size() != 3) fail(source, "frame " + std::to_string(i), "the rotation is not 3 x 3");
        for (int c2 = 0; c2 < 3; ++c2) x.pose.rotation(r, c2) = row[static_cast<std::size_t>(c2)].get<double>();
      }
      const auto tr = p.at("translation").get<std::vector<double>>();
      if (tr.size() != 3) fail(source, "frame " + std::to_string(i), "the translation is not [x, y, z]");
      x.pose.translation = Vec3(tr[0], tr[1], tr[2]);
      x.in_frame = f.value("in_frame", 1.0);
      t.frames.push_back(std::move(x));
    }
  } catch (const json::exception& e) {
    fail(source, "", std::string("not a valid truth file: ") + e.what());
  }
  return t;
}

}  // namespace adm::video
