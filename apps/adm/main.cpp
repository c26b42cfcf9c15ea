#include <algorithm>
#include <cctype>
#include <exception>
#include <functional>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "commands.h"

#if defined(__SANITIZE_ADDRESS__)
// Mesa 22.3's OSMesa (adm::render) leaks 320 bytes once per process; not ours to report.
extern "C" const char* __lsan_default_suppressions() { return "leak:libOSMesa.so\n"; }
#endif

namespace {

// The optimal string alignment distance (edits: insert, delete, substitute, swap two
// neighbours), ignoring case: "refin" -> "refine" 1, "fitt" -> "fit" 1, "rfeine" -> "refine" 1.
std::size_t edit_distance(const std::string& a, const std::string& b) {
  const auto lower = [](char c) { return std::tolower(static_cast<unsigned char>(c)); };
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i)
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) && lower(a[i - 2]) == lower(b[j - 1]))
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

// The commands `word` is likely a typo of: those at the smallest edit distance, if it is at
// most 2 and at most half the command's length (so "fix" finds "fit" but "abc" finds nothing),
// else the one command `word` (of two letters or more) begins.
std::vector<std::string> nearest_commands(const std::string& word, const std::vector<std::string>& commands) {
  std::vector<std::string> best;
  std::size_t best_d = 3;
  for (const std::string& c : commands) {
    const std::size_t d = edit_distance(word, c);
    if (d > 2 || d > c.size() / 2 || d > best_d) continue;
    if (d < best_d) best.clear();
    best_d = d;
    best.push_back(c);
  }
  if (best.empty() && word.size() >= 2) {
    for (const std::string& c : commands)
      if (c.size() > word.size() && edit_distance(word, c.substr(0, word.size())) == 0) best.push_back(c);
    if (best.size() > 1) best.clear();
  }
  return best;
}

// adm's own options come before the command and take no value, so the first argument that
// is not an option is the command; CLI11 alone would report an unknown one as "A subcommand
// is required", or print the main help for `adm fitt --help`. Returns whether the command is
// unknown, having said so on stderr.
bool unknown_command(int argc, char** argv, const CLI::App& app) {
  std::vector<std::string> commands;
  for (const CLI::App* sub : app.get_subcommands(std::function<bool(const CLI::App*)>{}))
    commands.push_back(sub->get_name());
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") return false;
    if (arg.empty() || arg[0] == '-') continue;
    if (std::find(commands.begin(), commands.end(), arg) != commands.end()) return false;
    std::string message = "adm: unknown command '" + arg + "'";
    const std::vector<std::string> near = nearest_commands(arg, commands);
    for (std::size_t k = 0; k < near.size(); ++k) {
      message += k == 0 ? "; did you mean '" : k + 1 == near.size() ? "' or '" : "', '";
      message += near[k];
    }
    if (!near.empty()) message += "'?";
    message += "\nThe commands:";
    for (std::size_t k = 0; k < commands.size(); ++k) {
      message += k ? ", " : " ";
      message += commands[k];
    }
    message += "\n`adm --help` describes them.\n";
    std::cerr << message;
    return true;
  }
  return false;
}

}  // namespace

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
      "  adm detect data/face/photos/grace_hopper.jpg   468 face landmarks -> grace_hopper.landmarks.json\n"
      "  adm animate hopper --path data/paths/tracking.json --out tracking.mp4 --truth tracking.truth.json");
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
  Command animate = add_animate(app);
  commands[app.get_subcommand("animate")] = std::move(animate);
  Command track = add_track(app);
  commands[app.get_subcommand("track")] = std::move(track);
  if (unknown_command(argc, argv, app)) return kBadInput;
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
