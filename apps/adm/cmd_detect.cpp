// adm detect IMAGE [--out FILE] [--json] [--refinements N]: the 468 MediaPipe landmarks of
// the largest face in a PNG or JPEG photo (adm::vision::Detector: MediaPipe's face-mesh
// network run offline by Node.js), written as an adm-landmarks v1 file (docs/landmarks.md).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "adm/render/image.h"
#include "adm/vision/detector.h"
#include "adm/vision/landmarks.h"
#include "commands.h"

namespace adm::cli {

namespace {

struct Options {
  std::string image, out;
  int refinements = vision::DetectorOptions{}.refinements;
  bool json = false;
};

/// The default output: IMAGE's name with .landmarks.json, in the current directory.
std::filesystem::path default_output(const std::filesystem::path& image) {
  return image.stem().string() + ".landmarks.json";
}

/// The image as the landmarks file names it: relative to the file's own directory when it is
/// in that directory or below it, else its absolute path (so the name always resolves from the
/// file).
std::string image_reference(const std::filesystem::path& image, const std::filesystem::path& out) {
  std::error_code ec;
  const std::filesystem::path to = std::filesystem::absolute(image, ec).lexically_normal();
  if (ec) return image.string();
  const std::filesystem::path from = std::filesystem::absolute(out, ec).parent_path().lexically_normal();
  if (ec) return to.string();
  const std::filesystem::path rel = to.lexically_relative(from);
  if (rel.empty() || *rel.begin() == "..") return to.string();
  return rel.generic_string();
}

int run(const Options& o) {
  const std::filesystem::path out = o.out.empty() ? default_output(o.image) : std::filesystem::path(o.out);
  render::Image image;
  try {
    image = render::read_image(o.image);
  } catch (const IOError& e) {
    throw InvalidInput(e.what());  // an input that cannot be read is bad input
  }
  vision::DetectorOptions options;
  options.refinements = o.refinements;
  vision::Detector detector(options);
  const vision::Detection d =
      detector.detect({image.width, image.height, image.rgba}, o.image);
  vision::Landmarks landmarks = d.landmarks;
  landmarks.image_file = image_reference(o.image, out);
  if (d.faces > 1)
    std::cerr << "adm detect: " << o.image << ": " << d.faces << " faces found; the landmarks are the largest one's\n";
  vision::write_landmarks(out, landmarks);

  if (o.json) {
    nlohmann::json j;
    j["image"] = o.image;
    j["output"] = out.string();
    j["width"] = image.width;
    j["height"] = image.height;
    j["faces"] = d.faces;
    j["landmarks"] = landmarks.points.size();
    if (landmarks.box) j["box"] = *landmarks.box;
    if (landmarks.score) j["score"] = *landmarks.score;
    j["detector"] = landmarks.detector;
    j["refinements"] = o.refinements;
    j["seconds_load"] = detector.load_seconds();
    j["seconds_detect"] = d.seconds_detect;
    j["seconds_mesh"] = d.seconds_mesh;
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: %zu landmarks of %s%s -> %s (models %.2f s, face %.3f s, mesh %.3f s)\n", o.image.c_str(),
                landmarks.points.size(), d.faces > 1 ? "the largest of " : "",
                d.faces > 1 ? (std::to_string(d.faces) + " faces").c_str() : "one face", out.string().c_str(),
                detector.load_seconds(), d.seconds_detect, d.seconds_mesh);
  }
  return kSuccess;
}

}  // namespace

Command add_detect(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "detect", "Find a face's 468 MediaPipe landmarks in a photo and write them as adm-landmarks JSON");
  sub->footer(
      "The detector is MediaPipe's face-mesh network (TensorFlow.js, run by Node.js from\n"
      "share/adm/detector; $ADM_DETECTOR_DIR and $ADM_NODE override where it and node are).\n"
      "With several faces the largest is used (a note on stderr). No face, or a file that is not\n"
      "a readable PNG or JPEG: exit code 2.\n"
      "Examples:\n"
      "  adm detect data/face/photos/grace_hopper.jpg          -> grace_hopper.landmarks.json\n"
      "  adm detect photo.png --out photo.json --json");
  sub->add_option("IMAGE", o->image, "Photo (PNG or JPEG, told apart by content)")->required();
  sub->add_option("--out,-o", o->out,
                  "Output landmarks file, written atomically (default: IMAGE's name with .landmarks.json, "
                  "in the current directory). It names the image relative to its own directory, or by its "
                  "absolute path when the image is elsewhere");
  sub->add_option("--refinements", o->refinements, "Re-crops of the face-mesh network around its own landmarks")
      ->check(CLI::Range(0, 16))
      ->default_val(o->refinements);
  sub->add_flag("--json", o->json, "Print a JSON summary on stdout");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
