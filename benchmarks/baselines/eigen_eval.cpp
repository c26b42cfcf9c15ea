// Eigen's side of the linear re-evaluation (eval_workload.h):
//
//   EvalLinear/eigen/k:K   p = mean + B q, Eigen's column-major GEMV in float32, B: 3N x K
//                          (row 3i + c: point i, coordinate c), one thread
//
// This file is compiled for the machine (-march=native), Eigen's best case here: with the
// default x86-64 flags (SSE2) its k = 50 GEMV runs about 2.5x slower.
#include <Eigen/Core>
#include <chrono>
#include <map>
#include <memory>

#include "eval_workload.h"

namespace {

using Clock = std::chrono::steady_clock;
using adm::bench::kEvalPoints;

struct Input {
  Eigen::MatrixXf B;
  Eigen::VectorXf mean;
};

const Input& input(std::size_t k) {
  static std::map<std::size_t, std::unique_ptr<Input>> cache;
  auto& in = cache[k];
  if (!in) {
    in = std::make_unique<Input>();
    const auto rows = static_cast<Eigen::Index>(3 * kEvalPoints);
    in->B.resize(rows, static_cast<Eigen::Index>(k));
    in->mean.resize(rows);
    for (std::size_t j = 0; j <= k; ++j) {
      const adm::FieldPtr f = adm::bench::eval_field(j);
      for (std::size_t i = 0; i < kEvalPoints; ++i) {
        const adm::Vec3 v = f->eval(adm::bench::eval_uv(i));
        for (Eigen::Index c = 0; c < 3; ++c) {
          const float x = static_cast<float>(v[c]);
          if (j < k) in->B(static_cast<Eigen::Index>(3 * i) + c, static_cast<Eigen::Index>(j)) = x;
          else in->mean[static_cast<Eigen::Index>(3 * i) + c] = x;
        }
      }
    }
  }
  return *in;
}

void eval_eigen(benchmark::State& state) {
  const auto k = static_cast<std::size_t>(state.range(0));
  Eigen::setNbThreads(1);
  const Input& in = input(k);
  const std::vector<double> qd = adm::bench::eval_q(k);
  Eigen::VectorXf q(static_cast<Eigen::Index>(k));
  for (std::size_t j = 0; j < k; ++j) q[static_cast<Eigen::Index>(j)] = static_cast<float>(qd[j]);
  Eigen::VectorXf p(in.mean.size());
  double eval_seconds = 0, triad_seconds = 0;
  for (auto _ : state) {
    const auto start = Clock::now();
    p.noalias() = in.mean + in.B * q;
    const double t = std::chrono::duration<double>(Clock::now() - start).count();
    state.SetIterationTime(t);
    eval_seconds += t;
    benchmark::DoNotOptimize(p.data());
    triad_seconds += adm::bench::triad_pass(1);
  }
  for (std::size_t i : {std::size_t{0}, kEvalPoints / 3, kEvalPoints - 1}) {
    const auto r = static_cast<Eigen::Index>(3 * i);
    if (!adm::bench::matches_reference(k, i, adm::Vec3f(p[r], p[r + 1], p[r + 2]))) {
      state.SkipWithError("EvalLinear/eigen: wrong result");
      return;
    }
  }
  adm::bench::report_eval(state, k, eval_seconds, triad_seconds);
}

BENCHMARK(eval_eigen)->Name("EvalLinear/eigen")->ArgName("k")->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime();

}  // namespace
