// Atomic file output: write everything to a temporary file beside the target, then rename
// it over the target. Readers of the target see the old file or the complete new one.
#pragma once

#include <filesystem>
#include <functional>
#include <iosfwd>

namespace adm::io {

/// Calls write(stream) on a temporary file next to `path`, then renames it to `path`.
/// If write throws or any I/O fails, the temporary file is removed, `path` is untouched
/// and the exception propagates (I/O failures as IOError naming the file).
void write_atomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write);

}  // namespace adm::io
