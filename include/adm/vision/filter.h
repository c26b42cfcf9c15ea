// Temporal filters for tracking (docs/vision.md, "Filters"): a parameter measured once per frame
// (a muscle, an angle, a coordinate of the translation) is smoothed over time by one of
//   - KalmanFilter: a constant-velocity Kalman filter whose measurement variance is the fit's
//     reported variance (FitResult's standard deviations squared), so a frame the landmarks
//     determine poorly moves the estimate little; the motion model is the discrete white-noise
//     acceleration model (the acceleration constant over each frame interval, N(0, s_a^2)):
//       x_{k+1} = F x_k + G a_k,  F = [1 dt; 0 1],  G = [dt^2 / 2; dt],  Q = s_a^2 G G^T.
//     With a constant dt and measurement variance r its gain tends to the alpha-beta filter's of
//     Kalata's tracking index lambda = s_a dt^2 / sqrt(r) (Bar-Shalom, Li & Kirubarajan 2001,
//     §6.5), and its updated position variance to alpha r.
//   - ImmFilter: a still model (constant position, a random walk) and a moving one (the
//     constant-velocity model above), combined by the interacting multiple model algorithm,
//     smoothing like the first at rest and following like the second in motion.
//   - OneEuroFilter: Casiez, Roussel & Vogel's 1-euro filter (CHI 2012), an exponential
//     smoother whose cut-off frequency rises with the signal's speed,
//       f_c = min_cutoff + beta |dx/dt|,  a = 1 / (1 + tau / dt),  tau = 1 / (2 pi f_c),
//     for inputs that come without a variance.
// Both take the time step of each sample (frames may be dropped). A sample may be missing
// (NaN): the Kalman filter then only predicts, the 1-euro filter holds its value.
#pragma once

#include <cstddef>

namespace adm::vision {

class KalmanFilter {
 public:
  /// acceleration: s_a, the motion model's acceleration standard deviation (units per s^2).
  /// \throws InvalidInput unless acceleration is finite and >= 0.
  explicit KalmanFilter(double acceleration);

  /// Predicts dt seconds ahead, then, where z is finite, updates with the measurement z of
  /// variance `variance`. The first measurement sets the position (variance `variance`), the
  /// second, dt > 0 later, the velocity by two-point differencing (Bar-Shalom §5.5.3): from
  /// then on it is the Kalman filter above. Before the second, a missing sample holds the
  /// position. Returns the filtered position.
  /// \throws InvalidInput for a non-finite or negative dt, or a finite z with a variance that
  ///   is not finite and > 0; then nothing changed.
  double update(double z, double variance, double dt);

  /// Whether a measurement has been taken (the position is defined).
  [[nodiscard]] bool initialised() const noexcept { return stage_ > 0; }
  [[nodiscard]] double position() const noexcept { return x_[0]; }
  [[nodiscard]] double velocity() const noexcept { return x_[1]; }
  /// The state's covariance, P = [[p00, p01], [p01, p11]].
  [[nodiscard]] double p00() const noexcept { return p_[0]; }
  [[nodiscard]] double p01() const noexcept { return p_[1]; }
  [[nodiscard]] double p11() const noexcept { return p_[2]; }
  /// The gain of the last update (position, velocity); 0 after a missing sample.
  [[nodiscard]] double gain_position() const noexcept { return k_[0]; }
  [[nodiscard]] double gain_velocity() const noexcept { return k_[1]; }
  /// Forgets the state (the next measurement initialises it again).
  void reset() noexcept;

 private:
  double acceleration_;
  int stage_ = 0;  // 0: empty, 1: a position, 2: position and velocity
  double x_[2] = {0, 0};
  double p_[3] = {0, 0, 0};
  double k_[2] = {0, 0};
};

/// A two-model interacting multiple model (IMM) filter (Blom & Bar-Shalom 1988; Bar-Shalom,
/// Li & Kirubarajan §11.6) with Markov switching between its models (`switching`: the
/// probability per second of leaving a model):
///   - still: constant position, x_{k+1} = x_k + w_k with w_k ~ N(0, s_d^2 dt) (a random walk of
///     `still` = s_d units per sqrt(s)), its velocity 0;
///   - moving: the constant-velocity model of KalmanFilter (acceleration s.d. `moving`).
/// Each step mixes the two estimates by the model probabilities, runs both filters, re-weighs
/// the models by how well each predicted the measurement (its Gaussian likelihood), and
/// returns their probability-weighted combination. On a still signal the still model
/// dominates and the output is smoothed as by its filter; a motion raises the moving model's
/// probability within a frame or two, so the lag stays that of the moving filter.
/// Why the still model has no velocity: a constant-velocity model with a small acceleration
/// estimates a velocity from the noise and extrapolates it, so at rest its output wanders like
/// a line fitted through the recent measurements (the position gain of a growing-memory line
/// fit is about 4 / n after n samples, an average's 1 / n): a still face's parameters drift.
class ImmFilter {
 public:
  /// still: the still model's random walk s_d (units per sqrt(s)); moving: the moving model's
  /// acceleration s.d. (units per s^2). \throws InvalidInput unless both are finite and >= 0
  /// and 0 < switching. The default switching rate, 0.1 per second, keeps the still model's
  /// smoothing on a still signal (tests/vision/filter_test.cpp) and switches within a few
  /// frames of a motion.
  ImmFilter(double still, double moving, double switching = 0.1);
  /// As KalmanFilter::update (the same initialisation and missing samples).
  double update(double z, double variance, double dt);
  [[nodiscard]] bool initialised() const noexcept { return stage_ > 0; }
  [[nodiscard]] double position() const noexcept { return x_[0]; }
  [[nodiscard]] double velocity() const noexcept { return x_[1]; }
  /// The combined covariance's position entry.
  [[nodiscard]] double p00() const noexcept { return p_[0]; }
  /// The moving model's probability.
  [[nodiscard]] double moving_probability() const noexcept { return mu_[1]; }
  void reset() noexcept;

 private:
  double q_[2], switching_;  // s_d^2 (still), s_a^2 (moving)
  int stage_ = 0;
  double mu_[2] = {0.5, 0.5};
  double xm_[2][2] = {}, pm_[2][3] = {};  // per model: state, covariance (p00, p01, p11)
  double x_[2] = {0, 0}, p_[3] = {0, 0, 0};  // the combination
};

class OneEuroFilter {
 public:
  /// min_cutoff (Hz, > 0), beta (>= 0, per unit of speed), derivative_cutoff (Hz, > 0): the
  /// paper's f_cmin, beta and d_cutoff. \throws InvalidInput otherwise.
  OneEuroFilter(double min_cutoff, double beta, double derivative_cutoff = 1.0);

  /// Filters the sample x taken dt seconds after the previous one (dt > 0 after the first);
  /// a NaN x holds the previous output. Returns the filtered value.
  /// \throws InvalidInput for a non-finite or non-positive dt after the first sample.
  double update(double x, double dt);

  [[nodiscard]] bool initialised() const noexcept { return initialised_; }
  [[nodiscard]] double value() const noexcept { return x_; }
  void reset() noexcept;

  /// The smoothing factor of an exponential filter with cut-off frequency `cutoff` (Hz) at time
  /// step dt: 1 / (1 + 1 / (2 pi cutoff dt)).
  [[nodiscard]] static double smoothing(double cutoff, double dt) noexcept;

 private:
  double min_cutoff_, beta_, derivative_cutoff_;
  bool initialised_ = false;
  double x_ = 0, dx_ = 0;
};

}  // namespace adm::vision
