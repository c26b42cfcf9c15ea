// adm split IN --out OUT [--rounds N]: uniform refinement by stellar edge splits — each
// round splits every edge of the mesh once at its midpoint ((u,v) interpolated too).
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "adm/mesh/mesh.h"
#include "commands.h"

namespace adm::cli {

namespace {

struct Options {
  std::string in, out;
  int rounds = 1;
  bool json = false;
};

int run(const Options& o) {
  Mesh mesh = load_mesh(o.in);
  const std::size_t v0 = mesh.n_vertices(), f0 = mesh.n_faces();
  auto uv = mesh.find_attribute<Vertex, Vec2>("v:uv");
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t splits = 0;
  for (int r = 0; r < o.rounds; ++r) {
    std::vector<Edge> edges(mesh.edges().begin(), mesh.edges().end());
    mesh.reserve(mesh.n_vertices() + edges.size(), 4 * edges.size(), 4 * mesh.n_faces());
    for (Edge e : edges) {
      const auto [a, b] = mesh.vertices(e);
      const Vertex m = mesh.edge_split(e, 0.5 * (mesh.point(a) + mesh.point(b)));
      if (uv) (*uv)[m] = 0.5 * ((*uv)[a] + (*uv)[b]);
      ++splits;
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  mesh.validate();
  io::write_mesh(mesh, o.out);
  if (o.json) {
    nlohmann::json j{{"input", o.in}, {"output", o.out}, {"rounds", o.rounds}, {"splits", splits},
                     {"vertices", mesh.n_vertices()}, {"faces", mesh.n_faces()}, {"input_vertices", v0},
                     {"input_faces", f0}, {"seconds", seconds}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: %zu V / %zu F -> %zu edge splits in %d round(s) -> %s: %zu V / %zu F (%.3f ms)\n", o.in.c_str(),
                v0, f0, splits, o.rounds, o.out.c_str(), mesh.n_vertices(), mesh.n_faces(), seconds * 1e3);
  }
  return kSuccess;
}

}  // namespace

Command add_split(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("split", "Refine a mesh uniformly: split every edge once per round");
  sub->footer("Example:\n  adm split data/face/canonical_face_468.obj --rounds 2 --out face2.ply");
  sub->add_option("IN", o->in, "Input mesh (.obj or .ply)")->required();
  sub->add_option("--out,-o", o->out, "Output mesh (.obj or .ply), written atomically")->required();
  sub->add_option("--rounds,-r", o->rounds, "Number of rounds; each multiplies the face count by about 4")
      ->check(CLI::Range(1, 8));
  sub->add_flag("--json", o->json, "Print a JSON summary");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
