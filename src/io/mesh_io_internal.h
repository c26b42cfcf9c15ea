// Helpers shared by the format readers and writers (not installed).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "adm/mesh/mesh.h"

namespace adm::io::detail {

/// The whole file; IOError naming it if it cannot be read.
std::string read_file(const std::filesystem::path& path);

/// index[v] = position of live vertex v among the live vertices (in order).
std::vector<std::uint32_t> compact_vertex_indices(const Mesh& mesh);

}  // namespace adm::io::detail
