#include "adm/render/image.h"

#include <png.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <ostream>
#include <string>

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

}  // namespace

void validate(const Image& image, const char* what) {
  ADM_CHECK(image.width >= 1 && image.width <= kMaxImageSide && image.height >= 1 && image.height <= kMaxImageSide,
            what, ": size ", image.width, " x ", image.height, " is not in 1 .. ", kMaxImageSide, " per side");
  ADM_CHECK(image.rgba.size() == byte_count(image.width, image.height), what, ": rgba holds ", image.rgba.size(),
            " bytes, but a ", image.width, " x ", image.height, " RGBA image needs ",
            byte_count(image.width, image.height));
}

Image read_png(const std::filesystem::path& path) {
  const std::string file = path.string();
  if (std::error_code ec; std::filesystem::is_directory(path, ec))
    throw IOError(detail::concat("cannot read '", file, "': it is a directory"));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IOError(detail::concat("cannot read '", file, "': ", std::strerror(errno)));
  const std::string bytes{std::istreambuf_iterator<char>(in), {}};
  if (in.bad()) throw IOError(detail::concat("reading '", file, "' failed"));

  constexpr std::size_t kSignature = 8;
  if (bytes.size() < kSignature ||
      png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, kSignature) != 0)
    detail::throw_invalid_input(detail::concat(file, ": not a PNG file"));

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
