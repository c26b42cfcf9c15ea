#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <bit>
#include <cmath>
#include <functional>
#include <random>
#include <set>

#include "adm/core/error.h"
#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/field/model.h"
#include "adm/io/field_io.h"
#include "adm/io/model_io.h"
#include "io/io_test_util.h"

namespace adm {
namespace {

using Json = nlohmann::json;

FieldPtr baked(double a, int h, int w, Interpolation interpolation) {
  const auto f = analytic_field([a](const Vec2& p) {
    return Vec3(p.x() + 0.1 * std::sin(a * p.y()), p.y() - 0.05 * std::cos(a * p.x()),
                0.3 * std::exp(-a * p.squaredNorm()));
  });
  return GridField::bake(*f, h, w, interpolation);
}

// Every node kind and every saveable field kind (grid, constant, the three falloff regions
// with a vector and a field direction, scaled, sum); a field shared by several nodes and
// fields; an output that is not the last node.
Model every_kind() {
  Model m;
  const auto p = [&](const char* name, double lo, double hi, double def = 0) {
    return m.add_parameter({name, def, lo, hi, std::string("the ") + name});
  };
  const std::size_t brow = p("brow", -1, 1), smile = p("smile", -1, 1, 0.25), id0 = p("id0", -3, 3),
                    id1 = p("id1", -3, 3), jaw = p("jaw", 0, 0.5), rx = p("rx", -1, 1), ry = p("ry", -1, 1),
                    rz = p("rz", -1, 1), tx = p("tx", -5, 5), ty = p("ty", -5, 5), tz = p("tz", -5, 5);
  const FieldPtr rest = baked(1.3, 9, 13, Interpolation::kBicubic), pc0 = baked(-0.7, 6, 5, Interpolation::kBilinear);
  const FieldPtr up = constant_field(Vec3(0.1, 0.2, 0.3));
  const auto region = [](FalloffRegion::Kind k, std::vector<Vec2> pts) { return FalloffRegion{k, std::move(pts)}; };
  const FieldPtr brows =
      std::make_shared<FalloffField>(region(FalloffRegion::Kind::kPolyline, {{0.2, 0.7}, {0.45, 0.75}}), 0.15, up);
  const FieldPtr lips = std::make_shared<FalloffField>(region(FalloffRegion::Kind::kPoints, {{0.3, 0.3}, {0.7, 0.3}}),
                                                       0.2, Vec3(0, 1.0 / 3, 0.1));
  const FieldPtr chin = std::make_shared<FalloffField>(
      region(FalloffRegion::Kind::kPolygon, {{0.2, 0.0}, {0.8, 0.0}, {0.5, 0.4}}), 0.1, Vec3(1, 0, 0),
      FalloffOptions{Vec2(15.8, 20.8), {{{0.3, 0.45}, {0.5, 0.43}, {0.7, 0.45}}, {{0.1, 0.1}, {0.1, 0.3}}}});
  auto n = m.add_constant(rest);
  n = m.add_vector(n, brow, brows);
  n = m.add_vector(n, smile, sum_field({scaled_field(lips, -0.7), pc0, up}));
  n = m.add_linear_combination(n, {id0, id1}, {pc0, scaled_field(rest, 1e-3)});
  n = m.add_weighted_rotation(n, jaw, chin, Vec3(0.5, 0.7, -0.3), Vec3(1, 0.2, 0));
  n = m.add_rigid_transform(n, {rx, ry, rz}, {tx, ty, tz});
  m.set_output(n);
  m.add_vector(n, brow, up);
  return m;
}

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

::testing::AssertionResult same_bits(const Vec3& a, const Vec3& b) {
  for (Eigen::Index c = 0; c < 3; ++c)
    if (bits(a[c]) != bits(b[c])) return ::testing::AssertionFailure() << a.transpose() << " vs " << b.transpose();
  return ::testing::AssertionSuccess();
}

TEST(ModelIo, SaveLoadSaveIsByteIdenticalAndEvaluatesBitForBit) {
  test::TempDir dir;
  std::filesystem::create_directories(dir / "a");
  std::filesystem::create_directories(dir / "b");
  const Model m = every_kind();
  io::save_model(m, dir / "a/face.json");
  const Model loaded = io::load_model(dir / "a/face.json");
  io::save_model(loaded, dir / "b/face.json");

  std::set<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir / "a")) names.insert(e.path().filename().string());
  EXPECT_EQ(names.size(), 3u);  // the JSON and the two grid fields
  for (const auto& name : names)
    EXPECT_EQ(test::read_text(dir / "a" / name), test::read_text(dir / "b" / name)) << name;

  ASSERT_EQ(loaded.parameters().size(), m.parameters().size());
  for (std::size_t k = 0; k < m.parameters().size(); ++k) {
    const Parameter &a = m.parameters()[k], &b = loaded.parameters()[k];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(bits(a.default_value), bits(b.default_value));
    EXPECT_EQ(bits(a.min), bits(b.min));
    EXPECT_EQ(bits(a.max), bits(b.max));
    EXPECT_EQ(a.description, b.description);
  }
  EXPECT_EQ(loaded.n_nodes(), m.n_nodes());
  EXPECT_EQ(loaded.output(), m.output());

  std::mt19937_64 rng(11);
  std::vector<std::vector<double>> qs{m.defaults()};
  for (int t = 0; t < 6; ++t) {
    std::vector<double> q;
    for (const Parameter& p : m.parameters()) q.push_back(std::uniform_real_distribution<double>(p.min, p.max)(rng));
    qs.push_back(q);
  }
  for (const auto& q : qs)
    for (int i = -2; i <= 22; ++i)
      for (int j = -2; j <= 22; ++j) {
        const Vec2 uv(j / 20.0 + 0.013 * (i % 3), i / 20.0);
        Jacobian ja, jb;
        ASSERT_TRUE(same_bits(m.eval(q, uv, ja), loaded.eval(q, uv, jb))) << uv.transpose();
        ASSERT_EQ(ja.cols(), jb.cols());
        for (Eigen::Index c = 0; c < ja.cols(); ++c) ASSERT_TRUE(same_bits(ja.col(c), jb.col(c))) << uv.transpose();
      }
}

TEST(ModelIo, SavedGridFilesAreReferencedRelativeToTheModel) {
  test::TempDir dir;
  io::save_model(every_kind(), dir / "face.json");
  const Json j = Json::parse(test::read_text(dir / "face.json"));
  EXPECT_EQ(j["format"], "adm-model");
  EXPECT_EQ(j["version"], 1);
  for (const Json& f : j["fields"])
    if (f["kind"] == "grid") {
      const std::string file = f["file"];
      EXPECT_EQ(std::filesystem::path(file).parent_path(), "");
      EXPECT_TRUE(std::filesystem::exists(dir / file)) << file;
    }
  // The directory can move: references are relative.
  std::filesystem::rename(dir.path(), dir.path().string() + "-moved");
  EXPECT_NO_THROW((void)io::load_model(dir.path().string() + "-moved/face.json"));
  std::filesystem::rename(dir.path().string() + "-moved", dir.path());
}

// A small valid model, written by hand: nodes and fields listed after their users.
Json base() {
  return Json::parse(R"({
    "format": "adm-model", "version": 1,
    "parameters": [{"name": "smile", "default": 0, "min": -1, "max": 1, "description": "lip corners up"},
                   {"name": "jaw", "default": 0, "min": 0, "max": 0.5}],
    "fields": [{"name": "bump", "kind": "falloff", "region": {"kind": "points", "points": [[0.5, 0.5]]},
                "radius": 0.25, "direction": "up"},
               {"name": "rest", "kind": "constant", "value": [1, 2, 3]},
               {"name": "up", "kind": "constant", "value": [0, 0, 1]}],
    "nodes": [{"name": "face", "kind": "add_vector", "input": "base", "parameter": "smile", "field": "bump"},
              {"name": "base", "kind": "constant", "field": "rest"}],
    "output": "face"
  })");
}

std::filesystem::path write_model(const test::TempDir& dir, const Json& j, const std::string& name = "m.json") {
  test::write_text(dir / name, j.dump(2));
  return dir / name;
}

// Expects load_model(path) to throw E naming the file and containing every fragment.
template <class E = InvalidInput>
void expect_load_error(const std::filesystem::path& path, std::initializer_list<std::string> fragments) {
  try {
    (void)io::load_model(path);
    ADD_FAILURE() << "no exception";
  } catch (const E& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path.string()), std::string::npos) << what;
    for (const auto& f : fragments) EXPECT_NE(what.find(f), std::string::npos) << "'" << f << "' not in: " << what;
  }
}

TEST(ModelIo, NodesAndFieldsMayComeInAnyOrder) {
  test::TempDir dir;
  const Model m = io::load_model(write_model(dir, base()));
  ASSERT_EQ(m.n_nodes(), 2u);
  EXPECT_EQ(m.output(), 1u);  // the input is built first
  const std::vector<double> q{0.5, 0};
  // p = rest + smile * bump: the falloff weight is 1 on its point and 0 beyond the radius.
  EXPECT_EQ(m.eval(q, Vec2(0.5, 0.5)), Vec3(1, 2, 3.5));
  EXPECT_EQ(m.eval(q, Vec2(0.0, 0.0)), Vec3(1, 2, 3));
  EXPECT_EQ(m.parameters()[0].description, "lip corners up");
  EXPECT_EQ(m.parameters()[1].description, "");
}

TEST(ModelIo, MissingModelFileIsAnIOError) {
  test::TempDir dir;
  expect_load_error<IOError>(dir / "none.json", {});
}

TEST(ModelIo, MalformedJsonNamesLineAndColumn) {
  test::TempDir dir;
  test::write_text(dir / "m.json", "{\n  \"format\": \"adm-model\",\n  \"version\": 1 x\n}\n");
  // The stray x is the 16th character of line 3.
  expect_load_error(dir / "m.json", {"m.json:3:16: malformed JSON"});
  test::write_text(dir / "cut.json", "{\n  \"format\": [1, 2,\n");
  expect_load_error(dir / "cut.json", {"cut.json:3:1: malformed JSON"});  // ends early
}

TEST(ModelIo, WrongFormatIsRejected) {
  test::TempDir dir;
  Json j = base();
  j["format"] = "adm-mesh";
  expect_load_error(write_model(dir, j), {"/format", "'adm-mesh'"});
  j.erase("format");
  expect_load_error(write_model(dir, j, "none.json"), {"not an adm-model file"});
}

TEST(ModelIo, WrongVersionIsRejected) {
  test::TempDir dir;
  Json j = base();
  j["version"] = 2;
  expect_load_error(write_model(dir, j), {"/version", "version 2"});
  j["version"] = "1";
  expect_load_error(write_model(dir, j, "s.json"), {"/version", "positive integer"});
}

TEST(ModelIo, UnknownNodeKindIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][0]["kind"] = "twist";
  expect_load_error(write_model(dir, j), {"/nodes/0/kind", "node 'face'", "unknown node kind 'twist'"});
}

TEST(ModelIo, UnknownFieldKindIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["fields"][1]["kind"] = "analytic";
  expect_load_error(write_model(dir, j), {"/fields/1/kind", "field 'rest'", "unknown field kind 'analytic'"});
}

TEST(ModelIo, MissingParameterMemberIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["parameters"][1].erase("max");
  expect_load_error(write_model(dir, j), {"/parameters/1", "parameter 'jaw'", "missing member \"max\""});
}

TEST(ModelIo, DuplicateParameterIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["parameters"][1]["name"] = "smile";
  expect_load_error(write_model(dir, j), {"/parameters/1/name", "parameter 'smile'", "duplicate"});
}

TEST(ModelIo, DuplicateNodeIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][1]["name"] = "face";
  expect_load_error(write_model(dir, j), {"/nodes/1/name", "node 'face'", "duplicate"});
}

TEST(ModelIo, UnknownParameterIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][0]["parameter"] = "smiel";
  expect_load_error(write_model(dir, j), {"/nodes/0/parameter", "node 'face'", "unknown parameter 'smiel'"});
}

TEST(ModelIo, UnknownFieldIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][1]["field"] = "rset";
  expect_load_error(write_model(dir, j), {"/nodes/1/field", "node 'base'", "unknown field 'rset'"});
  j = base();
  j["fields"][0]["direction"] = "down";
  expect_load_error(write_model(dir, j, "d.json"), {"/fields/0/direction", "field 'bump'", "unknown field 'down'"});
}

TEST(ModelIo, UnknownNodeIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][0]["input"] = "bsae";
  expect_load_error(write_model(dir, j), {"/nodes/0/input", "node 'face'", "unknown node 'bsae'"});
  j = base();
  j["output"] = "head";
  expect_load_error(write_model(dir, j, "o.json"), {"/output", "unknown node 'head'"});
}

TEST(ModelIo, UnknownMemberIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][0]["paramter"] = "jaw";
  expect_load_error(write_model(dir, j), {"/nodes/0/paramter", "node 'face'", "unknown member \"paramter\""});
}

TEST(ModelIo, NodeCycleIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["nodes"][1] = {{"name", "base"}, {"kind", "add_vector"}, {"input", "face"}, {"parameter", "jaw"}, {"field", "up"}};
  expect_load_error(write_model(dir, j), {"nodes 'face' -> 'base' -> 'face' form a cycle"});
  j["nodes"][1]["input"] = "base";
  expect_load_error(write_model(dir, j, "self.json"), {"nodes 'base' -> 'base' form a cycle"});
}

TEST(ModelIo, FieldCycleIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["fields"][2] = {{"name", "up"}, {"kind", "sum"}, {"fields", {"rest", "bump"}}};
  expect_load_error(write_model(dir, j), {"fields 'bump' -> 'up' -> 'bump' form a cycle"});
}

TEST(ModelIo, DefaultOutsideItsRangeIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["parameters"][1]["default"] = 0.75;
  expect_load_error(write_model(dir, j), {"/parameters/1/default", "parameter 'jaw'", "outside [0, 0.5]"});
}

TEST(ModelIo, MissingGridFileIsAnIOErrorNamingTheField) {
  test::TempDir dir;
  Json j = base();
  j["fields"][1] = {{"name", "rest"}, {"kind", "grid"}, {"file", "nothere.exr"}};
  expect_load_error<IOError>(write_model(dir, j), {"/fields/1/file", "field 'rest'", "nothere.exr"});
}

TEST(ModelIo, MalformedGridFileIsNamed) {
  test::TempDir dir;
  test::write_text(dir / "bad.exr", "not an image");
  Json j = base();
  j["fields"][1] = {{"name", "rest"}, {"kind", "grid"}, {"file", "bad.exr"}};
  expect_load_error(write_model(dir, j), {"/fields/1/file", "field 'rest'", "bad.exr", "not an OpenEXR file"});
}

TEST(ModelIo, NonFiniteOrNonNumericValuesAreRejected) {
  test::TempDir dir;
  std::string text = base().dump(2);
  text.replace(text.find("0.25"), 4, "1e999");  // the radius
  test::write_text(dir / "inf.json", text);
  expect_load_error(dir / "inf.json", {"not finite", "1e999"});
  Json j = base();
  j["fields"][0]["radius"] = "wide";
  expect_load_error(write_model(dir, j), {"/fields/0/radius", "field 'bump'", "expected a number"});
}

TEST(ModelIo, WrongArrayLengthsAreRejected) {
  test::TempDir dir;
  Json j = base();
  j["fields"][1]["value"] = {1, 2};
  expect_load_error(write_model(dir, j), {"/fields/1/value", "field 'rest'", "array of 3 numbers"});
  j = base();
  j["nodes"][0] = {{"name", "face"},
                   {"kind", "rigid_transform"},
                   {"input", "base"},
                   {"rotation", {"smile", "jaw"}},
                   {"translation", {"smile", "jaw", "jaw"}}};
  expect_load_error(write_model(dir, j, "r.json"), {"/nodes/0/rotation", "node 'face'", "expected 3 names, got 2"});
  j = base();
  j["fields"][0]["region"]["points"] = {{0.5, 0.5, 0.5}};
  expect_load_error(write_model(dir, j, "p.json"), {"/fields/0/region/points/0", "array of 2 numbers"});
  j = base();
  j["nodes"][0] = {{"name", "face"},
                   {"kind", "linear_combination"},
                   {"input", "base"},
                   {"parameters", {"smile", "jaw"}},
                   {"fields", {"up"}}};
  expect_load_error(write_model(dir, j, "l.json"), {"/nodes/0/fields", "2 parameters but 1 fields"});
}

TEST(ModelIo, SavingAnAnalyticFieldNamesTheNode) {
  test::TempDir dir;
  Model m;
  const auto k = m.add_parameter({"q", 0, -1, 1, ""});
  m.add_vector(m.add_constant(constant_field(Vec3(1, 2, 3))), k,
               analytic_field([](const Vec2& p) { return Vec3(p.x(), 0, 0); }));
  try {
    io::save_model(m, dir / "m.json");
    ADD_FAILURE() << "no exception";
  } catch (const InvalidInput& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("m.json"), std::string::npos) << what;
    EXPECT_NE(what.find("node 1 (add_vector) field 0"), std::string::npos) << what;
    EXPECT_NE(what.find("'analytic'"), std::string::npos) << what;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "m.json"));
  EXPECT_THROW(io::save_model(Model(), dir / "empty.json"), InvalidInput);
}

TEST(ModelIo, AFailedSaveLeavesTheOldFiles) {
  test::TempDir dir;
  Model small;
  small.add_constant(GridField::bake(*constant_field(Vec3(1, 2, 3)), 2, 2));
  io::save_model(small, dir / "m.json");
  const std::string json = test::read_text(dir / "m.json"), exr = test::read_text(dir / "m.field0.exr");
  std::vector<Vec3> noise;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> d(-1, 1);
  for (int k = 0; k < 100 * 200; ++k) noise.emplace_back(d(rng), d(rng), d(rng));
  Model big;
  big.add_constant(std::make_shared<GridField>(100, 200, std::move(noise)));
  {
    const test::FileSizeLimit limit(32 * 1024);
    EXPECT_THROW(io::save_model(big, dir / "m.json"), IOError);
  }
  EXPECT_EQ(test::read_text(dir / "m.json"), json);
  EXPECT_EQ(test::read_text(dir / "m.field0.exr"), exr);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 2);
  EXPECT_NO_THROW((void)io::load_model(dir / "m.json"));
}

// ---- names and the base ------------------------------------------------------------------

// A model written by hand (not by save_model): names of its own, grid files named its way,
// a field used by two others, a grid field whose name has a space.
const char* kHandWritten = R"({
  "format": "adm-model",
  "version": 1,
  "parameters": [
    {"name": "smile", "default": 0, "min": -1, "max": 1, "description": "lip corners up"},
    {"name": "jaw", "default": 0, "min": 0, "max": 0.5, "description": "opens the mouth"}
  ],
  "fields": [
    {"name": "lift", "kind": "falloff", "region": {"kind": "points", "points": [[0.5, 0.4]]},
     "radius": 0.2, "direction": "up"},
    {"name": "up", "kind": "constant", "value": [0, 0, 1]},
    {"name": "half up", "kind": "scaled", "field": "up", "scale": 0.5},
    {"name": "rest", "kind": "grid", "file": "samples/rest-geometry.exr"},
    {"name": "chin weight", "kind": "grid", "file": "samples/weight.exr"}
  ],
  "nodes": [
    {"name": "neutral", "kind": "constant", "field": "rest"},
    {"name": "smiling", "kind": "add_vector", "input": "neutral", "parameter": "smile", "field": "lift"},
    {"name": "raised", "kind": "add_vector", "input": "smiling", "parameter": "smile", "field": "half up"},
    {"name": "face", "kind": "weighted_rotation", "input": "raised", "parameter": "jaw", "weight": "chin weight",
     "centre": [0.5, 0.7, -0.3], "axis": [1, 0, 0]}
  ],
  "output": "face"
})";

std::filesystem::path write_hand_written(const test::TempDir& dir) {
  std::filesystem::create_directories(dir / "hand/samples");
  io::write_grid_field_exr(*GridField::bake(*constant_field(Vec3(0.1, 0.2, 0.3)), 3, 4),
                           dir / "hand/samples/rest-geometry.exr");
  io::write_grid_field_exr(*GridField::bake(*constant_field(Vec3(1, 0, 0)), 2, 2), dir / "hand/samples/weight.exr");
  test::write_text(dir / "hand/face.json", kHandWritten);
  return dir / "hand/face.json";
}

std::set<std::string> names_of(const Json& items) {
  std::set<std::string> out;
  for (const Json& item : items) out.insert(item["name"].get<std::string>());
  return out;
}

TEST(ModelIo, AHandWrittenFilesNamesSurviveALoadAndASave) {
  test::TempDir dir;
  const Model m = io::load_model(write_hand_written(dir));
  ASSERT_EQ(m.n_nodes(), 4u);
  EXPECT_EQ(m.node_name(m.output()), "face");
  EXPECT_EQ(m.field_name(*m.nodes()[m.output()].fields[0]), "chin weight");
  std::filesystem::create_directories(dir / "out");
  io::save_model(m, dir / "out/saved.json");

  const Json hand = Json::parse(kHandWritten), saved = Json::parse(test::read_text(dir / "out/saved.json"));
  EXPECT_EQ(names_of(saved["nodes"]), names_of(hand["nodes"]));
  EXPECT_EQ(names_of(saved["fields"]), names_of(hand["fields"]));
  EXPECT_EQ(saved["output"], "face");
  // Each node refers to the same named input, parameter and fields as in the hand-written file.
  for (const Json& h : hand["nodes"]) {
    const auto it = std::find_if(saved["nodes"].begin(), saved["nodes"].end(),
                                 [&](const Json& n) { return n["name"] == h["name"]; });
    ASSERT_NE(it, saved["nodes"].end()) << h["name"];
    EXPECT_EQ(*it, h) << h["name"];
  }
  for (const Json& h : hand["fields"]) {
    const auto it = std::find_if(saved["fields"].begin(), saved["fields"].end(),
                                 [&](const Json& f) { return f["name"] == h["name"]; });
    ASSERT_NE(it, saved["fields"].end()) << h["name"];
    if (h["kind"] == "grid") {
      // Written beside the saved file, named after the field where the name can be a file name.
      const std::string file = (*it)["file"];
      EXPECT_EQ(std::filesystem::path(file).parent_path(), "") << file;
      EXPECT_TRUE(std::filesystem::exists(dir / "out" / file)) << file;
      EXPECT_EQ(file.find(' '), std::string::npos) << file;
      if (h["name"] == "rest") {
        EXPECT_EQ(file, "saved.rest.exr");
      }
    } else {
      EXPECT_EQ(*it, h) << h["name"];
    }
  }
  for (std::size_t k = 0; k < hand["parameters"].size(); ++k)
    EXPECT_EQ(saved["parameters"][k]["description"], hand["parameters"][k]["description"]);

  // And once saved, they stay: loading and saving again writes the same bytes.
  const Model again = io::load_model(dir / "out/saved.json");
  std::filesystem::create_directories(dir / "out2");
  io::save_model(again, dir / "out2/saved.json");
  EXPECT_EQ(test::read_text(dir / "out2/saved.json"), test::read_text(dir / "out/saved.json"));
  const std::vector<double> q{0.5, 0.25};
  EXPECT_EQ(again.eval(q, Vec2(0.45, 0.5)), m.eval(q, Vec2(0.45, 0.5)));
}

TEST(ModelIo, NamesTheSaverMakesUpAvoidTheModelsOwn) {
  test::TempDir dir;
  Model m;
  const auto k = m.add_parameter({"k", 0, -1, 1, ""});
  const FieldPtr a = constant_field(Vec3(1, 0, 0)), b = constant_field(Vec3(0, 1, 0));
  const auto n0 = m.add_constant(a);
  const auto n1 = m.add_vector(n0, k, b);
  m.add_vector(n1, k, a);
  m.set_node_name(n0, "node1");  // what the saver would call node 1
  m.set_field_name(b, "field0");  // and the first field it meets
  io::save_model(m, dir / "m.json");
  const Json j = Json::parse(test::read_text(dir / "m.json"));
  EXPECT_EQ(names_of(j["nodes"]).size(), 3u);
  EXPECT_EQ(names_of(j["fields"]).size(), 2u);
  EXPECT_EQ(j["nodes"][0]["name"], "node1");
  const Model back = io::load_model(dir / "m.json");
  EXPECT_EQ(back.node_name(0), "node1");
  const std::vector<double> q{0.5};
  EXPECT_EQ(back.eval(q, Vec2(0.5, 0.5)), m.eval(q, Vec2(0.5, 0.5)));
}

TEST(ModelIo, TheBaseIsFoundFromTheModelFileAndSavedToReachTheSameMesh) {
  test::TempDir dir;
  std::filesystem::create_directories(dir / "models");
  Json j = base();
  j["base"] = "../meshes/square.obj";
  const Model m = io::load_model(write_model(dir, j, "models/m.json"));
  EXPECT_EQ(m.base(), dir / "meshes/square.obj");  // resolved against the model file; not read

  const auto saved_base = [&](const std::string& where) {
    std::filesystem::create_directories((dir / where).parent_path());
    io::save_model(m, dir / where);
    const Json s = Json::parse(test::read_text(dir / where));
    EXPECT_EQ(io::load_model(dir / where).base(), dir / "meshes/square.obj") << where;
    return s.value("base", "");
  };
  EXPECT_EQ(saved_base("models/again.json"), "../meshes/square.obj");
  EXPECT_EQ(saved_base("elsewhere/deeper/m.json"), "../../meshes/square.obj");
  EXPECT_EQ(saved_base("meshes/m.json"), "square.obj");
  EXPECT_EQ(saved_base("m.json"), "meshes/square.obj");

  // An absolute base stays reachable; a model without one is saved without the member.
  j["base"] = (dir / "meshes/square.obj").string();
  EXPECT_EQ(io::load_model(write_model(dir, j, "abs.json")).base(), dir / "meshes/square.obj");
  io::save_model(io::load_model(write_model(dir, base(), "none.json")), dir / "none-saved.json");
  EXPECT_FALSE(Json::parse(test::read_text(dir / "none-saved.json")).contains("base"));
}

TEST(ModelIo, ABadBaseIsNamed) {
  test::TempDir dir;
  Json j = base();
  j["base"] = "";
  expect_load_error(write_model(dir, j), {"/base", "empty file name"});
  j["base"] = 3;
  expect_load_error(write_model(dir, j), {"/base", "expected a string"});
  j.erase("base");
  j["bsae"] = "m.obj";
  expect_load_error(write_model(dir, j), {"/bsae", "unknown member"});
}

}  // namespace
}  // namespace adm
