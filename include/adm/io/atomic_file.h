// Atomic, durable file output: write everything to a temporary file beside the target,
// fsync it, rename it over the target, fsync the directory. Readers of the target see the old
// file or the complete new one, and so does anyone after a crash or a power cut once
// write_atomically has returned (docs/reliability.md, "Durability").
#pragma once

#include <filesystem>
#include <functional>
#include <iosfwd>

namespace adm::io {

/// Calls write(stream) on a temporary file ".NAME.tmp-PID-N" next to `path`, then fsyncs it,
/// renames it to `path` and fsyncs the directory.
/// If write throws or any I/O fails before the rename, the temporary file is removed, `path`
/// is untouched and the exception propagates (I/O failures as IOError naming `path` and the
/// system's error, e.g. "cannot write 'm.obj': No space left on device"). A failure of the
/// directory's fsync, after the rename, is an IOError too (the new file is in place, but a
/// crash could still bring the old one back).
///
/// Test hook: the environment variable ADM_TEST_WRITE_FAULT=write[:N] makes the write(2)
/// calls of the process's N-th atomic write (counting from 0; default 0) fail with ENOSPC,
/// and ADM_TEST_WRITE_FAULT=fsync[:N] its fsync with EIO; the others are untouched.
void write_atomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write);

/// For writers that produce their file themselves (adm::video's, through FFmpeg): a fresh name
/// ".NAME.tmp-PID-N" beside `path`, as write_atomically's temporaries (not created here).
/// \throws IOError as write_atomically for a missing directory or a `path` that is a directory.
[[nodiscard]] std::filesystem::path temporary_path(const std::filesystem::path& path);

/// write_atomically's last steps for a complete, closed temporary `tmp` beside `path`: fsync it,
/// rename it over `path`, fsync the directory. If anything fails before the rename, `tmp` is
/// removed and `path` untouched; IOError naming `path` and the system's error either way.
void commit_temporary(const std::filesystem::path& tmp, const std::filesystem::path& path);

}  // namespace adm::io
