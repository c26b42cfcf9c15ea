#include "adm/face/face_data.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "adm/core/check.h"
#include "adm/core/error.h"
#include "adm/io/mesh_io.h"

#ifndef ADM_SOURCE_DATA_DIR
#define ADM_SOURCE_DATA_DIR ""
#endif

namespace adm::face {

namespace {

constexpr std::size_t kVertices = 468;

struct Obj {
  std::vector<Vec3> positions;
  std::vector<Vec2> uv;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

Obj read(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw IOError(path.string() + ": face data file not found");
  io::ReadReport report;
  const Mesh mesh = io::read_mesh(path, {.keep_isolated_vertices = true}, &report);
  ADM_CHECK(mesh.n_vertices() == kVertices && report.seam_splits == 0 && report.has_uv, path.string(),
            ": expected ", kVertices, " vertices with one (u,v) each, got ", mesh.n_vertices(), " vertices",
            report.has_uv ? "" : " without (u,v)", report.seam_splits ? " with (u,v) seams" : "");
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  Obj obj;
  for (Vertex v : mesh.vertices()) {
    obj.positions.push_back(mesh.point(v));
    obj.uv.push_back((*uv)[v]);
  }
  for (Face f : mesh.faces()) {
    const auto t = mesh.vertices(f);
    obj.triangles.push_back({t[0].idx(), t[1].idx(), t[2].idx()});
  }
  return obj;
}

}  // namespace

const std::vector<std::uint32_t>& FaceData::region(const std::string& name) const {
  const auto it = regions.find(name);
  ADM_CHECK(it != regions.end(), "face data: no region named '", name, "'");
  return it->second;
}

const Identity& FaceData::identity(const std::string& name) const {
  for (const Identity& i : identities)
    if (i.name == name) return i;
  std::string known;
  for (const Identity& i : identities) known += (known.empty() ? "" : ", ") + i.name;
  detail::throw_invalid_input(detail::concat("face data: no identity named '", name, "' (", known, ")"));
}

std::vector<std::vector<std::uint32_t>> FaceData::hole_loops() const {
  // A loop from an upper ring and a lower ring that share their end points: the upper ring
  // from its first to its last vertex, then the lower ring back.
  const auto ring = [&](const std::vector<std::uint32_t>& upper, const std::vector<std::uint32_t>& lower) {
    std::vector<std::uint32_t> loop(upper.begin(), upper.end());
    for (auto it = lower.rbegin() + 1; it + 1 != lower.rend(); ++it) loop.push_back(*it);
    return loop;
  };
  // The eye rings 0: Upper0 lacks the corners that Lower0 starts and ends with.
  const auto eye = [&](const std::string& side) {
    const auto& up = region(side + "EyeUpper0");
    const auto& lo = region(side + "EyeLower0");
    std::vector<std::uint32_t> upper{lo.front()};
    upper.insert(upper.end(), up.begin(), up.end());
    upper.push_back(lo.back());
    return ring(upper, lo);
  };
  std::vector<std::vector<std::uint32_t>> loops{region("silhouette"),
                                                ring(region("lipsUpperInner"), region("lipsLowerInner")),
                                                eye("right"), eye("left")};
  // Orient: the silhouette counter-clockwise in (u,v), the holes clockwise.
  for (std::size_t k = 0; k < loops.size(); ++k) {
    double area2 = 0;
    const auto& l = loops[k];
    for (std::size_t i = 0; i < l.size(); ++i) {
      const Vec2& a = uv[l[i]];
      const Vec2& b = uv[l[(i + 1) % l.size()]];
      area2 += a.x() * b.y() - a.y() * b.x();
    }
    if ((k == 0) != (area2 > 0)) std::reverse(loops[k].begin(), loops[k].end());
  }
  return loops;
}

std::filesystem::path default_data_directory() {
  if (const char* env = std::getenv("ADM_FACE_DATA"); env && *env) return env;
  return std::filesystem::path(ADM_SOURCE_DATA_DIR) / "face";
}

FaceData load_face_data(const std::filesystem::path& directory) {
  FaceData data;
  data.directory = directory;
  struct Source {
    const char* name;
    const char* file;
    const char* texture;
    const char* description;
  };
  const Source sources[] = {
      {"canonical", "canonical_face_468.obj", "", "MediaPipe's canonical face (Apache-2.0)"},
      {"astronaut", "individual_astronaut_468.obj", "texture_astronaut.png",
       "Eileen Collins (NASA portrait, public domain); smiling at rest"},
      {"hopper", "individual_hopper_468.obj", "texture_hopper.png",
       "Grace Hopper (US Navy portrait, public domain); neutral"}};
  for (const Source& s : sources) {
    const std::filesystem::path file = directory / s.file;
    Obj obj = read(file);
    if (data.identities.empty()) {
      data.uv = std::move(obj.uv);
      data.triangles = std::move(obj.triangles);
    } else {
      ADM_CHECK(obj.triangles == data.triangles, file.string(), ": its triangles differ from ", sources[0].file,
                "'s (the faces must be registered)");
      for (std::size_t i = 0; i < kVertices; ++i)
        ADM_CHECK((obj.uv[i] - data.uv[i]).norm() < 1e-6, file.string(), ": vertex ", i, " has (u,v) (", obj.uv[i].x(),
                  ", ", obj.uv[i].y(), "), ", sources[0].file, " has (", data.uv[i].x(), ", ", data.uv[i].y(), ")");
    }
    Identity id{s.name, s.description, std::move(obj.positions), {}};
    if (*s.texture) {
      id.texture = directory / s.texture;
      if (!std::filesystem::exists(id.texture)) throw IOError(id.texture.string() + ": face texture not found");
    }
    data.identities.push_back(std::move(id));
  }

  const std::filesystem::path annotations = directory / "mesh_annotations.json";
  std::ifstream in(annotations);
  if (!in) throw IOError(annotations.string() + ": face data file not found");
  nlohmann::json j;
  try {
    in >> j;
    for (const auto& [name, ids] : j.at("regions").items()) {
      std::vector<std::uint32_t> region;
      for (const auto& id : ids) {
        const auto v = id.get<std::int64_t>();
        ADM_CHECK(v >= 0 && static_cast<std::size_t>(v) < kVertices, annotations.string(), ": region '", name,
                  "' names vertex ", v, ", outside 0..", kVertices - 1);
        region.push_back(static_cast<std::uint32_t>(v));
      }
      data.regions.emplace(name, std::move(region));
    }
  } catch (const nlohmann::json::exception& e) {
    detail::throw_invalid_input(detail::concat(annotations.string(), ": ", e.what()));
  }

  std::set<std::uint32_t> mouth, right_eye, left_eye;
  for (const char* r : {"lipsUpperInner", "lipsLowerInner"}) mouth.insert(data.region(r).begin(), data.region(r).end());
  for (const char* r : {"rightEyeUpper0", "rightEyeLower0"})
    right_eye.insert(data.region(r).begin(), data.region(r).end());
  for (const char* r : {"leftEyeUpper0", "leftEyeLower0"}) left_eye.insert(data.region(r).begin(), data.region(r).end());
  const auto within = [](const std::set<std::uint32_t>& s, const std::array<std::uint32_t, 3>& t) {
    return s.contains(t[0]) && s.contains(t[1]) && s.contains(t[2]);
  };
  for (const auto& t : data.triangles)
    if (!within(mouth, t) && !within(right_eye, t) && !within(left_eye, t)) data.open_triangles.push_back(t);
  return data;
}

}  // namespace adm::face
