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

}  // namespace adm::video
