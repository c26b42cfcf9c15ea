#include "adm/vision/camera_io.h"

#include <nlohmann/json.hpp>

#include <cmath>

#include "adm/core/check.h"
#include "json_reader.h"

namespace adm::vision {

namespace {

using Json = nlohmann::json;

constexpr int kMaxSide = 8192;  // adm::render::kMaxImageSide (vision does not depend on render)

// Every error names the source and the JSON path.
struct Parser : internal::JsonReader {
  using JsonReader::number;
  double number(const Json& obj, const std::string& path, const char* key) const {
    return number(member(obj, path, key), detail::concat(path, ".", key));
  }
  int side(const Json& obj, const std::string& path, const char* key) const {
    const Json& j = member(obj, path, key);
    const std::string where = detail::concat(path, ".", key);
    if (!j.is_number_integer() && !j.is_number_unsigned())
      fail(where, detail::concat("expected an integer number of pixels, found ", j.dump()));
    const auto v = j.get<long long>();
    if (v < 1 || v > kMaxSide) fail(where, detail::concat(v, " pixels is not in 1 .. ", kMaxSide));
    return static_cast<int>(v);
  }
  Vec3 vec3(const Json& j, const std::string& path) const {
    if (!j.is_array() || j.size() != 3) fail(path, detail::concat("expected [x, y, z], found ", j.dump()));
    Vec3 v;
    for (std::size_t k = 0; k < 3; ++k) v[static_cast<Eigen::Index>(k)] = number(j[k], detail::concat(path, "[", k, "]"));
    return v;
  }
};

}  // namespace

ViewCamera camera_from_json(const Json& doc, const std::string& source, const std::string& path) {
  const Parser P{{source}};
  P.object(doc, path);
  const std::string fpath = path + ".format";
  const std::string format = P.string(P.member(doc, path, "format"), fpath);
  const bool fit = format == "adm-fit";
  if (!fit && format != "adm-camera")
    P.fail(fpath, detail::concat("\"", format, "\" is neither \"adm-camera\" nor \"adm-fit\""));
  const Json& version = P.member(doc, path, "version");
  if (!version.is_number_integer() || version.get<long long>() != 1)
    P.fail(path + ".version", detail::concat("version ", version.dump(), " is not supported (this adm reads version 1)"));
  if (fit) {
    if (const auto u = doc.find("units"); u != doc.end() && *u == "cm")
      P.fail(path + ".units", "a fit of 3D points (units \"cm\") has no camera; fit pixel landmarks (a photo)");
  }

  ViewCamera c;
  const std::string ppath = path + ".pose";
  const Json& pose = P.object(P.member(doc, path, "pose"), ppath);
  const std::string rpath = ppath + ".rotation";
  const Json& R = P.member(pose, ppath, "rotation");
  if (!R.is_array() || R.size() != 3) P.fail(rpath, "expected 3 rows of 3 numbers");
  for (std::size_t a = 0; a < 3; ++a) {
    const Vec3 row = P.vec3(R[a], detail::concat(rpath, "[", a, "]"));
    c.rotation.row(static_cast<Eigen::Index>(a)) = row.transpose();
  }
  c.translation = P.vec3(P.member(pose, ppath, "translation"), ppath + ".translation");
  if (const auto s = pose.find("scale"); s != pose.end() && !s->is_null()) {
    const double scale = P.number(*s, ppath + ".scale");
    if (!(scale > 0)) P.fail(ppath + ".scale", detail::concat("the scale ", scale, " is not positive"));
    c.translation /= scale;  // s R p + t and R p + t / s project to the same pixels
  }
  const std::string cpath = path + ".camera";
  const Json& cam = P.object(P.member(doc, path, "camera"), cpath);
  c.focal = P.number(cam, cpath, "focal");
  c.cx = P.number(cam, cpath, "cx");
  c.cy = P.number(cam, cpath, "cy");
  c.width = P.side(cam, cpath, "width");
  c.height = P.side(cam, cpath, "height");
  if (const auto n = doc.find("near"); n != doc.end() && !n->is_null()) c.near = P.number(*n, path + ".near");
  try {
    check_view_camera(c);
  } catch (const InvalidInput& e) {
    P.fail(path, e.what());
  }
  return c;
}

ViewCamera parse_camera(std::string_view text, const std::string& source) {
  const Json doc = Parser{{source}}.parse(text, kMaxCameraJsonDepth);
  return camera_from_json(doc, source, "$");
}

ViewCamera read_camera(const std::filesystem::path& path) {
  return parse_camera(internal::read_text(path), path.string());
}

std::string format_camera(const ViewCamera& c) {
  check_view_camera(c);
  nlohmann::ordered_json j;
  j["format"] = "adm-camera";
  j["version"] = 1;
  nlohmann::ordered_json R = nlohmann::ordered_json::array();
  for (Eigen::Index a = 0; a < 3; ++a) R.push_back({c.rotation(a, 0), c.rotation(a, 1), c.rotation(a, 2)});
  j["pose"] = {{"rotation", R}, {"translation", {c.translation.x(), c.translation.y(), c.translation.z()}}};
  j["camera"] = {{"focal", c.focal}, {"cx", c.cx}, {"cy", c.cy}, {"width", c.width}, {"height", c.height}};
  j["near"] = c.near;
  return j.dump(2) + "\n";  // nlohmann writes the shortest text that reads back the same double
}

}  // namespace adm::vision
