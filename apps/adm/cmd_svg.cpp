// adm svg MESH --out FILE.svg [--space uv|xy|xz|yz]: a wireframe drawing of a mesh.
#include <cstdio>
#include <map>
#include <string>

#include "adm/io/svg.h"
#include "commands.h"

namespace adm::cli {

namespace {

struct Options {
  std::string in, out;
  io::SvgOptions::Space space = io::SvgOptions::Space::kUV;
  double width = 800;
  bool json = false;
};

int run(const Options& o) {
  const Mesh mesh = load_mesh(o.in);
  io::SvgOptions svg;
  svg.space = o.space;
  svg.width = o.width;
  io::write_svg(mesh, o.out, svg);
  if (o.json) {
    static const char* const kSpaces[] = {"uv", "xy", "xz", "yz"};
    const nlohmann::json j = {{"input", o.in}, {"output", o.out}, {"faces", mesh.n_faces()},
                              {"vertices", mesh.n_vertices()}, {"space", kSpaces[static_cast<int>(o.space)]},
                              {"width", o.width}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: %zu faces drawn -> %s\n", o.in.c_str(), mesh.n_faces(), o.out.c_str());
  }
  return kSuccess;
}

}  // namespace

Command add_svg(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("svg", "Draw a mesh's wireframe as SVG, in (u,v) space or projected");
  sub->footer("Examples:\n  adm svg data/face/canonical_face_468.obj --space uv --out face-uv.svg\n"
              "  adm svg demo/meshes/contour.obj --space xy --width 1200 --out face-xy.svg --json");
  sub->add_option("MESH", o->in, "Mesh file (.obj or .ply)")->required();
  sub->add_option("--out,-o", o->out, "Output .svg, written atomically")->required();
  const std::map<std::string, io::SvgOptions::Space> spaces{{"uv", io::SvgOptions::Space::kUV},
                                                            {"xy", io::SvgOptions::Space::kXY},
                                                            {"xz", io::SvgOptions::Space::kXZ},
                                                            {"yz", io::SvgOptions::Space::kYZ}};
  sub->add_option("--space", o->space, "uv (the parameter domain; needs texture coordinates), or a plane")
      ->transform(CLI::CheckedTransformer(spaces, CLI::ignore_case))
      ->default_str("uv");
  sub->add_option("--width", o->width, "Width in pixels")->check(CLI::Range(16.0, 20000.0))->default_val(800);
  sub->add_flag("--json", o->json, "Print what was drawn as JSON");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
