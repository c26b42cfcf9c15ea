// Grid fields (geometry images) on disk: OpenEXR for storage, 16-bit PNG for looking at.
//
// OpenEXR layout (one part, scan lines, ZIP compression, lossless; docs/formats.md):
//   data window   W x H pixels; pixel (x, y) = sample (row y, column x), so image row 0 is
//                 v = 0 (a viewer shows v growing downwards).
//   R, G, B       FLOAT: the sample's x, y, z rounded to the nearest float (clamped to
//                 +-FLT_MAX; 0 where masked): what EXR viewers and other tools see.
//   f64.x.hi, f64.x.lo, f64.y.hi, f64.y.lo, f64.z.hi, f64.z.lo
//                 UINT: the high and low 32 bits of each coordinate's IEEE-754 binary64.
//   mask          UINT: the mask bytes (0 = no data); present exactly when the mask is.
//   attributes    adm.format = "adm-grid-field", adm.version = 1 (int),
//                 adm.interpolation = "bilinear" | "bicubic", adm.name, adm.description.
// Why both R,G,B and f64.*: GridField stores doubles, and a float keeps 24 of their 53
// mantissa bits (and 8 of their 11 exponent bits), so float channels alone would not give
// back the samples; a hi + lo pair of floats misses bits as well, and values beyond float's
// range. The UINT pair is the double itself, so read(write(g)) reproduces every sample
// bit for bit (masked samples included); R,G,B keep the file useful to ordinary EXR tools.
// R,G,B rather than X,Y,Z: OpenEXR reserves Y for luminance, and viewers display RGB.
//
// Reading accepts adm's files and plain geometry images from other tools (R, G, B of any
// pixel type, no adm attributes: the samples are the float values, bicubic, no mask). When
// the f64.* channels are present they are the samples, and R,G,B must agree with them
// (a tool that edited R,G,B but kept f64.* would otherwise be ignored silently).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "adm/field/grid_field.h"

namespace adm::io {

/// Free-form metadata stored with a grid field (attributes adm.name and adm.description).
struct GridFieldInfo {
  std::string name;
  std::string description;
};

/// The largest grid side written or read (16384: a 16384^2 grid already takes 10 GB in
/// memory while reading); larger data windows are rejected before anything is allocated.
inline constexpr int kMaxGridSide = 16384;
/// The most samples a grid read may have (2^26, e.g. 8192 x 8192: 1.5 GiB of samples), and
/// the most channels its file may have (adm's have 10): a header claiming more is refused
/// before anything is allocated. Samples are read in strips, so memory follows the data the
/// file actually holds, never the size its header claims.
inline constexpr std::int64_t kMaxGridSamples = std::int64_t{1} << 26;
inline constexpr std::size_t kMaxGridChannels = 64;

/// Writes `field` as OpenEXR, atomically (a temporary file beside `path`, renamed over it
/// when complete: a failed write leaves an existing file untouched and no temporary).
/// \throws InvalidInput if a side exceeds kMaxGridSide or the samples kMaxGridSamples;
///   IOError if writing fails.
void write_grid_field_exr(const GridField& field, const std::filesystem::path& path, const GridFieldInfo& info = {});

/// Reads a grid field written by write_grid_field_exr (exactly) or a plain R,G,B image.
/// GridField cannot be copied or moved, hence the shared pointer (as GridField::bake).
/// \throws IOError if the file cannot be opened or read; InvalidInput naming the file and
///   the defect: not an OpenEXR file, corrupt, another format tag or a newer version, an
///   unknown interpolation, a missing, incomplete, subsampled or mistyped channel, a side
///   outside 2 .. kMaxGridSide, more than kMaxGridSamples samples or kMaxGridChannels channels, a non-finite valid sample or a mask value above 255
///   (named by row and column), R,G,B disagreeing with f64.*.
[[nodiscard]] std::shared_ptr<const GridField> read_grid_field_exr(const std::filesystem::path& path,
                                                                   GridFieldInfo* info = nullptr);

/// The value -> level mapping of write_grid_field_png16, per channel c with a range
/// [lo_c, hi_c]: a valid sample's level is 1 + round(65534 (v - lo_c) / (hi_c - lo_c)),
/// clamped to 1 .. 65535, or 32768 when lo_c = hi_c; a masked sample is (0, 0, 0), which
/// no valid sample can be.
struct PngRange {
  /// 0: [lo_c, hi_c] is the minimum and maximum of channel c over the valid samples
  /// (0, 0 when there are none). r > 0: [-r, r] for all three channels (so 0 is level 32768).
  double symmetric = 0;
};

/// Writes a 16-bit RGB PNG (x, y, z -> R, G, B; image row i = grid row i) for viewing,
/// atomically. The ranges go in a tEXt chunk "adm:range" ("R lo hi\nG lo hi\nB lo hi",
/// numbers that read back exactly), the mapping in words in "Description".
/// \throws InvalidInput for a negative or non-finite range; IOError if writing fails.
void write_grid_field_png16(const GridField& field, const std::filesystem::path& path, const PngRange& range = {});

}  // namespace adm::io
