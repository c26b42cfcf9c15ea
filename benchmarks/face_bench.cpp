// The paper's strategies on the face itself [GVV §5.2, Figure 2], now that adm::face exists:
//
//   AdaptPaperScaleFace/{uniform,normals,contour}  Grace Hopper's face model (rest geometry
//       image + muscles) from the face's 792-face RBMT base (greedy, as the paper's library:
//       its base had 414), one adapt() from the base, timed; the demo's thresholds (uniform
//       depth 4, normals 25 degrees, contour 1e-3 of the diagonal; max level 6).
//   ReadaptFace/{normals,contour}  the face adapted to about 15,000-25,000 faces, then the
//       muscles moving along a smooth path (jaw, smile, brows), one set_parameters() per frame.
// Same counters as adapt_bench.cpp (faces, field and rank evaluations, thread CPU time).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <numbers>

#include "adm/adapt/criteria.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"

namespace {

using Clock = std::chrono::steady_clock;

double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

struct Face {
  std::shared_ptr<const adm::Model> model;
  adm::Mesh base;
};

const Face& face() {
  static const Face f = [] {
    const adm::face::FaceData data = adm::face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
    const adm::face::FaceModels models = adm::face::build_face_models(data);
    return Face{models.variant("hopper").model, adm::face::face_base_mesh(data).rbmt};
  }();
  return f;
}

enum Strategy { kUniform, kNormals, kContour };

std::unique_ptr<adm::Criterion> criterion(Strategy s, bool readapt) {
  const double deg = std::numbers::pi / 180;
  switch (s) {
    case kUniform: return adm::uniform_criterion(4);
    case kNormals: {
      const double a = (readapt ? 15 : 25) * deg;
      return adm::normals_criterion({a, a, 0.1});
    }
    case kContour: {
      adm::ContourOptions o;
      o.avg_error = readapt ? 3e-4 : 1e-3;
      return adm::contour_criterion(o);
    }
  }
  return nullptr;
}

adm::AdaptOptions limits(Strategy s, bool readapt) {
  adm::AdaptOptions o;
  o.max_level = s == kUniform ? 24 : readapt ? 8 : 6;
  o.max_faces = 400'000;
  return o;
}

void paper_scale_face(benchmark::State& state, Strategy strategy) {
  double faces = 0, evaluations = 0, cpu = 0, iterations = 0, ranks = 0;
  for (auto _ : state) {
    adm::AdaptiveModel am(face().model, face().base, criterion(strategy, false), limits(strategy, false));
    const double c0 = thread_cpu_seconds();
    const auto t0 = Clock::now();
    const adm::AdaptiveStats s = am.adapt();
    state.SetIterationTime(std::chrono::duration<double>(Clock::now() - t0).count());
    cpu += thread_cpu_seconds() - c0;
    ++iterations;
    faces = double(am.mesh().n_faces());
    evaluations = double(s.field_evaluations);
    ranks = double(s.adapt.rank_evaluations);
  }
  state.counters["faces"] = faces;
  state.counters["field_evaluations"] = evaluations;
  state.counters["rank_evaluations"] = ranks;
  state.counters["thread_cpu_us"] = 1e6 * cpu / std::max(iterations, 1.0);
}

void readapt_face(benchmark::State& state, Strategy strategy) {
  const adm::Model& m = *face().model;
  adm::AdaptiveModel am(face().model, face().base, criterion(strategy, true), limits(strategy, true));
  am.adapt();
  const double start_faces = double(am.mesh().n_faces());
  const std::size_t jaw = m.parameter("jaw_open"), sl = m.parameter("smile_left"), sr = m.parameter("smile_right"),
                    bl = m.parameter("brow_raise_left"), br = m.parameter("brow_raise_right");
  std::vector<double> frame_seconds, frame_cpu;
  double splits = 0, welds = 0, faces = 0;
  int frame = 0;
  for (auto _ : state) {
    const double t = frame++ / 60.0;  // one frame every 1/60 s
    std::vector<double> q = m.defaults();
    q[jaw] = 0.35 - 0.35 * std::cos(1.7 * t);
    q[sl] = q[sr] = 0.5 - 0.5 * std::cos(1.1 * t);
    q[bl] = 0.5 - 0.5 * std::cos(2.3 * t);
    q[br] = 0.5 - 0.5 * std::cos(1.9 * t);
    const double c0 = thread_cpu_seconds();
    const auto t0 = Clock::now();
    const adm::AdaptiveStats s = am.set_parameters(q);
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    frame_cpu.push_back(thread_cpu_seconds() - c0);
    state.SetIterationTime(dt);
    frame_seconds.push_back(dt);
    splits += double(s.adapt.splits);
    welds += double(s.adapt.welds);
    faces += double(am.mesh().n_faces());
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  const double n = double(std::max(frame, 1));
  state.counters["median_frame_ms"] = 1e3 * median(frame_seconds);
  state.counters["median_frame_thread_cpu_ms"] = 1e3 * median(frame_cpu);
  state.counters["splits_per_frame"] = splits / n;
  state.counters["welds_per_frame"] = welds / n;
  state.counters["faces"] = faces / n;
  state.counters["start_faces"] = start_faces;
}

BENCHMARK_CAPTURE(paper_scale_face, uniform, kUniform)->Name("AdaptPaperScaleFace/uniform")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale_face, normals, kNormals)->Name("AdaptPaperScaleFace/normals")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale_face, contour, kContour)->Name("AdaptPaperScaleFace/contour")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(readapt_face, normals, kNormals)->Name("ReadaptFace/normals")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt_face, contour, kContour)->Name("ReadaptFace/contour")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);

}  // namespace
