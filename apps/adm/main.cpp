#include <exception>
#include <iostream>
#include <map>

#include "adm/core/error.h"
#include "commands.h"

#if defined(__SANITIZE_ADDRESS__)
// Mesa 22.3's OSMesa (adm::render) leaks 320 bytes once per process; not ours to report.
extern "C" const char* __lsan_default_suppressions() { return "leak:libOSMesa.so\n"; }
#endif

int main(int argc, char** argv) {
  using namespace adm::cli;
  CLI::App app{"adm: adaptive deformable models — meshes, 4-8 refinement, deformation fields"};
  app.require_subcommand(1);
  app.footer(
      "Exit codes: 0 success, 1 runtime failure, 2 bad input. `adm SUBCOMMAND --help` for each.\n"
      "Examples:\n"
      "  adm demo --out demo                         the face case study (Figures 2 and 3)\n"
      "  adm serve                                   the browser viewer at http://127.0.0.1:8080/\n"
      "  adm info data/face/canonical_face_468.obj   counts and topology of a mesh\n"
      "  adm rbmt face.obj --method matching --out face-rbmt.obj\n"
      "  adm refine face-rbmt.obj --uniform 4 --out face-r4.obj\n"
      "  adm refine examples/models/bumps.json --strategy contour --avg-error 1e-3 --out bumps.obj\n"
      "  adm detect data/face/photos/grace_hopper.jpg   468 face landmarks -> grace_hopper.landmarks.json");
  app.set_version_flag("--version", "adm 0.1.0");
  std::map<CLI::App*, Command> commands;
  Command info = add_info(app);
  commands[app.get_subcommand("info")] = std::move(info);
  Command split = add_split(app);
  commands[app.get_subcommand("split")] = std::move(split);
  Command svg = add_svg(app);
  commands[app.get_subcommand("svg")] = std::move(svg);
  Command rbmt = add_rbmt(app);
  commands[app.get_subcommand("rbmt")] = std::move(rbmt);
  Command refine = add_refine(app);
  commands[app.get_subcommand("refine")] = std::move(refine);
  Command demo = add_demo(app);
  commands[app.get_subcommand("demo")] = std::move(demo);
  Command serve = add_serve(app);
  commands[app.get_subcommand("serve")] = std::move(serve);
  Command detect = add_detect(app);
  commands[app.get_subcommand("detect")] = std::move(detect);
  Command fit = add_fit(app);
  commands[app.get_subcommand("fit")] = std::move(fit);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kSuccess : kBadInput;
  }
  for (auto& [sub, run] : commands) {
    if (!sub->parsed()) continue;
    try {
      return run();
    } catch (const adm::InvalidInput& e) {
      std::cerr << "adm " << sub->get_name() << ": error: " << e.what() << "\n";
      return kBadInput;
    } catch (const adm::IOError& e) {
      std::cerr << "adm " << sub->get_name() << ": error: " << e.what() << "\n";
      return kRuntimeFailure;
    } catch (const std::exception& e) {
      std::cerr << "adm " << sub->get_name() << ": internal error: " << e.what() << "\n";
      return kRuntimeFailure;
    }
  }
  return kBadInput;
}
