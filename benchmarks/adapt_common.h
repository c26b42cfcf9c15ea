// The timing loops shared by the adaptive-surface benchmarks (adapt_bench.cpp, face_bench.cpp):
// one adapt() from the base, and one set_parameters() per frame along a path.
#pragma once

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <functional>
#include <memory>
#include <vector>

#include "adm/adapt/deformable_surface.h"

namespace adm::bench {

/// CPU seconds of the calling thread: on a shared machine, what the timed work cost this
/// thread whatever the other processes did (wall time is the target; this is the check).
inline double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

/// Times one adapt() of a fresh model per iteration (construction, which samples the base, is
/// not timed). Counters: faces, field and rank evaluations, thread CPU time.
inline void time_adapt(benchmark::State& state, const std::function<std::unique_ptr<AdaptiveModel>()>& make) {
  double faces = 0, evaluations = 0, cpu = 0, iterations = 0, ranks = 0;
  for (auto _ : state) {
    const std::unique_ptr<AdaptiveModel> am = make();
    const double c0 = thread_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    const AdaptiveStats s = am->adapt();
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    cpu += thread_cpu_seconds() - c0;
    ++iterations;
    faces = double(am->mesh().n_faces());
    evaluations = double(s.field_evaluations);
    ranks = double(s.adapt.rank_evaluations);
  }
  state.counters["faces"] = faces;
  state.counters["field_evaluations"] = evaluations;
  state.counters["rank_evaluations"] = ranks;
  state.counters["thread_cpu_us"] = 1e6 * cpu / std::max(iterations, 1.0);
}

/// Adapts `am` once, then times one step(frame) per iteration (a re-adaptation: new
/// parameters, a new camera, ...). Counters: median frame (wall and thread CPU), splits and
/// welds per frame, faces (mean over the frames, and at the start).
inline void time_frames(benchmark::State& state, AdaptiveModel& am, const std::function<AdaptiveStats(int)>& step) {
  am.adapt();
  const double start_faces = double(am.mesh().n_faces());
  std::vector<double> frame_seconds, frame_cpu;
  double splits = 0, welds = 0, faces = 0;
  int frame = 0;
  for (auto _ : state) {
    const double c0 = thread_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    const AdaptiveStats s = step(frame++);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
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

/// time_frames with one set_parameters(q(t)) per frame, t advancing 1/60 s a frame.
inline void time_readapt(benchmark::State& state, AdaptiveModel& am,
                         const std::function<std::vector<double>(double)>& q_at) {
  time_frames(state, am, [&](int frame) { return am.set_parameters(q_at(frame / 60.0)); });
}

}  // namespace adm::bench
