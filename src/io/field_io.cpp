#include "adm/io/field_io.h"

#include <png.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <ImfTestFile.h>
#include <Iex.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <ostream>
#include <vector>

#include "adm/core/check.h"
#include "adm/io/atomic_file.h"

namespace adm::io {

namespace {

constexpr const char* kFormatTag = "adm-grid-field";
constexpr int kVersion = 1;
constexpr std::array<const char*, 3> kView = {"R", "G", "B"};
constexpr std::array<const char*, 6> kExact = {"f64.x.hi", "f64.x.lo", "f64.y.hi", "f64.y.lo", "f64.z.hi", "f64.z.lo"};

std::size_t index(int i, int j, int w) {
  return static_cast<std::size_t>(i) * static_cast<std::size_t>(w) + static_cast<std::size_t>(j);
}

// The R,G,B value of a coordinate. Clamped first: converting a double beyond float's range
// is undefined behaviour (and raises the overflow exception the debug tests trap).
float view_of(double x) {
  constexpr double m = std::numeric_limits<float>::max();
  return static_cast<float>(std::clamp(x, -m, m));
}

std::string shortest(double x) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), x);
  return {buf.data(), r.ptr};
}

// Imf::OStream over the std::ostream that write_atomically provides.
class StreamAdapter final : public Imf::OStream {
 public:
  StreamAdapter(std::ostream& out, const std::string& name) : Imf::OStream(name.c_str()), out_(out), name_(name) {}
  void write(const char c[], int n) override {
    out_.write(c, n);
    check();
  }
  uint64_t tellp() override { return static_cast<uint64_t>(static_cast<std::streamoff>(out_.tellp())); }
  void seekp(uint64_t pos) override {
    out_.seekp(static_cast<std::streamoff>(pos));
    check();
  }

 private:
  void check() const {
    if (!out_) throw IOError(detail::concat("writing '", name_, "' failed (disk full?)"));
  }
  std::ostream& out_;
  std::string name_;
};

[[noreturn]] void bad_file(const std::string& file, const std::string& what) {
  detail::throw_invalid_input(detail::concat(file, ": ", what));
}

/// Walks the attributes of an OpenEXR file's header(s) (name, type, int32 size, value) as
/// OpenEXR will read them, before it opens the file. OpenEXR allocates what an attribute
/// claims before reading it (an unknown type's size, a preview's width x height), so a forged
/// claim (found by fuzz_exr: 1.6 GB in a 400-byte file) would cost that much memory. Refused
/// here: a size beyond the end of the file, a size other than the value OpenEXR reads for a
/// known type (OpenEXR reads the value, not the size, for those), a header without end.
void check_exr_attributes(const std::filesystem::path& path, const std::string& file) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::int64_t>(in.tellg());
  in.seekg(0);
  std::array<unsigned char, 8> magic{};
  if (!in.read(reinterpret_cast<char*>(magic.data()), 8)) return;  // OpenEXR says what is wrong
  const bool multipart = (magic[5] & 0x10) != 0;  // version flags, bit 12: several headers
  const auto corrupt = [&](const std::string& what) { bad_file(file, "corrupt OpenEXR file: " + what); };
  const auto read_string = [&](std::string& out) {
    out.clear();
    for (char c; in.get(c);) {
      if (c == '\0') return true;
      if (out.size() == 255) return false;
      out += c;
    }
    return false;
  };
  const auto read_u32 = [&]() -> std::int64_t {
    std::array<unsigned char, 4> n{};
    if (!in.read(reinterpret_cast<char*>(n.data()), 4)) return -1;
    return std::int64_t{n[0]} | std::int64_t{n[1]} << 8 | std::int64_t{n[2]} << 16 | std::int64_t{n[3]} << 24;
  };
  // The bytes OpenEXR reads for each known fixed-size type, whatever the size says.
  static const std::map<std::string, std::int64_t> kFixed{
      {"box2i", 16}, {"box2f", 16}, {"compression", 1}, {"lineOrder", 1}, {"envmap", 1}, {"deepImageState", 1},
      {"int", 4}, {"float", 4}, {"double", 8}, {"v2i", 8}, {"v2f", 8}, {"v2d", 16}, {"v3i", 12}, {"v3f", 12},
      {"v3d", 24}, {"m33f", 36}, {"m33d", 72}, {"m44f", 64}, {"m44d", 128}, {"rational", 8}, {"timecode", 8},
      {"keycode", 28}, {"chromaticities", 32}, {"tiledesc", 9}};
  for (;;) {  // one header (several for multi-part files, ended by an empty one)
    std::size_t attributes = 0;
    for (std::string name, type;;) {
      if (!read_string(name)) corrupt("a header without end");
      if (name.empty()) break;
      ++attributes;
      const std::int64_t bytes = read_string(type) ? read_u32() : -1;
      const std::int64_t at = static_cast<std::int64_t>(in.tellg());
      if (bytes < 0 || bytes >= (std::int64_t{1} << 31) || at < 0 || bytes > size - at)
        corrupt(detail::concat("attribute '", name, "' claims ", bytes, " bytes beyond the end of the ", size,
                               "-byte file"));
      if (const auto fixed = kFixed.find(type); fixed != kFixed.end() && bytes != fixed->second)
        corrupt(detail::concat("attribute '", name, "' of type ", type, " has ", bytes, " bytes, not ", fixed->second));
      if (type == "chlist") {  // read to its empty name, as OpenEXR does: it must end where its size says
        std::string channel;
        while (read_string(channel) && !channel.empty()) in.seekg(16, std::ios::cur);
        if (!in || static_cast<std::int64_t>(in.tellg()) != at + bytes)
          corrupt(detail::concat("attribute '", name, "' (chlist) does not end at its ", bytes, " bytes"));
        continue;
      }
      if (type == "preview") {  // width, height, then 4 width height bytes
        const std::int64_t w = read_u32(), h = read_u32();
        // 4 w h within the size first: w and h up to 2^32 would overflow (found by fuzz_exr).
        const bool fits = bytes >= 8 && w >= 0 && h >= 0 && (w == 0 || h <= (bytes - 8) / 4 / w);
        if (!fits || 8 + 4 * w * h != bytes) corrupt(detail::concat("attribute '", name, "' (preview) is inconsistent"));
        in.seekg(at + bytes);
        continue;
      }
      in.seekg(bytes, std::ios::cur);
    }
    if (!multipart || attributes == 0) return;
  }
}

const std::string* string_attribute(const Imf::Header& h, const std::string& file, const char* name) {
  const auto it = h.find(name);
  if (it == h.end()) return nullptr;
  const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute());
  if (!s) bad_file(file, detail::concat("attribute ", name, " is a ", it.attribute().typeName(), ", not a string"));
  return &s->value();
}

void check_channel(const Imf::ChannelList& channels, const std::string& file, const char* name, bool want_uint) {
  const Imf::Channel* c = channels.findChannel(name);
  if (!c) bad_file(file, detail::concat("no channel ", name));
  if (c->xSampling != 1 || c->ySampling != 1) bad_file(file, detail::concat("channel ", name, " is subsampled"));
  if (want_uint && c->type != Imf::UINT) bad_file(file, detail::concat("channel ", name, " must be UINT"));
}

}  // namespace

void write_grid_field_exr(const GridField& g, const std::filesystem::path& path, const GridFieldInfo& info) {
  const int h = g.height(), w = g.width();
  const std::string file = path.string();
  ADM_CHECK(h <= kMaxGridSide && w <= kMaxGridSide, file, ": a ", h, " x ", w, " grid field exceeds the ", kMaxGridSide,
            " samples per side adm writes");
  ADM_CHECK(std::int64_t{h} * w <= kMaxGridSamples, file, ": a ", h, " x ", w, " grid field exceeds the ",
            kMaxGridSamples, " samples adm reads back");
  const std::size_t n = index(h, 0, w);
  std::vector<float> view(3 * n, 0.0f);
  std::vector<std::uint32_t> bits(6 * n);
  std::vector<std::uint32_t> mask(g.mask().begin(), g.mask().end());
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t c = 0; c < 3; ++c) {
      const double x = g.samples()[k][static_cast<Eigen::Index>(c)];
      if (mask.empty() || mask[k] != 0) view[3 * k + c] = view_of(x);
      const auto b = std::bit_cast<std::uint64_t>(x);
      bits[6 * k + 2 * c] = static_cast<std::uint32_t>(b >> 32);
      bits[6 * k + 2 * c + 1] = static_cast<std::uint32_t>(b);
    }

  Imf::Header header(w, h);
  header.compression() = Imf::ZIP_COMPRESSION;
  header.insert("adm.format", Imf::StringAttribute(kFormatTag));
  header.insert("adm.version", Imf::IntAttribute(kVersion));
  header.insert("adm.interpolation",
                Imf::StringAttribute(g.interpolation() == Interpolation::kBilinear ? "bilinear" : "bicubic"));
  header.insert("adm.name", Imf::StringAttribute(info.name));
  header.insert("adm.description", Imf::StringAttribute(info.description));
  Imf::FrameBuffer fb;
  const Imath::Box2i window = header.dataWindow();
  for (std::size_t c = 0; c < 3; ++c) {
    header.channels().insert(kView[c], Imf::Channel(Imf::FLOAT));
    fb.insert(kView[c], Imf::Slice::Make(Imf::FLOAT, view.data() + c, window, 3 * sizeof(float)));
  }
  for (std::size_t c = 0; c < 6; ++c) {
    header.channels().insert(kExact[c], Imf::Channel(Imf::UINT));
    fb.insert(kExact[c], Imf::Slice::Make(Imf::UINT, bits.data() + c, window, 6 * sizeof(std::uint32_t)));
  }
  if (!mask.empty()) {
    header.channels().insert("mask", Imf::Channel(Imf::UINT));
    fb.insert("mask", Imf::Slice::Make(Imf::UINT, mask.data(), window));
  }
  write_atomically(path, [&](std::ostream& out) {
    StreamAdapter stream(out, file);
    try {
      Imf::OutputFile exr(stream, header);
      exr.setFrameBuffer(fb);
      exr.writePixels(h);
    } catch (const Iex::BaseExc& e) {
      throw IOError(detail::concat("writing '", file, "' failed: ", e.what()));
    }
  });
}

std::shared_ptr<const GridField> read_grid_field_exr(const std::filesystem::path& path, GridFieldInfo* info) {
  const std::string file = path.string();
  if (std::error_code ec; std::filesystem::is_directory(path, ec))
    throw IOError(detail::concat("cannot read '", file, "': it is a directory"));
  if (!std::ifstream(path, std::ios::binary))
    throw IOError(detail::concat("cannot read '", file, "': ", std::strerror(errno)));
  if (!Imf::isOpenExrFile(file.c_str())) bad_file(file, "not an OpenEXR file");
  check_exr_attributes(path, file);
  try {
    Imf::InputFile exr(file.c_str());
    const Imf::Header& header = exr.header();

    const std::string* tag = string_attribute(header, file, "adm.format");
    if (tag && *tag != kFormatTag) bad_file(file, detail::concat("format tag '", *tag, "' is not '", kFormatTag, "'"));
    if (tag) {
      const auto* version = header.findTypedAttribute<Imf::IntAttribute>("adm.version");
      if (!version) bad_file(file, "no int attribute adm.version");
      if (version->value() < 1 || version->value() > kVersion)
        bad_file(file, detail::concat("version ", version->value(), " of ", kFormatTag, "; this adm reads version ",
                                      kVersion));
    }
    Interpolation interpolation = Interpolation::kBicubic;
    if (const std::string* mode = string_attribute(header, file, "adm.interpolation")) {
      if (*mode == "bilinear")
        interpolation = Interpolation::kBilinear;
      else if (*mode != "bicubic")
        bad_file(file, detail::concat("unknown interpolation '", *mode, "' (bilinear or bicubic)"));
    }
    if (info) {
      const std::string* name = string_attribute(header, file, "adm.name");
      const std::string* description = string_attribute(header, file, "adm.description");
      *info = {name ? *name : "", description ? *description : ""};
    }

    const Imath::Box2i window = header.dataWindow();
    const std::int64_t w64 = std::int64_t{window.max.x} - window.min.x + 1;
    const std::int64_t h64 = std::int64_t{window.max.y} - window.min.y + 1;
    if (w64 < 2 || h64 < 2 || w64 > kMaxGridSide || h64 > kMaxGridSide)
      bad_file(file, detail::concat("a ", h64, " x ", w64, " grid (rows x columns); adm reads 2 .. ", kMaxGridSide,
                                    " samples per side"));
    const Imf::ChannelList& channels = header.channels();
    std::size_t n_channels = 0;
    for (auto it = channels.begin(); it != channels.end(); ++it) ++n_channels;
    if (n_channels > kMaxGridChannels)
      bad_file(file, detail::concat(n_channels, " channels; adm reads files of at most ", kMaxGridChannels));
    if (h64 * w64 > kMaxGridSamples)
      bad_file(file, detail::concat("a ", h64, " x ", w64, " grid has ", h64 * w64, " samples; adm reads at most ",
                                    kMaxGridSamples));
    const int h = static_cast<int>(h64), w = static_cast<int>(w64);

    for (const char* c : kView) check_channel(channels, file, c, false);
    std::size_t n_exact = 0;
    for (const char* c : kExact) n_exact += channels.findChannel(c) ? 1u : 0u;
    if (n_exact != 0)
      for (const char* c : kExact) check_channel(channels, file, c, true);
    const bool has_mask = channels.findChannel("mask") != nullptr;
    if (has_mask) check_channel(channels, file, "mask", true);

    // Read in strips of about 2^20 samples, the samples growing as the strips arrive: what is
    // allocated follows what the file holds, not what its header claims (a truncated file or
    // a forged data window fails at its first missing strip).
    const int strip = static_cast<int>(std::clamp<std::int64_t>((std::int64_t{1} << 20) / w64, 1, h64));
    std::vector<Vec3> samples;
    std::vector<std::uint8_t> mask;
    std::vector<float> view;
    std::vector<std::uint32_t> bits, mask32;
    for (int y0 = 0; y0 < h; y0 += strip) {
      const int rows = std::min(strip, h - y0);
      const std::size_t m = index(rows, 0, w);
      view.assign(3 * m, 0.0f);
      bits.assign(n_exact ? 6 * m : 0, 0);
      mask32.assign(has_mask ? m : 0, 0);
      const Imath::Box2i part(Imath::V2i(window.min.x, window.min.y + y0),
                              Imath::V2i(window.max.x, window.min.y + y0 + rows - 1));
      Imf::FrameBuffer fb;
      for (std::size_t c = 0; c < 3; ++c)
        fb.insert(kView[c], Imf::Slice::Make(Imf::FLOAT, view.data() + c, part, 3 * sizeof(float)));
      if (n_exact)
        for (std::size_t c = 0; c < 6; ++c)
          fb.insert(kExact[c], Imf::Slice::Make(Imf::UINT, bits.data() + c, part, 6 * sizeof(std::uint32_t)));
      if (has_mask) fb.insert("mask", Imf::Slice::Make(Imf::UINT, mask32.data(), part));
      exr.setFrameBuffer(fb);
      exr.readPixels(part.min.y, part.max.y);

      samples.resize(index(y0 + rows, 0, w));
      mask.resize(samples.size());
      for (int i = y0; i < y0 + rows; ++i)
        for (int j = 0; j < w; ++j) {
          const std::size_t k = index(i, j, w), l = index(i - y0, j, w);
          if (has_mask && mask32[l] > 255)
            bad_file(file, detail::concat("mask value ", mask32[l], " at (row ", i, ", column ", j, ") is not a byte"));
          mask[k] = has_mask ? static_cast<std::uint8_t>(mask32[l]) : 1;
          for (std::size_t c = 0; c < 3; ++c) {
            double& x = samples[k][static_cast<Eigen::Index>(c)];
            x = n_exact ? std::bit_cast<double>(std::uint64_t{bits[6 * l + 2 * c]} << 32 | bits[6 * l + 2 * c + 1])
                        : double{view[3 * l + c]};
            if (mask[k] == 0) continue;
            if (!std::isfinite(x)) bad_file(file, detail::concat("sample (row ", i, ", column ", j, ") is not finite"));
            if (n_exact && view[3 * l + c] != view_of(x))
              bad_file(file, detail::concat("channel ", kView[c], " at (row ", i, ", column ", j, ") is ",
                                            view[3 * l + c], " but the f64.* channels hold ", shortest(x),
                                            ": R,G,B were edited; delete the f64.* channels to use them"));
          }
        }
    }
    if (!has_mask) mask.clear();
    return std::make_shared<GridField>(h, w, std::move(samples), interpolation, std::move(mask));
  } catch (const Iex::ErrnoExc& e) {
    throw IOError(detail::concat("reading '", file, "' failed: ", e.what()));
  } catch (const Iex::BaseExc& e) {
    bad_file(file, detail::concat("corrupt OpenEXR file: ", e.what()));
  }
}

// ---- PNG ---------------------------------------------------------------------------------

namespace {

struct PngSink {
  std::ostream* out;
  char error[256];
};

extern "C" void png_sink_write(png_structp png, png_bytep data, size_t n) {
  auto* sink = static_cast<PngSink*>(png_get_io_ptr(png));
  sink->out->write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n));
  if (!*sink->out) png_error(png, "write failed (disk full?)");
}

extern "C" void png_sink_flush(png_structp png) { static_cast<PngSink*>(png_get_io_ptr(png))->out->flush(); }

extern "C" void png_sink_error(png_structp png, png_const_charp message) {
  auto* sink = static_cast<PngSink*>(png_get_error_ptr(png));
  std::snprintf(sink->error, sizeof sink->error, "%s", message);
  png_longjmp(png, 1);
}

extern "C" void png_sink_warning(png_structp, png_const_charp) {}

// libpng reports errors by longjmp, so this function holds no object with a destructor
// (the jump would skip it); it returns false with sink.error set on failure.
bool encode_png(PngSink& sink, png_uint_32 w, png_uint_32 h, png_bytepp rows, png_textp text, int n_text) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &sink, png_sink_error, png_sink_warning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, &sink, png_sink_write, png_sink_flush);
  png_set_IHDR(png, info, w, h, 16, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_text(png, info, text, n_text);
  png_set_rows(png, info, rows);
  png_write_png(png, info, PNG_TRANSFORM_IDENTITY, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

void write_grid_field_png16(const GridField& g, const std::filesystem::path& path, const PngRange& range) {
  const std::string file = path.string();
  ADM_CHECK(std::isfinite(range.symmetric) && range.symmetric >= 0, file, ": the PNG range ", range.symmetric,
            " must be finite and >= 0");
  const int h = g.height(), w = g.width();
  std::array<double, 3> lo{}, hi{};
  if (range.symmetric > 0) {
    lo.fill(-range.symmetric);
    hi.fill(range.symmetric);
  } else {
    lo.fill(std::numeric_limits<double>::infinity());
    hi.fill(-std::numeric_limits<double>::infinity());
    for (int i = 0; i < h; ++i)
      for (int j = 0; j < w; ++j)
        if (g.sample_valid(i, j))
          for (std::size_t c = 0; c < 3; ++c) {
            lo[c] = std::min(lo[c], g.sample(i, j)[static_cast<Eigen::Index>(c)]);
            hi[c] = std::max(hi[c], g.sample(i, j)[static_cast<Eigen::Index>(c)]);
          }
    for (std::size_t c = 0; c < 3; ++c)
      if (lo[c] > hi[c]) lo[c] = hi[c] = 0;  // no valid sample
  }
  const auto level = [&](double v, std::size_t c) -> unsigned {
    if (lo[c] == hi[c]) return 32768;
    // Halves keep hi - lo finite for ranges near the largest double.
    const double t = std::clamp((0.5 * v - 0.5 * lo[c]) / (0.5 * hi[c] - 0.5 * lo[c]), 0.0, 1.0);
    return 1 + static_cast<unsigned>(std::lround(t * 65534));
  };
  std::vector<png_byte> pixels(index(h, 0, w) * 6, 0);
  std::vector<png_bytep> rows(static_cast<std::size_t>(h));
  for (int i = 0; i < h; ++i) {
    rows[static_cast<std::size_t>(i)] = pixels.data() + index(i, 0, w) * 6;
    for (int j = 0; j < w; ++j) {
      if (!g.sample_valid(i, j)) continue;
      for (std::size_t c = 0; c < 3; ++c) {
        const unsigned p = level(g.sample(i, j)[static_cast<Eigen::Index>(c)], c);
        png_byte* px = pixels.data() + index(i, j, w) * 6 + 2 * c;
        px[0] = static_cast<png_byte>(p >> 8);  // PNG samples are big-endian
        px[1] = static_cast<png_byte>(p & 0xff);
      }
    }
  }
  std::string ranges;
  for (std::size_t c = 0; c < 3; ++c)
    ranges += detail::concat(kView[c], ' ', shortest(lo[c]), ' ', shortest(hi[c]), c < 2 ? "\n" : "");
  std::string description = detail::concat(
      "adm grid field, ", h, " x ", w, " samples (x, y, z in R, G, B; row i is v = i / ", h - 1,
      "). In channel c a level p in 1..65535 stands for lo + (p - 1) (hi - lo) / 65534 with lo, hi from adm:range "
      "(level 32768 when lo = hi); (0, 0, 0) marks masked samples.");
  std::string key_range = "adm:range", key_description = "Description", key_software = "Software", software = "adm";
  std::array<png_text, 3> text{};
  const auto set = [&](std::size_t k, std::string& key, std::string& value) {
    text[k].compression = PNG_TEXT_COMPRESSION_NONE;
    text[k].key = key.data();
    text[k].text = value.data();
    text[k].text_length = value.size();
  };
  set(0, key_range, ranges);
  set(1, key_description, description);
  set(2, key_software, software);
  write_atomically(path, [&](std::ostream& out) {
    PngSink sink{&out, {}};
    if (!encode_png(sink, static_cast<png_uint_32>(w), static_cast<png_uint_32>(h), rows.data(), text.data(),
                    static_cast<int>(text.size())))
      throw IOError(detail::concat("writing '", file, "' failed: ", sink.error[0] ? sink.error : "out of memory"));
  });
}

}  // namespace adm::io
