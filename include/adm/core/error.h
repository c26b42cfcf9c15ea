// The exception hierarchy of adm, rooted in the standard types so callers can catch
// either ours or std's. Every message names what is wrong and where (file, line,
// element, value), so a user can act on it.
#pragma once

#include <stdexcept>
#include <string>

namespace adm {

/// Input given to adm is invalid: malformed files, out-of-range parameters, degenerate or
/// non-manifold meshes, violated preconditions of a public function.
class InvalidInput : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A topological invariant of a data structure is broken (reported by validate() and by
/// internal checks). Seeing one means a bug, in adm or in code that edited a mesh directly.
class TopologyError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

/// Reading or writing a file failed for reasons outside the data (missing file,
/// permissions, disk full).
class IOError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {
[[noreturn]] void throw_invalid_input(const std::string& message);
[[noreturn]] void throw_topology_error(const std::string& message);
[[noreturn]] void assertion_failed(const char* expr, const char* file, int line, const std::string& message);
}  // namespace detail

}  // namespace adm
