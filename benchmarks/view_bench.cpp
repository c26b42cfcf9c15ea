// The criteria beyond the paper (issue 17) on the face, per frame, next to ReadaptFace
// (face_bench.cpp) in the same run:
//
//   ReadaptView   Grace Hopper's face seen by a 1280 x 720 camera (30 degrees vertical field of
//       view) framing the whole face, the view criterion at kViewPixels (about 20,000 faces),
//       max level 10; the camera moving on a smooth path (yaw +-20 degrees, pitch +-8, distance
//       50 +- 8 cm), one set_view() per frame, the parameters fixed.
//   ReadaptViewTracking   the same, the parameters also moving as in ReadaptFaceTracking
//       (set_view() then set_parameters(), both timed: a tracker with a moving viewer).
//   Budget/20000   ROAM's fixed budget at 20,000 faces with ReadaptFace/normals' criterion's
//       rank as the priority (normals, 15 degrees) on its parameter path (jaw, smile, brows), one
//       set_parameters() per frame: the budget's own cost next to the thresholds'.
//   BudgetContour/20000   the same with the contour criterion's rank (3e-4 of the diagonal).
//   BudgetView/20000   the view criterion's rank at 20,000 faces along ReadaptView's camera path.
// Counters as ReadaptFace's (time_frames): median frame, splits and welds per frame (ROAM's
// per-frame cost is proportional to the change in the mesh), faces.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "adapt_common.h"
#include "face_paths.h"
#include "adm/adapt/criteria.h"
#include "adm/adapt/view_criterion.h"
#include "view_common.h"

namespace {

using adm::bench::view_face;

constexpr double kViewPixels = 0.27;  // tau: about 20,000 faces at the path's start

adm::ViewCamera camera_at(int frame) {
  const double t = frame / 60.0;
  return adm::bench::camera_on(view_face().centre, 50 + 8 * std::sin(0.5 * t), 20 * std::sin(0.9 * t),
                               8 * std::sin(0.7 * t));
}

std::unique_ptr<adm::Criterion> view() {
  adm::ViewOptions o;
  o.pixels = kViewPixels;
  return adm::view_criterion(camera_at(0), o);
}

adm::AdaptOptions limits() {
  adm::AdaptOptions o;
  o.max_level = 10;
  o.max_faces = 400'000;
  return o;
}

void readapt_view(benchmark::State& state, bool moving_parameters) {
  adm::AdaptiveModel am(view_face().model, view_face().base, view(), limits());
  adm::bench::time_frames(state, am, [&](int frame) {
    adm::AdaptiveStats s = am.set_view(camera_at(frame));
    if (moving_parameters) {
      const adm::AdaptiveStats p = am.set_parameters(adm::bench::face_tracking_path(*view_face().model, frame / 60.0));
      s.adapt.splits += p.adapt.splits;
      s.adapt.welds += p.adapt.welds;
    }
    return s;
  });
}

void budget_readapt(benchmark::State& state, bool contour) {
  const adm::Model& m = *view_face().model;
  std::unique_ptr<adm::Criterion> criterion;
  if (contour) {
    adm::ContourOptions c;
    c.avg_error = 3e-4;
    criterion = adm::contour_criterion(c);
  } else {
    const double a = 15 * std::numbers::pi / 180;  // ReadaptFace/normals'
    criterion = adm::normals_criterion({a, a, 0.1});
  }
  adm::AdaptiveModel am(view_face().model, view_face().base, std::move(criterion), limits());
  am.set_budget(static_cast<std::size_t>(state.range(0)));
  adm::bench::time_readapt(state, am, [&](double t) { return adm::bench::face_muscle_path(m, t); });
}

void budget_view(benchmark::State& state) {
  adm::AdaptiveModel am(view_face().model, view_face().base, view(), limits());
  am.set_budget(static_cast<std::size_t>(state.range(0)));
  adm::bench::time_frames(state, am, [&](int frame) { return am.set_view(camera_at(frame)); });
}

}  // namespace

BENCHMARK_CAPTURE(readapt_view, camera, false)->Name("ReadaptView")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt_view, tracking, true)->Name("ReadaptViewTracking")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(budget_readapt, normals, false)->Name("Budget")->Arg(20000)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(budget_readapt, contour, true)->Name("BudgetContour")->Arg(20000)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK(budget_view)->Name("BudgetView")->Arg(20000)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
