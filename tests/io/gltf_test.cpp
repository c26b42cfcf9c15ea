#include "adm/io/gltf.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/io_test_util.h"
#include "support/shapes.h"

namespace adm {
namespace {

using nlohmann::json;
using test::TempDir;

// glTF constants, from the specification.
constexpr int kFloat = 5126, kUnsignedShort = 5123, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr std::uint32_t kChunkJson = 0x4E4F534A, kChunkBin = 0x004E4942;

std::vector<std::uint8_t> bytes_of(const std::filesystem::path& p) {
  const std::string s = test::read_text(p);
  return {s.begin(), s.end()};
}

/// A curved nx x ny grid with unit normals, uv, colours, two morph targets (one with normal deltas)
/// and the bundled PNG; one duplicate triangle makes the index count odd, so the
/// UNSIGNED_SHORT index view's length is not a multiple of 4.
io::GltfMesh sample_mesh(int nx = 4, int ny = 3) {
  const test::Soup soup = test::grid_soup(nx, ny);
  io::GltfMesh m;
  m.name = "sample";
  for (const Vec3& p : soup.points) {
    const float x = static_cast<float>(p.x()) * 0.37f - 1.1f, y = static_cast<float>(p.y()) / 3.0f;
    m.positions.emplace_back(x, y, 0.25f * x * x - y / 7.0f);
    m.normals.push_back(Eigen::Vector3f(-0.5f * x, 1.0f / 7.0f, 1.0f).normalized());
    // v in [0.5, 1]: there 1 - v is a float, so the glTF v flip is exact (see gltf.h).
    m.uv.emplace_back(static_cast<float>(p.x()) / static_cast<float>(nx) * 0.9f + 0.01f,
                      0.5f + static_cast<float>(p.y()) / static_cast<float>(ny) * 0.4999f);
    m.colors.emplace_back(static_cast<float>(p.x()) / static_cast<float>(nx), 0.25f, p.y() > 1 ? 1.0f : 0.0f);
  }
  m.triangles = soup.triangles;
  m.triangles.push_back(soup.triangles.front());
  io::GltfMorphTarget smile{"smile", {}, {}}, blink{"blink", {}, {}};
  for (const Eigen::Vector3f& p : m.positions) {
    smile.position_deltas.emplace_back(0.1f * p.y(), -0.03f, p.x() / 11.0f);
    blink.position_deltas.emplace_back(0, 0, p.x() > 0 ? 0.2f : -0.05f);
    blink.normal_deltas.emplace_back(0.01f * p.x(), 0, -0.02f);
  }
  m.morph_targets = {smile, blink};
  m.weights = {0.25f, 0.75f};
  m.texture_png = bytes_of(std::string(ADM_DATA_DIR) + "/face/texture_hopper.png");
  m.metallic = 0.125f;
  m.roughness = 0.625f;
  m.double_sided = false;
  return m;
}

void expect_equal(const io::GltfMesh& a, const io::GltfMesh& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.uv, b.uv);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.triangles, b.triangles);
  ASSERT_EQ(a.morph_targets.size(), b.morph_targets.size());
  for (std::size_t k = 0; k < a.morph_targets.size(); ++k) {
    EXPECT_EQ(a.morph_targets[k].name, b.morph_targets[k].name);
    EXPECT_EQ(a.morph_targets[k].position_deltas, b.morph_targets[k].position_deltas);
    EXPECT_EQ(a.morph_targets[k].normal_deltas, b.morph_targets[k].normal_deltas);
  }
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.texture_png, b.texture_png);
  EXPECT_EQ(a.metallic, b.metallic);
  EXPECT_EQ(a.roughness, b.roughness);
  EXPECT_EQ(a.double_sided, b.double_sided);
  ASSERT_EQ(a.animations.size(), b.animations.size());
  for (std::size_t k = 0; k < a.animations.size(); ++k) {
    EXPECT_EQ(a.animations[k].name, b.animations[k].name);
    EXPECT_EQ(a.animations[k].times, b.animations[k].times);
    EXPECT_EQ(a.animations[k].weights, b.animations[k].weights);
    EXPECT_EQ(a.animations[k].rotations, b.animations[k].rotations);
    EXPECT_EQ(a.animations[k].translations, b.animations[k].translations);
  }
}

/// sample_mesh with a three-keyframe animation of both weights, a turn about +y and a move.
io::GltfMesh animated_mesh() {
  io::GltfMesh m = sample_mesh();
  io::GltfAnimation a;
  a.name = "track";
  a.times = {0.0f, 0.5f, 1.25f};
  a.weights = {0, 0, 0.5f, 0.25f, 1, 0.125f};
  for (float t : a.times) {
    const float half = 0.3f * t;  // half the angle about +y
    a.rotations.emplace_back(0.0f, std::sin(half), 0.0f, std::cos(half));
    a.translations.emplace_back(t, -2 * t, -50.0f);
  }
  m.animations.push_back(a);
  return m;
}

std::uint32_t u32_at(const std::string& s, std::size_t offset) {
  std::uint32_t x = 0;
  std::memcpy(&x, s.data() + offset, 4);
  return x;  // glTF is little-endian, as is every platform adm's tests run on
}

/// The JSON of a .gltf file, or of a .glb file's JSON chunk (with the BIN chunk in *bin).
json parse_json(const std::filesystem::path& p, std::string* bin = nullptr) {
  const std::string s = test::read_text(p);
  if (p.extension() == ".gltf") return json::parse(s);
  const std::uint32_t json_length = u32_at(s, 12);
  if (bin != nullptr) *bin = s.substr(20 + json_length + 8);
  return json::parse(s.substr(20, json_length));
}

/// [min, max] of each coordinate, computed here rather than taken from the writer.
std::pair<std::vector<double>, std::vector<double>> bounds(const std::vector<Eigen::Vector3f>& v) {
  std::vector<double> lo(3, std::numeric_limits<double>::infinity()), hi(3, -std::numeric_limits<double>::infinity());
  for (const Eigen::Vector3f& p : v)
    for (int c = 0; c < 3; ++c) {
      lo[static_cast<std::size_t>(c)] = std::min(lo[static_cast<std::size_t>(c)], static_cast<double>(p[c]));
      hi[static_cast<std::size_t>(c)] = std::max(hi[static_cast<std::size_t>(c)], static_cast<double>(p[c]));
    }
  return {lo, hi};
}

class GltfContainer : public ::testing::TestWithParam<std::string> {};

TEST_P(GltfContainer, RoundTripsEveryArrayExactly) {
  TempDir dir;
  const io::GltfMesh m = sample_mesh();
  io::write_gltf(dir / ("m" + GetParam()), m);
  expect_equal(io::read_gltf(dir / ("m" + GetParam())), m);
}

TEST_P(GltfContainer, RoundTripsAMinimalMeshWithGltfDefaults) {
  TempDir dir;
  io::GltfMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}};
  io::write_gltf(dir / ("m" + GetParam()), m);
  expect_equal(io::read_gltf(dir / ("m" + GetParam())), m);
}

TEST_P(GltfContainer, MissingWeightsAreWrittenAsZeros) {
  TempDir dir;
  io::GltfMesh m = sample_mesh();
  m.weights.clear();
  io::write_gltf(dir / ("m" + GetParam()), m);
  EXPECT_EQ(parse_json(dir / ("m" + GetParam()))["meshes"][0]["weights"], json::array({0.0, 0.0}));
  EXPECT_EQ(io::read_gltf(dir / ("m" + GetParam())).weights, std::vector<float>({0, 0}));
}

TEST_P(GltfContainer, FollowsTheSpecification) {
  TempDir dir;
  const io::GltfMesh m = sample_mesh();
  const std::size_t nv = m.positions.size();
  io::write_gltf(dir / ("m" + GetParam()), m);
  const json j = parse_json(dir / ("m" + GetParam()));

  EXPECT_EQ(j["asset"]["version"], "2.0");
  EXPECT_EQ(j["asset"]["generator"], "adm");
  ASSERT_EQ(j["scenes"].size(), 1u);
  EXPECT_EQ(j["scenes"][j.value("scene", 0u)]["nodes"], json::array({0}));
  ASSERT_EQ(j["nodes"].size(), 1u);
  EXPECT_EQ(j["nodes"][0]["mesh"], 0);

  ASSERT_EQ(j["meshes"].size(), 1u);
  const json& mesh = j["meshes"][0];
  EXPECT_EQ(mesh["name"], "sample");
  EXPECT_EQ(mesh["extras"]["targetNames"], json::array({"smile", "blink"}));
  EXPECT_EQ(mesh["weights"], json::array({0.25, 0.75}));
  ASSERT_EQ(mesh["primitives"].size(), 1u);
  const json& primitive = mesh["primitives"][0];
  EXPECT_EQ(primitive.value("mode", 4), 4);  // TRIANGLES

  const json& accessors = j["accessors"];
  const auto accessor = [&](const json& index) -> const json& { return accessors[index.get<std::size_t>()]; };
  const auto expect_vertex_accessor = [&](const json& a, const char* type) {
    EXPECT_EQ(a["componentType"], kFloat);
    EXPECT_EQ(a["type"], type);
    EXPECT_EQ(a["count"], nv);
  };
  const json& position = accessor(primitive["attributes"]["POSITION"]);
  expect_vertex_accessor(position, "VEC3");
  const auto [lo, hi] = bounds(m.positions);
  EXPECT_EQ(position["min"].get<std::vector<double>>(), lo);
  EXPECT_EQ(position["max"].get<std::vector<double>>(), hi);
  expect_vertex_accessor(accessor(primitive["attributes"]["NORMAL"]), "VEC3");
  expect_vertex_accessor(accessor(primitive["attributes"]["TEXCOORD_0"]), "VEC2");
  expect_vertex_accessor(accessor(primitive["attributes"]["COLOR_0"]), "VEC3");
  const json& indices = accessor(primitive["indices"]);
  EXPECT_EQ(indices["componentType"], kUnsignedShort);  // fewer than 65536 vertices
  EXPECT_EQ(indices["type"], "SCALAR");
  EXPECT_EQ(indices["count"], 3 * m.triangles.size());

  ASSERT_EQ(primitive["targets"].size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    const json& delta = accessor(primitive["targets"][k]["POSITION"]);
    expect_vertex_accessor(delta, "VEC3");
    const auto [dlo, dhi] = bounds(m.morph_targets[k].position_deltas);
    EXPECT_EQ(delta["min"].get<std::vector<double>>(), dlo) << "target " << k;
    EXPECT_EQ(delta["max"].get<std::vector<double>>(), dhi) << "target " << k;
  }
  EXPECT_FALSE(primitive["targets"][0].contains("NORMAL"));
  expect_vertex_accessor(accessor(primitive["targets"][1]["NORMAL"]), "VEC3");

  // Buffer views: inside the one buffer, 4-byte aligned, with the target of their use.
  ASSERT_EQ(j["buffers"].size(), 1u);
  const std::size_t buffer_length = j["buffers"][0]["byteLength"];
  const json& views = j["bufferViews"];
  for (const json& view : views) {
    const std::size_t offset = view.value("byteOffset", 0u), length = view["byteLength"];
    EXPECT_EQ(offset % 4, 0u) << view;
    EXPECT_LE(offset + length, buffer_length) << view;
  }
  for (const json& a : accessors) {
    EXPECT_EQ(a.value("byteOffset", 0u), 0u);
    const json& view = views[a["bufferView"].get<std::size_t>()];
    EXPECT_EQ(view.value("byteStride", 0u), 0u);  // tightly packed
    EXPECT_EQ(view["target"], a["type"] == "SCALAR" ? kElementArrayBuffer : kArrayBuffer) << a;
  }

  // Material and the embedded PNG (a bufferView without target).
  ASSERT_EQ(j["materials"].size(), 1u);
  const json& material = j["materials"][primitive["material"].get<std::size_t>()];
  EXPECT_EQ(material.value("doubleSided", false), false);
  EXPECT_EQ(material["pbrMetallicRoughness"]["metallicFactor"], 0.125);
  EXPECT_EQ(material["pbrMetallicRoughness"]["roughnessFactor"], 0.625);
  const json& texture = j["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"].get<std::size_t>()];
  const json& image = j["images"][texture["source"].get<std::size_t>()];
  EXPECT_EQ(image["mimeType"], "image/png");
  const json& image_view = views[image["bufferView"].get<std::size_t>()];
  EXPECT_FALSE(image_view.contains("target"));
  EXPECT_EQ(image_view["byteLength"], m.texture_png.size());

  if (GetParam() == ".gltf") {
    const std::string uri = j["buffers"][0]["uri"];
    EXPECT_EQ(uri.rfind("data:application/octet-stream;base64,", 0), 0u);
  } else {
    EXPECT_FALSE(j["buffers"][0].contains("uri"));  // the GLB BIN chunk
  }
}

INSTANTIATE_TEST_SUITE_P(Gltf, GltfContainer, ::testing::Values(".glb", ".gltf"),
                         [](const auto& param_info) { return param_info.param.substr(1); });

TEST_P(GltfContainer, RoundTripsAnAnimationExactly) {
  TempDir dir;
  const io::GltfMesh m = animated_mesh();
  io::write_gltf(dir / ("m" + GetParam()), m);
  expect_equal(io::read_gltf(dir / ("m" + GetParam())), m);
  // Only rotations, only weights: each alone is an animation.
  for (int which = 0; which < 2; ++which) {
    io::GltfMesh one = animated_mesh();
    if (which == 0)
      one.animations[0].weights.clear();
    else
      one.animations[0].rotations.clear();
    one.animations[0].translations.clear();
    io::write_gltf(dir / ("one" + GetParam()), one);
    expect_equal(io::read_gltf(dir / ("one" + GetParam())), one);
  }
}

// glTF 2.0, 5.2 and 3.11: samplers reference an input accessor of SCALAR FLOAT times with min
// and max, outputs of the animated property's type (weights: SCALAR, #keyframes x #targets;
// rotation: VEC4; translation: VEC3), channels target node 0 by path.
TEST_P(GltfContainer, AnimationFollowsTheSpecification) {
  TempDir dir;
  const io::GltfMesh m = animated_mesh();
  io::write_gltf(dir / ("m" + GetParam()), m);
  const json j = parse_json(dir / ("m" + GetParam()));
  ASSERT_EQ(j["animations"].size(), 1u);
  const json& a = j["animations"][0];
  EXPECT_EQ(a["name"], "track");
  ASSERT_EQ(a["channels"].size(), 3u);
  std::vector<std::string> paths;
  for (const json& c : a["channels"]) {
    EXPECT_EQ(c["target"]["node"], 0);
    paths.push_back(c["target"]["path"]);
    const json& sampler = a["samplers"][c["sampler"].get<std::size_t>()];
    EXPECT_EQ(sampler.value("interpolation", "LINEAR"), "LINEAR");
    const json& input = j["accessors"][sampler["input"].get<std::size_t>()];
    EXPECT_EQ(input["type"], "SCALAR");
    EXPECT_EQ(input["componentType"], kFloat);
    EXPECT_EQ(input["count"], 3);
    EXPECT_EQ(input["min"], json::array({0.0}));
    EXPECT_EQ(input["max"], json::array({1.25}));
    const json& output = j["accessors"][sampler["output"].get<std::size_t>()];
    EXPECT_EQ(output["componentType"], kFloat);
    const std::string path = c["target"]["path"];
    if (path == "weights") {
      EXPECT_EQ(output["type"], "SCALAR");
      EXPECT_EQ(output["count"], 6);
    } else if (path == "rotation") {
      EXPECT_EQ(output["type"], "VEC4");
      EXPECT_EQ(output["count"], 3);
    } else {
      EXPECT_EQ(output["type"], "VEC3");
      EXPECT_EQ(output["count"], 3);
    }
  }
  std::sort(paths.begin(), paths.end());
  EXPECT_EQ(paths, (std::vector<std::string>{"rotation", "translation", "weights"}));
}

TEST(Gltf, InvalidAnimationsAreRejected) {
  const auto rejects = [](const std::function<void(io::GltfMesh&)>& change, const std::string& part) {
    io::GltfMesh m = animated_mesh();
    change(m);
    try {
      io::validate(m);
      ADD_FAILURE() << "accepted: " << part;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  rejects([](io::GltfMesh& m) { m.animations[0].times.clear(); }, "no keyframe times");
  rejects([](io::GltfMesh& m) { m.animations[0].times[1] = 0; }, "times[1]");
  rejects([](io::GltfMesh& m) { m.animations[0].times[0] = -1; }, "times[0]");
  rejects([](io::GltfMesh& m) { m.animations[0].times[2] = std::numeric_limits<float>::quiet_NaN(); }, "times[2]");
  rejects([](io::GltfMesh& m) { m.animations[0].weights.pop_back(); }, "weights has 5");
  rejects([](io::GltfMesh& m) { m.animations[0].weights[3] = std::numeric_limits<float>::infinity(); }, "weights[3]");
  rejects([](io::GltfMesh& m) { m.animations[0].rotations[1] *= 2; }, "rotations[1]");
  rejects([](io::GltfMesh& m) { m.animations[0].translations.pop_back(); }, "translations");
  rejects([](io::GltfMesh& m) { m.animations.push_back(m.animations[0]); }, "2 animations");
  rejects(
      [](io::GltfMesh& m) {
        m.animations[0].weights.clear();
        m.animations[0].rotations.clear();
        m.animations[0].translations.clear();
      },
      "animates nothing");
  rejects(
      [](io::GltfMesh& m) {
        m.morph_targets.clear();
        m.weights.clear();
      },
      "no morph targets");
}

TEST(Gltf, ExtensionIsCaseInsensitive) {
  TempDir dir;
  io::write_gltf(dir / "m.GLB", sample_mesh());
  EXPECT_EQ(test::read_text(dir / "m.GLB").substr(0, 4), "glTF");
  io::write_gltf(dir / "m.glTF", sample_mesh());
  EXPECT_EQ(test::read_text(dir / "m.glTF").front(), '{');
}

TEST(Gltf, GlbHasTheBinaryLayoutOfTheSpecification) {
  TempDir dir;
  const io::GltfMesh m = sample_mesh();
  io::write_gltf(dir / "m.glb", m);
  const std::string s = test::read_text(dir / "m.glb");
  ASSERT_GE(s.size(), 28u);
  EXPECT_EQ(s.substr(0, 4), "glTF");
  EXPECT_EQ(u32_at(s, 4), 2u);        // version
  EXPECT_EQ(u32_at(s, 8), s.size());  // total length
  const std::uint32_t json_length = u32_at(s, 12);
  EXPECT_EQ(u32_at(s, 16), kChunkJson);
  EXPECT_EQ(json_length % 4, 0u);
  const std::size_t bin_header = 20 + json_length;
  ASSERT_LE(bin_header + 8, s.size());
  const std::uint32_t bin_length = u32_at(s, bin_header);
  EXPECT_EQ(u32_at(s, bin_header + 4), kChunkBin);
  EXPECT_EQ(bin_length % 4, 0u);
  EXPECT_EQ(bin_header + 8 + bin_length, s.size());

  std::string bin;
  const json j = parse_json(dir / "m.glb", &bin);
  const std::size_t buffer_length = j["buffers"][0]["byteLength"];
  EXPECT_LE(buffer_length, bin.size());  // the chunk may add up to 3 bytes of padding
  EXPECT_LT(bin.size() - buffer_length, 4u);

  // TEXCOORD_0 holds glTF's v (down): 1 - adm's v.
  const json& uv = j["accessors"][j["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"].get<std::size_t>()];
  const std::size_t offset = j["bufferViews"][uv["bufferView"].get<std::size_t>()].value("byteOffset", 0u);
  for (std::size_t v = 0; v < m.uv.size(); ++v) {
    float stored[2];
    std::memcpy(stored, bin.data() + offset + 8 * v, 8);
    EXPECT_EQ(stored[0], m.uv[v].x());
    EXPECT_EQ(stored[1], 1.0f - m.uv[v].y());
  }
}

TEST(Gltf, VFlipIsWithinHalfAnUlpOfOneBelowOneHalf) {
  // The contract of GltfMesh::uv: exact where 1 - v is a float, else off by <= 2^-25.
  TempDir dir;
  io::GltfMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  m.triangles = {{0, 1, 2}, {2, 1, 3}};
  m.uv = {{0, 0.1f}, {0.3f, 1e-9f}, {0.5f, 0.375f}, {1, 0.4999f}};
  io::write_gltf(dir / "m.glb", m);
  const io::GltfMesh r = io::read_gltf(dir / "m.glb");
  ASSERT_EQ(r.uv.size(), m.uv.size());
  for (std::size_t v = 0; v < m.uv.size(); ++v) {
    EXPECT_EQ(r.uv[v].x(), m.uv[v].x());
    EXPECT_LE(std::abs(r.uv[v].y() - m.uv[v].y()), std::ldexp(1.0f, -25)) << v;
  }
  EXPECT_EQ(r.uv[2].y(), 0.375f);  // a multiple of 2^-24
}

/// n vertices on a strip, triangles (i, i+1, i+2): the last vertex is index n - 1.
io::GltfMesh strip(std::uint32_t n) {
  io::GltfMesh m;
  for (std::uint32_t i = 0; i < n; ++i)
    m.positions.emplace_back(static_cast<float>(i / 2), static_cast<float>(i % 2), 0);
  for (std::uint32_t i = 0; i + 2 < n; ++i) m.triangles.push_back({i, i + 1, i + 2});
  return m;
}

TEST(Gltf, IndexTypeAvoidsThePrimitiveRestartValue) {
  // glTF forbids the largest value of the index type (primitive restart): UNSIGNED_SHORT
  // serves up to 65535 vertices (indices 0..65534), more need UNSIGNED_INT.
  TempDir dir;
  for (const std::uint32_t n : {65535u, 65536u, 70001u}) {
    const io::GltfMesh m = strip(n);
    io::write_gltf(dir / "strip.glb", m);
    const json j = parse_json(dir / "strip.glb");
    const json& indices = j["accessors"][j["meshes"][0]["primitives"][0]["indices"].get<std::size_t>()];
    EXPECT_EQ(indices["componentType"], n <= 65535 ? kUnsignedShort : kUnsignedInt) << n;
    const io::GltfMesh r = io::read_gltf(dir / "strip.glb");
    EXPECT_EQ(r.positions, m.positions) << n;
    EXPECT_EQ(r.triangles, m.triangles) << n;
  }
}

std::string base64(const std::string& bytes) {
  static const char* const kDigits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    std::uint32_t group = 0;
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    for (std::size_t k = 0; k < 3; ++k) group = (group << 8) | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    for (std::size_t k = 0; k < 4; ++k) out += k <= n ? kDigits[(group >> (18 - 6 * k)) & 63u] : '=';
  }
  return out;
}

TEST(Gltf, ReadsInterleavedNonIndexedFilesWithQuantizedUvAndColorsAndNoMaterial) {
  // A file as another tool might write it: POSITION and NORMAL interleaved in one view
  // (byteStride 24), TEXCOORD_0 as normalized UNSIGNED_BYTE, COLOR_0 as normalized
  // UNSIGNED_BYTE RGBA, no indices, no material.
  TempDir dir;
  const std::vector<float> interleaved = {0, 0, 0, 0, 0, 1, 2, 0, 0, 0, 0, 1, 0, 3, 0, 0, 0, 1};
  std::string bin(reinterpret_cast<const char*>(interleaved.data()), interleaved.size() * sizeof(float));
  bin += std::string("\x00\xff\xff\xff\x00\x00", 6);
  bin += std::string(2, '\0');  // the colours' view starts 4-byte aligned, at 80
  bin += std::string("\xff\x00\x00\x80\x00\xff\x00\xff\x00\x00\xff\x00", 12);
  json j;
  j["asset"] = {{"version", "2.0"}};
  j["buffers"] =
      json::array({{{"byteLength", bin.size()}, {"uri", "data:application/octet-stream;base64," + base64(bin)}}});
  j["bufferViews"] = json::array({{{"buffer", 0}, {"byteLength", 72}, {"byteStride", 24}, {"target", kArrayBuffer}},
                                  {{"buffer", 0}, {"byteOffset", 72}, {"byteLength", 6}, {"target", kArrayBuffer}},
                                  {{"buffer", 0}, {"byteOffset", 80}, {"byteLength", 12}, {"target", kArrayBuffer}}});
  j["accessors"] =
      json::array({{{"bufferView", 0},
                    {"componentType", kFloat},
                    {"count", 3},
                    {"type", "VEC3"},
                    {"min", {0, 0, 0}},
                    {"max", {2, 3, 0}}},
                   {{"bufferView", 0}, {"byteOffset", 12}, {"componentType", kFloat}, {"count", 3}, {"type", "VEC3"}},
                   {{"bufferView", 1}, {"componentType", 5121}, {"normalized", true}, {"count", 3}, {"type", "VEC2"}},
                   {{"bufferView", 2}, {"componentType", 5121}, {"normalized", true}, {"count", 3}, {"type", "VEC4"}}});
  json primitive;
  primitive["attributes"] = {{"POSITION", 0}, {"NORMAL", 1}, {"TEXCOORD_0", 2}, {"COLOR_0", 3}};
  j["meshes"] = json::array({json{{"primitives", json::array({primitive})}}});
  j["nodes"] = json::array({json{{"mesh", 0}}});
  j["scenes"] = json::array({json{{"nodes", json::array({0})}}});
  test::write_text(dir / "other.gltf", j.dump());
  const io::GltfMesh m = io::read_gltf(dir / "other.gltf");
  EXPECT_EQ(m.positions, (std::vector<Eigen::Vector3f>{{0, 0, 0}, {2, 0, 0}, {0, 3, 0}}));
  EXPECT_EQ(m.normals, std::vector<Eigen::Vector3f>(3, Eigen::Vector3f(0, 0, 1)));
  // glTF (u, v) = (0, 1), (1, 1), (0, 0), v down; adm's v = 1 - glTF's v.
  EXPECT_EQ(m.uv, (std::vector<Eigen::Vector2f>{{0, 0}, {1, 0}, {0, 1}}));
  EXPECT_EQ(m.colors, (std::vector<Eigen::Vector3f>{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}));  // alpha dropped
  EXPECT_EQ(m.triangles, (std::vector<std::array<std::uint32_t, 3>>{{0, 1, 2}}));
  // glTF's defaults without a material.
  EXPECT_EQ(m.metallic, 1.0f);
  EXPECT_EQ(m.roughness, 1.0f);
  EXPECT_FALSE(m.double_sided);
  EXPECT_TRUE(m.texture_png.empty());
}

// ---- errors --------------------------------------------------------------------------

TEST(Gltf, InvalidMeshesAreRejectedNamingArrayAndElement) {
  TempDir dir;
  const auto rejects = [&](const io::GltfMesh& m, const std::string& fragment) {
    ADM_EXPECT_INVALID(io::validate(m), fragment);
    ADM_EXPECT_INVALID(io::write_gltf(dir / "bad.glb", m), fragment);
    EXPECT_FALSE(std::filesystem::exists(dir / "bad.glb"));
  };
  const io::GltfMesh good = sample_mesh();
  EXPECT_NO_THROW(io::validate(good));
  io::GltfMesh m;
  rejects(m, "no positions");
  m.positions = good.positions;
  rejects(m, "no triangles");

  m = good;
  m.normals.pop_back();
  rejects(m, "normals has 19 elements, expected 20");
  m = good;
  m.uv.emplace_back(0, 0);
  rejects(m, "uv has 21 elements, expected 20");
  m = good;
  m.colors.pop_back();
  rejects(m, "colors has 19 elements, expected 20");
  m = good;
  m.morph_targets[0].position_deltas.pop_back();
  rejects(m, "morph_targets[0] ('smile').position_deltas has 19 elements");
  m = good;
  m.morph_targets[1].normal_deltas.pop_back();
  rejects(m, "morph_targets[1] ('blink').normal_deltas has 19 elements");
  m = good;
  m.morph_targets[0].position_deltas.clear();
  rejects(m, "position_deltas has 0 elements");
  m = good;
  m.normals.clear();
  rejects(m, "morph_targets[1] ('blink') has normal_deltas but the mesh has no normals");
  m = good;
  m.weights = {1};
  rejects(m, "weights has 1 elements, expected 2");

  m = good;
  m.triangles[2][1] = 20;
  rejects(m, "triangles[2][1] = 20 is out of range (20 vertices)");

  m = good;
  m.positions[4].y() = std::numeric_limits<float>::quiet_NaN();
  rejects(m, "positions[4].y is NaN");
  m = good;
  m.uv[3].y() = std::numeric_limits<float>::infinity();
  rejects(m, "uv[3].v is infinite");
  m = good;
  m.colors[2].x() = std::numeric_limits<float>::quiet_NaN();
  rejects(m, "colors[2].r is NaN");
  m = good;
  m.colors[7].z() = 1.25f;
  rejects(m, "colors[7].b = 1.25 is outside [0, 1]");
  m = good;
  m.morph_targets[1].position_deltas[0].z() = -std::numeric_limits<float>::infinity();
  rejects(m, "morph_targets[1] ('blink').position_deltas[0].z is infinite");
  m = good;
  m.weights[1] = std::numeric_limits<float>::quiet_NaN();
  rejects(m, "weights[1] is NaN");

  m = good;
  m.normals[5] *= 1.01f;
  rejects(m, "normals[5] has length");
  m = good;
  m.normals[6].setZero();
  rejects(m, "normals[6] has length 0");
  m = good;
  m.roughness = 1.5f;
  rejects(m, "roughness = 1.5 is outside [0, 1]");
  m = good;
  m.texture_png[1] = 'Q';
  rejects(m, "PNG signature");
  m = good;
  m.uv.clear();
  rejects(m, "texture_png needs uv");
}

TEST(Gltf, WriteErrorsNameTheFile) {
  TempDir dir;
  ADM_EXPECT_INVALID(io::write_gltf(dir / "m.obj", sample_mesh()), "m.obj': unsupported glTF container '.obj'");
  ADM_EXPECT_INVALID(io::write_gltf(dir / "m", sample_mesh()), "unsupported glTF container ''");
  io::GltfMesh nan = sample_mesh();
  nan.positions[0].x() = std::numeric_limits<float>::quiet_NaN();
  ADM_EXPECT_INVALID(io::write_gltf(dir / "m.glb", nan),
                     "cannot write '" + (dir / "m.glb").string() + "': positions[0].x");
  EXPECT_THROW(io::write_gltf(dir / "no/such/dir/m.glb", sample_mesh()), IOError);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(Gltf, AFailedWriteKeepsTheGoodFile) {
  TempDir dir;
  io::GltfMesh small;
  small.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  small.triangles = {{0, 1, 2}};
  for (const std::string ext : {".glb", ".gltf"}) {
    const std::filesystem::path p = dir / ("m" + ext);
    io::write_gltf(p, small);
    const std::string good = test::read_text(p);
    // Invalid input: rejected before the file is touched.
    io::GltfMesh bad = sample_mesh();
    bad.triangles[0][0] = 1000;
    EXPECT_THROW(io::write_gltf(p, bad), InvalidInput);
    EXPECT_EQ(test::read_text(p), good);
    // I/O failure half-way (the mesh with its PNG is far beyond the limit).
    {
      const test::FileSizeLimit limit(16 * 1024);
      EXPECT_THROW(io::write_gltf(p, sample_mesh()), IOError);
    }
    EXPECT_EQ(test::read_text(p), good);
  }
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 2);  // no temporaries
}

TEST(Gltf, ReadErrorsNameTheFile) {
  TempDir dir;
  const std::filesystem::path missing = dir / "missing.glb";
  try {
    (void)io::read_gltf(missing);
    ADD_FAILURE() << "no error";
  } catch (const IOError& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
  }

  io::write_gltf(dir / "m.glb", sample_mesh());
  io::write_gltf(dir / "m.gltf", sample_mesh());
  const std::string glb = test::read_text(dir / "m.glb"), gltf = test::read_text(dir / "m.gltf");
  const auto rejects = [&](const std::string& name, const std::string& contents, const std::string& fragment) {
    test::write_text(dir / name, contents);
    ADM_EXPECT_INVALID((void)io::read_gltf(dir / name), "'" + (dir / name).string() + "': ");
    ADM_EXPECT_INVALID((void)io::read_gltf(dir / name), fragment);
  };
  rejects("empty.glb", "", "not a valid glTF file");
  rejects("half.glb", glb.substr(0, glb.size() / 2), "not a valid binary glTF (GLB) file");
  rejects("header.glb", glb.substr(0, 24), "not a valid binary glTF (GLB) file");
  rejects("half.gltf", gltf.substr(0, gltf.size() / 2), "not a valid glTF file");
  rejects("mesh.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "not a valid glTF file");
  rejects("other.json", R"({"hello": "world"})", "not a valid glTF file");

  // Well-formed files whose content adm cannot use.
  json j = json::parse(gltf);
  const std::size_t position = j["meshes"][0]["primitives"][0]["attributes"]["POSITION"];
  j["accessors"][position]["count"] = 1000;
  rejects("long.gltf", j.dump(),
          "accessor 0 (POSITION) (1000 elements of 12 bytes at offset 0) exceeds its bufferView");
  {
    io::GltfMesh triangle;
    triangle.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    triangle.triangles = {{0, 1, 2}};
    io::write_gltf(dir / "triangle.gltf", triangle);
    json t = json::parse(test::read_text(dir / "triangle.gltf"));
    t["accessors"][t["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<std::size_t>()]["count"] = 2;
    rejects("short.gltf", t.dump(), "triangles[0][2] = 2 is out of range (2 vertices)");
  }
  j = json::parse(gltf);
  j["accessors"][position]["componentType"] = kUnsignedShort;
  rejects("type.gltf", j.dump(), "accessor 0 (POSITION) has the unsupported componentType 5123");
  j = json::parse(gltf);
  j["meshes"][0]["primitives"][0]["mode"] = 1;
  rejects("lines.gltf", j.dump(), "mode 1; adm reads triangles");
  j = json::parse(gltf);
  j["meshes"][0]["extras"]["targetNames"] = json::array({"one"});
  rejects("names.gltf", j.dump(), "targetNames is not an array of 2 names");
  j = json::parse(gltf);
  j["meshes"][0]["weights"] = json::array({1e300, 0.0});
  rejects("weights.gltf", j.dump(), "weights[0] is infinite");
  j = json::parse(gltf);
  j.erase("meshes");
  j["nodes"][0].erase("mesh");
  rejects("nomesh.gltf", j.dump(), "the file has no mesh");
  // The texture's bufferView past the end of its buffer (found by fuzz_gltf: tinygltf hands an
  // image's view over unchecked; reading it overflowed the heap before the fix).
  j = json::parse(gltf);
  const std::size_t image_view = j["images"][0]["bufferView"];
  j["bufferViews"][image_view]["byteLength"] = j["bufferViews"][image_view]["byteLength"].get<std::size_t>() + 100000;
  rejects("image.gltf", j.dump(), "bufferView " + std::to_string(image_view) + " (bytes ");
  rejects("image.gltf", j.dump(), "exceeds its buffer of");
}

}  // namespace
}  // namespace adm
