// The paper's strategies on the face itself [GVV §5.2, Figure 2], now that adm::face exists:
//
//   AdaptPaperScaleFace/{uniform,normals,contour}  Grace Hopper's face model (rest geometry
//       image + muscles) from the face's 792-face RBMT base (greedy, as the paper's library:
//       its base had 414), one adapt() from the base, timed; the demo's thresholds (uniform
//       depth 4, normals 25 degrees, contour 1e-3 of the diagonal; max level 6).
//   ReadaptFace/{normals,contour}  the face adapted to about 15,000-25,000 faces, then the
//       muscles moving along a smooth path (jaw, smile, brows), one set_parameters() per frame.
//   ReadaptFaceTracking/{normals,contour}  the same mesh, every parameter (all six muscles and
//       the jaw) moving a little each frame, as a tracker's fits do.
//   EvalFace/{single,batch}  the face model at fresh points, as the contour criterion meets
//       them: groups of 56 points inside one small triangle (a split's two new faces), over
//       the whole face; Model::eval one point at a time against Model::eval_batch per group.
//       Points per second on one core.
// Same counters as adapt_bench.cpp (faces, field and rank evaluations, thread CPU time).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <numbers>
#include <random>
#include <span>

#include "adm/adapt/criteria.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"
#include "adapt_common.h"
#include "face_paths.h"

namespace {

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
  adm::bench::time_adapt(state, [&] {
    return std::make_unique<adm::AdaptiveModel>(face().model, face().base, criterion(strategy, false),
                                                limits(strategy, false));
  });
}

void readapt_face(benchmark::State& state, Strategy strategy) {
  const adm::Model& m = *face().model;
  adm::AdaptiveModel am(face().model, face().base, criterion(strategy, true), limits(strategy, true));
  adm::bench::time_readapt(state, am, [&](double t) { return adm::bench::face_muscle_path(m, t); });
}

void readapt_face_tracking(benchmark::State& state, Strategy strategy) {
  const adm::Model& m = *face().model;
  adm::AdaptiveModel am(face().model, face().base, criterion(strategy, true), limits(strategy, true));
  adm::bench::time_readapt(state, am, [&](double t) { return adm::bench::face_tracking_path(m, t); });
}

/// Groups of kGroup points, each inside one small triangle of a base face (the rule's spread
/// at the adapted size), from every base face in turn.
constexpr std::size_t kGroup = 56;
const std::vector<adm::Vec2>& eval_points() {
  static const std::vector<adm::Vec2> pts = [] {
    const adm::Mesh& base = face().base;
    const auto uv = base.find_attribute<adm::Vertex, adm::Vec2>("v:uv");
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> d(0, 1);
    std::vector<adm::Vec2> out;
    for (int round = 0; round < 16; ++round)
      for (adm::Face f : base.faces()) {
        const auto v = base.vertices(f);
        // A triangle of 1/8 the face's size around a random point of it.
        double a = d(rng), b = d(rng);
        if (a + b > 1) a = 1 - a, b = 1 - b;
        a *= 7.0 / 8, b *= 7.0 / 8;
        for (std::size_t i = 0; i < kGroup; ++i) {
          double x = d(rng), y = d(rng);
          if (x + y > 1) x = 1 - x, y = 1 - y;
          const double s = a + x / 8, t = b + y / 8;
          out.push_back((1 - s - t) * (*uv)[v[0]] + s * (*uv)[v[1]] + t * (*uv)[v[2]]);
        }
      }
    return out;
  }();
  return pts;
}

void eval_face(benchmark::State& state, bool batch) {
  const adm::Model& m = *face().model;
  const std::vector<adm::Vec2>& uv = eval_points();
  std::vector<double> q = m.defaults();
  for (std::size_t k = 0; k < q.size(); ++k) q[k] = 0.3 * m.parameters()[k].max;
  std::vector<adm::Vec3> out(uv.size());
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    if (batch) {
      for (std::size_t i = 0; i < uv.size(); i += kGroup)
        m.eval_batch(q, std::span(uv).subspan(i, kGroup), std::span(out).subspan(i, kGroup));
    } else {
      for (std::size_t i = 0; i < uv.size(); ++i) out[i] = m.eval(q, uv[i]);
    }
    benchmark::DoNotOptimize(out.data());
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(uv.size()));
  state.counters["ns_per_point"] = benchmark::Counter(double(uv.size()) * 1e-9,
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
}

BENCHMARK_CAPTURE(paper_scale_face, uniform, kUniform)->Name("AdaptPaperScaleFace/uniform")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale_face, normals, kNormals)->Name("AdaptPaperScaleFace/normals")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale_face, contour, kContour)->Name("AdaptPaperScaleFace/contour")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(readapt_face, normals, kNormals)->Name("ReadaptFace/normals")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt_face, contour, kContour)->Name("ReadaptFace/contour")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt_face_tracking, normals, kNormals)->Name("ReadaptFaceTracking/normals")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt_face_tracking, contour, kContour)->Name("ReadaptFaceTracking/contour")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(eval_face, single, false)->Name("EvalFace/single")->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(eval_face, batch, true)->Name("EvalFace/batch")->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
