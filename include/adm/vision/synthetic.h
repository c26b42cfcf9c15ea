// Synthetic ground truth for fitting (tests and benchmarks, docs/vision.md "Measured"): random
// pose, identity and expression, the model's landmark points (Model::eval, the double-precision
// reference, not the fitter's sampled evaluation) projected by a known camera, then Gaussian
// noise and, optionally, outliers.
#pragma once

#include <random>
#include <vector>

#include "adm/vision/fit.h"

namespace adm::vision {

struct SyntheticOptions {
  int width = 640, height = 480;           ///< the image; the camera has the default field of view
  double max_yaw = 45, max_pitch = 25, max_roll = 15;  ///< degrees, uniform in [-max, max]
  double min_iod = 60, max_iod = 200;      ///< inter-ocular distance in pixels, uniform
  double identity_sd = 2;                  ///< identity coefficients uniform in [-sd, sd]
  bool random_expression = true;           ///< expression uniform over its ranges (else defaults)
  double expression_min = 0, expression_max = 1;  ///< the part of each range drawn, as fractions
  double noise = 0;                        ///< Gaussian noise per coordinate, pixels
  double outlier_fraction = 0;             ///< landmarks displaced by outlier_min .. outlier_max px
  double outlier_min = 10, outlier_max = 50;
  bool depth = false;                      ///< also give MediaPipe-style relative depth
};

struct SyntheticCase {
  Camera camera;
  Pose pose;
  std::vector<double> q;
  std::vector<Vec3> points;  ///< the noise-free model points in camera coordinates
  Landmarks landmarks;       ///< what a detector would report
  std::vector<bool> outlier;
};

/// A random case. The face's centre projects within the middle half of the image.
[[nodiscard]] SyntheticCase synthesize(const LandmarkModel& model, const SyntheticOptions& options, std::mt19937_64& rng);

/// The noisy landmarks of a known case (another noise draw of the same truth).
[[nodiscard]] Landmarks observe(const SyntheticCase& truth, const SyntheticOptions& options, std::mt19937_64& rng);

}  // namespace adm::vision
