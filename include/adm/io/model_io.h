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
// written so that they read back exactly; grid samples as doubles). A Model has no names
// for its nodes and fields, so save_model names them node0.. and field0.. in order, and a
// hand-written file's node and field names do not survive a load and a save.
#pragma once

#include <filesystem>

#include "adm/field/model.h"

namespace adm::io {

/// Reads a model; grid files are found relative to the model file's directory.
/// \throws IOError if the model file or a grid file cannot be read; InvalidInput naming
///   the file, the JSON path (e.g. /nodes/3/parameter) and the item for: malformed JSON
///   (with line and column), another format or version, an unknown node or field kind, an
///   unknown or misspelt member, a missing member, a duplicate or unknown name (parameter,
///   field, node), a cycle, a default outside its range, a malformed grid file, a
///   non-finite or non-numeric value, an array of the wrong length.
[[nodiscard]] Model load_model(const std::filesystem::path& path);

/// Writes `model` to `path` and each grid field to "<stem>.<field>.exr" beside it. Checks
/// everything before writing anything; each file is replaced atomically, the JSON last (so
/// a failed save never leaves a truncated file; the set of files is not replaced as a unit).
/// \throws InvalidInput for a model without nodes or with a field that cannot be saved
///   (naming the node and the field's kind); IOError if writing fails.
void save_model(const Model& model, const std::filesystem::path& path);

}  // namespace adm::io
