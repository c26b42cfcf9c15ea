// A parameter path: keyframes of a face's parameters and pose over time, the input of
// `adm animate` (docs/vision.md "Animation paths", docs/cli.md). The file, JSON:
//
//   {"fps": 30,                                   optional, frames per second, (0, 1000]
//    "size": [640, 480],                          optional, the frames' width and height
//    "camera": {"vertical_fov_degrees": 63}       optional; or {"focal": px, "cx": px, "cy": px}
//                                                 (cx, cy optional: the image centre)
//    "description": "...",                        optional, ignored
//    "format": "adm-path", "version": 1,          optional; checked when given
//    "keyframes": [                               one or more, times strictly increasing
//      {"time": 0.0,                              seconds, 0 .. kMaxPathSeconds
//       "parameters": {"smile_left": 0.5, ...},   optional; the model's parameter names
//       "pose": {"yaw": 0, "pitch": 0, "roll": 0, optional; degrees (adm::vision's convention)
//                "translation": [0, 0, -40]}},    cm; camera coordinates X = R p + t
//      ...]}
//
// A value a keyframe leaves out is the previous keyframe's (held); at the first keyframe, the
// model's default, angles 0 and the translation (0, 0, -40). Between keyframes every value is
// interpolated linearly in time (the angles as numbers, then R = Rz(roll) Ry(yaw) Rx(pitch)); before
// the first keyframe and after the last the value is held. Unknown keys are errors (typos must not
// pass silently).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "adm/core/types.h"
#include "adm/field/model.h"
#include "adm/vision/camera.h"

namespace adm::video {

/// The default translation of a path's first keyframe, cm: the face's front about 32 cm from the
/// camera (its origin is about 4 cm behind the face's centre), about a third of the height of a
/// 63° field of view.
inline const Vec3 kDefaultPathTranslation(0, 0, -40);

/// The latest keyframe time a path may have, seconds (a day).
inline constexpr double kMaxPathSeconds = 86400;

struct PathCamera {
  double vertical_fov_degrees = vision::kDefaultVerticalFovDegrees;  ///< used when focal is 0
  double focal = 0;                 ///< pixels; 0: from the field of view
  std::optional<double> cx, cy;     ///< the principal point; default the image's centre
  /// The camera of a width x height image. \throws InvalidInput for a bad size.
  [[nodiscard]] vision::Camera camera(int width, int height) const;
};

struct Keyframe {
  double time = 0;
  std::vector<std::pair<std::string, double>> parameters;  ///< as given, in file order
  std::optional<double> yaw, pitch, roll;                  ///< degrees
  std::optional<Vec3> translation;                         ///< cm
};

struct AnimationPath {
  std::string source;                      ///< the file (or a name) that messages quote
  std::optional<double> fps;
  std::optional<std::array<int, 2>> size;  ///< width, height
  PathCamera camera;
  std::vector<Keyframe> keyframes;
};

/// Parses a path's JSON text. \throws InvalidInput "SOURCE: ..." for malformed JSON, a missing or
/// misplaced key, a value of the wrong type, a non-finite or out-of-range number (naming the
/// keyframe by index and the key), times not strictly increasing, or no keyframe.
[[nodiscard]] AnimationPath parse_path(const std::string& json, const std::string& source);
/// parse_path of a file. \throws IOError if it cannot be read, as parse_path otherwise.
[[nodiscard]] AnimationPath read_path(const std::filesystem::path& file);

/// The face at one time.
struct PathState {
  double time = 0;
  std::vector<double> q;        ///< the model's parameters, in its order
  vision::YawPitchRoll angles;  ///< degrees
  Vec3 translation = kDefaultPathTranslation;
  [[nodiscard]] vision::Pose pose() const;
};

/// A path resolved against a model: each keyframe's full state.
class PathSampler {
 public:
  /// \throws InvalidInput "SOURCE: keyframe K: ..." for a parameter the model does not have (the
  ///   message lists the model's) or a value outside its range.
  PathSampler(const AnimationPath& path, const Model& model);
  /// The state at time t (linear between keyframes, held outside them). At a keyframe's time, its
  /// values exactly.
  [[nodiscard]] PathState at(double t) const;
  /// The last keyframe's time, seconds.
  [[nodiscard]] double duration() const { return keys_.back().time; }
  /// Frames at t = i / fps for i = 0 .. n - 1, n = floor(duration fps + 1e-9) + 1 (so a keyframe
  /// on the frame grid, the last included, is a frame).
  [[nodiscard]] std::int64_t frame_count(double fps) const;
  [[nodiscard]] const std::vector<PathState>& keyframes() const noexcept { return keys_; }

 private:
  std::vector<PathState> keys_;
};

/// One frame of `adm animate --truth`: what the frame shows.
struct TruthFrame {
  std::int64_t index = 0;
  double time = 0;                 ///< seconds, index / fps
  std::vector<double> q;           ///< every parameter, in AnimationTruth::names' order
  vision::YawPitchRoll angles;     ///< degrees
  vision::Pose pose;               ///< R = rotation_from_angles(angles), t (cm)
  double in_frame = 1;             ///< the share of the 468 landmarks in front of the camera and in the image
};

/// The ground truth of a rendered path (docs/cli.md, `adm animate --truth`):
///   {"format": "adm-animation-truth", "version": 1, "model", "path", "video", "fps", "frames_count",
///    "width", "height", "camera": {"focal", "cx", "cy", "width", "height", "vertical_fov_degrees"},
///    "noise": {"sigma", "seed"}, "parameters": [names],
///    "frames": [{"index", "time", "parameters": {name: value}, "pose": {"yaw", "pitch", "roll",
///                "rotation": [[3 x 3]], "translation": [x, y, z]}, "in_frame"}]}
struct AnimationTruth {
  std::string model, path, video;  ///< as given to adm animate
  double fps = 30;
  vision::Camera camera;           ///< with the frames' width and height
  double noise_sigma = 0;
  std::uint64_t noise_seed = 0;
  std::vector<std::string> names;  ///< the model's parameters, in order
  std::vector<TruthFrame> frames;
};

/// The JSON text of a truth (one document, indented by one space).
[[nodiscard]] std::string format_truth(const AnimationTruth& truth);
/// Reads a truth file. \throws IOError if it cannot be read, InvalidInput "FILE: ..." if it is not
///   an adm-animation-truth v1 document (a missing key, a frame whose parameters are not the
///   listed names, a rotation that is not 3 x 3).
[[nodiscard]] AnimationTruth read_truth(const std::filesystem::path& file);

}  // namespace adm::video
