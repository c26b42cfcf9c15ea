// adm animate MODEL --path PATH.json --out VIDEO [--size WxH] [--fps F] [--noise SIGMA] [--seed N]
//             [--truth TRUTH.json] [--texture PNG] [--crf N] [--pixel-format F] [--supersample N] [--json]
// Renders the face MODEL (canonical, astronaut, hopper, pca or a model file) along a parameter
// path (adm/video/animation.h, docs/vision.md "Animation paths") to a video, textured, through the
// path's pinhole camera, and with --truth writes what each frame shows: the ground truth that
// tracking is measured against.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "adm/core/check.h"
#include "adm/face/face_model.h"
#include "adm/io/atomic_file.h"
#include "adm/io/model_io.h"
#include "adm/render/image.h"
#include "adm/video/animation.h"
#include "adm/video/face_render.h"
#include "adm/video/video.h"
#include "commands.h"
#include "vision_common.h"
#include "progress.h"

namespace adm::cli {

namespace {

struct Options {
  std::string model, path, out, size, truth, texture, pixel_format;
  double fps = 0, noise = 0;
  std::uint64_t seed = 14;
  int crf = 20, supersample = 2;
  bool json = false;
};

// "640x480" -> {640, 480}.
std::array<int, 2> parse_size(const std::string& s) {
  const std::size_t x = s.find_first_of("xX");
  int w = 0, h = 0;
  std::size_t used_w = 0, used_h = 0;
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    w = std::stoi(s.substr(0, x), &used_w);
    h = std::stoi(s.substr(x + 1), &used_h);
  } catch (const std::exception&) {
    throw InvalidInput(detail::concat("--size ", s, ": expected WIDTHxHEIGHT, e.g. 640x480"));
  }
  ADM_CHECK(used_w == x && used_h == s.size() - x - 1, "--size ", s, ": expected WIDTHxHEIGHT, e.g. 640x480");
  ADM_CHECK(w >= 1 && h >= 1 && w <= render::kMaxImageSide && h <= render::kMaxImageSide, "--size ", s,
            ": width and height must be within 1 .. ", render::kMaxImageSide);
  return {w, h};
}

// The standard normal distribution's quantiles at the 65,536 levels (k + 0.5) / 65536 of a 16-bit
// uniform variable (by bisection on erfc): a sample is one table look-up, and the noise is the
// same with any standard library. Its tails end at +-4.33 standard deviations.
const std::vector<float>& normal_quantiles() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (std::size_t k = 0; k < 32768; ++k) {
      const double p = (static_cast<double>(k) + 0.5) / 65536.0;  // below 1/2: a negative quantile
      double lo = -10, hi = 0;
      for (int it = 0; it < 64; ++it) {
        const double mid = 0.5 * (lo + hi);
        (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
      }
      t[k] = static_cast<float>(0.5 * (lo + hi));
      t[65535 - k] = -t[k];
    }
    return t;
  }();
  return table;
}

// Additive Gaussian noise on R, G, B, in 8-bit levels, rounded and clamped: each channel's sample
// is sigma times normal_quantiles() at the next 16 bits of std::mt19937_64(seed) (four samples
// per 64-bit draw, low bits first). The seed is --seed + the frame's index, so each frame's
// noise is the same whatever frames come before.
void add_noise(render::Image& im, double sigma, std::uint64_t seed) {
  const std::vector<float>& z = normal_quantiles();
  std::mt19937_64 rng(seed);
  std::uint64_t bits = 0;
  int left = 0;
  for (std::size_t k = 0; k < im.rgba.size(); ++k) {
    if (k % 4 == 3) continue;
    if (left == 0) {
      bits = rng();
      left = 4;
    }
    const double n = sigma * z[static_cast<std::size_t>(bits & 0xFFFF)];
    bits >>= 16;
    --left;
    const double v = std::round(im.rgba[k] + n);
    im.rgba[k] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
  }
}

int run(const Options& o) {
  // Everything that can be wrong with the input is checked before the video is opened.
  video::AnimationPath path;
  try {
    path = video::read_path(o.path);
  } catch (const IOError& e) {
    throw InvalidInput(e.what());
  }
  std::array<int, 2> size = path.size.value_or(std::array<int, 2>{640, 480});
  if (!o.size.empty()) size = parse_size(o.size);
  double fps = path.fps.value_or(30);
  if (o.fps != 0) {
    ADM_CHECK(std::isfinite(o.fps) && o.fps > 0 && o.fps <= 1000, "--fps ", o.fps, " must be in (0, 1000]");
    fps = o.fps;
  }
  ADM_CHECK(std::isfinite(o.noise) && o.noise >= 0 && o.noise <= 255, "--noise ", o.noise,
            " must be a standard deviation in 0 .. 255 (8-bit levels)");
  ADM_CHECK(o.supersample >= 1 && o.supersample <= 8, "--supersample ", o.supersample, " must be in 1 .. 8");
  ADM_CHECK(o.crf >= 0 && o.crf <= 51, "--crf ", o.crf, " must be in 0 .. 51");
  const auto same = [](const std::string& a, const std::string& b) {
    std::error_code ec;
    return std::filesystem::weakly_canonical(a, ec) == std::filesystem::weakly_canonical(b, ec) && !ec;
  };
  ADM_CHECK(!same(o.out, o.path), "--out ", o.out, " is the path file");
  if (!o.truth.empty()) {
    ADM_CHECK(std::filesystem::path(o.truth).extension() == ".json", "--truth ", o.truth, ": expected a .json file");
    ADM_CHECK(!same(o.truth, o.out), "--truth and --out name the same file");
    ADM_CHECK(!same(o.truth, o.path), "--truth ", o.truth, " is the path file");
  }
  const face::FaceData data = face::load_face_data(face_data_dir());
  const LoadedModel loaded = load_fit_model(o.model, data, "MODEL");
  const video::PathSampler sampler(path, *loaded.model);
  const vision::Camera camera = path.camera.camera(size[0], size[1]);
  std::optional<render::Image> texture;
  if (!o.texture.empty()) texture = render::read_image(o.texture);
  else if (!loaded.texture.empty()) texture = render::read_png(loaded.texture);

  video::WriterOptions wo;
  wo.fps = fps;
  wo.crf = o.crf;
  wo.pixel_format = o.pixel_format;
  video::VideoWriter writer(o.out, size[0], size[1], wo);  // checks the extension and the size

  video::FaceRenderOptions ro;
  ro.width = size[0];
  ro.height = size[1];
  ro.supersample = o.supersample;
  const video::FaceRenderer renderer(loaded.model, data, texture ? &*texture : nullptr, ro);

  const std::int64_t n = sampler.frame_count(fps);
  const std::vector<Parameter>& params = loaded.model->parameters();
  video::AnimationTruth truth;
  truth.model = o.model;
  truth.path = o.path;
  truth.video = o.out;
  truth.fps = fps;
  truth.camera = camera;
  truth.noise_sigma = o.noise;
  truth.noise_seed = o.seed;
  for (const Parameter& p : params) truth.names.push_back(p.name);
  std::vector<Vec3> landmarks(data.uv.size());
  ProgressBar progress("adm animate", static_cast<int>(n));
  const auto t0 = std::chrono::steady_clock::now();
  for (std::int64_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / fps;
    const video::PathState s = sampler.at(t);
    const vision::Pose pose = s.pose();
    render::Image image = renderer.render(s.q, camera, pose);
    if (o.noise > 0) add_noise(image, o.noise, o.seed + static_cast<std::uint64_t>(i));
    writer.write(image);
    if (!o.truth.empty()) {
      // The share of the 468 landmarks in front of the camera and inside the image.
      loaded.model->eval_batch(s.q, data.uv, landmarks);
      std::size_t inside = 0;
      for (const Vec3& p : landmarks) {
        const Vec3 X = pose.rotation * p + pose.translation;
        if (!(X.z() < 0)) continue;
        const Vec2 x = vision::project(camera, X);
        if (x.x() >= 0 && x.y() >= 0 && x.x() < size[0] && x.y() < size[1]) ++inside;
      }
      video::TruthFrame f;
      f.index = i;
      f.time = t;
      f.q = s.q;
      f.angles = s.angles;
      f.pose = pose;
      f.in_frame = static_cast<double>(inside) / static_cast<double>(landmarks.size());
      truth.frames.push_back(std::move(f));
    }
    progress.update(static_cast<int>(i + 1), "frame " + std::to_string(i));
  }
  writer.close();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  progress.finish();
  if (!o.truth.empty()) {
    const std::string text = video::format_truth(truth);
    io::write_atomically(o.truth, [&](std::ostream& os) { os << text; });
  }
  const double rate = seconds > 0 ? static_cast<double>(n) / seconds : 0;
  if (o.json) {
    nlohmann::json j = {{"video", o.out}, {"frames", n}, {"width", size[0]}, {"height", size[1]}, {"fps", fps},
                        {"seconds", seconds}, {"frames_per_second", rate}};
    if (!o.truth.empty()) j["truth"] = o.truth;
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("wrote %s: %lld frames, %d x %d at %g fps (%.2f s of video), %.1f frames/s rendered and encoded%s%s\n",
                o.out.c_str(), static_cast<long long>(n), size[0], size[1], fps, static_cast<double>(n) / fps, rate,
                o.truth.empty() ? "" : "; truth in ", o.truth.c_str());
  }
  return kSuccess;
}

}  // namespace

Command add_animate(CLI::App& app) {
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("animate", "render the face along a parameter path to a video (textured; the ground truth of tracking)");
  sub->footer(
      "Examples:\n"
      "  adm animate hopper --path data/paths/tracking.json --out tracking.mp4 --truth tracking.truth.json\n"
      "  adm animate astronaut --path data/paths/tracking-leave.json --out leave.mp4 --noise 4 --size 320x240\n"
      "The path format: docs/cli.md, docs/vision.md \"Animation paths\". Video formats: .mp4, .webm, .avi, .y4m.");
  sub->add_option("model", o->model, "canonical, astronaut, hopper, pca or a face model file (.json)")->required();
  sub->add_option("--path", o->path, "the parameter path (JSON keyframes)")->required();
  sub->add_option("--out", o->out, "the video to write (.mp4, .webm, .avi, .y4m)")->required();
  sub->add_option("--size", o->size, "WIDTHxHEIGHT (default: the path's \"size\", else 640x480)");
  sub->add_option("--fps", o->fps, "frames per second (default: the path's \"fps\", else 30)");
  sub->add_option("--noise", o->noise, "additive Gaussian image noise, standard deviation in 8-bit levels (default 0)");
  sub->add_option("--seed", o->seed, "the noise's seed (default 14; frame i uses seed + i)");
  sub->add_option("--truth", o->truth, "also write each frame's truth (parameters, pose, camera) to this .json");
  sub->add_option("--texture", o->texture, "a PNG or JPEG texture (default: the person's)");
  sub->add_option("--crf", o->crf, "video quality 0 (best) .. 51 (default 20)");
  sub->add_option("--pixel-format", o->pixel_format,
                  "an FFmpeg pixel format for the encoder, e.g. yuv420p for a .y4m Chromium's fake camera reads "
                  "(default: by the encoder)");
  sub->add_option("--supersample", o->supersample, "samples per pixel side (default 2)");
  sub->add_flag("--json", o->json, "print a JSON summary");
  return [o] { return run(*o); };
}

}  // namespace adm::cli
