// Writes the seed corpora's generated files (tests/fuzz/corpus/<target>/, committed) with
// adm's own writers: small meshes, grid fields, images, glTF files, models and landmarks.
// Usage: fuzz_make_seeds CORPUS_DIR   (once, by hand; tests/fuzz/README.md)
#include <png.h>
// clang-format off
#include <cstdio>
#include <jpeglib.h>
// clang-format on
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "adm/field/grid_field.h"
#include "adm/field/vector_field.h"
#include "adm/io/field_io.h"
#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/mesh/build.h"
#include "adm/render/image.h"
#include "adm/vision/landmarks.h"

namespace fs = std::filesystem;

namespace {

adm::Mesh square(int n) {
  std::vector<adm::Vec3> p;
  std::vector<std::array<std::uint32_t, 3>> t;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) p.emplace_back(double(i) / n, double(j) / n, 0.1 * i * j);
  const auto id = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      t.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      t.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  adm::Mesh m = adm::build_mesh(p, t);
  auto uv = m.add_attribute<adm::Vertex, adm::Vec2>("v:uv");
  for (adm::Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
  return m;
}

std::shared_ptr<adm::GridField> grid(int n, bool masked, adm::Interpolation interpolation) {
  std::vector<adm::Vec3> s;
  std::vector<std::uint8_t> mask;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      s.emplace_back(j / double(n - 1), i / double(n - 1), 0.25 * (i - j));
      mask.push_back(masked && i == 0 && j == 0 ? 0 : 1);
    }
  if (!masked) mask.clear();
  return std::make_shared<adm::GridField>(n, n, std::move(s), interpolation, std::move(mask));
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void spit(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

/// A small JPEG with libjpeg: RGB, gray or CMYK (Adobe marker), baseline or progressive.
void write_jpeg(const fs::path& path, int w, int h, J_COLOR_SPACE space, bool progressive) {
  jpeg_compress_struct cinfo{};
  jpeg_error_mgr jerr{};
  cinfo.err = jpeg_std_error(&jerr);
  jpeg_create_compress(&cinfo);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  jpeg_stdio_dest(&cinfo, f);
  cinfo.image_width = static_cast<JDIMENSION>(w);
  cinfo.image_height = static_cast<JDIMENSION>(h);
  cinfo.input_components = space == JCS_GRAYSCALE ? 1 : space == JCS_CMYK ? 4 : 3;
  cinfo.in_color_space = space;
  jpeg_set_defaults(&cinfo);
  jpeg_set_quality(&cinfo, 70, TRUE);
  if (progressive) jpeg_simple_progression(&cinfo);
  jpeg_start_compress(&cinfo, TRUE);
  std::vector<JSAMPLE> row(static_cast<std::size_t>(w * cinfo.input_components));
  while (cinfo.next_scanline < cinfo.image_height) {
    for (std::size_t i = 0; i < row.size(); ++i) row[i] = static_cast<JSAMPLE>((i * 37 + cinfo.next_scanline * 11) % 256);
    JSAMPROW r = row.data();
    jpeg_write_scanlines(&cinfo, &r, 1);
  }
  jpeg_finish_compress(&cinfo);
  jpeg_destroy_compress(&cinfo);
  std::fclose(f);
}

/// A small PNG with libpng's simplified API in the given format.
void write_png_format(const fs::path& path, int w, int h, png_uint_32 format) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(w);
  image.height = static_cast<png_uint_32>(h);
  image.format = format;
  if (format & PNG_FORMAT_FLAG_COLORMAP) image.colormap_entries = 16;
  std::vector<png_byte> pixels(PNG_IMAGE_SIZE(image));
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<png_byte>((i * 29) % 256);
  std::vector<png_byte> colormap(PNG_IMAGE_COLORMAP_SIZE(image));
  for (std::size_t i = 0; i < colormap.size(); ++i) colormap[i] = static_cast<png_byte>((i * 53) % 256);
  if (format & PNG_FORMAT_FLAG_COLORMAP)
    for (auto& p : pixels) p = static_cast<png_byte>(p % 16);
  png_image_write_to_file(&image, path.c_str(), 0, pixels.data(), 0,
                          (format & PNG_FORMAT_FLAG_COLORMAP) ? colormap.data() : nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds CORPUS_DIR\n");
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* t : {"obj", "ply", "exr", "png", "gltf", "model", "landmarks"}) fs::create_directories(out / t);
  const adm::Mesh m = square(2);
  adm::io::write_obj(m, out / "obj" / "square-uv.obj");
  adm::io::WriteOptions no_uv;
  no_uv.write_uv = false;
  adm::io::write_obj(m, out / "obj" / "square.obj", no_uv);
  adm::io::write_ply(m, out / "ply" / "square-binary.ply");
  adm::io::WriteOptions ascii;
  ascii.ply_encoding = adm::io::PlyEncoding::kAscii;
  adm::io::write_ply(m, out / "ply" / "square-ascii.ply", ascii);
  adm::io::write_ply(m, out / "ply" / "square-ascii-nouv.ply", [] {
    adm::io::WriteOptions o;
    o.ply_encoding = adm::io::PlyEncoding::kAscii;
    o.write_uv = false;
    return o;
  }());

  adm::io::write_grid_field_exr(*grid(4, false, adm::Interpolation::kBicubic), out / "exr" / "grid4.exr",
                                {"grid4", "a 4 x 4 grid"});
  adm::io::write_grid_field_exr(*grid(3, true, adm::Interpolation::kBilinear), out / "exr" / "grid3-masked.exr");
  adm::io::write_grid_field_png16(*grid(4, false, adm::Interpolation::kBicubic), out / "png" / "grid4-png16.png");
  adm::io::write_grid_field_png16(*grid(3, true, adm::Interpolation::kBicubic), out / "png" / "grid3-masked-png16.png",
                                  {0.5});
  adm::render::Image image;
  image.width = 5;
  image.height = 3;
  for (int k = 0; k < 15; ++k)
    for (int c = 0; c < 4; ++c) image.rgba.push_back(static_cast<std::uint8_t>(17 * k + 60 * c));
  adm::render::write_png(out / "png" / "rgba5x3.png", image);
  write_png_format(out / "png" / "gray.png", 7, 5, PNG_FORMAT_GRAY);
  write_png_format(out / "png" / "gray-alpha.png", 6, 4, PNG_FORMAT_GA);
  write_png_format(out / "png" / "rgba16.png", 4, 4, PNG_FORMAT_LINEAR_RGB_ALPHA);
  write_png_format(out / "png" / "palette.png", 8, 8, PNG_FORMAT_RGBA_COLORMAP);
  fs::create_directories(out / "jpeg");
  write_jpeg(out / "jpeg" / "rgb.jpg", 24, 16, JCS_RGB, false);
  write_jpeg(out / "jpeg" / "progressive.jpg", 20, 12, JCS_RGB, true);
  write_jpeg(out / "jpeg" / "gray.jpg", 16, 16, JCS_GRAYSCALE, false);
  write_jpeg(out / "jpeg" / "cmyk.jpg", 8, 8, JCS_CMYK, false);

  adm::io::GltfMesh g;
  g.name = "square";
  g.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  g.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
  g.uv = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  g.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  g.triangles = {{0, 1, 2}, {0, 2, 3}};
  g.morph_targets.push_back({"lift", {{0, 0, 1}, {0, 0, 0}, {0, 0, 1}, {0, 0, 0}}, {}});
  g.weights = {0.5f};
  const std::string png = slurp(out / "png" / "rgba5x3.png");
  g.texture_png.assign(png.begin(), png.end());
  adm::io::write_gltf(out / "gltf" / "square.glb", g);
  adm::io::write_gltf(out / "gltf" / "square.gltf", g);
  g.texture_png.clear();
  g.normals.clear();
  g.colors.clear();
  adm::io::write_gltf(out / "gltf" / "square-plain.glb", g);

  // Models: every saveable kind, naming the harness's grid.exr, and one that carries its own
  // grid file after the separator line (fuzz_model.cpp).
  {
    const fs::path tmp = fs::temp_directory_path() / "adm-fuzz-seeds";
    fs::remove_all(tmp);
    fs::create_directories(tmp);
    adm::Model model;
    const std::size_t lift = model.add_parameter({"lift", 0.5, 0, 1, "lift"});
    const std::size_t tilt = model.add_parameter({"tilt", 0, -1, 1, "tilt"});
    const auto base = model.add_constant(grid(4, false, adm::Interpolation::kBicubic));
    const auto up = model.add_vector(base, lift, std::make_shared<adm::ConstantField>(adm::Vec3(0, 0, 0.2)));
    (void)model.add_vector(up, tilt, std::make_shared<adm::ScaledField>(
                                         std::make_shared<adm::ConstantField>(adm::Vec3(0.1, 0, 0)), 0.5));
    adm::io::save_model(model, tmp / "m.json");
    std::string json = slurp(tmp / "m.json");
    std::string exr_name;
    for (const auto& e : fs::directory_iterator(tmp))
      if (e.path().extension() == ".exr") exr_name = e.path().filename().string();
    const auto replace = [](std::string s, const std::string& from, const std::string& to) {
      for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
        s.replace(at, from.size(), to);
      return s;
    };
    spit(out / "model" / "grid-constant-scaled.json", replace(json, exr_name, "grid.exr"));
    spit(out / "model" / "own-grid.json",
         replace(json, exr_name, "g.exr") + "\n--adm-fuzz-file--\n" + slurp(out / "exr" / "grid3-masked.exr"));
    fs::remove_all(tmp);
  }

  adm::vision::Landmarks lm;
  lm.image_width = 64;
  lm.image_height = 48;
  lm.image_file = "photo.png";
  lm.points.resize(adm::vision::kMediaPipeLandmarks);
  for (std::size_t i = 0; i < lm.points.size(); ++i) {
    lm.points[i].present = i % 7 != 3;
    lm.points[i].position = adm::Vec3(double(i % 60) + 0.5, double(i % 40) + 0.25, 0.01 * double(i % 5));
    lm.points[i].has_z = i % 2 == 0;
  }
  lm.detector = "seed";
  lm.faces = 1;
  lm.box = std::array<double, 4>{1, 2, 60, 44};
  lm.score = 0.9;
  spit(out / "landmarks" / "px.json", adm::vision::format_landmarks(lm));
  lm.units = adm::vision::LandmarkUnits::kCentimetres;
  lm.image_width = lm.image_height = 0;
  lm.image_file.clear();
  lm.box.reset();
  for (auto& p : lm.points) p.has_z = true;
  spit(out / "landmarks" / "cm.json", adm::vision::format_landmarks(lm));
  return 0;
}
