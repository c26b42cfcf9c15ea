// The linear re-evaluation workload shared by adm (eval_bench.cpp) and the Eigen baseline
// (baselines/eigen_eval.cpp):
//
//   p = mean + sum_k q_k V_k over N = 10^6 points, the (u,v) of a 1000 x 1000 grid, for
//   K = 10 and 50 fields, float32 samples and float32 output, q fixed (uniform in [-3, 3]).
//
// Bytes moved per point are counted as the minimum traffic, the same for both: 12 (K + 1)
// read (the mean and K columns) + 12 written. The triad a[i] = b[i] + s c[i] over doubles
// (3 x 128 MiB) counts 24 bytes per element (STREAM's convention; neither counts
// write-allocate). Every evaluation is followed by one triad pass on as many threads, timed
// apart: "triad_fraction" is the evaluation's bytes/s over the triad's in the same run, and
// each evaluation starts with caches the triad has flushed, as in an application that does
// other work between evaluations.
//
// Everything here is defined in eval_bench.cpp (compiled like the library), so the baseline's
// own flags do not leak into shared code.
#pragma once

#include <benchmark/benchmark.h>

#include <cstddef>
#include <vector>

#include "adm/field/vector_field.h"

namespace adm::bench {

constexpr std::size_t kEvalPoints = 1000 * 1000;

/// Field j of the workload (a smooth polynomial); the mean is field K.
FieldPtr eval_field(std::size_t j);
/// The (u,v) of point i.
Vec2 eval_uv(std::size_t i);
/// The K parameter values.
std::vector<double> eval_q(std::size_t k);
/// True if p is within float tolerance of the double-precision value at point i.
bool matches_reference(std::size_t k, std::size_t i, const Vec3f& p);
/// The seconds of one triad pass on `threads` threads, and whether its result is right.
double triad_pass(int threads);
bool triad_ok();
/// Items, bytes and triad_fraction of a finished EvalLinear run.
void report_eval(benchmark::State& state, std::size_t k, double eval_seconds, double triad_seconds);

}  // namespace adm::bench
