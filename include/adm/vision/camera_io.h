// Cameras as JSON: the camera of view-dependent adaptation (adm/adapt/view_camera.h) read from
// the files adm writes, so a photo's fitted camera drives `adm refine --strategy view`
// directly (docs/vision.md, "Camera files").
//
// Two documents are read, with the same members:
//   an adm-camera file, written by format_camera():
//     {"format": "adm-camera", "version": 1,
//      "pose":   {"rotation": [[r00, r01, r02], [..], [..]], "translation": [x, y, z]},
//      "camera": {"focal": px, "cx": px, "cy": px, "width": px, "height": px},
//      "near": model units (optional, default 1e-3)}
//   an adm-fit file (`adm fit`'s fit.json, vision/fit_io.h) of pixel landmarks: its "pose" and
//   "camera" are these members (the rest is ignored). A pose "scale" s other than 1 (X = s R p
//   + t) is folded into the translation: R p + t / s projects to the same pixels. A fit of 3D
//   points (units cm) has no camera and is refused.
// The conventions are vision::Camera's and vision::Pose's (camera.h): X = R p + t in OpenGL
// camera coordinates (looking down -z), pixels from the top-left corner, y down.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include <nlohmann/json_fwd.hpp>

#include "adm/adapt/view_camera.h"

namespace adm::vision {

/// The deepest JSON nesting parse_camera reads (a fit.json is 3 deep, $.pose.rotation[i][j]).
inline constexpr int kMaxCameraJsonDepth = 8;

/// The camera of an adm-camera or adm-fit document. Every error names `source` and the JSON
/// path: a missing or mistyped member, a non-finite number, a width or height outside
/// 1 .. 8192 or not an integer, and what check_view_camera refuses (a focal length or near
/// plane <= 0, a matrix that is not a rotation).
/// \throws InvalidInput
[[nodiscard]] ViewCamera parse_camera(std::string_view text, const std::string& source = "camera");
/// The same for an already parsed document (`path` names it in messages, e.g. "$.camera").
[[nodiscard]] ViewCamera camera_from_json(const nlohmann::json& doc, const std::string& source,
                                          const std::string& path = "$");
/// Reads a camera file. \throws IOError if it cannot be read, InvalidInput as parse_camera.
[[nodiscard]] ViewCamera read_camera(const std::filesystem::path& path);
/// The adm-camera document of `camera` (numbers written so that parse_camera reads back the
/// same doubles). \throws InvalidInput as check_view_camera.
[[nodiscard]] std::string format_camera(const ViewCamera& camera);

}  // namespace adm::vision
