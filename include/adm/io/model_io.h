// Deformable models on disk: the JSON format "adm-model", version 1 (docs/model-format.md),
// with grid fields in OpenEXR files beside it (field_io.h).
//
// A file lists the parameters, the vector fields and the deformation nodes by name; fields
// and nodes may reference each other in any order (they are built in dependency order, and
// a cycle is an error that names it). Saveable fields: grid, constant, falloff, scaled, sum;
// analytic and mesh fields have no file form (bake them into a GridField first).
//
// Round trip: save_model(load_model(f)) writes the same bytes as f when f was written by
// save_model, and a loaded model evaluates bit for bit like the saved one (numbers are
// written so that they read back exactly; grid samples as doubles). The loaded Model keeps
// the file's node and field names (Model::node_name, Model::field_name) and its base
// (Model::base), so a hand-written file's names survive a load and a save; items without a
// name are saved as node<i> and field<j>.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>

#include "adm/field/model.h"

namespace adm::io {

/// Caps on what load_model reads, so a hostile file gets a clear error rather than exhausting
/// the stack or the memory: the file's size, the JSON's nesting depth (adm-model files are at most 6 deep) and
/// its number of values (objects, arrays, strings, numbers, ...: checked while parsing), the
/// length of each of "parameters", "fields" and "nodes", and the depth of fields built from
/// fields (scaled, sum, falloff with a field as direction), which evaluate recursively.
inline constexpr std::uintmax_t kMaxModelFileBytes = std::uintmax_t{16} << 20;  // 16 MiB
inline constexpr int kMaxModelJsonDepth = 64;
inline constexpr std::size_t kMaxModelJsonValues = 1'000'000;
inline constexpr std::size_t kMaxModelItems = 10'000;
inline constexpr std::size_t kMaxFieldDepth = 64;

/// Reads a model; grid files and the optional "base" mesh are found relative to the model
/// file's directory (Model::base() is that path; the mesh is not read here).
/// \throws IOError if the model file or a grid file cannot be read; InvalidInput naming
///   the file, the JSON path (e.g. /nodes/3/parameter) and the item for: malformed JSON
///   (with line and column), another format or version, an unknown node or field kind, an
///   unknown or misspelt member, a missing member, a duplicate or unknown name (parameter,
///   field, node), a cycle, a default outside its range, a malformed grid file, a
///   non-finite or non-numeric value, an array of the wrong length, an empty or non-string
///   "base", or a file beyond the caps above.
[[nodiscard]] Model load_model(const std::filesystem::path& path);

/// Writes `model` to `path` and each grid field to "<stem>.<field name>.exr" beside it
/// ("<stem>.field<j>.exr" for a name that cannot be part of a file name). Model::base(), if
/// any, is written relative to `path`'s directory, so the saved file names the same mesh
/// wherever it is saved (the mesh is not copied; absolute where no relative path exists). Checks
/// everything before writing anything; each file is replaced atomically, the JSON last (so
/// a failed save never leaves a truncated file; the set of files is not replaced as a unit).
/// \throws InvalidInput for a model without nodes or with a field that cannot be saved
///   (naming the node and the field's kind); IOError if writing fails.
void save_model(const Model& model, const std::filesystem::path& path);

}  // namespace adm::io
