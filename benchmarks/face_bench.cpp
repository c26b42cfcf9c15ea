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
#include "adapt_common.h"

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
  const std::size_t jaw = m.parameter("jaw_open"), sl = m.parameter("smile_left"), sr = m.parameter("smile_right"),
                    bl = m.parameter("brow_raise_left"), br = m.parameter("brow_raise_right");
  adm::bench::time_readapt(state, am, [&](double t) {
    std::vector<double> q = m.defaults();
    q[jaw] = 0.35 - 0.35 * std::cos(1.7 * t);
    q[sl] = q[sr] = 0.5 - 0.5 * std::cos(1.1 * t);
    q[bl] = 0.5 - 0.5 * std::cos(2.3 * t);
    q[br] = 0.5 - 0.5 * std::cos(1.9 * t);
    return q;
  });
}

BENCHMARK_CAPTURE(paper_scale_face, uniform, kUniform)->Name("AdaptPaperScaleFace/uniform")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale_face, normals, kNormals)->Name("AdaptPaperScaleFace/normals")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale_face, contour, kContour)->Name("AdaptPaperScaleFace/contour")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(readapt_face, normals, kNormals)->Name("ReadaptFace/normals")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt_face, contour, kContour)->Name("ReadaptFace/contour")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);

}  // namespace
