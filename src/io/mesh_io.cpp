#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "adm/io/mesh_io.h"
#include "mesh_io_internal.h"

namespace adm::io {

namespace detail {

std::string read_file(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw IOError("cannot read '" + path.string() + "': it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IOError("cannot open '" + path.string() + "': " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IOError("reading '" + path.string() + "' failed");
  return std::move(ss).str();
}

std::vector<std::uint32_t> compact_vertex_indices(const Mesh& mesh) {
  std::vector<std::uint32_t> index(mesh.vertices_size(), Vertex::kInvalidIndex);
  std::uint32_t next = 0;
  for (Vertex v : mesh.vertices()) index[v.idx()] = next++;
  return index;
}

}  // namespace detail

namespace {
std::string extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}
}  // namespace

Mesh read_mesh(const std::filesystem::path& path, const ReadOptions& options, ReadReport* report) {
  const std::string ext = extension(path);
  if (ext == ".obj") return read_obj(path, options, report);
  if (ext == ".ply") return read_ply(path, options, report);
  throw InvalidInput("'" + path.string() + "': unsupported mesh format '" + ext + "' (supported: .obj, .ply)");
}

void write_mesh(const Mesh& mesh, const std::filesystem::path& path, const WriteOptions& options) {
  const std::string ext = extension(path);
  if (ext == ".obj") return write_obj(mesh, path, options);
  if (ext == ".ply") return write_ply(mesh, path, options);
  throw InvalidInput("'" + path.string() + "': unsupported mesh format '" + ext + "' (supported: .obj, .ply)");
}

}  // namespace adm::io
