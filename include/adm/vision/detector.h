// The landmark detector: MediaPipe's face-mesh network (468 landmarks, the canonical mesh's
// vertices in order) and the BlazeFace face detector, as TensorFlow.js graph models shipped in
// the npm package @vladmandic/human, run offline by Node.js with the TensorFlow.js wasm
// backend (share/adm/detector/, docs/vision.md). Nothing is downloaded at run time.
//
// A Detector owns one Node.js child process (web/detector/detect.mjs, installed as
// share/adm/detector/detect.mjs) that loads the models once and then answers one request per
// image over pipes, so a video pays the model load once. It runs with V8's
// --single-threaded, so that between frames its garbage collector and compilers do not take
// the core the caller's per-frame work runs on. The pipeline itself is
// web/detector/facemesh.js (BlazeFace boxes, the largest face, square crops turned so the eyes
// are level, the face-mesh network re-run on crops around its own landmarks).
//
// The child's protocol (detect.mjs documents it): a JSON header line {"width", "height",
// "refinements"} then 4 width height RGBA bytes; one JSON line back. Its stdin is a socket
// pair (written with MSG_NOSIGNAL: a dead child never raises SIGPIPE here), its stdout and
// stderr pipes (the last 4 KiB of stderr go into error messages); every descriptor is
// close-on-exec and the child is reaped by the destructor. A Detector serves one call at a
// time (not thread-safe).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>

#include "adm/vision/landmarks.h"

namespace adm::vision {

/// 8-bit RGBA pixels, row 0 at the top (adm::render::Image's layout), not owned.
struct RgbaView {
  int width = 0;
  int height = 0;
  std::span<const std::uint8_t> rgba;  ///< 4 width height bytes
};

/// The `detector` string of the landmarks a Detector returns.
inline constexpr const char* kDetectorName = "mediapipe-facemesh (@vladmandic/human 3.3.6, tfjs-wasm)";

struct DetectorOptions {
  /// The detector's directory (detect.mjs, its models and the TensorFlow.js files). Empty:
  /// $ADM_DETECTOR_DIR, else share/adm/detector beside the running executable
  /// (<prefix>/bin/../share/adm/detector), else the build tree's.
  std::filesystem::path directory;
  /// The Node.js executable. Empty: $ADM_NODE, else `node` on the PATH.
  std::string node;
  /// Re-crops of the face-mesh network around the previous landmarks (each refines the crop),
  /// 0 .. 16.
  int refinements = 3;
  /// How long the start (with the model load) and each image may take before the child is
  /// killed and IOError thrown, seconds (> 0).
  double timeout_seconds = 60;
};

/// What one image gave.
///
/// landmarks: scheme mediapipe-468, units px, the image's size, 468 present points with z (in
/// pixels like x, smaller is closer, arbitrary offset), detector = kDetectorName, faces, box =
/// the landmarks' bounding box [x0, y0, x1, y1], score = the face-mesh network's face-presence
/// confidence on its last crop, in [0, 1]. image_file is left empty (the caller knows it).
struct Detection {
  Landmarks landmarks;   ///< 468 points in pixels with relative z; faces, box, score set
  int faces = 0;         ///< faces the face detector found (the largest is used)
  double seconds_detect = 0;  ///< face detector (BlazeFace)
  double seconds_mesh = 0;    ///< face-mesh network, all refinements
  /// The first crop came from DetectRequest::previous (the face detector was not run).
  bool tracked = false;
};

/// Per-call choices of Detector::detect.
struct DetectRequest {
  /// Tracking: the previous frame's landmarks (scheme mediapipe-468, pixels, this image's size,
  /// every point present). The face detector is skipped and the first crop is the one around
  /// them; if the face-mesh network does not find a face there (its face-presence score below
  /// 0.5) the full pipeline runs instead. Detection::tracked says which. nullptr: the full
  /// pipeline.
  const Landmarks* previous = nullptr;
  /// Re-crops around the landmarks, 0 .. 16; -1: DetectorOptions::refinements.
  int refinements = -1;
};

class Detector {
 public:
  /// Starts the Node.js process and loads the models.
  /// \throws InvalidInput for bad options; IOError when Node.js or the detector's files are
  ///   missing (saying what to run: scripts/setup) or the process fails to start or load.
  explicit Detector(const DetectorOptions& options = {});
  ~Detector();
  Detector(const Detector&) = delete;
  Detector& operator=(const Detector&) = delete;

  /// The landmarks of the largest face in `image`.
  /// \throws InvalidInput if the image is invalid (size 1 .. 8192 per side, 4 w h bytes) or
  ///   no face is found ("no face found in IMAGE", IMAGE = image_name); IOError if the
  ///   process died, sent something malformed or timed out (it is killed and restarted on the
  ///   next call), or reported an error for this image (it goes on).
  [[nodiscard]] Detection detect(const RgbaView& image, const std::string& image_name = "image",
                                 const DetectRequest& request = {});

  /// Seconds the last start took: Node.js, TensorFlow.js's wasm backend, both models and a
  /// warm-up run of each.
  [[nodiscard]] double load_seconds() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace adm::vision
