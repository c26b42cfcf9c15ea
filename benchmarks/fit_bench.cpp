// Fitting the face model to landmarks (adm::vision, docs/vision.md) and the landmark detector:
//
//   FitLandmarks/cold[_nocov]  one fit() of the PCA face (identity, muscles, pose, focal length
//       all free) to 468 synthetic landmarks with 1 px Gaussian noise, from the default start
//       (the closed-form affine start, then the solve); a fixed pool of 64 random cases (the
//       issue's draws: yaw +-45, pitch +-25, roll +-15 degrees, IOD 60-200 px, identity within
//       +-2 s.d., muscles uniform over their ranges), visited in turn. _nocov: without the
//       covariance (FitOptions::covariance = false).
//   FitLandmarks/warm[_nocov]  tracking: the truth moves a little between frames (a random walk
//       in pose and expression, the same person), and frame t + 1 is fitted warm-started from
//       frame t's result (FitOptions::warm_start). The chain of results is computed once before
//       timing, so every timed fit starts from exactly what a tracker would hand it.
//   Detect/{astronaut,hopper}[/with_load]  adm::vision::Detector::detect on the two shipped
//       portraits (read by adm::render::read_image); with_load constructs the Detector (Node.js,
//       TensorFlow.js's wasm backend, both models) inside the timed region.
//
// Counters: solver iterations per fit, thread CPU time per fit (one core: the wall time is the
// figure; the CPU time shows what the other processes on this shared VM cost it), and the
// pool's convergence (a fit that does not converge or lands far from the truth fails the run).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "adm/face/face_model.h"
#include "adm/render/image.h"
#include "adm/vision/detector.h"
#include "adm/vision/fit.h"
#include "adm/vision/synthetic.h"
#include "adapt_common.h"

namespace {

using namespace adm;
using namespace adm::vision;

const std::filesystem::path kData = ADM_DATA_DIR;

struct Setup {
  face::FaceData data;
  face::FaceModels models;
  std::unique_ptr<LandmarkModel> lm;
};

const Setup& setup() {
  static const Setup s = [] {
    Setup out;
    out.data = face::load_face_data(kData / "face");
    out.models = face::build_face_models(out.data);
    out.lm = std::make_unique<LandmarkModel>(out.models.variant("pca").model, out.data);
    return out;
  }();
  return s;
}
const LandmarkModel& pca() { return *setup().lm; }

constexpr int kPool = 64;

const std::vector<SyntheticCase>& cold_pool() {
  static const std::vector<SyntheticCase> pool = [] {
    std::mt19937_64 rng(20261213);
    SyntheticOptions so;
    so.noise = 1;
    std::vector<SyntheticCase> v;
    for (int i = 0; i < kPool; ++i) v.push_back(synthesize(pca(), so, rng));
    return v;
  }();
  return pool;
}

// The truth of one frame: its points in camera coordinates from (q, pose), then a noise draw.
SyntheticCase frame_case(const SyntheticCase& like, const std::vector<double>& q, const Pose& pose,
                         const SyntheticOptions& so, std::mt19937_64& rng) {
  SyntheticCase c;
  c.camera = like.camera;
  c.pose = pose;
  c.q = q;
  const std::vector<Vec3> p = pca().points(q);
  c.points.resize(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) c.points[i] = pose.rotation * p[i] + pose.translation;
  c.landmarks = observe(c, so, rng);
  c.outlier.assign(p.size(), false);
  return c;
}

struct Track {
  std::vector<SyntheticCase> frames;
  std::vector<FitResult> chain;  // chain[t]: frame t's fit (cold at t = 0, then warm from t - 1)
};

// A random walk at about 30 frames per second: each frame the head turns by about 0.5 degrees
// per axis, moves by about 1 mm, and every muscle moves by about 0.02 of its range (reflected
// at the bounds); the person (identity) stays.
const Track& track(bool covariance) {
  static std::optional<Track> tracks[2];
  std::optional<Track>& slot = tracks[covariance ? 1 : 0];
  if (slot) return *slot;
  Track t;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> N(0, 1);
  SyntheticOptions so;
  so.noise = 1;
  so.max_yaw = 20, so.max_pitch = 10, so.max_roll = 5;
  so.min_iod = so.max_iod = 120;
  so.expression_min = 0.2, so.expression_max = 0.8;
  const Model& m = pca().model();
  constexpr int kFrames = 2 * kPool + 1;
  const SyntheticCase first = synthesize(pca(), so, rng);
  std::vector<double> q = first.q;
  YawPitchRoll a = angles_from_rotation(first.pose.rotation);
  Vec3 translation = first.pose.translation;
  const auto reflect = [](double x, double lo, double hi) {
    if (x < lo) x = 2 * lo - x;
    if (x > hi) x = 2 * hi - x;
    return std::clamp(x, lo, hi);
  };
  t.frames.push_back(first);
  for (int f = 1; f < kFrames; ++f) {
    a.yaw = reflect(a.yaw + 0.5 * N(rng), -45, 45);
    a.pitch = reflect(a.pitch + 0.5 * N(rng), -25, 25);
    a.roll = reflect(a.roll + 0.5 * N(rng), -15, 15);
    translation += Vec3(0.1 * N(rng), 0.1 * N(rng), 0.1 * N(rng));
    for (std::size_t k : pca().expression_parameters()) {
      const auto& p = m.parameters()[k];
      q[k] = reflect(q[k] + 0.02 * (p.max - p.min) * N(rng), p.min, p.max);
    }
    Pose pose;
    pose.rotation = rotation_from_angles(a);
    pose.translation = translation;
    t.frames.push_back(frame_case(first, q, pose, so, rng));
  }
  FitOptions o;
  o.covariance = covariance;
  t.chain.push_back(fit(pca(), t.frames[0].landmarks, o));
  for (int f = 1; f < kFrames; ++f) {
    FitOptions w = o;
    w.warm_start = &t.chain.back();
    t.chain.push_back(fit(pca(), t.frames[std::size_t(f)].landmarks, w));
  }
  slot = std::move(t);
  return *slot;
}

// A fit far from the truth means the benchmark times something other than a working fit.
bool plausible(const SyntheticCase& c, const FitResult& r) {
  return r.converged && rotation_angle_degrees(r.pose.rotation, c.pose.rotation) < 5 && r.rms < 5;
}

void fit_landmarks(benchmark::State& state, bool warm, bool covariance) {
  const std::vector<SyntheticCase>* pool = warm ? nullptr : &cold_pool();
  const Track* tr = warm ? &track(covariance) : nullptr;
  FitOptions o;
  o.covariance = covariance;
  std::size_t i = 0;
  double iterations = 0, cpu = 0, fits = 0, bad = 0;
  for (auto _ : state) {
    const SyntheticCase& c = warm ? tr->frames[1 + i % (tr->frames.size() - 1)] : (*pool)[i % pool->size()];
    FitOptions oi = o;
    if (warm) oi.warm_start = &tr->chain[i % (tr->frames.size() - 1)];
    const double c0 = bench::thread_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    FitResult r = fit(pca(), c.landmarks, oi);
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    cpu += bench::thread_cpu_seconds() - c0;
    benchmark::DoNotOptimize(r.q.data());
    iterations += r.iterations;
    bad += plausible(c, r) ? 0 : 1;
    ++fits;
    ++i;
  }
  if (bad > 0) state.SkipWithError("a fit did not converge or is far from the truth");
  state.counters["solver_iterations"] = iterations / std::max(fits, 1.0);
  state.counters["thread_cpu_us"] = 1e6 * cpu / std::max(fits, 1.0);
  state.SetItemsProcessed(static_cast<std::int64_t>(fits));
}

BENCHMARK_CAPTURE(fit_landmarks, cold, false, true)->Name("FitLandmarks/cold")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit_landmarks, cold_nocov, false, false)->Name("FitLandmarks/cold_nocov")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit_landmarks, warm, true, true)->Name("FitLandmarks/warm")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit_landmarks, warm_nocov, true, false)->Name("FitLandmarks/warm_nocov")->UseManualTime()->Unit(benchmark::kMicrosecond);

// ---- the detector --------------------------------------------------------------------------

const render::Image& portrait(const std::string& name) {
  static const render::Image astronaut = render::read_image(kData / "face" / "photos" / "astronaut.png");
  static const render::Image hopper = render::read_image(kData / "face" / "photos" / "grace_hopper.jpg");
  return name == "astronaut" ? astronaut : hopper;
}

void detect(benchmark::State& state, const std::string& name, bool with_load) {
  const render::Image& image = portrait(name);
  const RgbaView view{image.width, image.height, image.rgba};
  std::unique_ptr<Detector> kept;
  try {
    if (!with_load) kept = std::make_unique<Detector>();
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  double mesh = 0, face = 0, load = 0, n = 0;
  for (auto _ : state) {
    try {
      const auto t0 = std::chrono::steady_clock::now();
      std::unique_ptr<Detector> local;
      if (with_load) local = std::make_unique<Detector>();
      Detector& d = with_load ? *local : *kept;
      const Detection r = d.detect(view, name);
      state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      benchmark::DoNotOptimize(r.landmarks.points.data());
      if (r.landmarks.n_present() != kMediaPipeLandmarks) {
        state.SkipWithError("the detector returned fewer than 468 landmarks");
        break;
      }
      mesh += r.seconds_mesh;
      face += r.seconds_detect;
      if (with_load) load += d.load_seconds();
      ++n;
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      break;
    }
  }
  if (n > 0) {
    state.counters["face_detector_ms"] = 1e3 * face / n;
    state.counters["face_mesh_ms"] = 1e3 * mesh / n;
    if (with_load) state.counters["load_ms"] = 1e3 * load / n;
  }
  state.counters["width"] = image.width;
  state.counters["height"] = image.height;
}

BENCHMARK_CAPTURE(detect, astronaut, std::string("astronaut"), false)->Name("Detect/astronaut")->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(detect, hopper, std::string("hopper"), false)->Name("Detect/hopper")->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(detect, astronaut_load, std::string("astronaut"), true)->Name("Detect/astronaut/with_load")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK_CAPTURE(detect, hopper_load, std::string("hopper"), true)->Name("Detect/hopper/with_load")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
