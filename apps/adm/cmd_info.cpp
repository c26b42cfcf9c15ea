// adm info FILE [--json]: counts, topology, bounding box and (u,v) range of a mesh file.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "adm/mesh/mesh.h"
#include "commands.h"

namespace adm::cli {

namespace {

struct Options {
  std::string file;
  bool json = false;
  bool keep_isolated = false;
};

/// Connected components over faces (isolated vertices are components of their own).
std::size_t count_components(const Mesh& mesh) {
  std::vector<std::uint32_t> label(mesh.vertices_size(), Vertex::kInvalidIndex);
  std::size_t n = 0;
  std::vector<Vertex> stack;
  for (Vertex s : mesh.vertices()) {
    if (label[s.idx()] != Vertex::kInvalidIndex) continue;
    label[s.idx()] = static_cast<std::uint32_t>(n);
    stack.push_back(s);
    while (!stack.empty()) {
      const Vertex v = stack.back();
      stack.pop_back();
      for (Vertex w : mesh.vertices(v)) {
        if (label[w.idx()] == Vertex::kInvalidIndex) {
          label[w.idx()] = static_cast<std::uint32_t>(n);
          stack.push_back(w);
        }
      }
    }
    ++n;
  }
  return n;
}

int run(const Options& o) {
  io::ReadReport report;
  io::ReadOptions read_options;
  read_options.keep_isolated_vertices = o.keep_isolated;
  const Mesh mesh = load_mesh(o.file, &report, read_options);
  mesh.validate();

  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (Vertex v : mesh.vertices()) {
    lo = lo.cwiseMin(mesh.point(v));
    hi = hi.cwiseMax(mesh.point(v));
  }
  const auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  Vec2 uv_lo = Vec2::Constant(std::numeric_limits<double>::infinity()), uv_hi = -uv_lo;
  if (uv)
    for (Vertex v : mesh.vertices()) {
      uv_lo = uv_lo.cwiseMin((*uv)[v]);
      uv_hi = uv_hi.cwiseMax((*uv)[v]);
    }
  const std::size_t loops = mesh.n_boundary_loops();
  const std::size_t components = count_components(mesh);
  const long long chi = mesh.euler_characteristic();
  // Orientable surface: chi = 2c - 2g - b summed over components.
  const long long genus2 = 2 * static_cast<long long>(components) - chi - static_cast<long long>(loops);

  if (o.json) {
    nlohmann::json j;
    j["file"] = o.file;
    j["vertices"] = mesh.n_vertices();
    j["edges"] = mesh.n_edges();
    j["faces"] = mesh.n_faces();
    j["boundary_loops"] = loops;
    j["euler_characteristic"] = chi;
    j["components"] = components;
    j["genus"] = genus2 / 2;
    j["manifold"] = true;
    j["oriented"] = true;
    j["closed"] = loops == 0;
    j["isolated_vertices_dropped"] = o.keep_isolated ? 0 : report.isolated_vertices;
    j["uv_seam_splits"] = report.seam_splits;
    if (mesh.n_vertices() > 0) j["bounding_box"] = {{"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}}};
    j["has_uv"] = uv.has_value();
    if (uv && mesh.n_vertices() > 0) j["uv_range"] = {{"min", {uv_lo.x(), uv_lo.y()}}, {"max", {uv_hi.x(), uv_hi.y()}}};
    std::cout << j.dump(2) << "\n";
    return kSuccess;
  }
  std::printf("file                  %s\n", o.file.c_str());
  std::printf("vertices              %zu\n", mesh.n_vertices());
  std::printf("edges                 %zu\n", mesh.n_edges());
  std::printf("faces                 %zu\n", mesh.n_faces());
  std::printf("boundary loops        %zu\n", loops);
  std::printf("euler characteristic  %lld\n", chi);
  std::printf("components            %zu (genus %lld)\n", components, genus2 / 2);
  std::printf("manifold              yes, consistently oriented%s\n", loops == 0 ? ", closed" : ", with boundary");
  if (report.isolated_vertices > 0)
    std::printf("isolated vertices     %zu (%s)\n", report.isolated_vertices, o.keep_isolated ? "kept" : "dropped");
  if (report.seam_splits > 0) std::printf("uv seam splits        %zu vertices duplicated\n", report.seam_splits);
  if (mesh.n_vertices() > 0)
    std::printf("bounding box          [%g, %g, %g] .. [%g, %g, %g]\n", lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
  if (uv && mesh.n_vertices() > 0)
    std::printf("uv                    yes, [%g, %g] .. [%g, %g]\n", uv_lo.x(), uv_lo.y(), uv_hi.x(), uv_hi.y());
  else
    std::printf("uv                    no\n");
  return kSuccess;
}

}  // namespace

Command add_info(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("info", "Print counts, topology, bounding box and (u,v) range of a mesh");
  sub->footer("Example:\n  adm info data/face/canonical_face_468.obj --json");
  sub->add_option("FILE", o->file, "Mesh file (.obj or .ply)")->required();
  sub->add_flag("--json", o->json, "Print one JSON object");
  sub->add_flag("--keep-isolated", o->keep_isolated, "Keep vertices no face uses instead of dropping them");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
