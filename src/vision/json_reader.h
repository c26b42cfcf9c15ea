// Reading adm's JSON documents (adm-landmarks, adm-camera / adm-fit) with every error naming the
// source and the JSON path. Private to adm::vision.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>

#include "adm/core/check.h"
#include "adm/core/error.h"

namespace adm::vision::internal {

using Json = nlohmann::json;

struct JsonReader {
  const std::string& source;

  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    adm::detail::throw_invalid_input(adm::detail::concat(source, ": ", path, ": ", what));
  }
  const Json& object(const Json& j, const std::string& path) const {
    if (!j.is_object()) fail(path, adm::detail::concat("expected an object, found ", j.type_name()));
    return j;
  }
  const Json& member(const Json& obj, const std::string& path, const char* key) const {
    const auto it = obj.find(key);
    if (it == obj.end()) fail(path, adm::detail::concat("missing member \"", key, "\""));
    return *it;
  }
  double number(const Json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, adm::detail::concat("expected a number, found ", j.type_name()));
    const double x = j.get<double>();
    if (!std::isfinite(x)) fail(path, "the number is not finite");
    return x;
  }
  std::string string(const Json& j, const std::string& path) const {
    if (!j.is_string()) fail(path, adm::detail::concat("expected a string, found ", j.type_name()));
    return j.get<std::string>();
  }

  /// The document `text`, refusing nesting deeper than `max_depth` as the parser meets it
  /// (before a hostile document is built, or printed in a message).
  Json parse(std::string_view text, int max_depth) const {
    try {
      const Json::parser_callback_t depth_cap = [this, max_depth](int depth, Json::parse_event_t, Json&) {
        if (depth > max_depth) fail("$", adm::detail::concat("JSON nested deeper than ", max_depth, " levels"));
        return true;
      };
      return Json::parse(text.begin(), text.end(), depth_cap);
    } catch (const Json::exception& e) {
      fail("$", adm::detail::concat("not valid JSON (", e.what(), ")"));
    }
  }
};

/// The bytes of a file. \throws IOError naming it if it cannot be opened or read.
inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IOError(adm::detail::concat("cannot open ", path.string()));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IOError(adm::detail::concat("cannot read ", path.string()));
  return ss.str();
}

}  // namespace adm::vision::internal
