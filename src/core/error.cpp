#include "adm/core/error.h"

#include <string>

namespace adm::detail {

void throw_invalid_input(const std::string& message) { throw InvalidInput(message); }

void throw_topology_error(const std::string& message) { throw TopologyError(message); }

void assertion_failed(const char* expr, const char* file, int line, const std::string& message) {
  std::string what = std::string("internal check failed: ") + expr + " at " + file + ":" +
                     std::to_string(line);
  if (!message.empty()) what += ": " + message;
  throw TopologyError(what);
}

}  // namespace adm::detail
