#include "adm/io/gltf.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <exception>
#include <initializer_list>
#include <limits>
#include <map>
#include <ostream>
#include <string>
#include <utility>

#include "adm/core/check.h"
#include "adm/core/error.h"
#include "adm/io/atomic_file.h"
#include "mesh_io_internal.h"
#include "tinygltf.h"

namespace adm::io {

namespace {

using ::adm::detail::concat;

constexpr std::array<unsigned char, 8> kPngSignature = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};

// Vertex attributes and indices are copied as raw floats and integers.
static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
static_assert(sizeof(Eigen::Vector2f) == 2 * sizeof(float));
static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(std::uint32_t));

bool is_png(const unsigned char* bytes, std::size_t size) {
  return size >= kPngSignature.size() && std::equal(kPngSignature.begin(), kPngSignature.end(), bytes);
}

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

std::string target_label(const GltfMesh& mesh, std::size_t k) {
  std::string label = concat("morph_targets[", k, "]");
  if (!mesh.morph_targets[k].name.empty()) label += " ('" + mesh.morph_targets[k].name + "')";
  return label;
}

void check_length(std::size_t n, std::size_t n_vertices, const std::string& array, bool optional) {
  if (n == n_vertices || (optional && n == 0)) return;
  throw InvalidInput(
      concat(array, " has ", n, " elements, expected ", n_vertices, " (one per position)", optional ? " or none" : ""));
}

// Checked before anything compares the values: with floating-point traps on (debug tests),
// an ordered comparison with a NaN would trap instead of throwing.
template <int N>
void check_finite(const std::vector<Eigen::Matrix<float, N, 1>>& values, const std::string& array,
                  const char* component_names) {
  for (std::size_t i = 0; i < values.size(); ++i)
    for (int c = 0; c < N; ++c) {
      const float x = values[i][c];
      if (!std::isfinite(x))
        throw InvalidInput(concat(array, '[', i, "].", component_names[c], " is ", std::isnan(x) ? "NaN" : "infinite"));
    }
}

void check_unit_factor(float x, const char* name) {
  if (!std::isfinite(x) || x < 0 || x > 1) throw InvalidInput(concat(name, " = ", x, " is outside [0, 1]"));
}

// Throws InvalidInput without naming a file; write_gltf and read_gltf add the file.
void check_mesh(const GltfMesh& mesh, bool check_unit_normals) {
  const std::size_t nv = mesh.positions.size();
  if (nv == 0) throw InvalidInput("the mesh has no positions");
  if (mesh.triangles.empty()) throw InvalidInput("the mesh has no triangles");
  // 2^32 - 1 is UNSIGNED_INT's primitive restart value, which glTF forbids as an index.
  if (nv >= std::numeric_limits<std::uint32_t>::max())
    throw InvalidInput(concat("the mesh has ", nv, " positions; glTF allows fewer than 2^32 - 1"));
  check_length(mesh.normals.size(), nv, "normals", true);
  check_length(mesh.uv.size(), nv, "uv", true);
  check_length(mesh.colors.size(), nv, "colors", true);
  for (std::size_t k = 0; k < mesh.morph_targets.size(); ++k) {
    const GltfMorphTarget& target = mesh.morph_targets[k];
    check_length(target.position_deltas.size(), nv, target_label(mesh, k) + ".position_deltas", false);
    check_length(target.normal_deltas.size(), nv, target_label(mesh, k) + ".normal_deltas", true);
    if (!target.normal_deltas.empty() && mesh.normals.empty())
      throw InvalidInput(target_label(mesh, k) + " has normal_deltas but the mesh has no normals");
  }
  if (!mesh.weights.empty() && mesh.weights.size() != mesh.morph_targets.size())
    throw InvalidInput(concat("weights has ", mesh.weights.size(), " elements, expected ", mesh.morph_targets.size(),
                              " (one per morph target) or none"));
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f)
    for (std::size_t c = 0; c < 3; ++c)
      if (mesh.triangles[f][c] >= nv)
        throw InvalidInput(
            concat("triangles[", f, "][", c, "] = ", mesh.triangles[f][c], " is out of range (", nv, " vertices)"));

  check_finite(mesh.positions, "positions", "xyz");
  check_finite(mesh.normals, "normals", "xyz");
  check_finite(mesh.uv, "uv", "uv");
  check_finite(mesh.colors, "colors", "rgb");
  for (std::size_t i = 0; i < mesh.colors.size(); ++i)
    for (int c = 0; c < 3; ++c)
      if (mesh.colors[i][c] < 0 || mesh.colors[i][c] > 1)
        throw InvalidInput(concat("colors[", i, "].", "rgb"[c], " = ", mesh.colors[i][c], " is outside [0, 1]"));
  for (std::size_t k = 0; k < mesh.morph_targets.size(); ++k) {
    check_finite(mesh.morph_targets[k].position_deltas, target_label(mesh, k) + ".position_deltas", "xyz");
    check_finite(mesh.morph_targets[k].normal_deltas, target_label(mesh, k) + ".normal_deltas", "xyz");
  }
  for (std::size_t k = 0; k < mesh.weights.size(); ++k)
    if (!std::isfinite(mesh.weights[k]))
      throw InvalidInput(concat("weights[", k, "] is ", std::isnan(mesh.weights[k]) ? "NaN" : "infinite"));
  if (check_unit_normals)
    for (std::size_t v = 0; v < mesh.normals.size(); ++v) {
      // In double: the squared length of a large finite float vector overflows a float.
      const double length = mesh.normals[v].cast<double>().norm();
      if (!(std::abs(length - 1.0) <= static_cast<double>(kGltfUnitTolerance)))
        throw InvalidInput(concat("normals[", v, "] has length ", length,
                                  "; glTF requires unit normals (| |n| - 1 | <= ", kGltfUnitTolerance, ")"));
    }

  if (mesh.animations.size() > 1)
    throw InvalidInput(concat("the mesh has ", mesh.animations.size(), " animations; adm writes at most one"));
  for (const GltfAnimation& a : mesh.animations) {
    const std::size_t n = a.times.size();
    if (n == 0) throw InvalidInput("animation '" + a.name + "' has no keyframe times");
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(a.times[i]) || a.times[i] < 0)
        throw InvalidInput(concat("animation times[", i, "] = ", a.times[i], " is not a finite time >= 0"));
      if (i > 0 && !(a.times[i] > a.times[i - 1]))
        throw InvalidInput(concat("animation times[", i, "] = ", a.times[i], " does not follow times[", i - 1,
                                  "] = ", a.times[i - 1], " (times must increase strictly)"));
    }
    if (a.weights.empty() && a.rotations.empty() && a.translations.empty())
      throw InvalidInput("animation '" + a.name + "' animates nothing (no weights, rotations or translations)");
    const std::size_t nt = mesh.morph_targets.size();
    if (!a.weights.empty() && (nt == 0 || a.weights.size() != n * nt))
      throw InvalidInput(concat("animation weights has ", a.weights.size(), " values, expected ", n, " keyframes x ",
                                nt, " morph targets", nt == 0 ? " (the mesh has no morph targets)" : ""));
    for (std::size_t i = 0; i < a.weights.size(); ++i)
      if (!std::isfinite(a.weights[i])) throw InvalidInput(concat("animation weights[", i, "] is not finite"));
    check_length(a.rotations.size(), n, "animation rotations", true);
    check_length(a.translations.size(), n, "animation translations", true);
    check_finite(a.rotations, "animation rotations", "xyzw");
    check_finite(a.translations, "animation translations", "xyz");
    for (std::size_t i = 0; i < a.rotations.size(); ++i) {
      const double length = a.rotations[i].cast<double>().norm();
      if (!(std::abs(length - 1.0) <= static_cast<double>(kGltfUnitTolerance)))
        throw InvalidInput(concat("animation rotations[", i, "] has length ", length, "; glTF requires unit quaternions"));
    }
  }

  check_unit_factor(mesh.metallic, "metallic");
  check_unit_factor(mesh.roughness, "roughness");
  if (!mesh.texture_png.empty()) {
    if (!is_png(mesh.texture_png.data(), mesh.texture_png.size()))
      throw InvalidInput("texture_png does not start with the PNG signature");
    if (mesh.uv.empty()) throw InvalidInput("texture_png needs uv (the texture is mapped through TEXCOORD_0)");
  }
}

// ---- writing -------------------------------------------------------------------------

// Appends `size` bytes as a new bufferView of buffer 0, starting on a 4-byte boundary
// (glTF: an accessor's offset must be a multiple of its component size, and vertex
// attribute data 4-byte aligned). Returns the view's index.
int add_view(tinygltf::Model& model, const void* data, std::size_t size, int target) {
  std::vector<unsigned char>& bytes = model.buffers[0].data;
  bytes.resize((bytes.size() + 3) / 4 * 4, 0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = bytes.size();
  view.byteLength = size;
  view.target = target;
  const auto* begin = static_cast<const unsigned char*>(data);
  bytes.insert(bytes.end(), begin, begin + size);
  model.bufferViews.push_back(std::move(view));
  return static_cast<int>(model.bufferViews.size() - 1);
}

int add_accessor(tinygltf::Model& model, int view, int component_type, int type, std::size_t count) {
  tinygltf::Accessor accessor;
  accessor.bufferView = view;
  accessor.byteOffset = 0;
  accessor.componentType = component_type;
  accessor.type = type;
  accessor.count = count;
  model.accessors.push_back(std::move(accessor));
  return static_cast<int>(model.accessors.size() - 1);
}

// A VEC3 FLOAT vertex attribute; with_bounds sets min and max (required for POSITION,
// base and morph target alike).
int add_vec3(tinygltf::Model& model, const std::vector<Eigen::Vector3f>& values, bool with_bounds) {
  const int view =
      add_view(model, values.data(), values.size() * sizeof(Eigen::Vector3f), TINYGLTF_TARGET_ARRAY_BUFFER);
  const int index = add_accessor(model, view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, values.size());
  if (with_bounds) {
    Eigen::Vector3f lo = values[0], hi = values[0];
    for (const Eigen::Vector3f& p : values) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    // float -> double is exact, so the JSON bounds are the float bounds.
    tinygltf::Accessor& accessor = model.accessors[static_cast<std::size_t>(index)];
    accessor.minValues = {lo.x(), lo.y(), lo.z()};
    accessor.maxValues = {hi.x(), hi.y(), hi.z()};
  }
  return index;
}

tinygltf::Model build_model(const GltfMesh& mesh) {
  const std::size_t nv = mesh.positions.size();
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "adm";
  model.buffers.emplace_back();

  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  primitive.material = 0;
  primitive.attributes["POSITION"] = add_vec3(model, mesh.positions, true);
  if (!mesh.normals.empty()) primitive.attributes["NORMAL"] = add_vec3(model, mesh.normals, false);
  if (!mesh.uv.empty()) {
    std::vector<float> flipped;
    flipped.reserve(2 * nv);
    for (const Eigen::Vector2f& t : mesh.uv) {
      flipped.push_back(t.x());
      flipped.push_back(1.0f - t.y());
    }
    const int view = add_view(model, flipped.data(), flipped.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    primitive.attributes["TEXCOORD_0"] =
        add_accessor(model, view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, nv);
  }
  if (!mesh.colors.empty()) primitive.attributes["COLOR_0"] = add_vec3(model, mesh.colors, false);
  for (const GltfMorphTarget& target : mesh.morph_targets) {
    std::map<std::string, int> attributes;
    attributes["POSITION"] = add_vec3(model, target.position_deltas, true);
    if (!target.normal_deltas.empty()) attributes["NORMAL"] = add_vec3(model, target.normal_deltas, false);
    primitive.targets.push_back(std::move(attributes));
  }
  {
    // The largest value of each index type is the primitive restart value, which glTF
    // forbids: UNSIGNED_SHORT holds the indices of up to 65535 vertices.
    const std::size_t n_indices = 3 * mesh.triangles.size();
    int view = 0, component_type = 0;
    if (nv <= std::numeric_limits<std::uint16_t>::max()) {
      std::vector<std::uint16_t> indices;
      indices.reserve(n_indices);
      for (const auto& t : mesh.triangles)
        for (std::uint32_t v : t) indices.push_back(static_cast<std::uint16_t>(v));
      view =
          add_view(model, indices.data(), indices.size() * sizeof(std::uint16_t), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      component_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
    } else {
      view = add_view(model, mesh.triangles.data(), n_indices * sizeof(std::uint32_t),
                      TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
      component_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    }
    primitive.indices = add_accessor(model, view, component_type, TINYGLTF_TYPE_SCALAR, n_indices);
  }

  tinygltf::Material material;
  material.pbrMetallicRoughness.metallicFactor = mesh.metallic;
  material.pbrMetallicRoughness.roughnessFactor = mesh.roughness;
  material.doubleSided = mesh.double_sided;
  if (!mesh.texture_png.empty()) {
    // No target: an image's bufferView is not vertex data.
    tinygltf::Image image;
    image.mimeType = "image/png";
    image.bufferView = add_view(model, mesh.texture_png.data(), mesh.texture_png.size(), 0);
    model.images.push_back(std::move(image));
    tinygltf::Sampler sampler;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    sampler.wrapS = TINYGLTF_TEXTURE_WRAP_REPEAT;
    sampler.wrapT = TINYGLTF_TEXTURE_WRAP_REPEAT;
    model.samplers.push_back(std::move(sampler));
    tinygltf::Texture texture;
    texture.source = 0;
    texture.sampler = 0;
    model.textures.push_back(std::move(texture));
    material.pbrMetallicRoughness.baseColorTexture.index = 0;
    material.pbrMetallicRoughness.baseColorTexture.texCoord = 0;
  }
  model.materials.push_back(std::move(material));

  tinygltf::Mesh gltf_mesh;
  gltf_mesh.name = mesh.name;
  gltf_mesh.primitives.push_back(std::move(primitive));
  if (!mesh.morph_targets.empty()) {
    for (std::size_t k = 0; k < mesh.morph_targets.size(); ++k)
      gltf_mesh.weights.push_back(mesh.weights.empty() ? 0.0 : static_cast<double>(mesh.weights[k]));
    tinygltf::Value::Array names;
    for (const GltfMorphTarget& target : mesh.morph_targets) names.emplace_back(target.name);
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(std::move(names));
    gltf_mesh.extras = tinygltf::Value(std::move(extras));
  }
  model.meshes.push_back(std::move(gltf_mesh));

  tinygltf::Node node;
  node.name = mesh.name;
  node.mesh = 0;
  model.nodes.push_back(std::move(node));

  for (const GltfAnimation& a : mesh.animations) {
    tinygltf::Animation animation;
    animation.name = a.name;
    const auto add_data = [&](const float* data, std::size_t floats, int type, std::size_t count) {
      const int view = add_view(model, data, floats * sizeof(float), 0);
      return add_accessor(model, view, TINYGLTF_COMPONENT_TYPE_FLOAT, type, count);
    };
    const int input = add_data(a.times.data(), a.times.size(), TINYGLTF_TYPE_SCALAR, a.times.size());
    {  // glTF requires min and max on an animation's input.
      tinygltf::Accessor& accessor = model.accessors[static_cast<std::size_t>(input)];
      accessor.minValues = {a.times.front()};
      accessor.maxValues = {a.times.back()};
    }
    const auto add_channel = [&](int output, const char* path) {
      tinygltf::AnimationSampler sampler;
      sampler.input = input;
      sampler.output = output;
      sampler.interpolation = "LINEAR";
      animation.samplers.push_back(std::move(sampler));
      tinygltf::AnimationChannel channel;
      channel.sampler = static_cast<int>(animation.samplers.size() - 1);
      channel.target_node = 0;
      channel.target_path = path;
      animation.channels.push_back(std::move(channel));
    };
    if (!a.weights.empty())
      add_channel(add_data(a.weights.data(), a.weights.size(), TINYGLTF_TYPE_SCALAR, a.weights.size()), "weights");
    if (!a.rotations.empty())
      add_channel(add_data(a.rotations[0].data(), 4 * a.rotations.size(), TINYGLTF_TYPE_VEC4, a.rotations.size()),
                  "rotation");
    if (!a.translations.empty())
      add_channel(
          add_data(a.translations[0].data(), 3 * a.translations.size(), TINYGLTF_TYPE_VEC3, a.translations.size()),
          "translation");
    model.animations.push_back(std::move(animation));
  }
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(std::move(scene));
  model.defaultScene = 0;
  return model;
}

// ---- reading -------------------------------------------------------------------------

// tinygltf's image "loader": keeps the encoded bytes (adm does not decode textures). For an
// image in a bufferView, tinygltf hands over the view's bytes without checking that the view
// lies inside its buffer (found by fuzz_gltf: a heap overflow): those bytes are not read here;
// Reader::image_bytes() takes them from the view once it is checked.
bool keep_image_bytes(tinygltf::Image* image, const int /*image_idx*/, std::string* /*err*/, std::string* /*warn*/,
                      int /*req_width*/, int /*req_height*/, const unsigned char* bytes, int size, void* /*user*/) {
  image->as_is = true;
  if (image->bufferView >= 0) return true;
  if (size > 0) image->image.assign(bytes, bytes + size);  // a data: URI or a file, decoded by tinygltf
  return true;
}

// JSON numbers are doubles; one beyond float's range becomes an infinity (which the checks
// then report) instead of an out-of-range conversion.
float to_float(double x) {
  if (std::isfinite(x) && std::abs(x) > static_cast<double>(std::numeric_limits<float>::max()))
    return x > 0 ? std::numeric_limits<float>::infinity() : -std::numeric_limits<float>::infinity();
  return static_cast<float>(x);
}

std::string trimmed(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  for (char& c : s)
    if (c == '\n') c = ' ';
  return s;
}

std::size_t component_size(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

const char* type_name(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return "SCALAR";
    case TINYGLTF_TYPE_VEC2: return "VEC2";
    case TINYGLTF_TYPE_VEC3: return "VEC3";
    case TINYGLTF_TYPE_VEC4: return "VEC4";
    default: return "a matrix type";
  }
}

class Reader {
 public:
  Reader(const std::filesystem::path& path, const tinygltf::Model& model) : path_(path), model_(model) {}

  [[nodiscard]] InvalidInput error(const std::string& what) const {
    return InvalidInput("'" + path_.string() + "': " + what);
  }

  // An accessor's elements, located and bounds-checked: element i starts at
  // base + i * stride and has `components` components of `component_type`.
  struct View {
    const unsigned char* base = nullptr;
    std::size_t stride = 0;
    std::size_t count = 0;
    int component_type = 0;
    bool normalized = false;
  };

  // A bufferView that exists, refers to a buffer that exists and lies inside it.
  [[nodiscard]] const tinygltf::BufferView& checked_view(int index, const std::string& name) const {
    if (index < 0 || static_cast<std::size_t>(index) >= model_.bufferViews.size())
      throw error(concat(name, " has no valid bufferView (", index, ")"));
    const tinygltf::BufferView& view = model_.bufferViews[static_cast<std::size_t>(index)];
    if (view.buffer < 0 || static_cast<std::size_t>(view.buffer) >= model_.buffers.size())
      throw error(concat("bufferView ", index, " refers to buffer ", view.buffer, ", which does not exist"));
    const std::vector<unsigned char>& data = model_.buffers[static_cast<std::size_t>(view.buffer)].data;
    if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset)
      throw error(concat("bufferView ", index, " (bytes ", view.byteOffset, " + ", view.byteLength,
                         ") exceeds its buffer of ", data.size(), " bytes (truncated file?)"));
    return view;
  }

  // An image's encoded bytes: its bufferView's (checked), or what its URI held.
  [[nodiscard]] std::vector<unsigned char> image_bytes(std::size_t index) const {
    const tinygltf::Image& image = model_.images[index];
    if (image.bufferView < 0) return image.image;
    const tinygltf::BufferView& view = checked_view(image.bufferView, concat("image ", index));
    const unsigned char* base = model_.buffers[static_cast<std::size_t>(view.buffer)].data.data() + view.byteOffset;
    return {base, base + view.byteLength};
  }

  [[nodiscard]] View locate(int index, const std::string& what, int type,
                            std::initializer_list<int> component_types) const {
    const std::string name = concat("accessor ", index, " (", what, ")");
    if (index < 0 || static_cast<std::size_t>(index) >= model_.accessors.size())
      throw error(concat(what, " refers to accessor ", index, ", which does not exist"));
    const tinygltf::Accessor& accessor = model_.accessors[static_cast<std::size_t>(index)];
    if (accessor.sparse.isSparse) throw error(name + " is sparse; adm does not read sparse accessors");
    if (accessor.type != type)
      throw error(concat(name, " has type ", type_name(accessor.type), ", expected ", type_name(type)));
    if (std::find(component_types.begin(), component_types.end(), accessor.componentType) == component_types.end())
      throw error(concat(name, " has the unsupported componentType ", accessor.componentType));
    const tinygltf::BufferView& view = checked_view(accessor.bufferView, name);
    const std::vector<unsigned char>& data = model_.buffers[static_cast<std::size_t>(view.buffer)].data;
    const std::size_t components = static_cast<std::size_t>(type == TINYGLTF_TYPE_SCALAR ? 1 : type);
    const std::size_t element = components * component_size(accessor.componentType);
    const std::size_t stride = view.byteStride != 0 ? view.byteStride : element;
    if (stride < element)
      throw error(concat("bufferView ", accessor.bufferView, " has byteStride ", stride, " < ", element));
    if (accessor.count > 0) {
      const bool fits = accessor.byteOffset <= view.byteLength && element <= view.byteLength - accessor.byteOffset &&
                        accessor.count - 1 <= (view.byteLength - accessor.byteOffset - element) / stride;
      if (!fits)
        throw error(concat(name, " (", accessor.count, " elements of ", element, " bytes at offset ",
                           accessor.byteOffset, ") exceeds its bufferView of ", view.byteLength, " bytes"));
    }
    return {data.data() + view.byteOffset + accessor.byteOffset, stride, accessor.count, accessor.componentType,
            accessor.normalized};
  }

  template <int N>
  [[nodiscard]] std::vector<Eigen::Matrix<float, N, 1>> read_floats(int index, const std::string& what) const {
    const View view = locate(index, what, N, {TINYGLTF_COMPONENT_TYPE_FLOAT});
    std::vector<Eigen::Matrix<float, N, 1>> values(view.count);
    for (std::size_t i = 0; i < view.count; ++i)
      std::memcpy(values[i].data(), view.base + i * view.stride, N * sizeof(float));
    return values;
  }

  [[nodiscard]] std::vector<float> read_scalars(int index, const std::string& what) const {
    const View view = locate(index, what, TINYGLTF_TYPE_SCALAR, {TINYGLTF_COMPONENT_TYPE_FLOAT});
    std::vector<float> values(view.count);
    for (std::size_t i = 0; i < view.count; ++i) std::memcpy(&values[i], view.base + i * view.stride, sizeof(float));
    return values;
  }

  // Component c of the element at p: a FLOAT, or a normalized UNSIGNED_BYTE / SHORT in [0, 1].
  [[nodiscard]] static float component(const View& view, const unsigned char* p, int c) {
    float t = 0;
    if (view.component_type == TINYGLTF_COMPONENT_TYPE_FLOAT) {
      std::memcpy(&t, p + 4 * c, 4);
    } else if (view.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) {
      t = static_cast<float>(p[c]) / 255.0f;
    } else {
      std::uint16_t s = 0;
      std::memcpy(&s, p + 2 * c, 2);
      t = static_cast<float>(s) / 65535.0f;
    }
    return t;
  }

  [[nodiscard]] std::vector<Eigen::Vector2f> read_texcoords(int index) const {
    const View view = locate(
        index, "TEXCOORD_0", TINYGLTF_TYPE_VEC2,
        {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT});
    if (view.component_type != TINYGLTF_COMPONENT_TYPE_FLOAT && !view.normalized)
      throw error(concat("accessor ", index, " (TEXCOORD_0) has integer components but is not normalized"));
    std::vector<Eigen::Vector2f> uv(view.count);
    for (std::size_t i = 0; i < view.count; ++i) {
      const unsigned char* p = view.base + i * view.stride;
      for (int c = 0; c < 2; ++c) {
        const float t = component(view, p, c);
        uv[i][c] = c == 0 ? t : 1.0f - t;
      }
    }
    return uv;
  }

  // COLOR_0: VEC3 or VEC4 (alpha dropped), FLOAT or normalized UNSIGNED_BYTE/SHORT.
  [[nodiscard]] std::vector<Eigen::Vector3f> read_colors(int index) const {
    const bool rgba = index >= 0 && static_cast<std::size_t>(index) < model_.accessors.size() &&
                      model_.accessors[static_cast<std::size_t>(index)].type == TINYGLTF_TYPE_VEC4;
    const View view = locate(
        index, "COLOR_0", rgba ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3,
        {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT});
    if (view.component_type != TINYGLTF_COMPONENT_TYPE_FLOAT && !view.normalized)
      throw error(concat("accessor ", index, " (COLOR_0) has integer components but is not normalized"));
    std::vector<Eigen::Vector3f> colors(view.count);
    for (std::size_t i = 0; i < view.count; ++i) {
      const unsigned char* p = view.base + i * view.stride;
      for (int c = 0; c < 3; ++c) {
        const float t = component(view, p, c);
        colors[i][c] = t;
      }
    }
    return colors;
  }

  [[nodiscard]] std::vector<std::array<std::uint32_t, 3>> read_triangles(int index) const {
    const View view = locate(index, "indices", TINYGLTF_TYPE_SCALAR,
                             {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                              TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT});
    if (view.count % 3 != 0)
      throw error(concat("accessor ", index, " (indices) has ", view.count, " indices, not a multiple of 3"));
    std::vector<std::array<std::uint32_t, 3>> triangles(view.count / 3);
    for (std::size_t i = 0; i < view.count; ++i) {
      const unsigned char* p = view.base + i * view.stride;
      std::uint32_t v = 0;
      if (view.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) {
        v = *p;
      } else if (view.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
        std::uint16_t s = 0;
        std::memcpy(&s, p, 2);
        v = s;
      } else {
        std::memcpy(&v, p, 4);
      }
      triangles[i / 3][i % 3] = v;
    }
    return triangles;
  }

  [[nodiscard]] GltfMesh read_mesh() const {
    if (model_.meshes.empty()) throw error("the file has no mesh");
    const tinygltf::Mesh& gltf_mesh = model_.meshes[0];
    if (gltf_mesh.primitives.empty()) throw error("mesh 0 has no primitives");
    const tinygltf::Primitive& primitive = gltf_mesh.primitives[0];
    if (primitive.mode != TINYGLTF_MODE_TRIANGLES)
      throw error(concat("mesh 0 primitive 0 has mode ", primitive.mode, "; adm reads triangles (mode 4) only"));

    GltfMesh mesh;
    mesh.name = gltf_mesh.name;
    const auto attribute = [](const std::map<std::string, int>& attributes, const char* name) {
      const auto it = attributes.find(name);
      return it == attributes.end() ? -1 : it->second;
    };
    const int position = attribute(primitive.attributes, "POSITION");
    if (position < 0) throw error("mesh 0 primitive 0 has no POSITION attribute");
    mesh.positions = read_floats<3>(position, "POSITION");
    if (const int normal = attribute(primitive.attributes, "NORMAL"); normal >= 0)
      mesh.normals = read_floats<3>(normal, "NORMAL");
    if (const int uv = attribute(primitive.attributes, "TEXCOORD_0"); uv >= 0) mesh.uv = read_texcoords(uv);
    if (const int color = attribute(primitive.attributes, "COLOR_0"); color >= 0) mesh.colors = read_colors(color);
    if (primitive.indices >= 0) {
      mesh.triangles = read_triangles(primitive.indices);
    } else {
      // Non-indexed: vertices 3f, 3f+1, 3f+2 make triangle f.
      if (mesh.positions.size() % 3 != 0)
        throw error(
            concat("mesh 0 primitive 0 has no indices and ", mesh.positions.size(), " vertices, not a multiple of 3"));
      for (std::uint32_t v = 0; v + 2 < mesh.positions.size(); v += 3) mesh.triangles.push_back({v, v + 1, v + 2});
    }

    for (std::size_t k = 0; k < primitive.targets.size(); ++k) {
      const std::string what = concat("morph target ", k, ' ');
      GltfMorphTarget target;
      // A target without POSITION moves no vertex.
      if (const int p = attribute(primitive.targets[k], "POSITION"); p >= 0)
        target.position_deltas = read_floats<3>(p, what + "POSITION");
      else
        target.position_deltas.assign(mesh.positions.size(), Eigen::Vector3f::Zero());
      if (const int n = attribute(primitive.targets[k], "NORMAL"); n >= 0)
        target.normal_deltas = read_floats<3>(n, what + "NORMAL");
      mesh.morph_targets.push_back(std::move(target));
    }
    const std::size_t n_targets = mesh.morph_targets.size();
    if (gltf_mesh.extras.Has("targetNames")) {
      const tinygltf::Value& names = gltf_mesh.extras.Get("targetNames");
      if (!names.IsArray() || names.ArrayLen() != n_targets)
        throw error(concat("mesh.extras.targetNames is not an array of ", n_targets, " names (one per morph target)"));
      for (std::size_t k = 0; k < n_targets; ++k) {
        const tinygltf::Value& name = names.Get(static_cast<int>(k));
        if (!name.IsString()) throw error(concat("mesh.extras.targetNames[", k, "] is not a string"));
        mesh.morph_targets[k].name = name.Get<std::string>();
      }
    }
    if (!gltf_mesh.weights.empty() && gltf_mesh.weights.size() != n_targets)
      throw error(concat("mesh.weights has ", gltf_mesh.weights.size(), " values for ", n_targets, " morph targets"));
    mesh.weights.assign(n_targets, 0.0f);
    for (std::size_t k = 0; k < gltf_mesh.weights.size(); ++k) mesh.weights[k] = to_float(gltf_mesh.weights[k]);

    // glTF's defaults when there is no material.
    mesh.metallic = 1.0f;
    mesh.roughness = 1.0f;
    mesh.double_sided = false;
    if (primitive.material >= 0) {
      if (static_cast<std::size_t>(primitive.material) >= model_.materials.size())
        throw error(concat("mesh 0 primitive 0 refers to material ", primitive.material, ", which does not exist"));
      const tinygltf::Material& material = model_.materials[static_cast<std::size_t>(primitive.material)];
      mesh.metallic = to_float(material.pbrMetallicRoughness.metallicFactor);
      mesh.roughness = to_float(material.pbrMetallicRoughness.roughnessFactor);
      mesh.double_sided = material.doubleSided;
      mesh.texture_png = base_color_png(material.pbrMetallicRoughness.baseColorTexture.index);
    }
    read_animation(mesh);
    return mesh;
  }

 private:
  // The first animation's channels on the node that shows mesh 0.
  void read_animation(GltfMesh& mesh) const {
    if (model_.animations.empty()) return;
    int node = -1;
    for (std::size_t i = 0; i < model_.nodes.size() && node < 0; ++i)
      if (model_.nodes[i].mesh == 0) node = static_cast<int>(i);
    const tinygltf::Animation& animation = model_.animations[0];
    GltfAnimation out;
    out.name = animation.name;
    bool any = false;
    for (std::size_t c = 0; c < animation.channels.size(); ++c) {
      const tinygltf::AnimationChannel& channel = animation.channels[c];
      if (channel.target_node != node) continue;
      const std::string what = concat("animation 0 channel ", c, " (", channel.target_path, ")");
      if (channel.sampler < 0 || static_cast<std::size_t>(channel.sampler) >= animation.samplers.size())
        throw error(concat(what, " refers to sampler ", channel.sampler, ", which does not exist"));
      const tinygltf::AnimationSampler& sampler = animation.samplers[static_cast<std::size_t>(channel.sampler)];
      if (sampler.interpolation != "LINEAR")
        throw error(concat(what, " has interpolation ", sampler.interpolation, "; adm reads LINEAR only"));
      std::vector<float> times = read_scalars(sampler.input, what + " input");
      if (any && times != out.times) throw error(what + " has other keyframe times than the channels before it");
      out.times = std::move(times);
      any = true;
      if (channel.target_path == "weights") {
        out.weights = read_scalars(sampler.output, what + " output");
      } else if (channel.target_path == "rotation") {
        out.rotations = read_floats<4>(sampler.output, what + " output");
      } else if (channel.target_path == "translation") {
        out.translations = read_floats<3>(sampler.output, what + " output");
      }  // scale: not represented; ignored
    }
    if (any) mesh.animations.push_back(std::move(out));
  }

  [[nodiscard]] std::vector<std::uint8_t> base_color_png(int texture) const {
    if (texture < 0) return {};
    if (static_cast<std::size_t>(texture) >= model_.textures.size())
      throw error(concat("the base-colour texture ", texture, " does not exist"));
    const int source = model_.textures[static_cast<std::size_t>(texture)].source;
    if (source < 0) return {};
    if (static_cast<std::size_t>(source) >= model_.images.size())
      throw error(concat("texture ", texture, " refers to image ", source, ", which does not exist"));
    std::vector<unsigned char> bytes = image_bytes(static_cast<std::size_t>(source));
    if (!is_png(bytes.data(), bytes.size())) return {};
    return bytes;
  }

  const std::filesystem::path& path_;
  const tinygltf::Model& model_;
};

}  // namespace

void validate(const GltfMesh& mesh) { check_mesh(mesh, true); }

void write_gltf(const std::filesystem::path& path, const GltfMesh& mesh) {
  const std::string ext = lower_extension(path);
  if (ext != ".glb" && ext != ".gltf")
    throw InvalidInput("'" + path.string() + "': unsupported glTF container '" + ext + "' (supported: .glb, .gltf)");
  try {
    check_mesh(mesh, true);
  } catch (const InvalidInput& e) {
    throw InvalidInput("cannot write '" + path.string() + "': " + e.what());
  }
  const tinygltf::Model model = build_model(mesh);
  // GLB lengths are 32-bit, a .gltf holds the buffer as base64 (4/3 larger), and the reader
  // (tinygltf) takes 32-bit lengths: 2 GiB keeps both containers readable.
  constexpr std::size_t kMaxBytes = std::size_t{1} << 31;
  if (model.buffers[0].data.size() > kMaxBytes)
    throw InvalidInput(concat("cannot write '", path.string(), "': ", model.buffers[0].data.size(),
                              " bytes of binary data exceed adm's 2 GiB limit for glTF"));
  const bool binary = ext == ".glb";
  write_atomically(path, [&](std::ostream& out) {
    tinygltf::TinyGLTF writer;
    if (!writer.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/!binary, binary))
      throw IOError("writing '" + path.string() + "' failed");
  });
}

GltfMesh read_gltf(const std::filesystem::path& path) {
  const std::string bytes = detail::read_file(path);
  const auto error = [&](const std::string& what) { return InvalidInput("'" + path.string() + "': " + what); };
  if (bytes.size() > std::numeric_limits<std::uint32_t>::max()) throw error("larger than 4 GiB, glTF's limit");
  const bool binary = bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0;

  tinygltf::Model model;
  std::string err, warn;
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&keep_image_bytes, nullptr);
  const std::string base_dir = path.parent_path().string();
  const auto size = static_cast<unsigned int>(bytes.size());
  bool ok = false;
  try {
    ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                              size, base_dir)
                : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(), size, base_dir);
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    // tinygltf reports most defects through `err`, a few by letting an exception escape.
    throw error(concat("not a valid glTF file: ", e.what()));
  }
  if (!ok) {
    if (err.empty()) err = "unknown parse error";
    throw error(concat(binary ? "not a valid binary glTF (GLB) file: " : "not a valid glTF file: ", trimmed(err)));
  }

  GltfMesh mesh = Reader(path, model).read_mesh();
  try {
    check_mesh(mesh, /*check_unit_normals=*/false);
  } catch (const InvalidInput& e) {
    throw error(e.what());
  }
  return mesh;
}

}  // namespace adm::io
