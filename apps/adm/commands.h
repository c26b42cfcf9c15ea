// The adm command-line tool: each subcommand registers itself on the CLI11 app and returns
// the function that runs it. Exit codes: 0 success, 1 runtime failure, 2 bad input.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "adm/field/model.h"
#include "adm/hierarchy/rbmt.h"
#include "adm/io/mesh_io.h"

namespace adm::cli {

enum ExitCode : int { kSuccess = 0, kRuntimeFailure = 1, kBadInput = 2 };

using Command = std::function<int()>;

Command add_info(CLI::App& app);
Command add_split(CLI::App& app);
Command add_svg(CLI::App& app);
Command add_rbmt(CLI::App& app);
Command add_refine(CLI::App& app);
Command add_demo(CLI::App& app);
Command add_serve(CLI::App& app);
Command add_detect(CLI::App& app);
Command add_fit(CLI::App& app);
Command add_animate(CLI::App& app);
Command add_track(CLI::App& app);

/// The unit square as a 4 x 4-cell grid with (u,v) = (x, y): the default base polyhedron of
/// a model that names none (adm refine, adm serve).
Mesh unit_square_base();

/// The base polyhedron to adapt a model (read from `model_file`) over: the mesh `base_option`
/// (--base) if given, else the model's own ("base" in its file, Model::base()), else
/// unit_square_base(). \throws InvalidInput if the mesh cannot be read or has no (u,v), or if
/// the model is undefined at q at a base vertex's (u,v): the message names the vertex and the
/// base, and for the unit square says to give one (--base, or "base" in the model file).
Mesh model_base(const Model& model, std::span<const double> q, const std::string& model_file,
                const std::string& base_option);

/// The face data (adm serve, adm demo): $ADM_FACE_DATA, else <prefix>/share/adm/face next to
/// the executable (installed, or the build tree), else the source tree's data/face/.
std::filesystem::path face_data_dir();

/// Reads a mesh given on the command line; a file that cannot be opened is bad input.
inline Mesh load_mesh(const std::filesystem::path& path, io::ReadReport* report = nullptr,
                      const io::ReadOptions& options = {}) {
  try {
    return io::read_mesh(path, options, report);
  } catch (const IOError& e) {
    throw InvalidInput(e.what());
  }
}

/// --method values.
inline const std::map<std::string, RbmtMethod> kMethods{{"greedy", RbmtMethod::kGreedy},
                                                        {"matching", RbmtMethod::kMatching}};

/// The RBMT conversion's counts, as `adm rbmt --stats` writes them.
nlohmann::json conversion_json(const RbmtReport& r);
/// Writes j to path atomically (nothing if path is empty).
void write_stats(const std::string& path, const nlohmann::json& j);

}  // namespace adm::cli
