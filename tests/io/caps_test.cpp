// Inputs that are well-formed but hostile (docs/reliability.md, "Hostile inputs"): headers that
// announce more than any file holds, nesting and sizes beyond what adm reads. Each gets a clear
// InvalidInput naming the cap, quickly and without allocating what the header claims.
#include <gtest/gtest.h>
#include <zlib.h>

#include <ImfChannelList.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <cstdint>
#include <string>
#include <vector>

#include "adm/io/field_io.h"
#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/render/image.h"
#include "io/io_test_util.h"

namespace adm {
namespace {

/// Runs f, expecting an InvalidInput whose message contains every one of `parts`.
template <class F>
void expect_refused(F&& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning " << parts.front();
  } catch (const InvalidInput& e) {
    for (const std::string& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

TEST(HostileInput, APlyHeaderAnnouncingABillionVerticesIsRefusedBeforeAllocating) {
  test::TempDir dir;
  for (const char* format : {"ascii", "binary_little_endian"}) {
    test::write_text(dir / "big.ply", std::string("ply\nformat ") + format +
                                          " 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\n"
                                          "property float z\nelement face 1000000000\nproperty list uchar int "
                                          "vertex_indices\nend_header\n0 0 0\n");
    expect_refused([&] { (void)io::read_mesh(dir / "big.ply"); }, {"big.ply", "'vertex'", "1000000000", "bytes after the header"});
  }
  // Faces too: a valid vertex list, then a billion faces announced.
  test::write_text(dir / "faces.ply",
                   "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 1000000000\nproperty list uchar int vertex_indices\nend_header\n"
                   "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_refused([&] { (void)io::read_mesh(dir / "faces.ply"); }, {"'face'", "1000000000"});
}

TEST(HostileInput, AnObjFaceNamingTheBillionthVertexIsRefused) {
  // OBJ has no header: its memory is bounded by the file's size. An index beyond the
  // vertices the file holds names the line.
  test::TempDir dir;
  test::write_text(dir / "far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 1000000000\n");
  expect_refused([&] { (void)io::read_mesh(dir / "far.obj"); }, {"far.obj:4", "1000000000"});
}

/// An OpenEXR file whose header claims a width x height data window with the given FLOAT
/// channels, and holds no pixels at all.
void write_exr_header_only(const std::filesystem::path& path, int width, int height,
                           const std::vector<std::string>& channels) {
  Imf::Header header(width, height);
  for (const std::string& c : channels) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
  header.compression() = Imf::ZIP_COMPRESSION;
  Imf::OutputFile out(path.c_str(), header);  // closed without a pixel written
}

TEST(HostileInput, AnExrClaiming16384SquaredBy100ChannelsIsRefusedByItsHeader) {
  test::TempDir dir;
  std::vector<std::string> channels{"R", "G", "B"};
  for (int c = 0; c < 97; ++c) channels.push_back("extra" + std::to_string(c));
  write_exr_header_only(dir / "wide.exr", 16384, 16384, channels);
  expect_refused([&] { (void)io::read_grid_field_exr(dir / "wide.exr"); },
                 {"wide.exr", "100 channels", std::to_string(io::kMaxGridChannels)});
  // Three channels but 2^28 samples: over the samples cap.
  write_exr_header_only(dir / "big.exr", 16384, 16384, {"R", "G", "B"});
  expect_refused([&] { (void)io::read_grid_field_exr(dir / "big.exr"); },
                 {"big.exr", "268435456 samples", std::to_string(io::kMaxGridSamples)});
  // Within the caps but holding no pixels: refused at its first strip, not after allocating
  // the 8192^2 grid its header claims.
  write_exr_header_only(dir / "empty.exr", 8192, 8192, {"R", "G", "B"});
  expect_refused([&] { (void)io::read_grid_field_exr(dir / "empty.exr"); }, {"empty.exr"});
}

TEST(HostileInput, AGltfAccessorOf2To31ElementsIsRefused) {
  test::TempDir dir;
  // 36 bytes of buffer (three vertices), and an accessor claiming 2^31 of them.
  const std::string gltf = R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 4}]}],
    "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 2147483648, "type": "VEC3",
                   "min": [0, 0, 0], "max": [1, 1, 0]}]})";
  test::write_text(dir / "big.gltf", gltf);
  expect_refused([&] { (void)io::read_gltf(dir / "big.gltf"); }, {"big.gltf", "2147483648"});
}

/// A model whose "fields" member is an array nested `depth` deep.
std::string nested_model(std::size_t depth) {
  return R"({"format": "adm-model", "version": 1, "parameters": [], "nodes": [], "output": "x", "fields": )" +
         std::string(depth, '[') + std::string(depth, ']') + "}";
}

TEST(HostileInput, AModelNested100000DeepIsRefusedWhileParsing) {
  test::TempDir dir;
  test::write_text(dir / "deep.json", nested_model(100'000));
  expect_refused([&] { (void)io::load_model(dir / "deep.json"); },
                 {"deep.json", "nested deeper than " + std::to_string(io::kMaxModelJsonDepth)});
}

TEST(HostileInput, AModelWithAMillionNodesIsRefusedWhileParsing) {
  test::TempDir dir;
  std::string nodes;
  nodes.reserve(40'000'000);
  // Built with += : GCC 12 reports a false -Wrestrict for "literal" + std::string.
  for (int i = 0; i < 1'000'000; ++i) {
    if (i) nodes += ',';
    nodes += R"({"name":"n)";
    nodes += std::to_string(i);
    nodes += R"(","kind":"constant","field":"f"})";
  }
  test::write_text(dir / "wide.json", R"({"format":"adm-model","version":1,"parameters":[],)"
                                      R"("fields":[{"name":"f","kind":"constant","value":[0,0,0]}],"nodes":[)" +
                                          nodes + R"(],"output":"n0"})");
  // 45 MB: refused by its size before it is parsed.
  expect_refused([&] { (void)io::load_model(dir / "wide.json"); },
                 {"wide.json", "adm reads model files of at most " + std::to_string(io::kMaxModelFileBytes)});
  // Within the size cap, a million values (an array of zeros) are refused while parsing.
  std::string zeros(2'400'000, '0');
  for (std::size_t i = 1; i < zeros.size(); i += 2) zeros[i] = ',';
  zeros.back() = '0';
  test::write_text(dir / "zeros.json", R"({"format":"adm-model","version":1,"parameters":[],"fields":[{"name":"f",)"
                                       R"("kind":"falloff","region":{"kind":"points","points":[[)" +
                                           zeros + R"(]]}}],"nodes":[],"output":"n"})");
  expect_refused([&] { (void)io::load_model(dir / "zeros.json"); },
                 {"zeros.json", "more than " + std::to_string(io::kMaxModelJsonValues) + " JSON values"});
}

TEST(HostileInput, AModelWithMoreItemsThanTheCapOrFieldsNestedTooDeepIsRefused) {
  test::TempDir dir;
  // 10,001 parameters: a few JSON values each, within the values cap, over the items cap.
  std::string params;
  for (std::size_t i = 0; i <= io::kMaxModelItems; ++i) {
    if (i) params += ',';
    params += R"({"name":"p)";
    params += std::to_string(i);
    params += R"(","default":0,"min":0,"max":1})";
  }
  test::write_text(dir / "many.json", R"({"format":"adm-model","version":1,"parameters":[)" + params +
                                          R"(],"fields":[{"name":"f","kind":"constant","value":[0,0,0]}],)"
                                          R"("nodes":[{"name":"n","kind":"constant","field":"f"}],"output":"n"})");
  expect_refused([&] { (void)io::load_model(dir / "many.json"); },
                 {"/parameters", std::to_string(io::kMaxModelItems + 1) + " parameters"});
  // A chain of scaled fields one deeper than the cap (they evaluate recursively).
  std::string fields = R"({"name":"f0","kind":"constant","value":[0,0,1]})";
  for (std::size_t i = 1; i <= io::kMaxFieldDepth; ++i) {
    fields += R"(,{"name":"f)";
    fields += std::to_string(i);
    fields += R"(","kind":"scaled","field":"f)";
    fields += std::to_string(i - 1);
    fields += R"(","scale":0.5})";
  }
  test::write_text(dir / "chain.json", R"({"format":"adm-model","version":1,"parameters":[],"fields":[)" + fields +
                                           R"(],"nodes":[{"name":"n","kind":"constant","field":"f0"}],"output":"n"})");
  expect_refused([&] { (void)io::load_model(dir / "chain.json"); },
                 {"deep; adm reads at most " + std::to_string(io::kMaxFieldDepth)});
}

void put_u32(std::string& s, std::uint32_t x) {
  for (int shift = 24; shift >= 0; shift -= 8) s += static_cast<char>((x >> shift) & 0xFF);
}

/// A PNG's signature and IHDR chunk (CRC included) for a width x height 8-bit RGBA image,
/// then an empty IDAT and IEND: no pixels at all.
std::string png_header(std::uint32_t width, std::uint32_t height) {
  std::string chunk = "IHDR";
  put_u32(chunk, width);
  put_u32(chunk, height);
  chunk += std::string("\x08\x06\x00\x00\x00", 5);  // depth 8, RGBA, deflate, adaptive filters, no interlace
  std::string png("\x89PNG\r\n\x1a\n", 8);
  const auto add = [&png](const std::string& type_and_data) {
    put_u32(png, static_cast<std::uint32_t>(type_and_data.size() - 4));
    png += type_and_data;
    put_u32(png, static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(type_and_data.data()),
                                                 static_cast<uInt>(type_and_data.size()))));
  };
  add(chunk);
  add("IDAT");  // no pixel data at all
  add("IEND");
  return png;
}

TEST(HostileInput, AHundredMegapixelPngIsRefusedByItsHeader) {
  test::TempDir dir;
  test::write_text(dir / "big.png", png_header(10'000, 10'000));
  expect_refused([&] { (void)render::read_png(dir / "big.png"); },
                 {"big.png", "10000 x 10000", std::to_string(render::kMaxImageSide)});
  expect_refused([&] { (void)render::read_image(dir / "big.png"); }, {"big.png", "10000 x 10000"});
}

TEST(HostileInput, AHundredMegapixelJpegIsRefusedByItsHeader) {
  // The shipped portrait with its frame header's size changed to 10000 x 10000.
  test::TempDir dir;
  std::string jpeg = test::read_text(std::filesystem::path(ADM_DATA_DIR) / "face/photos/grace_hopper.jpg");
  std::size_t sof = std::string::npos;
  for (std::size_t i = 2; i + 9 < jpeg.size(); ++i)
    if (static_cast<unsigned char>(jpeg[i]) == 0xFF &&
        (static_cast<unsigned char>(jpeg[i + 1]) == 0xC0 || static_cast<unsigned char>(jpeg[i + 1]) == 0xC2)) {
      sof = i;
      break;
    }
  ASSERT_NE(sof, std::string::npos) << "no SOF0/SOF2 marker";
  // FF Cn, length (2), precision (1), height (2), width (2).
  for (std::size_t at : {sof + 5, sof + 7}) {
    jpeg[at] = static_cast<char>(10'000 >> 8);
    jpeg[at + 1] = static_cast<char>(10'000 & 0xFF);
  }
  test::write_text(dir / "big.jpg", jpeg);
  expect_refused([&] { (void)render::read_image(dir / "big.jpg"); },
                 {"big.jpg", "10000 x 10000", std::to_string(render::kMaxImageSide)});
}

}  // namespace
}  // namespace adm
