#include "adm/vision/landmarks.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <sstream>

#include "adm/core/check.h"
#include "adm/io/atomic_file.h"
#include "json_reader.h"

namespace adm::vision {

namespace {

using Json = nlohmann::json;

constexpr const char* kFormat = "adm-landmarks";
constexpr int kVersion = 1;
constexpr int kMaxSide = 8192;  // adm::render::kMaxImageSide (vision does not depend on render)
constexpr std::size_t kMinPresent = 6;

// Parsing helpers: every error names the source and the JSON path.
struct Parser : internal::JsonReader {
  int integer(const Json& j, const std::string& path) const {
    if (!j.is_number_integer() && !j.is_number_unsigned())
      fail(path, detail::concat("expected an integer, found ", j.dump()));
    const auto v = j.get<long long>();
    if (v < 0 || v > 1'000'000'000) fail(path, detail::concat("the integer ", v, " is out of range"));
    return static_cast<int>(v);
  }
};

}  // namespace

std::size_t Landmarks::n_present() const {
  std::size_t n = 0;
  for (const auto& p : points) n += p.present ? 1 : 0;
  return n;
}

Landmarks parse_landmarks(std::string_view text, const std::string& source) {
  const Parser P{{source}};
  // An adm-landmarks document is 3 deep ($.points[i][c]).
  const Json doc = P.parse(text, kMaxLandmarksJsonDepth);
  if (!doc.is_object()) P.fail("$", detail::concat("expected an object, found ", doc.type_name()));
  Landmarks out;
  if (const std::string f = P.string(P.member(doc, "$", "format"), "$.format"); f != kFormat)
    P.fail("$.format", detail::concat("\"", f, "\" is not \"", kFormat, "\""));
  if (const int v = P.integer(P.member(doc, "$", "version"), "$.version"); v != kVersion)
    P.fail("$.version", detail::concat("version ", v, " is not supported (this adm reads version ", kVersion, ")"));
  out.scheme = P.string(P.member(doc, "$", "scheme"), "$.scheme");
  if (out.scheme != kMediaPipeScheme)
    P.fail("$.scheme", detail::concat("unknown scheme \"", out.scheme, "\" (known: \"", kMediaPipeScheme, "\")"));
  if (const auto it = doc.find("units"); it != doc.end()) {
    const std::string u = P.string(*it, "$.units");
    if (u == "px")
      out.units = LandmarkUnits::kPixels;
    else if (u == "cm")
      out.units = LandmarkUnits::kCentimetres;
    else
      P.fail("$.units", detail::concat("unknown units \"", u, "\" (known: \"px\", \"cm\")"));
  }
  const bool px = out.units == LandmarkUnits::kPixels;
  if (const auto it = doc.find("image"); it != doc.end() && !it->is_null()) {
    if (!it->is_object()) P.fail("$.image", detail::concat("expected an object, found ", it->type_name()));
    out.image_width = P.integer(P.member(*it, "$.image", "width"), "$.image.width");
    out.image_height = P.integer(P.member(*it, "$.image", "height"), "$.image.height");
    if (out.image_width < 1 || out.image_width > kMaxSide || out.image_height < 1 || out.image_height > kMaxSide)
      P.fail("$.image", detail::concat("the image size ", out.image_width, " x ", out.image_height, " is not in 1 .. ",
                                       kMaxSide, " per side"));
    if (const auto f = it->find("file"); f != it->end() && !f->is_null()) out.image_file = P.string(*f, "$.image.file");
  } else if (px) {
    P.fail("$", "missing member \"image\" (pixel landmarks need the image's width and height)");
  }
  if (const auto it = doc.find("detector"); it != doc.end() && !it->is_null())
    out.detector = P.string(*it, "$.detector");
  if (const auto it = doc.find("faces"); it != doc.end() && !it->is_null()) out.faces = P.integer(*it, "$.faces");
  if (const auto it = doc.find("score"); it != doc.end() && !it->is_null()) out.score = P.number(*it, "$.score");
  if (const auto it = doc.find("box"); it != doc.end() && !it->is_null()) {
    if (!it->is_array() || it->size() != 4) P.fail("$.box", "expected [x0, y0, x1, y1]");
    std::array<double, 4> b{};
    for (std::size_t k = 0; k < 4; ++k) b[k] = P.number((*it)[k], detail::concat("$.box[", k, "]"));
    out.box = b;
  }

  const Json& pts = P.member(doc, "$", "points");
  if (!pts.is_array()) P.fail("$.points", detail::concat("expected an array, found ", pts.type_name()));
  if (pts.size() != kMediaPipeLandmarks)
    P.fail("$.points", detail::concat(pts.size(), " entries; the scheme ", kMediaPipeScheme, " has ",
                                      kMediaPipeLandmarks));
  out.points.resize(kMediaPipeLandmarks);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Json& e = pts[i];
    const std::string path = detail::concat("$.points[", i, "]");
    if (e.is_null()) continue;
    if (!e.is_array() || e.size() < 2 || e.size() > 3)
      P.fail(path, detail::concat("expected [x, y] or [x, y, z] or null, found ", e.dump()));
    Landmark& l = out.points[i];
    l.position.x() = P.number(e[0], path + "[0]");
    l.position.y() = P.number(e[1], path + "[1]");
    if (e.size() == 3 && !e[2].is_null()) {
      l.position.z() = P.number(e[2], path + "[2]");
      l.has_z = true;
    }
    if (!px && !l.has_z) P.fail(path, "3D landmarks (units cm) need x, y and z");
    l.present = true;
  }
  if (out.n_present() < kMinPresent)
    P.fail("$.points", detail::concat(out.n_present(), " landmarks are present; a fit needs at least ", kMinPresent));
  return out;
}

Landmarks read_landmarks(const std::filesystem::path& path) {
  return parse_landmarks(internal::read_text(path), path.string());
}

std::string format_landmarks(const Landmarks& l) {
  ADM_CHECK(l.points.size() == kMediaPipeLandmarks, "landmarks: ", l.points.size(), " points; the scheme ",
            kMediaPipeScheme, " has ", kMediaPipeLandmarks);
  const bool px = l.units == LandmarkUnits::kPixels;
  // One point per line; numbers with 17 significant digits read back exactly.
  std::ostringstream os;
  os.precision(17);
  os << "{\"format\": \"" << kFormat << "\", \"version\": " << kVersion << ", \"scheme\": " << Json(l.scheme).dump()
     << ", \"units\": \"" << (px ? "px" : "cm") << "\",\n";
  if (l.image_width > 0 || px) {
    os << " \"image\": {\"width\": " << l.image_width << ", \"height\": " << l.image_height;
    if (!l.image_file.empty()) os << ", \"file\": " << Json(l.image_file).dump();
    os << "},\n";
  }
  if (!l.detector.empty()) os << " \"detector\": " << Json(l.detector).dump() << ",\n";
  if (l.faces > 0) os << " \"faces\": " << l.faces << ",\n";
  if (l.box) os << " \"box\": [" << (*l.box)[0] << ", " << (*l.box)[1] << ", " << (*l.box)[2] << ", " << (*l.box)[3] << "],\n";
  if (l.score) os << " \"score\": " << *l.score << ",\n";
  os << " \"points\": [\n";
  for (std::size_t i = 0; i < l.points.size(); ++i) {
    const Landmark& p = l.points[i];
    os << "  ";
    if (!p.present) {
      os << "null";
    } else {
      ADM_CHECK(p.position.allFinite(), "landmarks: point ", i, " is not finite");
      os << '[' << p.position.x() << ", " << p.position.y();
      if (p.has_z) os << ", " << p.position.z();
      os << ']';
    }
    os << (i + 1 < l.points.size() ? ",\n" : "\n");
  }
  os << " ]}\n";
  std::string text = os.str();
  (void)parse_landmarks(text, "landmarks to write");  // refuses what would not read back
  return text;
}

void write_landmarks(const std::filesystem::path& path, const Landmarks& landmarks) {
  const std::string text = format_landmarks(landmarks);
  io::write_atomically(path, [&](std::ostream& os) { os << text; });
}

Landmarks mirror(const Landmarks& l, const std::vector<std::size_t>& mirror_of) {
  ADM_CHECK(l.units == LandmarkUnits::kPixels, "mirror: only pixel landmarks are mirrored");
  ADM_CHECK(mirror_of.size() == l.points.size(), "mirror: ", mirror_of.size(), " partners for ", l.points.size(),
            " landmarks");
  Landmarks out = l;
  for (std::size_t i = 0; i < l.points.size(); ++i) {
    ADM_CHECK(mirror_of[i] < l.points.size(), "mirror: partner ", mirror_of[i], " of landmark ", i, " is out of range");
    Landmark p = l.points[mirror_of[i]];
    p.position.x() = l.image_width - p.position.x();
    out.points[i] = p;
  }
  if (l.box) out.box = std::array<double, 4>{l.image_width - (*l.box)[2], (*l.box)[1], l.image_width - (*l.box)[0], (*l.box)[3]};
  return out;
}

}  // namespace adm::vision
