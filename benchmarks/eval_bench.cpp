// Re-evaluating a linear (PCA-like) model over many points, against memory bandwidth:
//
//   EvalLinear/adm/k:K           SampledModel::eval, p = mean + sum_k q_k V_k, 1 thread
//   EvalLinear/adm_2threads/k:K  the same on 2 threads
//   EvalLinear/eigen/k:K         Eigen's column-major GEMV p = mean + B q, float32, B: 3N x K
//   StreamTriad/threads:T        a[i] = b[i] + s c[i] over doubles, arrays far beyond the caches
//
// N = 10^6 points (a 1000 x 1000 grid of (u,v)), K = 10 and 50 fields, float32 samples and
// float32 output for both. Items: points. Bytes moved per point are counted as the minimum
// traffic, the same for both: 12 (K + 1) read (the mean and K columns) + 12 written;
// the triad counts 24 bytes per element (STREAM's convention: no write-allocate, in neither).
// "triad_fraction" = the EvalLinear's bytes/s over the triad's bytes/s on as many threads,
// the triad being timed in the same run, one pass after every evaluation (not in the
// reported time), so that both see the same machine.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <random>

#include "adm/field/pca.h"
#include "adm/field/sampled_model.h"

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kSide = 1000;
constexpr std::size_t kPoints = std::size_t{kSide} * kSide;
constexpr std::size_t kTriadElements = std::size_t{1} << 24;  // 3 x 128 MiB

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Field k: a smooth polynomial with random coefficients (cheap to sample).
adm::FieldPtr field(std::size_t k) {
  std::mt19937 rng(static_cast<unsigned>(k) + 1);
  std::uniform_real_distribution<double> c(-1, 1);
  const Eigen::Matrix<double, 3, 4> a = Eigen::Matrix<double, 3, 4>::NullaryExpr([&] { return c(rng); });
  return adm::analytic_field([a](const adm::Vec2& uv) {
    return adm::Vec3(a.col(0) + a.col(1) * uv.x() + a.col(2) * uv.y() + a.col(3) * (uv.x() * uv.y()));
  });
}

adm::Vec2 uv_of(std::size_t i) {
  return {double(i % kSide) / (kSide - 1), double(i / kSide) / (kSide - 1)};
}

std::vector<double> q_of(std::size_t k) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(-3, 3);
  std::vector<double> q(k);
  for (double& x : q) x = u(rng);
  return q;
}

// The reference at point i, in double.
adm::Vec3 reference(std::size_t k, std::size_t i) {
  const std::vector<double> q = q_of(k);
  adm::Vec3 p = field(k)->eval(uv_of(i));  // field k is the mean
  for (std::size_t j = 0; j < k; ++j) p += q[j] * field(j)->eval(uv_of(i));
  return p;
}

bool close(const adm::Vec3& a, const adm::Vec3& b) { return (a - b).norm() <= 1e-4 * (1 + b.norm()); }

std::size_t bytes_per_point(std::size_t k) { return 12 * (k + 1) + 12; }

class Triad {
 public:
  Triad() : a_(kTriadElements), b_(kTriadElements), c_(kTriadElements) {
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < kTriadElements; ++i) {
      a_[i] = 0;
      b_[i] = double(i % 1000);
      c_[i] = 1;
    }
  }
  /// One pass on `threads` threads; returns its seconds.
  double pass(int threads) {
    const auto start = Clock::now();
    double* __restrict a = a_.data();
    const double* __restrict b = b_.data();
    const double* __restrict c = c_.data();
    const double s = scale_;
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t i = 0; i < kTriadElements; ++i) a[i] = b[i] + s * c[i];
    const double t = seconds_since(start);
    benchmark::DoNotOptimize(a_.data());
    benchmark::ClobberMemory();
    return t;
  }
  [[nodiscard]] bool check() const { return a_[12345] == b_[12345] + scale_ * c_[12345]; }
  static constexpr double kBytes = 24.0 * kTriadElements;

 private:
  std::vector<double> a_, b_, c_;
  double scale_ = 3;
};

Triad& triad() {
  static Triad t;
  return t;
}

// A model mean + sum_k q_k V_k through add_pca(), sampled at the N points (kept across runs).
adm::SampledModel& sampled(std::size_t k) {
  static std::map<std::size_t, std::unique_ptr<adm::SampledModel>> cache;
  auto& m = cache[k];
  if (!m) {
    adm::Model model;
    std::vector<adm::FieldPtr> components;
    for (std::size_t j = 0; j < k; ++j) components.push_back(field(j));
    adm::add_pca(model, field(k), components);
    std::vector<adm::Vec2> uv(kPoints);
    for (std::size_t i = 0; i < kPoints; ++i) uv[i] = uv_of(i);
    m = std::make_unique<adm::SampledModel>(model, uv);
  }
  return *m;
}

struct EigenInput {
  Eigen::MatrixXf B;  // 3N x k, row 3i + c: point i, coordinate c
  Eigen::VectorXf mean;
};

const EigenInput& eigen_input(std::size_t k) {
  static std::map<std::size_t, std::unique_ptr<EigenInput>> cache;
  auto& in = cache[k];
  if (!in) {
    in = std::make_unique<EigenInput>();
    const auto rows = static_cast<Eigen::Index>(3 * kPoints);
    in->B.resize(rows, static_cast<Eigen::Index>(k));
    in->mean.resize(rows);
    for (std::size_t j = 0; j <= k; ++j) {
      const adm::FieldPtr f = field(j);
      for (std::size_t i = 0; i < kPoints; ++i) {
        const adm::Vec3f v = f->eval(uv_of(i)).cast<float>();
        const auto r = static_cast<Eigen::Index>(3 * i);
        if (j < k) in->B.block<3, 1>(r, static_cast<Eigen::Index>(j)) = v;
        else in->mean.segment<3>(r) = v;
      }
    }
  }
  return *in;
}

void finish(benchmark::State& state, std::size_t k, double eval_seconds, double triad_seconds) {
  const double bytes = double(bytes_per_point(k)) * double(kPoints) * double(state.iterations());
  state.SetItemsProcessed(static_cast<std::int64_t>(kPoints) * state.iterations());
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
  state.counters["triad_fraction"] =
      (bytes / eval_seconds) / (Triad::kBytes * double(state.iterations()) / triad_seconds);
}

void eval_adm(benchmark::State& state, int threads) {
  const auto k = static_cast<std::size_t>(state.range(0));
  adm::SampledModel& sm = sampled(k);
  sm.set_threads(threads);
  const std::vector<double> q = q_of(k);
  std::vector<adm::Vec3f> out(kPoints);
  double eval_seconds = 0, triad_seconds = 0;
  for (auto _ : state) {
    const auto start = Clock::now();
    sm.eval(q, out);
    const double t = seconds_since(start);
    state.SetIterationTime(t);
    eval_seconds += t;
    benchmark::DoNotOptimize(out.data());
    triad_seconds += triad().pass(threads);
  }
  for (std::size_t i : {std::size_t{0}, kPoints / 3, kPoints - 1})
    if (!close(out[i].cast<double>(), reference(k, i)) || !triad().check()) {
      state.SkipWithError("EvalLinear/adm: wrong result");
      return;
    }
  finish(state, k, eval_seconds, triad_seconds);
}

void eval_adm_1(benchmark::State& state) { eval_adm(state, 1); }
void eval_adm_2(benchmark::State& state) { eval_adm(state, 2); }

void eval_eigen(benchmark::State& state) {
  const auto k = static_cast<std::size_t>(state.range(0));
  Eigen::setNbThreads(1);
  const EigenInput& in = eigen_input(k);
  const std::vector<double> qd = q_of(k);
  const Eigen::VectorXf q = Eigen::Map<const Eigen::VectorXd>(qd.data(), static_cast<Eigen::Index>(k)).cast<float>();
  Eigen::VectorXf p(in.mean.size());
  double eval_seconds = 0, triad_seconds = 0;
  for (auto _ : state) {
    const auto start = Clock::now();
    p.noalias() = in.mean + in.B * q;
    const double t = seconds_since(start);
    state.SetIterationTime(t);
    eval_seconds += t;
    benchmark::DoNotOptimize(p.data());
    triad_seconds += triad().pass(1);
  }
  for (std::size_t i : {std::size_t{0}, kPoints / 3, kPoints - 1})
    if (!close(p.segment<3>(static_cast<Eigen::Index>(3 * i)).cast<double>(), reference(k, i))) {
      state.SkipWithError("EvalLinear/eigen: wrong result");
      return;
    }
  finish(state, k, eval_seconds, triad_seconds);
}

void stream_triad(benchmark::State& state) {
  const auto threads = static_cast<int>(state.range(0));
  Triad& t = triad();
  for (auto _ : state) state.SetIterationTime(t.pass(threads));
  if (!t.check()) state.SkipWithError("StreamTriad: wrong result");
  state.SetBytesProcessed(static_cast<std::int64_t>(Triad::kBytes) * state.iterations());
}

BENCHMARK(eval_adm_1)->Name("EvalLinear/adm")->ArgName("k")->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(eval_adm_2)->Name("EvalLinear/adm_2threads")->ArgName("k")->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(eval_eigen)->Name("EvalLinear/eigen")->ArgName("k")->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(stream_triad)->Name("StreamTriad")->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseManualTime();

}  // namespace
