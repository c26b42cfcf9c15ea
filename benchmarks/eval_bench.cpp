// adm's side of the linear re-evaluation (eval_workload.h; Eigen's in baselines/eigen_eval.cpp):
//
//   EvalLinear/adm/k:K           SampledModel::eval of mean + sum_k q_k V_k, one thread
//   EvalLinear/adm_2threads/k:K  the same on two threads
//   StreamTriad/threads:T        a[i] = b[i] + s c[i] over doubles, far beyond the caches
//
// The model is built through the library's API (add_pca on the workload's fields) and
// sampled once at the N points; items are points.
#include <chrono>
#include <map>
#include <memory>
#include <random>

#include "adm/field/pca.h"
#include "adm/field/sampled_model.h"
#include "eval_workload.h"

namespace adm::bench {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kSide = 1000;
static_assert(std::size_t{kSide} * kSide == kEvalPoints);
constexpr std::size_t kTriadElements = std::size_t{1} << 24;
constexpr double kTriadBytes = 24.0 * kTriadElements;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::size_t bytes_per_point(std::size_t k) { return 12 * (k + 1) + 12; }

class Triad {
 public:
  Triad() : a_(kTriadElements), b_(kTriadElements), c_(kTriadElements) {
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < kTriadElements; ++i) {  // first touch by the threads that use it
      a_[i] = 0;
      b_[i] = double(i % 1000);
      c_[i] = 1;
    }
  }
  double pass(int threads) {
    double* __restrict a = a_.data();
    const double* __restrict b = b_.data();
    const double* __restrict c = c_.data();
    const auto start = Clock::now();
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t i = 0; i < kTriadElements; ++i) a[i] = b[i] + kScale * c[i];
    const double t = seconds_since(start);
    benchmark::DoNotOptimize(a);
    benchmark::ClobberMemory();
    return t;
  }
  [[nodiscard]] bool ok() const { return a_[12345] == b_[12345] + kScale * c_[12345]; }

 private:
  static constexpr double kScale = 3;
  std::vector<double> a_, b_, c_;
};

Triad& triad() {
  static Triad t;
  return t;
}

// The model mean + sum_k q_k V_k, sampled at the N points (kept across runs).
SampledModel& sampled(std::size_t k) {
  static std::map<std::size_t, std::unique_ptr<SampledModel>> cache;
  auto& m = cache[k];
  if (!m) {
    Model model;
    std::vector<FieldPtr> components;
    for (std::size_t j = 0; j < k; ++j) components.push_back(eval_field(j));
    add_pca(model, eval_field(k), components);
    std::vector<Vec2> uv(kEvalPoints);
    for (std::size_t i = 0; i < kEvalPoints; ++i) uv[i] = eval_uv(i);
    m = std::make_unique<SampledModel>(model, uv);
  }
  return *m;
}

void eval_adm(benchmark::State& state, int threads) {
  const auto k = static_cast<std::size_t>(state.range(0));
  SampledModel& sm = sampled(k);
  sm.set_threads(threads);
  const std::vector<double> q = eval_q(k);
  std::vector<Vec3f> out(kEvalPoints);
  double eval_seconds = 0, triad_seconds = 0;
  for (auto _ : state) {
    const auto start = Clock::now();
    sm.eval(q, out);
    const double t = seconds_since(start);
    state.SetIterationTime(t);
    eval_seconds += t;
    benchmark::DoNotOptimize(out.data());
    triad_seconds += triad_pass(threads);
  }
  for (std::size_t i : {std::size_t{0}, kEvalPoints / 3, kEvalPoints - 1})
    if (!matches_reference(k, i, out[i])) {
      state.SkipWithError("EvalLinear/adm: wrong result");
      return;
    }
  report_eval(state, k, eval_seconds, triad_seconds);
}

void eval_adm_1(benchmark::State& state) { eval_adm(state, 1); }
void eval_adm_2(benchmark::State& state) { eval_adm(state, 2); }

void stream_triad(benchmark::State& state) {
  const auto threads = static_cast<int>(state.range(0));
  for (auto _ : state) state.SetIterationTime(triad_pass(threads));
  if (!triad_ok()) state.SkipWithError("StreamTriad: wrong result");
  state.SetBytesProcessed(static_cast<std::int64_t>(kTriadBytes) * state.iterations());
}

BENCHMARK(eval_adm_1)->Name("EvalLinear/adm")->ArgName("k")->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(eval_adm_2)->Name("EvalLinear/adm_2threads")->ArgName("k")->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(stream_triad)->Name("StreamTriad")->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseManualTime();

}  // namespace

FieldPtr eval_field(std::size_t j) {
  std::mt19937 rng(static_cast<unsigned>(j) + 1);
  std::uniform_real_distribution<double> c(-1, 1);
  Eigen::Matrix<double, 3, 4> a;
  for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = c(rng);
  return analytic_field([a](const Vec2& uv) {
    return Vec3(a.col(0) + a.col(1) * uv.x() + a.col(2) * uv.y() + a.col(3) * (uv.x() * uv.y()));
  });
}

Vec2 eval_uv(std::size_t i) { return {double(i % kSide) / (kSide - 1), double(i / kSide) / (kSide - 1)}; }

std::vector<double> eval_q(std::size_t k) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(-3, 3);
  std::vector<double> q(k);
  for (double& x : q) x = u(rng);
  return q;
}

bool matches_reference(std::size_t k, std::size_t i, const Vec3f& p) {
  const std::vector<double> q = eval_q(k);
  Vec3 r = eval_field(k)->eval(eval_uv(i));
  double magnitude = r.norm();
  for (std::size_t j = 0; j < k; ++j) {
    const Vec3 v = eval_field(j)->eval(eval_uv(i));
    r += q[j] * v;
    magnitude += std::abs(q[j]) * v.norm();
  }
  return (p.cast<double>() - r).norm() <= 1e-5 * magnitude;
}

double triad_pass(int threads) { return triad().pass(threads); }

bool triad_ok() { return triad().ok(); }

void report_eval(benchmark::State& state, std::size_t k, double eval_seconds, double triad_seconds) {
  const double bytes = double(bytes_per_point(k)) * double(kEvalPoints) * double(state.iterations());
  state.SetItemsProcessed(static_cast<std::int64_t>(kEvalPoints) * state.iterations());
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
  state.counters["triad_fraction"] = (bytes / eval_seconds) / (kTriadBytes * double(state.iterations()) / triad_seconds);
}

}  // namespace adm::bench
