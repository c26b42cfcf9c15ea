#include "adm/render/image.h"

#include <png.h>

// libjpeg's header needs <cstdio> (FILE, size_t) before it.
#include <csetjmp>
#include <cstdio>
// clang-format off
#include <jpeglib.h>
#include <jerror.h>
// clang-format on

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "adm/core/check.h"
#include "adm/io/atomic_file.h"

namespace adm::render {

namespace {

std::size_t byte_count(int width, int height) {
  return 4 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
}

// libpng's simplified API (png_image) reports errors through image.message instead of a
// longjmp, so no C++ object is ever jumped over; this frees its state on every path.
struct PngImage {
  png_image image{};
  PngImage() { image.version = PNG_IMAGE_VERSION; }
  ~PngImage() { png_image_free(&image); }
  PngImage(const PngImage&) = delete;
  PngImage& operator=(const PngImage&) = delete;
};

std::string read_file_bytes(const std::filesystem::path& path) {
  const std::string file = path.string();
  if (std::error_code ec; std::filesystem::is_directory(path, ec))
    throw IOError(detail::concat("cannot read '", file, "': it is a directory"));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IOError(detail::concat("cannot read '", file, "': ", std::strerror(errno)));
  std::string bytes{std::istreambuf_iterator<char>(in), {}};
  if (in.bad()) throw IOError(detail::concat("reading '", file, "' failed"));
  return bytes;
}

constexpr std::size_t kPngSignature = 8;

bool is_png(const std::string& bytes) {
  return bytes.size() >= kPngSignature &&
         png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, kPngSignature) == 0;
}

bool is_jpeg(const std::string& bytes) {
  return bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
         static_cast<unsigned char>(bytes[1]) == 0xD8 && static_cast<unsigned char>(bytes[2]) == 0xFF;
}

Image decode_png(const std::string& bytes, const std::string& file) {
  if (!is_png(bytes)) detail::throw_invalid_input(detail::concat(file, ": not a PNG file"));
  PngImage png;
  if (!png_image_begin_read_from_memory(&png.image, bytes.data(), bytes.size()))
    detail::throw_invalid_input(detail::concat(file, ": corrupt PNG file: ", png.image.message));
  const png_uint_32 w = png.image.width, h = png.image.height;
  ADM_CHECK(w >= 1 && h >= 1 && w <= kMaxImageSide && h <= kMaxImageSide, file, ": a ", w, " x ", h,
            " image; adm reads 1 .. ", kMaxImageSide, " pixels per side");
  png.image.format = PNG_FORMAT_RGBA;
  Image image{static_cast<int>(w), static_cast<int>(h), {}};
  image.rgba.resize(byte_count(image.width, image.height));
  if (!png_image_finish_read(&png.image, nullptr, image.rgba.data(), 0, nullptr))
    detail::throw_invalid_input(detail::concat(file, ": corrupt PNG file: ", png.image.message));
  return image;
}

// ---- JPEG (libjpeg-turbo) ----
// libjpeg reports errors by calling error_exit, which must not return: it longjmps back to
// decode_jpeg's setjmp. No C++ object with a destructor lives in decode_jpeg's frame or in
// any frame the jump crosses (libjpeg's own are C), and the caller turns the failure into an
// exception once the jump is over.

enum class JpegStatus { kOk, kCorrupt, kTooLarge };

struct JpegErrors {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

extern "C" void jpeg_error_exit(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, errors->message);
  std::longjmp(errors->jump, 1);
}

// Warnings (msg_level -1) about corrupt data would otherwise be printed and decoding go on
// with made-up pixels (a truncated file gets a gray bottom): they are errors, except for
// extraneous bytes between markers, which lose nothing. Trace messages (>= 0) are dropped.
extern "C" void jpeg_emit_message(j_common_ptr cinfo, int msg_level) {
  if (msg_level < 0 && cinfo->err->msg_code != JWRN_EXTRANEOUS_DATA) jpeg_error_exit(cinfo);
}

extern "C" void jpeg_output_message(j_common_ptr) {}

struct JpegOutput {
  std::vector<std::uint8_t>* rgba;  ///< resized by decode_jpeg
  int width = 0, height = 0;
};

// Decodes into out->rgba. Only trivially destructible locals: see above.
JpegStatus decode_jpeg(const unsigned char* data, std::size_t size, JpegOutput* out, JpegErrors* errors) {
  jpeg_decompress_struct cinfo{};
  cinfo.err = jpeg_std_error(&errors->mgr);
  errors->mgr.error_exit = jpeg_error_exit;
  errors->mgr.emit_message = jpeg_emit_message;
  errors->mgr.output_message = jpeg_output_message;
  errors->message[0] = '\0';
  if (setjmp(errors->jump)) {
    jpeg_destroy_decompress(&cinfo);
    return JpegStatus::kCorrupt;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(&cinfo, TRUE);
  out->width = static_cast<int>(std::min<JDIMENSION>(cinfo.image_width, 1u << 30));
  out->height = static_cast<int>(std::min<JDIMENSION>(cinfo.image_height, 1u << 30));
  if (out->width < 1 || out->height < 1 || out->width > kMaxImageSide || out->height > kMaxImageSide) {
    jpeg_destroy_decompress(&cinfo);
    return JpegStatus::kTooLarge;
  }
  // CMYK (and YCCK, converted to CMYK by libjpeg) has no conversion to RGB in libjpeg: take the
  // CMYK samples and convert below.
  const bool cmyk = cinfo.jpeg_color_space == JCS_CMYK || cinfo.jpeg_color_space == JCS_YCCK;
  cinfo.out_color_space = cmyk ? JCS_CMYK : JCS_EXT_RGBA;
  jpeg_start_decompress(&cinfo);
  const std::size_t row_bytes = 4 * static_cast<std::size_t>(out->width);
  out->rgba->resize(row_bytes * static_cast<std::size_t>(out->height));
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = out->rgba->data() + row_bytes * cinfo.output_scanline;
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  // Adobe's CMYK JPEGs (the ones in the wild) store inverted samples: R = C K / 255 etc.
  const bool inverted = cmyk && cinfo.saw_Adobe_marker;
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  if (cmyk) {
    std::uint8_t* p = out->rgba->data();
    for (std::size_t i = 0, n = out->rgba->size(); i < n; i += 4) {
      unsigned c = p[i], m = p[i + 1], y = p[i + 2], k = p[i + 3];
      if (!inverted) c = 255 - c, m = 255 - m, y = 255 - y, k = 255 - k;
      p[i] = static_cast<std::uint8_t>((c * k + 127) / 255);
      p[i + 1] = static_cast<std::uint8_t>((m * k + 127) / 255);
      p[i + 2] = static_cast<std::uint8_t>((y * k + 127) / 255);
      p[i + 3] = 255;
    }
  }
  return JpegStatus::kOk;
}

Image decode_jpeg_file(const std::string& bytes, const std::string& file) {
  if (!is_jpeg(bytes)) detail::throw_invalid_input(detail::concat(file, ": not a JPEG file"));
  Image image;
  JpegOutput out{&image.rgba};
  JpegErrors errors{};
  const JpegStatus status =
      decode_jpeg(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), &out, &errors);
  if (status == JpegStatus::kCorrupt)
    detail::throw_invalid_input(detail::concat(file, ": corrupt JPEG file: ", errors.message));
  ADM_CHECK(status == JpegStatus::kOk, file, ": a ", out.width, " x ", out.height, " image; adm reads 1 .. ",
            kMaxImageSide, " pixels per side");
  image.width = out.width;
  image.height = out.height;
  return image;
}

}  // namespace

void validate(const Image& image, const char* what) {
  ADM_CHECK(image.width >= 1 && image.width <= kMaxImageSide && image.height >= 1 && image.height <= kMaxImageSide,
            what, ": size ", image.width, " x ", image.height, " is not in 1 .. ", kMaxImageSide, " per side");
  ADM_CHECK(image.rgba.size() == byte_count(image.width, image.height), what, ": rgba holds ", image.rgba.size(),
            " bytes, but a ", image.width, " x ", image.height, " RGBA image needs ",
            byte_count(image.width, image.height));
}

Image read_png(const std::filesystem::path& path) {
  return decode_png(read_file_bytes(path), path.string());
}

Image read_jpeg(const std::filesystem::path& path) {
  return decode_jpeg_file(read_file_bytes(path), path.string());
}

Image read_image(const std::filesystem::path& path) {
  const std::string bytes = read_file_bytes(path);
  if (is_png(bytes)) return decode_png(bytes, path.string());
  if (is_jpeg(bytes)) return decode_jpeg_file(bytes, path.string());
  detail::throw_invalid_input(detail::concat(path.string(), " is not a PNG or JPEG image"));
}

void write_png(const std::filesystem::path& path, const Image& image) {
  const std::string file = path.string();
  validate(image, file.c_str());
  PngImage png;
  png.image.width = static_cast<png_uint_32>(image.width);
  png.image.height = static_cast<png_uint_32>(image.height);
  png.image.format = PNG_FORMAT_RGBA;
  // Two passes: the first asks for the encoded size, the second encodes into the buffer.
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&png.image, nullptr, &size, 0, image.rgba.data(), 0, nullptr))
    throw IOError(detail::concat("writing '", file, "' failed: ", png.image.message));
  std::unique_ptr<unsigned char[]> encoded(new unsigned char[size]);
  if (!png_image_write_to_memory(&png.image, encoded.get(), &size, 0, image.rgba.data(), 0, nullptr))
    throw IOError(detail::concat("writing '", file, "' failed: ", png.image.message));
  io::write_atomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(encoded.get()), static_cast<std::streamsize>(size));
  });
}

}  // namespace adm::render
