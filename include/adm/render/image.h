// 8-bit RGBA images and their PNG files: the output of adm::render and its textures; PNG and
// JPEG photos read for the landmark detector (adm detect).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace adm::render {

/// The largest width or height of an image adm reads, writes or renders (pixels).
inline constexpr int kMaxImageSide = 8192;

/// An 8-bit RGBA image, straight (not premultiplied) alpha. Row 0 is the top row; pixel
/// (x, y) is at rgba[4 (y width + x) + c], c = 0..3 for R, G, B, A.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;  // 4 * width * height bytes

  /// The R, G, B, A of pixel (x, y). \pre 0 <= x < width, 0 <= y < height (unchecked).
  [[nodiscard]] std::array<std::uint8_t, 4> pixel(int x, int y) const {
    const auto* p = rgba.data() + 4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                                       static_cast<std::size_t>(x));
    return {p[0], p[1], p[2], p[3]};
  }
};

/// Throws adm::InvalidInput (message starting with `what`) unless 1 <= width, height <=
/// kMaxImageSide and rgba holds exactly 4 width height bytes.
void validate(const Image& image, const char* what = "image");

/// Reads a PNG file as RGBA: gray, gray + alpha, RGB, RGBA and palette images of any bit
/// depth (16-bit samples are reduced to 8 bits, a tRNS chunk becomes alpha, a missing alpha
/// is 255). Throws adm::IOError naming the file when it cannot be read, adm::InvalidInput
/// naming the file when it is not a PNG, is corrupt or truncated, or is larger than
/// kMaxImageSide on a side.
Image read_png(const std::filesystem::path& path);

/// Reads a baseline or progressive JPEG file as RGBA (gray, YCbCr/RGB and CMYK/YCCK JPEGs;
/// alpha 255; the EXIF orientation is not applied). Decoding warnings about corrupt data
/// (a truncated file, a broken entropy-coded segment) are errors, except extraneous bytes
/// between markers. Nothing is printed. Throws adm::IOError naming the file when it cannot be
/// read, adm::InvalidInput naming the file when it is not a JPEG, is corrupt or truncated, or
/// is larger than kMaxImageSide on a side.
Image read_jpeg(const std::filesystem::path& path);

/// Reads a PNG or a JPEG file as RGBA, told apart by their magic bytes (PNG's 8-byte
/// signature; JPEG's FF D8 FF), whatever the file's name: read_png or read_jpeg. Throws
/// adm::IOError naming the file when it cannot be read, adm::InvalidInput "FILE is not a PNG
/// or JPEG image" for anything else, and as read_png / read_jpeg.
Image read_image(const std::filesystem::path& path);

/// Writes `image` as an 8-bit RGBA PNG, atomically: on any failure `path` keeps its old
/// contents (adm::io::write_atomically). Throws adm::InvalidInput for an invalid image
/// (see validate), adm::IOError naming the file when writing fails.
void write_png(const std::filesystem::path& path, const Image& image);

}  // namespace adm::render
