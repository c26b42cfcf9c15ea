#include "adm/vision/filter.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "adm/core/check.h"

namespace adm::vision {

namespace {

// The start both filters share, while stage < 2 (\pre z is finite, variance > 0): the first
// measurement is the position (velocity 0, unknown: its variance is not tracked until the
// second); a second one at the same instant is averaged in by the variances; the first at a
// later time gives the velocity by two-point differencing, with its exact covariance, and
// stage 2. k: the gains on z of position and velocity, for KalmanFilter::gain().
void start_step(int& stage, double x[2], double p[3], double k[2], double z, double variance, double dt) {
  if (stage == 0) {
    x[0] = z;
    x[1] = 0;
    p[0] = variance;
    p[1] = p[2] = 0;
    k[0] = 1;
    stage = 1;
  } else if (dt == 0) {  // a second measurement of the same instant: their weighted mean
    const double w = p[0] / (p[0] + variance);
    x[0] += w * (z - x[0]);
    p[0] = w * variance;
    k[0] = w;
  } else {  // two-point differencing: position z, velocity (z - z0) / dt
    const double r0 = p[0];
    x[1] = (z - x[0]) / dt;
    x[0] = z;
    p[0] = variance;
    p[1] = variance / dt;
    p[2] = (variance + r0) / (dt * dt);
    k[0] = 1;
    k[1] = 1 / dt;
    stage = 2;
  }
}

}  // namespace

KalmanFilter::KalmanFilter(double acceleration) : acceleration_(acceleration) {
  ADM_CHECK(std::isfinite(acceleration) && acceleration >= 0, "Kalman filter: the acceleration s.d. ", acceleration,
            " is not finite and >= 0");
}

void KalmanFilter::reset() noexcept {
  stage_ = 0;
  x_[0] = x_[1] = 0;
  p_[0] = p_[1] = p_[2] = 0;
  k_[0] = k_[1] = 0;
}

double KalmanFilter::update(double z, double variance, double dt) {
  ADM_CHECK(std::isfinite(dt) && dt >= 0, "Kalman filter: the time step ", dt, " is not finite and >= 0");
  const bool measured = std::isfinite(z);
  ADM_CHECK(!measured || (std::isfinite(variance) && variance > 0), "Kalman filter: the measurement variance ",
            variance, " is not finite and > 0");
  k_[0] = k_[1] = 0;
  if (stage_ < 2) {
    if (measured) start_step(stage_, x_, p_, k_, z, variance, dt);
    return x_[0];
  }
  // Predict: x = F x, P = F P F^T + Q.
  const double dt2 = dt * dt, q = acceleration_ * acceleration_;
  x_[0] += dt * x_[1];
  const double a = p_[0], b = p_[1], c = p_[2];
  p_[0] = a + 2 * dt * b + dt2 * c + q * dt2 * dt2 / 4;
  p_[1] = b + dt * c + q * dt2 * dt / 2;
  p_[2] = c + q * dt2;
  if (!measured) return x_[0];
  // Update with H = [1 0].
  const double s = p_[0] + variance;
  k_[0] = p_[0] / s;
  k_[1] = p_[1] / s;
  const double innovation = z - x_[0];
  x_[0] += k_[0] * innovation;
  x_[1] += k_[1] * innovation;
  // P = (I - K H) P, written so it stays symmetric: p00 (1 - k0), p01 (1 - k0), p11 - k1 p01.
  const double p01 = p_[1];
  p_[2] -= k_[1] * p01;
  p_[1] = p01 * (1 - k_[0]);
  p_[0] *= 1 - k_[0];
  return x_[0];
}

ImmFilter::ImmFilter(double still, double moving, double switching) : q_{still * still, moving * moving},
                                                                       switching_(switching) {
  ADM_CHECK(std::isfinite(still) && still >= 0, "IMM filter: the still model's random walk ", still,
            " is not finite and >= 0");
  ADM_CHECK(std::isfinite(moving) && moving >= 0, "IMM filter: the moving model's acceleration ", moving,
            " is not finite and >= 0");
  ADM_CHECK(std::isfinite(switching) && switching > 0, "IMM filter: the switching rate ", switching,
            " is not finite and > 0");
}

void ImmFilter::reset() noexcept {
  stage_ = 0;
  mu_[0] = mu_[1] = 0.5;
  for (int j = 0; j < 2; ++j) {
    xm_[j][0] = xm_[j][1] = 0;
    pm_[j][0] = pm_[j][1] = pm_[j][2] = 0;
  }
  x_[0] = x_[1] = 0;
  p_[0] = p_[1] = p_[2] = 0;
}

double ImmFilter::update(double z, double variance, double dt) {
  ADM_CHECK(std::isfinite(dt) && dt >= 0, "IMM filter: the time step ", dt, " is not finite and >= 0");
  const bool measured = std::isfinite(z);
  ADM_CHECK(!measured || (std::isfinite(variance) && variance > 0), "IMM filter: the measurement variance ",
            variance, " is not finite and > 0");
  if (stage_ < 2) {
    // The start as KalmanFilter's; both models alike from then on.
    if (!measured) return x_[0];
    double gains[2] = {0, 0};
    start_step(stage_, x_, p_, gains, z, variance, dt);
    if (stage_ == 2)
      for (int j = 0; j < 2; ++j) {
        std::copy(x_, x_ + 2, xm_[j]);
        std::copy(p_, p_ + 3, pm_[j]);
      }
    return x_[0];
  }
  // Mixing: c_j = sum_i pi_ij mu_i, mu_{i|j} = pi_ij mu_i / c_j, with pi_ij the probability of
  // going from model i to j in dt (leaving at rate `switching`).
  const double leave = dt > 0 ? 1 - std::exp(-switching_ * dt) : 0.0;
  const double pi[2][2] = {{1 - leave, leave}, {leave, 1 - leave}};
  double c[2], x0[2][2], p0[2][3];
  for (int j = 0; j < 2; ++j) {
    c[j] = pi[0][j] * mu_[0] + pi[1][j] * mu_[1];
    double w[2];
    for (int i = 0; i < 2; ++i) w[i] = c[j] > 0 ? pi[i][j] * mu_[i] / c[j] : 0.5;
    for (int a = 0; a < 2; ++a) x0[j][a] = w[0] * xm_[0][a] + w[1] * xm_[1][a];
    for (int a = 0; a < 3; ++a) p0[j][a] = 0;
    for (int i = 0; i < 2; ++i) {
      const double d0 = xm_[i][0] - x0[j][0], d1 = xm_[i][1] - x0[j][1];
      p0[j][0] += w[i] * (pm_[i][0] + d0 * d0);
      p0[j][1] += w[i] * (pm_[i][1] + d0 * d1);
      p0[j][2] += w[i] * (pm_[i][2] + d1 * d1);
    }
  }
  // Each model's prediction and update; its likelihood of the innovation.
  double like[2] = {1, 1};
  const double dt2 = dt * dt;
  for (int j = 0; j < 2; ++j) {
    double* x = xm_[j];
    double* p = pm_[j];
    const double a = p0[j][0], b = p0[j][1], cc = p0[j][2], q = q_[j];
    if (j == 0) {  // still: the position held, a random walk's variance q dt added; no velocity
      x[0] = x0[j][0];
      x[1] = 0;
      p[0] = a + q * dt;
      p[1] = p[2] = 0;
    } else {  // moving: constant velocity, F = [1 dt; 0 1], Q = q G G^T
      x[0] = x0[j][0] + dt * x0[j][1];
      x[1] = x0[j][1];
      p[0] = a + 2 * dt * b + dt2 * cc + q * dt2 * dt2 / 4;
      p[1] = b + dt * cc + q * dt2 * dt / 2;
      p[2] = cc + q * dt2;
    }
    if (!measured) continue;
    const double s = p[0] + variance, nu = z - x[0];
    like[j] = std::exp(-0.5 * nu * nu / s) / std::sqrt(2 * std::numbers::pi * s);
    const double k0 = p[0] / s, k1 = p[1] / s;
    x[0] += k0 * nu;
    x[1] += k1 * nu;
    const double p01 = p[1];
    p[2] -= k1 * p01;
    p[1] = p01 * (1 - k0);
    p[0] *= 1 - k0;
  }
  // The models' probabilities (unchanged by a missing sample but for the switching), where
  // both likelihoods underflow (a far outlier) the mixing's alone.
  double total = like[0] * c[0] + like[1] * c[1];
  if (!(total > 0)) {
    like[0] = like[1] = 1;
    total = c[0] + c[1];
  }
  for (int j = 0; j < 2; ++j) mu_[j] = like[j] * c[j] / total;
  // The combination.
  x_[0] = mu_[0] * xm_[0][0] + mu_[1] * xm_[1][0];
  x_[1] = mu_[0] * xm_[0][1] + mu_[1] * xm_[1][1];
  p_[0] = p_[1] = p_[2] = 0;
  for (int j = 0; j < 2; ++j) {
    const double d0 = xm_[j][0] - x_[0], d1 = xm_[j][1] - x_[1];
    p_[0] += mu_[j] * (pm_[j][0] + d0 * d0);
    p_[1] += mu_[j] * (pm_[j][1] + d0 * d1);
    p_[2] += mu_[j] * (pm_[j][2] + d1 * d1);
  }
  return x_[0];
}

OneEuroFilter::OneEuroFilter(double min_cutoff, double beta, double derivative_cutoff)
    : min_cutoff_(min_cutoff), beta_(beta), derivative_cutoff_(derivative_cutoff) {
  ADM_CHECK(std::isfinite(min_cutoff) && min_cutoff > 0, "1-euro filter: min_cutoff ", min_cutoff,
            " Hz is not finite and > 0");
  ADM_CHECK(std::isfinite(beta) && beta >= 0, "1-euro filter: beta ", beta, " is not finite and >= 0");
  ADM_CHECK(std::isfinite(derivative_cutoff) && derivative_cutoff > 0, "1-euro filter: derivative_cutoff ",
            derivative_cutoff, " Hz is not finite and > 0");
}

double OneEuroFilter::smoothing(double cutoff, double dt) noexcept {
  const double tau = 1 / (2 * std::numbers::pi * cutoff);
  return 1 / (1 + tau / dt);
}

void OneEuroFilter::reset() noexcept {
  initialised_ = false;
  x_ = dx_ = 0;
}

double OneEuroFilter::update(double x, double dt) {
  if (!initialised_) {
    if (std::isfinite(x)) {
      x_ = x;
      dx_ = 0;
      initialised_ = true;
    }
    return x_;
  }
  ADM_CHECK(std::isfinite(dt) && dt > 0, "1-euro filter: the time step ", dt, " is not finite and > 0");
  if (!std::isfinite(x)) return x_;
  // The speed, from the previous output, smoothed at the derivative cut-off; then the value,
  // smoothed at a cut-off that rises with the speed.
  const double dx = (x - x_) / dt;
  dx_ += smoothing(derivative_cutoff_, dt) * (dx - dx_);
  const double cutoff = min_cutoff_ + beta_ * std::abs(dx_);
  x_ += smoothing(cutoff, dt) * (x - x_);
  return x_;
}

}  // namespace adm::vision
