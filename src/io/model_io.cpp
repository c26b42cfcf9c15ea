#include "adm/io/model_io.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "adm/core/check.h"
#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/io/atomic_file.h"
#include "adm/io/field_io.h"

namespace adm::io {

namespace {

using Json = nlohmann::ordered_json;

constexpr const char* kFormat = "adm-model";
constexpr int kVersion = 1;

struct NodeKindName {
  Model::Kind kind;
  const char* name;
};
constexpr std::array<NodeKindName, 5> kNodeKinds = {{{Model::Kind::kConstant, "constant"},
                                                     {Model::Kind::kAddVector, "add_vector"},
                                                     {Model::Kind::kLinear, "linear_combination"},
                                                     {Model::Kind::kRigid, "rigid_transform"},
                                                     {Model::Kind::kWeightedRotation, "weighted_rotation"}}};
constexpr std::array<const char*, 3> kRegionKinds = {"points", "polyline", "polygon"};  // FalloffRegion::Kind order

const char* node_kind_name(Model::Kind kind) {
  for (const auto& k : kNodeKinds)
    if (k.kind == kind) return k.name;
  return "?";
}

// A name the saver makes up (prefix + index) that no item of the model is named: "node3",
// else "node3_1", ...
std::string fresh_name(const char* prefix, std::size_t i, const std::set<std::string>& taken) {
  std::string name = detail::concat(prefix, i);
  for (std::size_t k = 1; taken.count(name); ++k) name = detail::concat(prefix, i, '_', k);
  return name;
}

// A field name that can be part of a file name as it is.
bool is_file_safe(const std::string& name) {
  return !name.empty() && name.front() != '.' && name.size() <= 100 &&
         std::all_of(name.begin(), name.end(), [](char c) {
           return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
         });
}

Json vec(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

// Objects one member per line; arrays without objects inside on one line, so vectors and
// point lists stay readable. Scalars through nlohmann, whose numbers read back exactly.
void print(std::string& out, const Json& j, int indent) {
  const std::string pad(static_cast<std::size_t>(indent) + 2, ' ');
  if (j.is_object() && !j.empty()) {
    out += "{\n";
    bool first = true;
    for (const auto& [key, value] : j.items()) {
      out += first ? "" : ",\n";
      out += pad;
      out += Json(key).dump();
      out += ": ";
      print(out, value, indent + 2);
      first = false;
    }
    out += '\n';
    out.append(static_cast<std::size_t>(indent), ' ');
    out += '}';
  } else if (j.is_array() && std::any_of(j.begin(), j.end(), [](const Json& e) { return e.is_object(); })) {
    out += "[\n";
    for (std::size_t i = 0; i < j.size(); ++i) {
      out += pad;
      print(out, j[i], indent + 2);
      out += i + 1 < j.size() ? ",\n" : "\n";
    }
    out.append(static_cast<std::size_t>(indent), ' ');
    out += ']';
  } else if (j.is_array()) {
    out += "[";
    for (std::size_t i = 0; i < j.size(); ++i) {
      out += i ? ", " : "";
      print(out, j[i], indent);
    }
    out += "]";
  } else {
    out += j.dump();
  }
}

class Saver {
 public:
  Saver(const Model& model, const std::filesystem::path& path) : model_(model), path_(path) {
    std::set<std::string> taken;
    for (std::size_t i = 0; i < model_.n_nodes(); ++i) taken.insert(model_.node_name(i));
    for (std::size_t i = 0; i < model_.n_nodes(); ++i)
      node_names_.push_back(model_.node_name(i).empty() ? fresh_name("node", i, taken) : model_.node_name(i));
    for (const Model::Node& n : model_.nodes()) reserve_field_names(n.fields);
  }

  Json run() {
    Json params = Json::array();
    for (const Parameter& p : model_.parameters())
      params.push_back({{"name", p.name},
                        {"default", p.default_value},
                        {"min", p.min},
                        {"max", p.max},
                        {"description", p.description}});
    Json nodes = Json::array();
    for (std::size_t i = 0; i < model_.nodes().size(); ++i) nodes.push_back(node(i));
    Json root = {{"format", kFormat}, {"version", kVersion}};
    if (!model_.base().empty()) root["base"] = base_reference();
    root["parameters"] = std::move(params);
    root["fields"] = std::move(fields_);
    root["nodes"] = std::move(nodes);
    root["output"] = node_names_[model_.output()];
    return root;
  }
  struct Grid {
    const GridField* field;
    std::string name, file;  // file: relative to the model's directory
  };
  /// The grid fields to write.
  [[nodiscard]] const std::vector<Grid>& grids() const { return grids_; }

 private:
  // The base as the saved file must name it to reach the same mesh: relative to the saved
  // file's directory (so the two can move together), absolute when no relative path exists.
  std::string base_reference() const {
    const std::filesystem::path base = std::filesystem::absolute(model_.base()).lexically_normal();
    const std::filesystem::path dir = std::filesystem::absolute(path_).lexically_normal().parent_path();
    const std::filesystem::path relative = base.lexically_relative(dir);
    return (relative.empty() ? base : relative).generic_string();
  }

  // Every name the model gives a field it reaches, taken before the saver makes any up.
  void reserve_field_names(const std::vector<FieldPtr>& fields) {
    for (const FieldPtr& f : fields) {
      if (!seen_.insert(f.get()).second) continue;
      if (const std::string& name = model_.field_name(*f); !name.empty()) taken_.insert(name);
      if (const auto* s = dynamic_cast<const ScaledField*>(f.get())) reserve_field_names({s->field()});
      if (const auto* sum = dynamic_cast<const SumField*>(f.get())) reserve_field_names(sum->fields());
      if (const auto* fo = dynamic_cast<const FalloffField*>(f.get()); fo && fo->direction_field())
        reserve_field_names({fo->direction_field()});
    }
  }

  Json node(std::size_t i) {
    const Model::Node& n = model_.nodes()[i];
    const auto where = [&](std::size_t m) {
      return detail::concat("node ", i, " (", node_kind_name(n.kind), ") field ", m);
    };
    const auto param = [&](std::size_t k) { return model_.parameters()[n.ks[k]].name; };
    Json j = {{"name", node_names_[i]}, {"kind", node_kind_name(n.kind)}};
    if (n.kind != Model::Kind::kConstant) j["input"] = node_names_[n.input];
    switch (n.kind) {
      case Model::Kind::kConstant:
        j["field"] = field(n.fields[0], where(0));
        break;
      case Model::Kind::kAddVector:
        j["parameter"] = param(0);
        j["field"] = field(n.fields[0], where(0));
        break;
      case Model::Kind::kLinear:
        j["parameters"] = Json::array();
        j["fields"] = Json::array();
        for (std::size_t m = 0; m < n.ks.size(); ++m) {
          j["parameters"].push_back(param(m));
          j["fields"].push_back(field(n.fields[m], where(m)));
        }
        break;
      case Model::Kind::kRigid:
        j["rotation"] = {param(0), param(1), param(2)};
        j["translation"] = {param(3), param(4), param(5)};
        break;
      case Model::Kind::kWeightedRotation:
        j["parameter"] = param(0);
        j["weight"] = field(n.fields[0], where(0));
        j["centre"] = vec(n.centre);
        j["axis"] = vec(n.axis);
        break;
    }
    return j;
  }

  // The name of f, added (after the fields it is built from) when first seen.
  std::string field(const FieldPtr& f, const std::string& where) {
    if (const auto it = names_.find(f.get()); it != names_.end()) return it->second;
    Json j;
    if (const auto* c = dynamic_cast<const ConstantField*>(f.get())) {
      j = {{"kind", "constant"}, {"value", vec(c->value())}};
    } else if (const auto* s = dynamic_cast<const ScaledField*>(f.get())) {
      j = {{"kind", "scaled"}, {"field", field(s->field(), where + " > scaled field")}, {"scale", s->scale()}};
    } else if (const auto* sum = dynamic_cast<const SumField*>(f.get())) {
      Json terms = Json::array();
      for (std::size_t k = 0; k < sum->fields().size(); ++k)
        terms.push_back(field(sum->fields()[k], detail::concat(where, " > sum term ", k)));
      j = {{"kind", "sum"}, {"fields", std::move(terms)}};
    } else if (const auto* fo = dynamic_cast<const FalloffField*>(f.get())) {
      Json points = Json::array();
      for (const Vec2& p : fo->region().points) points.push_back({p.x(), p.y()});
      j = {{"kind", "falloff"},
           {"region",
            {{"kind", kRegionKinds[static_cast<std::size_t>(fo->region().kind)]}, {"points", std::move(points)}}},
           {"radius", fo->radius()},
           {"direction", fo->direction_field() ? Json(field(fo->direction_field(), where + " > falloff direction"))
                                               : vec(fo->direction())}};
      const FalloffOptions& o = fo->options();
      if (o.scale != Vec2(1, 1)) j["scale"] = {o.scale.x(), o.scale.y()};
      if (!o.barriers.empty()) {
        Json walls = Json::array();
        for (const auto& wall : o.barriers) {
          Json w = Json::array();
          for (const Vec2& p : wall) w.push_back({p.x(), p.y()});
          walls.push_back(std::move(w));
        }
        j["barriers"] = std::move(walls);
      }
    } else if (const auto* g = dynamic_cast<const GridField*>(f.get())) {
      grids_.push_back({g, "", ""});
      j = {{"kind", "grid"}};
    } else {
      detail::throw_invalid_input(detail::concat(path_.string(), ": cannot save ", where, ": a field of kind '",
                                                 f->kind(), "' has no file form (bake it into a GridField first)"));
    }
    const std::string& given = model_.field_name(*f);
    const std::string name = given.empty() ? fresh_name("field", names_.size(), taken_) : given;
    if (given.empty()) taken_.insert(name);
    if (j["kind"] == "grid") {
      grids_.back().name = name;
      // <stem>.<name>.exr, or <stem>.field<i>.exr for a name that cannot be part of a file name.
      const std::string tag = is_file_safe(name) ? name : fresh_name("field", names_.size(), taken_);
      std::string file = detail::concat(path_.stem().string(), '.', tag, ".exr");
      for (std::size_t k = 1; !files_.insert(file).second; ++k)
        file = detail::concat(path_.stem().string(), '.', tag, '_', k, ".exr");
      grids_.back().file = file;
      j["file"] = file;
    }
    names_.emplace(f.get(), name);
    Json named = {{"name", name}};
    named.update(j);
    fields_.push_back(std::move(named));
    return name;
  }

  const Model& model_;
  const std::filesystem::path& path_;
  std::vector<std::string> node_names_;
  std::set<const VectorField*> seen_;
  std::set<std::string> taken_, files_;  // field names; grid file names
  std::unordered_map<const VectorField*, std::string> names_;
  Json fields_ = Json::array();
  std::vector<Grid> grids_;
};

// ---- reading -----------------------------------------------------------------------------

/// Where in the file: a JSON pointer and the named item it belongs to.
struct At {
  std::string ptr;
  std::string item;
  [[nodiscard]] At operator/(const std::string& key) const { return {ptr + "/" + key, item}; }
  [[nodiscard]] At operator/(std::size_t i) const { return {detail::concat(ptr, '/', i), item}; }
};

// Orders items after the items they depend on by a depth-first search in file order (so a
// sorted file keeps its order); on a cycle, calls on_cycle with it (first item repeated last).
std::vector<std::size_t> dependency_order(const std::vector<std::vector<std::size_t>>& deps,
                                          const std::function<void(const std::vector<std::size_t>&)>& on_cycle) {
  enum class State { kNew, kOpen, kDone };
  std::vector<State> state(deps.size(), State::kNew);
  std::vector<std::size_t> order;
  std::vector<std::pair<std::size_t, std::size_t>> stack;  // (item, next dependency)
  for (std::size_t root = 0; root < deps.size(); ++root) {
    if (state[root] != State::kNew) continue;
    stack.emplace_back(root, 0);
    state[root] = State::kOpen;
    while (!stack.empty()) {
      const std::size_t v = stack.back().first, k = stack.back().second;
      if (k == deps[v].size()) {
        state[v] = State::kDone;
        order.push_back(v);
        stack.pop_back();
        continue;
      }
      ++stack.back().second;
      const std::size_t u = deps[v][k];
      if (state[u] == State::kOpen) {
        std::vector<std::size_t> cycle;
        auto it = std::find_if(stack.begin(), stack.end(), [u](const auto& e) { return e.first == u; });
        for (; it != stack.end(); ++it) cycle.push_back(it->first);
        cycle.push_back(u);
        on_cycle(cycle);
      } else if (state[u] == State::kNew) {
        state[u] = State::kOpen;
        stack.emplace_back(u, 0);
      }
    }
  }
  return order;
}

struct KindSpec {
  std::string kind;
  std::vector<std::string> members;  // all required
  std::vector<std::string> optional = {};
};
const std::vector<KindSpec> kFieldSpecs = {{"grid", {"name", "kind", "file"}},
                                           {"constant", {"name", "kind", "value"}},
                                           {"falloff", {"name", "kind", "region", "radius", "direction"}, {"scale", "barriers"}},
                                           {"scaled", {"name", "kind", "field", "scale"}},
                                           {"sum", {"name", "kind", "fields"}}};
const std::vector<KindSpec> kNodeSpecs = {
    {"constant", {"name", "kind", "field"}},
    {"add_vector", {"name", "kind", "input", "parameter", "field"}},
    {"linear_combination", {"name", "kind", "input", "parameters", "fields"}},
    {"rigid_transform", {"name", "kind", "input", "rotation", "translation"}},
    {"weighted_rotation", {"name", "kind", "input", "parameter", "weight", "centre", "axis"}}};

class Loader {
 public:
  explicit Loader(const std::filesystem::path& path) : path_(path), file_(path.string()) {}

  Model run() {
    const Json root = parse();
    const At at{"", ""};
    if (!root.is_object()) fail(at, "the top level is ", root.type_name(), ", not an object");
    if (!root.contains("format")) fail(at, "no \"format\": not an ", kFormat, " file");
    if (text(root["format"], at / "format") != kFormat)
      fail(at / "format", "format '", root["format"].get<std::string>(), "' is not '", kFormat, "'");
    const Json& version = member(root, at, "version");
    if (!version.is_number_integer() || version.get<std::int64_t>() < 1)
      fail(at / "version", "the version must be a positive integer");
    if (version.get<std::int64_t>() > kVersion)
      fail(at / "version", "version ", version.get<std::int64_t>(), " of ", kFormat, "; this adm reads version ",
           kVersion);
    members(root, at, {"format", "version", "parameters", "fields", "nodes", "output"}, {"base"});
    if (root.contains("base")) {
      const std::string base = text(root["base"], at / "base");
      if (base.empty()) fail(at / "base", "an empty file name (leave \"base\" out when the model has none)");
      model_.set_base((path_.parent_path() / base).lexically_normal());
    }
    for (const char* key : {"parameters", "fields", "nodes"})
      if (root[key].is_array() && root[key].size() > kMaxModelItems)
        fail(at / key, root[key].size(), " ", key, "; adm reads at most ", kMaxModelItems);
    load_parameters(array(root["parameters"], at / "parameters"), at / "parameters");
    load_fields(array(root["fields"], at / "fields"), at / "fields");
    load_nodes(array(root["nodes"], at / "nodes"), at / "nodes");
    const std::string out = text(root["output"], at / "output");
    const auto it = node_ids_.find(out);
    if (it == node_ids_.end()) fail(at / "output", "unknown node '", out, "'");
    model_.set_output(it->second);
    return std::move(model_);
  }

 private:
  template <class... Args>
  [[noreturn]] void fail(const At& at, const Args&... what) const {
    detail::throw_invalid_input(detail::concat(file_, ": ", at.ptr.empty() ? "/" : at.ptr, ": ", at.item,
                                               at.item.empty() ? "" : ": ", what...));
  }

  Json parse() const {
    std::ifstream in(path_, std::ios::binary);
    if (!in) throw IOError(detail::concat("cannot read '", file_, "': ", std::strerror(errno)));
    std::error_code ec;
    if (const auto bytes = std::filesystem::file_size(path_, ec); !ec && bytes > kMaxModelFileBytes)
      detail::throw_invalid_input(detail::concat(file_, ": ", bytes, " bytes; adm reads model files of at most ",
                                                 kMaxModelFileBytes, " (grid fields go in their own files)"));
    const std::string content{std::istreambuf_iterator<char>(in), {}};
    if (in.bad()) throw IOError(detail::concat("reading '", file_, "' failed"));
    try {
      // As the parser goes: a document nested deeper than any model, or larger than any, is
      // refused before it is built.
      std::size_t values = 0;
      const Json::parser_callback_t caps = [this, &values](int depth, Json::parse_event_t event, Json&) {
        if (depth > kMaxModelJsonDepth)
          detail::throw_invalid_input(detail::concat(file_, ": JSON nested deeper than ", kMaxModelJsonDepth,
                                                     " levels (an adm-model file is at most 6 deep)"));
        if (event != Json::parse_event_t::key && ++values > kMaxModelJsonValues)
          detail::throw_invalid_input(
              detail::concat(file_, ": more than ", kMaxModelJsonValues, " JSON values; adm reads no larger model"));
        return true;
      };
      return Json::parse(content, caps);
    } catch (const Json::parse_error& e) {
      // e.byte is the 1-based offset of the character where parsing stopped.
      const std::size_t at = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, content.size());
      const auto before = content.begin() + static_cast<std::ptrdiff_t>(at);
      const std::size_t line = 1 + static_cast<std::size_t>(std::count(content.begin(), before, '\n'));
      const std::size_t nl = content.rfind('\n', at == 0 ? 0 : at - 1);
      const std::size_t column = nl == std::string::npos || at == 0 ? at + 1 : at - nl;
      std::string why = e.what();
      if (const std::size_t p = why.find(": ", why.find("column")); p != std::string::npos) why = why.substr(p + 2);
      detail::throw_invalid_input(detail::concat(file_, ':', line, ':', column, ": malformed JSON: ", why));
    } catch (const Json::out_of_range& e) {  // a number beyond double's range
      const std::string why = e.what();
      detail::throw_invalid_input(
          detail::concat(file_, ": a number is not finite (", why.substr(why.find("] ") + 2), ")"));
    }
  }

  // ---- typed access, each naming the JSON path on failure ----
  const Json& member(const Json& obj, const At& at, const std::string& key) const {
    if (!obj.contains(key)) fail(at, "missing member \"", key, "\"");
    return obj[key];
  }
  // Checks that obj has every required member and no member outside required + optional.
  void members(const Json& obj, const At& at, const std::vector<std::string>& required,
               const std::vector<std::string>& optional = {}) const {
    for (const std::string& key : required) (void)member(obj, at, key);
    for (const auto& [key, value] : obj.items())
      if (std::find(required.begin(), required.end(), key) == required.end() &&
          std::find(optional.begin(), optional.end(), key) == optional.end())
        fail(at / key, "unknown member \"", key, "\"");
  }
  const Json& array(const Json& j, const At& at) const {
    if (!j.is_array()) fail(at, "expected an array, got ", j.type_name());
    return j;
  }
  std::string text(const Json& j, const At& at) const {
    if (!j.is_string()) fail(at, "expected a string, got ", j.type_name());
    return j.get<std::string>();
  }
  double number(const Json& j, const At& at) const {
    if (!j.is_number()) fail(at, "expected a number, got ", j.type_name());
    const double x = j.get<double>();
    if (!std::isfinite(x)) fail(at, "the number is not finite");
    return x;
  }
  template <int N>
  Eigen::Matrix<double, N, 1> numbers(const Json& j, const At& at) const {
    if (!j.is_array() || j.size() != N) fail(at, "expected an array of ", N, " numbers");
    Eigen::Matrix<double, N, 1> v;
    for (int i = 0; i < N; ++i) v[i] = number(j[static_cast<std::size_t>(i)], at / static_cast<std::size_t>(i));
    return v;
  }
  // An array of names (of `n` of them, or of at least one when n is 0).
  std::vector<std::string> names(const Json& j, const At& at, std::size_t n = 0) const {
    array(j, at);
    if (n ? j.size() != n : j.empty())
      fail(at, "expected ", n ? detail::concat(n) : "at least 1", " names, got ", j.size());
    std::vector<std::string> out;
    for (std::size_t i = 0; i < j.size(); ++i) out.push_back(text(j[i], at / i));
    return out;
  }
  // An array element's name and kind, checked against the kinds and their members.
  const KindSpec& named_item(const Json& j, At& at, const char* what, const std::vector<KindSpec>& specs,
                             std::map<std::string, std::size_t>& ids, std::size_t index) const {
    if (!j.is_object()) fail(at, "expected an object, got ", j.type_name());
    const std::string name = text(member(j, at, "name"), at / "name");
    if (name.empty()) fail(at / "name", "empty ", what, " name");
    at.item = detail::concat(what, " '", name, "'");
    if (const auto [it, fresh] = ids.emplace(name, index); !fresh)
      fail(at / "name", "duplicate ", what, " name (also at index ", it->second, ")");
    const std::string kind = text(member(j, at, "kind"), at / "kind");
    const auto spec = std::find_if(specs.begin(), specs.end(), [&](const KindSpec& s) { return kind == s.kind; });
    if (spec == specs.end()) {
      std::string known;
      for (const KindSpec& s : specs) known += detail::concat(known.empty() ? "" : ", ", s.kind);
      fail(at / "kind", "unknown ", what, " kind '", kind, "' (", kFormat, " ", kVersion, " has ", known, ")");
    }
    members(j, at, spec->members, spec->optional);
    return *spec;
  }
  template <class F>
  auto guard(const At& at, F&& build) const {
    try {
      return build();
    } catch (const InvalidInput& e) {
      fail(at, e.what());
    }
  }
  std::size_t parameter(const Json& j, const At& at) const {
    const std::string name = text(j, at);
    const auto it = param_ids_.find(name);
    if (it == param_ids_.end()) fail(at, "unknown parameter '", name, "'");
    return it->second;
  }
  [[noreturn]] void cycle(const At& at, const char* what, const Json& items, const std::vector<std::size_t>& c,
                          const char* relation) const {
    std::string chain;
    for (std::size_t k = 0; k < c.size(); ++k)
      chain += detail::concat(k ? " -> '" : "'", items[c[k]]["name"].get<std::string>(), "'");
    fail(at / c[0], what, " ", chain, " form a cycle (", relation, ")");
  }

  void load_parameters(const Json& ps, const At& at) {
    for (std::size_t i = 0; i < ps.size(); ++i) {
      At a = at / i;
      if (!ps[i].is_object()) fail(a, "expected an object, got ", ps[i].type_name());
      Parameter p;
      p.name = text(member(ps[i], a, "name"), a / "name");
      if (p.name.empty()) fail(a / "name", "empty parameter name");
      a.item = detail::concat("parameter '", p.name, "'");
      if (const auto [it, fresh] = param_ids_.emplace(p.name, i); !fresh)
        fail(a / "name", "duplicate parameter (also at /parameters/", it->second, ")");
      members(ps[i], a, {"name", "default", "min", "max"}, {"description"});
      if (ps[i].contains("description")) p.description = text(ps[i]["description"], a / "description");
      p.default_value = number(ps[i]["default"], a / "default");
      p.min = number(ps[i]["min"], a / "min");
      p.max = number(ps[i]["max"], a / "max");
      if (p.min > p.max) fail(a, "min ", p.min, " > max ", p.max);
      if (p.default_value < p.min || p.default_value > p.max)
        fail(a / "default", "default ", p.default_value, " is outside [", p.min, ", ", p.max, "]");
      model_.add_parameter(p);
    }
  }

  // Field references, checked when the dependencies are collected.
  std::size_t field_ref(const Json& j, const At& at) const {
    const std::string name = text(j, at);
    const auto it = field_ids_.find(name);
    if (it == field_ids_.end()) fail(at, "unknown field '", name, "'");
    return it->second;
  }

  void load_fields(const Json& fs, const At& at) {
    std::vector<At> where(fs.size());
    std::vector<const KindSpec*> specs(fs.size());
    for (std::size_t i = 0; i < fs.size(); ++i) {
      where[i] = at / i;
      specs[i] = &named_item(fs[i], where[i], "field", kFieldSpecs, field_ids_, i);
    }
    std::vector<std::vector<std::size_t>> deps(fs.size());
    for (std::size_t i = 0; i < fs.size(); ++i) {
      const Json& f = fs[i];
      const std::string kind = specs[i]->kind;
      if (kind == "scaled") deps[i].push_back(field_ref(f["field"], where[i] / "field"));
      if (kind == "sum")
        for (std::size_t k = 0; k < names(f["fields"], where[i] / "fields").size(); ++k)
          deps[i].push_back(field_ref(f["fields"][k], where[i] / "fields" / k));
      if (kind == "falloff" && f["direction"].is_string())
        deps[i].push_back(field_ref(f["direction"], where[i] / "direction"));
    }
    fields_.resize(fs.size());
    const std::vector<std::size_t> order =
        dependency_order(deps, [&](const auto& c) { cycle(at, "fields", fs, c, "each is built from the next"); });
    // Fields built from fields evaluate (and are destroyed) recursively: their depth is capped.
    std::vector<std::size_t> depth(fs.size(), 1);
    for (std::size_t i : order) {
      for (std::size_t d : deps[i]) depth[i] = std::max(depth[i], depth[d] + 1);
      if (depth[i] > kMaxFieldDepth)
        fail(where[i], "fields built from fields ", depth[i], " deep; adm reads at most ", kMaxFieldDepth);
    }
    for (std::size_t i : order) {
      fields_[i] = build_field(fs[i], where[i], specs[i]->kind);
      model_.set_field_name(fields_[i], fs[i]["name"].get<std::string>());
    }
  }

  FieldPtr build_field(const Json& f, const At& at, const std::string& kind) const {
    if (kind == "grid") {
      const std::filesystem::path grid = path_.parent_path() / text(f["file"], at / "file");
      const auto prefix = [&] { return detail::concat(file_, ": ", at.ptr, "/file: ", at.item, ": "); };
      try {
        return read_grid_field_exr(grid);
      } catch (const IOError& e) {
        throw IOError(prefix() + e.what());
      } catch (const InvalidInput& e) {
        detail::throw_invalid_input(prefix() + e.what());
      }
    }
    if (kind == "constant") return constant_field(numbers<3>(f["value"], at / "value"));
    if (kind == "scaled")
      return scaled_field(fields_[field_ids_.at(f["field"].get<std::string>())], number(f["scale"], at / "scale"));
    if (kind == "sum") {
      std::vector<FieldPtr> terms;
      for (const Json& t : f["fields"]) terms.push_back(fields_[field_ids_.at(t.get<std::string>())]);
      return sum_field(std::move(terms));
    }
    // falloff
    const Json& r = f["region"];
    const At ra = at / "region";
    if (!r.is_object()) fail(ra, "expected an object, got ", r.type_name());
    members(r, ra, {"kind", "points"});
    const std::string rk = text(r["kind"], ra / "kind");
    const auto k = std::find(kRegionKinds.begin(), kRegionKinds.end(), rk);
    if (k == kRegionKinds.end()) fail(ra / "kind", "unknown region kind '", rk, "' (points, polyline or polygon)");
    FalloffRegion region{static_cast<FalloffRegion::Kind>(k - kRegionKinds.begin()), {}};
    for (std::size_t i = 0; i < array(r["points"], ra / "points").size(); ++i)
      region.points.push_back(numbers<2>(r["points"][i], ra / "points" / i));
    const double radius = number(f["radius"], at / "radius");
    FalloffOptions options;
    if (f.contains("scale")) options.scale = numbers<2>(f["scale"], at / "scale");
    if (f.contains("barriers")) {
      const At ba = at / "barriers";
      for (std::size_t b = 0; b < array(f["barriers"], ba).size(); ++b) {
        std::vector<Vec2> wall;
        for (std::size_t i = 0; i < array(f["barriers"][b], ba / b).size(); ++i)
          wall.push_back(numbers<2>(f["barriers"][b][i], ba / b / i));
        options.barriers.push_back(std::move(wall));
      }
    }
    const Json& d = f["direction"];
    if (d.is_string())
      return guard(at, [&] {
        return std::make_shared<FalloffField>(region, radius, fields_[field_ids_.at(d.get<std::string>())], options);
      });
    const Vec3 dir = numbers<3>(d, at / "direction");
    return guard(at, [&] { return std::make_shared<FalloffField>(region, radius, dir, options); });
  }

  void load_nodes(const Json& ns, const At& at) {
    if (ns.empty()) fail(at, "a model needs at least one node");
    std::vector<At> where(ns.size());
    std::vector<const KindSpec*> specs(ns.size());
    for (std::size_t i = 0; i < ns.size(); ++i) {
      where[i] = at / i;
      specs[i] = &named_item(ns[i], where[i], "node", kNodeSpecs, node_index_, i);
    }
    std::vector<std::vector<std::size_t>> deps(ns.size());
    for (std::size_t i = 0; i < ns.size(); ++i) {
      if (!ns[i].contains("input")) continue;
      const std::string input = text(ns[i]["input"], where[i] / "input");
      const auto it = node_index_.find(input);
      if (it == node_index_.end()) fail(where[i] / "input", "unknown node '", input, "'");
      deps[i].push_back(it->second);
    }
    for (std::size_t i :
         dependency_order(deps, [&](const auto& c) { cycle(at, "nodes", ns, c, "each takes the next as input"); })) {
      const std::string name = ns[i]["name"].get<std::string>();
      node_ids_[name] = build_node(ns[i], where[i], specs[i]->kind);
      model_.set_node_name(node_ids_[name], name);
    }
  }

  Model::NodeId build_node(const Json& n, const At& at, const std::string& kind) {
    const auto field = [&](const char* key) { return fields_[field_ref(n[key], at / key)]; };
    const auto input = [&] { return node_ids_.at(n["input"].get<std::string>()); };
    if (kind == "constant") return model_.add_constant(field("field"));
    if (kind == "add_vector")
      return model_.add_vector(input(), parameter(n["parameter"], at / "parameter"), field("field"));
    if (kind == "linear_combination") {
      const std::size_t count = names(n["parameters"], at / "parameters").size();
      if (names(n["fields"], at / "fields").size() != count)
        fail(at / "fields", count, " parameters but ", n["fields"].size(), " fields");
      std::vector<std::size_t> ks;
      std::vector<FieldPtr> vs;
      for (std::size_t m = 0; m < count; ++m) {
        ks.push_back(parameter(n["parameters"][m], at / "parameters" / m));
        vs.push_back(fields_[field_ref(n["fields"][m], at / "fields" / m)]);
      }
      return model_.add_linear_combination(input(), std::move(ks), std::move(vs));
    }
    if (kind == "rigid_transform") {
      std::array<std::size_t, 3> r{}, t{};
      names(n["rotation"], at / "rotation", 3);
      names(n["translation"], at / "translation", 3);
      for (std::size_t a = 0; a < 3; ++a) {
        r[a] = parameter(n["rotation"][a], at / "rotation" / a);
        t[a] = parameter(n["translation"][a], at / "translation" / a);
      }
      return model_.add_rigid_transform(input(), r, t);
    }
    // weighted_rotation
    const std::size_t k = parameter(n["parameter"], at / "parameter");
    const FieldPtr w = field("weight");
    const Vec3 centre = numbers<3>(n["centre"], at / "centre"), axis = numbers<3>(n["axis"], at / "axis");
    return guard(at, [&] { return model_.add_weighted_rotation(input(), k, w, centre, axis); });
  }

  const std::filesystem::path& path_;
  std::string file_;
  Model model_;
  std::map<std::string, std::size_t> param_ids_, field_ids_, node_index_;
  std::map<std::string, Model::NodeId> node_ids_;
  std::vector<FieldPtr> fields_;
};

}  // namespace

Model load_model(const std::filesystem::path& path) { return Loader(path).run(); }

void save_model(const Model& model, const std::filesystem::path& path) {
  ADM_CHECK(model.n_nodes() > 0, path.string(), ": cannot save a model without nodes");
  Saver saver(model, path);
  const Json root = saver.run();
  std::string text;
  print(text, root, 0);
  text += '\n';
  for (const auto& grid : saver.grids())
    write_grid_field_exr(*grid.field, path.parent_path() / grid.file, {grid.name, ""});
  write_atomically(path, [&](std::ostream& out) { out << text; });
}

}  // namespace adm::io
