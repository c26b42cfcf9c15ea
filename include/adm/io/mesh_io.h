// Reading and writing triangle meshes: Wavefront OBJ (v, vt, f) and PLY (ASCII and binary
// little-endian). Formats are documented in docs/formats.md.
//
// Reading: texture coordinates become the vertex attribute "v:uv" (Vec2). In OBJ a mesh
// vertex is a (v, vt) pair: when a position is used with several texture coordinates (a
// UV seam) it becomes one vertex per pair, so the mesh is cut along the seam. Every input
// error is an InvalidInput naming the file and the line (ASCII) or element (binary); a
// file that cannot be opened is an IOError.
//
// Writing: to a temporary file in the target's directory, renamed into place when complete,
// so a failed or interrupted write never leaves a truncated file over a good one. Deleted
// elements are skipped (indices are compacted in order). "v:uv" is written when present.
#pragma once

#include <filesystem>
#include <string>

#include "adm/mesh/build.h"
#include "adm/mesh/mesh.h"

namespace adm::io {

struct ReadOptions {
  /// Keep vertices no face uses; by default they are dropped (and counted in the report).
  bool keep_isolated_vertices = false;
};

struct ReadReport {
  std::size_t isolated_vertices = 0;  ///< vertices no face uses (dropped unless kept)
  std::size_t seam_splits = 0;        ///< OBJ: extra vertices made for positions with several vt
  bool has_uv = false;
};

enum class PlyEncoding { kBinaryLittleEndian, kAscii };

struct WriteOptions {
  PlyEncoding ply_encoding = PlyEncoding::kBinaryLittleEndian;
  /// Write "v:uv" if the mesh has it.
  bool write_uv = true;
};

/// Reads an .obj or .ply file (chosen by extension, case-insensitive).
[[nodiscard]] Mesh read_mesh(const std::filesystem::path& path, const ReadOptions& options = {},
                             ReadReport* report = nullptr);
/// Writes an .obj or .ply file (chosen by extension), atomically.
void write_mesh(const Mesh& mesh, const std::filesystem::path& path, const WriteOptions& options = {});

[[nodiscard]] Mesh read_obj(const std::filesystem::path& path, const ReadOptions& options = {},
                            ReadReport* report = nullptr);
[[nodiscard]] Mesh read_ply(const std::filesystem::path& path, const ReadOptions& options = {},
                            ReadReport* report = nullptr);
void write_obj(const Mesh& mesh, const std::filesystem::path& path, const WriteOptions& options = {});
void write_ply(const Mesh& mesh, const std::filesystem::path& path, const WriteOptions& options = {});

}  // namespace adm::io
