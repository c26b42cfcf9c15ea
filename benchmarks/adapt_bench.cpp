// Adaptive deformable surfaces (adm::adapt), the paper's strategies at its scale and live
// re-adaptation:
//
//   AdaptPaperScale/{uniform,normals,contour}  from a 392-face RBMT base (the 14 x 14 grid) of
//       an analytic stand-in surface with face-like detail (a dome with a nose, brow ridges,
//       eye sockets and lips), one adapt() from the base, timed; faces and field evaluations
//       reported. Targets: each <= 1 ms; contour <= 2x normals (the paper: 2.5 s vs 0.7 s).
//   Readapt/{normals,contour}  the same surface adapted to about 20,000 faces, then q moving
//       along a smooth path, one set_parameters() per frame (re-evaluation, invalidation,
//       simplification, refinement), timed per frame; splits and welds per frame reported.
//       Targets: median frame <= 2 ms (normals), <= 16 ms (contour).
//   Readapt/contour-refresh-all  Readapt/contour without the support-aware refresh
//       (skip_unchanged = false): the A/B of its bookkeeping (these fields have no support box).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>

#include "adm/adapt/criteria.h"
#include "adm/mesh/build.h"
#include "adapt_common.h"
#include "grid.h"

namespace {

double gauss(const adm::Vec2& uv, double cu, double cv, double su, double sv) {
  const double du = (uv.x() - cu) / su, dv = (uv.y() - cv) / sv;
  return std::exp(-0.5 * (du * du + dv * dv));
}

/// The stand-in face: rest shape plus two expression fields, "smile" (lip corners up and
/// back) and "jaw" (chin down), as AddVector nodes [GVV eq. 4].
std::shared_ptr<const adm::Model> face_model() {
  auto m = std::make_shared<adm::Model>();
  const std::size_t smile = m->add_parameter({"smile", 0, -1, 1, "lip corners up and back"});
  const std::size_t jaw = m->add_parameter({"jaw", 0, 0, 1, "chin down"});
  const auto rest = m->add_constant(adm::analytic_field([](const adm::Vec2& uv) {
    const double x = (uv.x() - 0.5) / 0.5, y = (uv.y() - 0.5) / 0.6;
    const double dome = 0.35 * std::exp(-0.9 * (x * x + y * y));
    const double nose = 0.10 * gauss(uv, 0.5, 0.5, 0.06, 0.12);
    const double brows = 0.03 * (gauss(uv, 0.33, 0.72, 0.1, 0.04) + gauss(uv, 0.67, 0.72, 0.1, 0.04));
    const double eyes = -0.04 * (gauss(uv, 0.33, 0.63, 0.07, 0.05) + gauss(uv, 0.67, 0.63, 0.07, 0.05));
    const double lips = 0.025 * gauss(uv, 0.5, 0.27, 0.1, 0.035);
    return adm::Vec3(uv.x(), uv.y(), dome + nose + brows + eyes + lips);
  }));
  const auto s = m->add_vector(rest, smile, adm::analytic_field([](const adm::Vec2& uv) {
    const double w = gauss(uv, 0.36, 0.28, 0.07, 0.05) + gauss(uv, 0.64, 0.28, 0.07, 0.05);
    return adm::Vec3(0, 0.04 * w, -0.03 * w);
  }));
  m->add_vector(s, jaw, adm::analytic_field([](const adm::Vec2& uv) {
    const double t = std::clamp((0.35 - uv.y()) / 0.35, 0.0, 1.0);
    const double w = t * t * (3 - 2 * t) * gauss(uv, 0.5, 0.1, 0.25, 1);  // smooth, 0 above the mouth
    return adm::Vec3(0, -0.08 * w, -0.02 * w);
  }));
  return m;
}

/// The 14 x 14-cell grid with (u,v), listed from the cell diagonals: a 392-face RBMT base.
adm::Mesh paper_base() {
  const adm::bench::Grid g = adm::bench::make_grid(14);
  std::vector<adm::Vec3> p;
  for (const auto& q : g.points) p.emplace_back(q[0], q[1], 0);
  adm::Mesh m = adm::build_mesh(p, g.triangles);
  auto uv = m.add_attribute<adm::Vertex, adm::Vec2>("v:uv");
  for (adm::Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
  for (adm::Face f : m.faces())
    for (adm::Halfedge h : m.halfedges(f))
      if (const adm::Vec2 d = uv[m.to_vertex(h)] - uv[m.from_vertex(h)]; d.x() != 0 && d.y() != 0) {
        m.set_halfedge(f, h);  // the cell's diagonal is the block's subdivision edge
        break;
      }
  return m;
}

/// kContourRefreshAll: the contour criterion without the support-aware refresh
/// (ContourOptions::skip_unchanged = false), for the A/B of its bookkeeping on a model whose
/// analytic fields have no known support (every triangle is re-evaluated either way).
enum Strategy { kUniform, kNormals, kContour, kContourRefreshAll };

std::unique_ptr<adm::Criterion> criterion(Strategy s, bool readapt) {
  switch (s) {
    case kUniform: return adm::uniform_criterion(4);  // 392 -> 6,272 faces
    case kNormals: return adm::normals_criterion({readapt ? 0.052 : 0.12, readapt ? 0.052 : 0.12, 0.1});
    case kContour:
    case kContourRefreshAll: {
      adm::ContourOptions o;
      o.avg_error = readapt ? 3.4e-5 : 6e-4;
      o.skip_unchanged = s == kContour;
      return adm::contour_criterion(o);
    }
  }
  return nullptr;
}

void paper_scale(benchmark::State& state, Strategy strategy) {
  adm::bench::time_adapt(state, [&] {
    return std::make_unique<adm::AdaptiveModel>(face_model(), paper_base(), criterion(strategy, false));
  });
}

void readapt(benchmark::State& state, Strategy strategy) {
  adm::AdaptOptions limits;
  limits.max_faces = 200'000;
  adm::AdaptiveModel am(face_model(), paper_base(), criterion(strategy, true), limits);
  // A smooth path through both parameters.
  adm::bench::time_readapt(state, am, [](double t) {
    return std::vector<double>{0.8 * std::sin(2.1 * t), 0.5 - 0.5 * std::cos(1.3 * t)};
  });
}

BENCHMARK_CAPTURE(paper_scale, uniform, kUniform)->Name("AdaptPaperScale/uniform")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale, normals, kNormals)->Name("AdaptPaperScale/normals")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(paper_scale, contour, kContour)->Name("AdaptPaperScale/contour")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(readapt, normals, kNormals)->Name("Readapt/normals")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt, contour, kContour)->Name("Readapt/contour")->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(120);
BENCHMARK_CAPTURE(readapt, contour_refresh_all, kContourRefreshAll)
    ->Name("Readapt/contour-refresh-all")
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(120);

}  // namespace
