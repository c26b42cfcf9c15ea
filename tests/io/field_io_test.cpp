#include <gtest/gtest.h>
#include <png.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>

#include <bit>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <sstream>

#include "adm/core/error.h"
#include "adm/io/field_io.h"
#include "io/io_test_util.h"

namespace adm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

std::size_t files_in(const std::filesystem::path& dir) {
  return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(dir), {}));
}

// A 5 x 7 grid of doubles no float can hold (and extremes beyond float's range), with a
// mask whose masked samples hold NaN and infinity.
GridField awkward_grid() {
  std::vector<Vec3> s;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> d(-1, 1);
  for (int k = 0; k < 35; ++k) s.emplace_back(d(rng) / 3, 1 + d(rng) * 1e-9, d(rng) * 1e5);
  s[1] = Vec3(1e300, -1e-310, -0.0);  // beyond float's range, subnormal, negative zero
  s[2] = Vec3(std::numeric_limits<double>::max(), std::numeric_limits<double>::denorm_min(), 0.1);
  std::vector<std::uint8_t> mask(35, 1);
  mask[10] = 0;
  mask[11] = 255;
  mask[12] = 0;
  s[10] = Vec3(kNaN, kInf, -kInf);
  s[12] = Vec3(kNaN, 0, 0);
  return GridField(5, 7, std::move(s), Interpolation::kBilinear, std::move(mask));
}

// Expects f to throw E whose message names the file and contains every fragment.
template <class E = InvalidInput>
void expect_error(const std::function<void()>& f, const std::filesystem::path& file,
                  std::initializer_list<std::string> fragments) {
  try {
    f();
    ADD_FAILURE() << "no exception";
  } catch (const E& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file.string()), std::string::npos) << what;
    for (const auto& fragment : fragments) EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

// Writes an EXR with the given channels (4-byte words: float bits for FLOAT) via OpenEXR.
struct RawChannel {
  Imf::PixelType type;
  std::vector<std::uint32_t> words;
};
void write_raw_exr(const std::filesystem::path& path, int w, int h, std::map<std::string, RawChannel> channels,
                   const std::function<void(Imf::Header&)>& attributes = {}) {
  Imf::Header header(w, h);
  Imf::FrameBuffer fb;
  for (auto& [name, c] : channels) {
    c.words.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
    header.channels().insert(name, Imf::Channel(c.type));
    fb.insert(name, Imf::Slice::Make(c.type, c.words.data(), header.dataWindow()));
  }
  if (attributes) attributes(header);
  Imf::OutputFile out(path.c_str(), header);
  out.setFrameBuffer(fb);
  out.writePixels(h);
}

RawChannel floats(std::vector<float> v) {
  RawChannel c{Imf::FLOAT, {}};
  for (float x : v) c.words.push_back(std::bit_cast<std::uint32_t>(x));
  return c;
}

std::map<std::string, RawChannel> rgb(int n, float value = 0.5f) {
  const std::vector<float> v(static_cast<std::size_t>(n), value);
  return {{"R", floats(v)}, {"G", floats(v)}, {"B", floats(v)}};
}

// Reads a PNG with libpng: size, depth, colour type, 16-bit samples and text chunks.
struct Png {
  png_uint_32 width = 0, height = 0;
  int depth = 0, color = 0;
  std::vector<std::uint16_t> samples;  // row-major, 3 per pixel
  std::map<std::string, std::string> text;
};
bool decode(FILE* fp, Png& png, std::vector<png_byte>& data, std::vector<png_bytep>& rows) {
  png_structp p = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(p);
  if (setjmp(png_jmpbuf(p))) {
    png_destroy_read_struct(&p, &info, nullptr);
    return false;
  }
  png_init_io(p, fp);
  png_read_info(p, info);
  png.width = png_get_image_width(p, info);
  png.height = png_get_image_height(p, info);
  png.depth = png_get_bit_depth(p, info);
  png.color = png_get_color_type(p, info);
  data.assign(png_get_rowbytes(p, info) * png.height, 0);
  rows.resize(png.height);
  for (png_uint_32 i = 0; i < png.height; ++i) rows[i] = data.data() + i * png_get_rowbytes(p, info);
  png_read_image(p, rows.data());
  png_read_end(p, info);
  png_textp text = nullptr;
  const int n = png_get_text(p, info, &text, nullptr);
  for (int k = 0; k < n; ++k) png.text[text[k].key] = text[k].text;
  png_destroy_read_struct(&p, &info, nullptr);
  return true;
}
Png read_png(const std::filesystem::path& path) {
  Png png;
  std::vector<png_byte> data;
  std::vector<png_bytep> rows;
  FILE* fp = std::fopen(path.c_str(), "rb");
  EXPECT_NE(fp, nullptr);
  if (!fp) return png;
  EXPECT_TRUE(decode(fp, png, data, rows)) << "libpng cannot read " << path;
  std::fclose(fp);
  for (std::size_t k = 0; k + 1 < data.size(); k += 2)
    png.samples.push_back(static_cast<std::uint16_t>(data[k] << 8 | data[k + 1]));
  return png;
}

TEST(FieldIo, ExrRoundTripIsExact) {
  test::TempDir dir;
  const GridField g = awkward_grid();
  const io::GridFieldInfo info{"brow raiser", "left brow,\nfrontalis; ünïcödé"};
  io::write_grid_field_exr(g, dir / "g.exr", info);
  io::GridFieldInfo back;
  const auto r = io::read_grid_field_exr(dir / "g.exr", &back);
  ASSERT_EQ(r->height(), 5);
  ASSERT_EQ(r->width(), 7);
  EXPECT_EQ(r->interpolation(), Interpolation::kBilinear);
  EXPECT_EQ(r->mask(), g.mask());
  EXPECT_EQ(back.name, info.name);
  EXPECT_EQ(back.description, info.description);
  for (std::size_t k = 0; k < g.samples().size(); ++k)
    for (Eigen::Index c = 0; c < 3; ++c) EXPECT_EQ(bits(r->samples()[k][c]), bits(g.samples()[k][c])) << k << ", " << c;

  // Without a mask, bicubic: the mask stays absent.
  const GridField plain(3, 2, std::vector<Vec3>(6, Vec3(0.1, 0.2, 0.3)));
  io::write_grid_field_exr(plain, dir / "p.exr");
  const auto p = io::read_grid_field_exr(dir / "p.exr");
  EXPECT_EQ(p->interpolation(), Interpolation::kBicubic);
  EXPECT_TRUE(p->mask().empty());
  EXPECT_EQ(p->samples(), plain.samples());
}

TEST(FieldIo, ExrRgbChannelsHoldTheNearestFloats) {
  test::TempDir dir;
  const GridField g = awkward_grid();
  io::write_grid_field_exr(g, dir / "g.exr");
  Imf::InputFile in((dir / "g.exr").c_str());
  const Imath::Box2i window = in.header().dataWindow();
  ASSERT_EQ(window.max.x - window.min.x + 1, 7);
  ASSERT_EQ(window.max.y - window.min.y + 1, 5);
  std::vector<float> r(35), gc(35);
  Imf::FrameBuffer fb;
  fb.insert("R", Imf::Slice::Make(Imf::FLOAT, r.data(), window));
  fb.insert("G", Imf::Slice::Make(Imf::FLOAT, gc.data(), window));
  in.setFrameBuffer(fb);
  in.readPixels(window.min.y, window.max.y);
  for (std::size_t k = 0; k < 35; ++k) {
    if (g.mask()[k] == 0) {
      EXPECT_EQ(r[k], 0.0f);
      continue;
    }
    const double x = g.samples()[k].x();
    if (std::abs(x) <= std::numeric_limits<float>::max())
      EXPECT_EQ(r[k], static_cast<float>(x)) << k;
    else
      EXPECT_EQ(r[k], std::numeric_limits<float>::max()) << k;  // clamped
    EXPECT_EQ(gc[k], static_cast<float>(g.samples()[k].y())) << k;
  }
  const auto* tag = in.header().findTypedAttribute<Imf::StringAttribute>("adm.format");
  ASSERT_NE(tag, nullptr);
  EXPECT_EQ(tag->value(), "adm-grid-field");
  EXPECT_EQ(in.header().findTypedAttribute<Imf::IntAttribute>("adm.version")->value(), 1);
}

TEST(FieldIo, PlainRgbExrFromOtherToolsIsRead) {
  test::TempDir dir;
  std::vector<float> values;
  for (int k = 0; k < 12; ++k) values.push_back(0.1f * static_cast<float>(k));
  write_raw_exr(dir / "plain.exr", 4, 3, {{"R", floats(values)}, {"G", floats(values)}, {"B", floats(values)}});
  const auto g = io::read_grid_field_exr(dir / "plain.exr");
  ASSERT_EQ(g->height(), 3);
  ASSERT_EQ(g->width(), 4);
  EXPECT_EQ(g->interpolation(), Interpolation::kBicubic);
  EXPECT_TRUE(g->mask().empty());
  EXPECT_EQ(g->sample(2, 1).x(), double{values[9]});  // row 2, column 1 = pixel 2 * 4 + 1
}

TEST(FieldIo, MissingFileIsAnIOError) {
  test::TempDir dir;
  expect_error<IOError>([&] { (void)io::read_grid_field_exr(dir / "none.exr"); }, dir / "none.exr", {});
}

TEST(FieldIo, NotAnExrIsRejected) {
  test::TempDir dir;
  test::write_text(dir / "text.exr", "this is not an image\n");
  expect_error([&] { (void)io::read_grid_field_exr(dir / "text.exr"); }, dir / "text.exr", {"not an OpenEXR file"});
}

TEST(FieldIo, TruncatedExrIsRejected) {
  test::TempDir dir;
  io::write_grid_field_exr(awkward_grid(), dir / "g.exr");
  const std::string bytes = test::read_text(dir / "g.exr");
  test::write_text(dir / "cut.exr", bytes.substr(0, bytes.size() * 2 / 3));
  expect_error([&] { (void)io::read_grid_field_exr(dir / "cut.exr"); }, dir / "cut.exr", {"corrupt"});
}

TEST(FieldIo, MissingOrMistypedChannelsAreRejected) {
  test::TempDir dir;
  auto channels = rgb(6);
  channels.erase("B");
  write_raw_exr(dir / "rg.exr", 3, 2, channels);
  expect_error([&] { (void)io::read_grid_field_exr(dir / "rg.exr"); }, dir / "rg.exr", {"no channel B"});

  channels = rgb(6);
  channels["f64.x.hi"] = {Imf::UINT, {}};
  write_raw_exr(dir / "partial.exr", 3, 2, channels);
  expect_error([&] { (void)io::read_grid_field_exr(dir / "partial.exr"); }, dir / "partial.exr",
               {"no channel f64.x.lo"});

  channels = rgb(6);
  for (const char* c : {"f64.x.hi", "f64.x.lo", "f64.y.hi", "f64.y.lo", "f64.z.hi", "f64.z.lo"})
    channels[c] = {Imf::UINT, {}};
  channels["f64.y.lo"] = floats(std::vector<float>(6));
  write_raw_exr(dir / "typed.exr", 3, 2, channels);
  expect_error([&] { (void)io::read_grid_field_exr(dir / "typed.exr"); }, dir / "typed.exr", {"f64.y.lo", "UINT"});

  channels = rgb(6);
  channels["mask"] = {Imf::UINT, {1, 1, 256, 1, 1, 1}};
  write_raw_exr(dir / "mask.exr", 3, 2, channels);
  expect_error([&] { (void)io::read_grid_field_exr(dir / "mask.exr"); }, dir / "mask.exr",
               {"mask value 256", "row 0, column 2"});
}

TEST(FieldIo, DimensionsOutsideTheLimitsAreRejected) {
  test::TempDir dir;
  write_raw_exr(dir / "row.exr", 5, 1, rgb(5));
  expect_error([&] { (void)io::read_grid_field_exr(dir / "row.exr"); }, dir / "row.exr", {"1 x 5", "2 .. 16384"});
  write_raw_exr(dir / "wide.exr", io::kMaxGridSide + 1, 2, rgb(2 * (io::kMaxGridSide + 1)));
  expect_error([&] { (void)io::read_grid_field_exr(dir / "wide.exr"); }, dir / "wide.exr", {"2 x 16385", "2 .. 16384"});
  // The writer refuses what the reader would reject.
  const GridField wide(2, io::kMaxGridSide + 1, std::vector<Vec3>(2 * (io::kMaxGridSide + 1), Vec3::Zero()));
  expect_error([&] { io::write_grid_field_exr(wide, dir / "w.exr"); }, dir / "w.exr", {"16384"});
  EXPECT_FALSE(std::filesystem::exists(dir / "w.exr"));
}

TEST(FieldIo, NonFiniteSamplesAreRejected) {
  test::TempDir dir;
  auto channels = rgb(12);
  channels["G"] = floats({0, 0, 0, 0, 0, 0, 0, std::numeric_limits<float>::quiet_NaN(), 0, 0, 0, 0});
  write_raw_exr(dir / "nan.exr", 4, 3, channels);
  expect_error([&] { (void)io::read_grid_field_exr(dir / "nan.exr"); }, dir / "nan.exr",
               {"sample (row 1, column 3) is not finite"});
  // Masked samples may hold anything.
  channels["mask"] = {Imf::UINT, {1, 1, 1, 1, 1, 1, 1, 0, 1, 1, 1, 1}};
  write_raw_exr(dir / "masked.exr", 4, 3, channels);
  EXPECT_FALSE(io::read_grid_field_exr(dir / "masked.exr")->sample_valid(1, 3));
}

TEST(FieldIo, FormatTagVersionAndInterpolationAreChecked) {
  test::TempDir dir;
  const auto with = [&](const char* file, const std::function<void(Imf::Header&)>& attributes) {
    write_raw_exr(dir / file, 2, 2, rgb(4), attributes);
    return dir / file;
  };
  const auto tag = with("tag.exr", [](Imf::Header& h) { h.insert("adm.format", Imf::StringAttribute("other")); });
  expect_error([&] { (void)io::read_grid_field_exr(tag); }, tag, {"format tag 'other'"});
  const auto v2 = with("v2.exr", [](Imf::Header& h) {
    h.insert("adm.format", Imf::StringAttribute("adm-grid-field"));
    h.insert("adm.version", Imf::IntAttribute(2));
  });
  expect_error([&] { (void)io::read_grid_field_exr(v2); }, v2, {"version 2"});
  const auto mode =
      with("mode.exr", [](Imf::Header& h) { h.insert("adm.interpolation", Imf::StringAttribute("nearest")); });
  expect_error([&] { (void)io::read_grid_field_exr(mode); }, mode, {"unknown interpolation 'nearest'"});
}

TEST(FieldIo, EditedRgbDisagreeingWithTheExactChannelsIsRejected) {
  test::TempDir dir;
  auto channels = rgb(4, 0.5f);
  for (const char* c : {"f64.x.hi", "f64.x.lo", "f64.y.hi", "f64.y.lo", "f64.z.hi", "f64.z.lo"})
    channels[c] = {Imf::UINT, {}};
  // The exact channels hold 0.5 everywhere; R at pixel 3 (row 1, column 1) says 0.75.
  for (const char* c : {"f64.x.hi", "f64.y.hi", "f64.z.hi"})
    channels[c].words.assign(4, static_cast<std::uint32_t>(bits(0.5) >> 32));
  channels["R"] = floats({0.5f, 0.5f, 0.5f, 0.75f});
  write_raw_exr(dir / "edited.exr", 2, 2, channels);
  expect_error([&] { (void)io::read_grid_field_exr(dir / "edited.exr"); }, dir / "edited.exr",
               {"channel R at (row 1, column 1)"});
}

TEST(FieldIo, AFailedWriteLeavesTheOldFileAndNoTemporary) {
  test::TempDir dir;
  const GridField small(2, 2, std::vector<Vec3>(4, Vec3(1, 2, 3)));
  io::write_grid_field_exr(small, dir / "g.exr");
  io::write_grid_field_png16(small, dir / "g.png");
  const std::string exr = test::read_text(dir / "g.exr"), png = test::read_text(dir / "g.png");
  // Random samples do not compress: both files would be far beyond the limit.
  std::vector<Vec3> noise;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> d(-1, 1);
  for (int k = 0; k < 200 * 300; ++k) noise.emplace_back(d(rng), d(rng), d(rng));
  const GridField big(200, 300, std::move(noise));
  {
    const test::FileSizeLimit limit(64 * 1024);
    EXPECT_THROW(io::write_grid_field_exr(big, dir / "g.exr"), IOError);
    EXPECT_THROW(io::write_grid_field_png16(big, dir / "g.png"), IOError);
  }
  EXPECT_EQ(test::read_text(dir / "g.exr"), exr);
  EXPECT_EQ(test::read_text(dir / "g.png"), png);
  EXPECT_EQ(files_in(dir.path()), 2u);
}

TEST(FieldIo, Png16HasTheGridSizeDepthAndMinMaxMapping) {
  test::TempDir dir;
  const GridField g = awkward_grid();
  io::write_grid_field_png16(g, dir / "g.png");
  const Png png = read_png(dir / "g.png");
  EXPECT_EQ(png.width, 7u);
  EXPECT_EQ(png.height, 5u);
  EXPECT_EQ(png.depth, 16);
  EXPECT_EQ(png.color, PNG_COLOR_TYPE_RGB);
  ASSERT_EQ(png.samples.size(), 35u * 3);
  ASSERT_TRUE(png.text.count("adm:range"));
  std::istringstream ranges(png.text.at("adm:range"));
  for (Eigen::Index c = 0; c < 3; ++c) {
    std::string name;
    double lo = 0, hi = 0;
    ranges >> name >> lo >> hi;
    EXPECT_EQ(name, std::string(1, "RGB"[c]));
    // The range is the minimum and maximum over the valid samples, which map to 1 and 65535.
    double want_lo = kInf, want_hi = -kInf;
    for (std::size_t k = 0; k < 35; ++k)
      if (g.mask()[k]) {
        want_lo = std::min(want_lo, g.samples()[k][c]);
        want_hi = std::max(want_hi, g.samples()[k][c]);
      }
    EXPECT_EQ(lo, want_lo);
    EXPECT_EQ(hi, want_hi);
    for (std::size_t k = 0; k < 35; ++k) {
      const std::uint16_t p = png.samples[3 * k + static_cast<std::size_t>(c)];
      if (!g.mask()[k])
        EXPECT_EQ(p, 0) << k;
      else if (g.samples()[k][c] == want_lo)
        EXPECT_EQ(p, 1) << k;
      else if (g.samples()[k][c] == want_hi)
        EXPECT_EQ(p, 65535) << k;
      else
        EXPECT_TRUE(p >= 1 && p <= 65535) << k;
    }
  }
}

TEST(FieldIo, Png16SymmetricRangeMapsZeroToTheMiddle) {
  test::TempDir dir;
  // Columns: -2 (clamped), -1, 0, 0.25, 1, 3 (clamped); y is 0 everywhere, z = -x.
  const std::vector<double> x{-2, -1, 0, 0.25, 1, 3};
  std::vector<Vec3> s;
  for (int i = 0; i < 2; ++i)
    for (double v : x) s.emplace_back(v, 0, -v);
  io::write_grid_field_png16(GridField(2, 6, std::move(s)), dir / "s.png", {1.0});
  const Png png = read_png(dir / "s.png");
  ASSERT_EQ(png.samples.size(), 12u * 3);
  // level = 1 + round(65534 (v + 1) / 2): 0.25 -> 1 + round(40958.75), -0.25 -> 1 + round(24575.25).
  const std::vector<std::uint16_t> want_x{1, 1, 32768, 40960, 65535, 65535}, want_z{65535, 65535, 32768, 24576, 1, 1};
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_EQ(png.samples[3 * j], want_x[j]) << j;
    EXPECT_EQ(png.samples[3 * j + 1], 32768) << j;
    EXPECT_EQ(png.samples[3 * j + 2], want_z[j]) << j;
  }
  EXPECT_EQ(png.text.at("adm:range"), "R -1 1\nG -1 1\nB -1 1");
  expect_error(
      [&] { io::write_grid_field_png16(GridField(2, 2, std::vector<Vec3>(4, Vec3::Zero())), dir / "n.png", {-1}); },
      dir / "n.png", {"range"});
}

}  // namespace
}  // namespace adm
