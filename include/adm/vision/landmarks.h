// Landmarks: the `adm-landmarks` v1 file format (docs/landmarks.md) and the MediaPipe
// 468-point scheme, whose landmark i is vertex i of the face data's canonical mesh, so each
// landmark's (u,v) is known.
//
//   {"format": "adm-landmarks", "version": 1, "scheme": "mediapipe-468",
//    "units": "px",                                   (optional: "px", the default, or "cm")
//    "image": {"width": 512, "height": 512, "file": "photo.png"},   (required for "px")
//    "points": [[x, y, z], [x, y], null, ...]}                      (468 entries)
//
// "px": image pixels, origin at the top-left corner, y down; z (optional per point) is the
// detector's relative depth (MediaPipe: roughly in units of x, smaller is closer, arbitrary
// offset). "cm": 3D points in the model's frame and units (x, y, z all required), for a
// similarity + expression + identity fit. A null entry is a missing or occluded landmark.
// Optional members written by `adm detect`: "detector" (a string), "faces" (how many the
// detector found), "box" ([x0, y0, x1, y1] of the face used), "score".
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "adm/core/types.h"

namespace adm::vision {

inline constexpr std::size_t kMediaPipeLandmarks = 468;
inline constexpr const char* kMediaPipeScheme = "mediapipe-468";

enum class LandmarkUnits { kPixels, kCentimetres };

struct Landmark {
  bool present = false;   ///< false: missing or occluded (null in the file)
  Vec3 position = Vec3::Zero();  ///< x, y in pixels (z: relative depth), or x, y, z in cm
  bool has_z = false;
};

struct Landmarks {
  std::string scheme = kMediaPipeScheme;
  LandmarkUnits units = LandmarkUnits::kPixels;
  int image_width = 0, image_height = 0;  ///< pixels (0 for units cm)
  std::string image_file;                 ///< as written in the file (may be empty)
  std::vector<Landmark> points;           ///< kMediaPipeLandmarks entries
  // What a detector adds (optional in the file).
  std::string detector;
  int faces = 0;
  std::optional<std::array<double, 4>> box;
  std::optional<double> score;

  [[nodiscard]] std::size_t n_present() const;
};

/// The deepest JSON nesting parse_landmarks reads (its documents are 3 deep).
inline constexpr int kMaxLandmarksJsonDepth = 16;

/// Parses `text` (a JSON document) as adm-landmarks v1. `source` names the input in messages.
/// \throws InvalidInput naming the source and the JSON path of the first problem: not JSON,
///   a missing or mistyped member, an unknown format, version, scheme or units, a count other
///   than 468, a non-finite or missing coordinate, an image size outside 1 .. 8192, pixel
///   landmarks without an image, fewer than 6 present points, nesting deeper than
///   kMaxLandmarksJsonDepth.
[[nodiscard]] Landmarks parse_landmarks(std::string_view text, const std::string& source = "landmarks");
/// Reads a landmarks file. \throws IOError if it cannot be read, InvalidInput as parse_landmarks.
[[nodiscard]] Landmarks read_landmarks(const std::filesystem::path& path);
/// The JSON text of `landmarks` (what read_landmarks reads back exactly: numbers are written
/// with 17 significant digits). \throws InvalidInput if the landmarks would not parse.
[[nodiscard]] std::string format_landmarks(const Landmarks& landmarks);
/// Writes format_landmarks() atomically. \throws IOError, InvalidInput.
void write_landmarks(const std::filesystem::path& path, const Landmarks& landmarks);

/// The landmark set mirrored about the image's vertical centre line: x -> width - x and
/// landmark i takes the place of its mirror partner (mirror_pairs). Units px only.
[[nodiscard]] Landmarks mirror(const Landmarks& landmarks, const std::vector<std::size_t>& mirror_of);

}  // namespace adm::vision
