// The parameter paths the face's re-adaptation benchmarks share (face_bench.cpp,
// view_bench.cpp), t in seconds of path time.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "adm/field/model.h"

namespace adm::bench {

/// ReadaptFace's: the jaw, both smiles together and each brow on their own smooth cycles.
inline std::vector<double> face_muscle_path(const Model& m, double t) {
  std::vector<double> q = m.defaults();
  q[m.parameter("jaw_open")] = 0.35 - 0.35 * std::cos(1.7 * t);
  q[m.parameter("smile_left")] = q[m.parameter("smile_right")] = 0.5 - 0.5 * std::cos(1.1 * t);
  q[m.parameter("brow_raise_left")] = 0.5 - 0.5 * std::cos(2.3 * t);
  q[m.parameter("brow_raise_right")] = 0.5 - 0.5 * std::cos(1.9 * t);
  return q;
}

/// ReadaptFaceTracking's, a tracker's fits: each parameter around 0.3 of its range, by +-0.1,
/// at its own frequency and phase.
inline std::vector<double> face_tracking_path(const Model& m, double t) {
  std::vector<double> q = m.defaults();
  for (std::size_t k = 0; k < q.size(); ++k) {
    const Parameter& p = m.parameters()[k];
    const double x = 0.3 + 0.1 * std::sin((1.3 + 0.37 * double(k)) * t + double(k));
    q[k] = p.min + x * (p.max - p.min);
  }
  return q;
}

}  // namespace adm::bench
