// Shared by the libFuzzer harnesses (docs/reliability.md): a private scratch directory per
// process, the input written to a file there (the readers take paths, as the product calls
// them), and the one rule every harness checks: a reader either returns or throws one of
// adm's documented exceptions (InvalidInput, IOError). Anything else, an abort, a sanitizer
// report, a leak or a std::bad_alloc, is a bug the fuzzer reports.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "adm/core/error.h"

namespace adm::fuzz {

/// A directory of this process's own, removed at exit: by the destructor of the static that
/// holds its path, so that the path is alive while it is removed. (An atexit() handler
/// registered while that static was being initialised ran after its destructor, and found an
/// empty path: every run left its directory in /tmp.)
inline const std::filesystem::path& scratch_dir() {
  struct Scratch {
    std::filesystem::path path;
    ~Scratch() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Scratch dir = [] {
    std::string templ = (std::filesystem::temp_directory_path() / "adm-fuzz-XXXXXX").string();
    if (::mkdtemp(templ.data()) == nullptr) {
      std::perror("adm fuzz: mkdtemp");
      std::abort();
    }
    return Scratch{std::filesystem::path(templ)};
  }();
  return dir.path;
}

/// Writes `bytes` to `name` in the scratch directory and returns its path.
inline std::filesystem::path write_input(const std::string& name, std::string_view bytes) {
  const std::filesystem::path path = scratch_dir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) {
    std::fprintf(stderr, "adm fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

inline std::string_view as_view(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// Calls f(); returns normally when it returns or throws InvalidInput or IOError (the
/// documented errors of every reader); any other exception escapes to libFuzzer, which
/// reports it as a crash with the input.
template <class F>
void expect_documented_errors(F&& f) {
  try {
    f();
  } catch (const adm::InvalidInput&) {
  } catch (const adm::IOError&) {
  }
}

}  // namespace adm::fuzz
