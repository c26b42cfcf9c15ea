// adm rbmt IN --method greedy|matching --out OUT [--stats S.json]: converts a triangle mesh
// to RBMT form (a 4-8 base) and writes it with each face listed from its subdivision edge.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "adm/hierarchy/rbmt.h"
#include "adm/io/atomic_file.h"
#include "commands.h"
#include "progress.h"

namespace adm::cli {

namespace {

struct RbmtCmd {
  std::string in, out, stats;
  RbmtMethod method = RbmtMethod::kMatching;
  bool json = false;
};

int run_rbmt(const RbmtCmd& o) {
  ProgressBar bar("adm rbmt", 4);
  bar.update(0, "reading " + o.in);
  Mesh mesh = load_mesh(o.in);
  bar.update(1, "converting");
  RbmtOptions options;
  options.method = o.method;
  RbmtReport r;
  const auto t0 = std::chrono::steady_clock::now();
  Mesh out = to_rbmt(std::move(mesh), options, &r);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  bar.update(2, "validating");
  Hierarchy check(std::move(out));
  check.validate_hierarchy();
  bar.update(3, "writing " + o.out);
  io::write_mesh(check.mesh(), o.out);
  bar.update(4, "done");
  bar.finish();
  nlohmann::json j = conversion_json(r);
  j["seconds"] = seconds;
  write_stats(o.stats, j);
  if (o.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%s: %zu V / %zu F -> %s: %zu V / %zu F (%s; %zu interior, %zu boundary, %zu face splits; %.3f s)\n",
                o.in.c_str(), r.vertices_in, r.faces_in, o.out.c_str(), r.vertices_out, r.faces_out,
                r.already_rbmt ? "already RBMT, kept" : r.algorithm.c_str(), r.interior_splits, r.boundary_splits,
                r.face_splits, seconds);
  }
  return kSuccess;
}

}  // namespace

Command add_rbmt(CLI::App& app) {
  auto o = std::make_shared<RbmtCmd>();
  CLI::App* sub = app.add_subcommand("rbmt", "Convert a triangle mesh into RBMT form, the base of a 4-8 hierarchy");
  sub->footer("Faces are written from their subdivision edge (their first two vertices).\nExample:\n"
              "  adm rbmt data/face/canonical_face_468.obj --method matching --out face-rbmt.obj --stats s.json");
  sub->add_option("IN", o->in, "Input mesh (.obj or .ply)")->required();
  sub->add_option("--out,-o", o->out, "Output mesh, written atomically")->required();
  sub->add_option("--method", o->method, "greedy (longest edge first, as A48) or matching (fewest faces)")
      ->transform(CLI::CheckedTransformer(kMethods, CLI::ignore_case))
      ->default_str("matching");
  sub->add_option("--stats", o->stats, "Write the conversion counts as JSON");
  sub->add_flag("--json", o->json, "Print the counts as JSON");
  return [o] { return run_rbmt(*o); };
}

}  // namespace adm::cli

namespace adm::cli {

nlohmann::json conversion_json(const RbmtReport& r) {
  return {{"vertices_in", r.vertices_in},         {"faces_in", r.faces_in},
          {"vertices_out", r.vertices_out},       {"faces_out", r.faces_out},
          {"interior_splits", r.interior_splits}, {"boundary_splits", r.boundary_splits},
          {"face_splits", r.face_splits},         {"already_rbmt", r.already_rbmt},
          {"algorithm", r.algorithm},             {"optimal", r.optimal}};
}

void write_stats(const std::string& path, const nlohmann::json& j) {
  if (path.empty()) return;
  io::write_atomically(path, [&](std::ostream& out) { out << j.dump(2) << "\n"; });
}

}  // namespace adm::cli
