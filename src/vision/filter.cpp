#include "adm/vision/filter.h"

#include <cmath>
#include <numbers>

#include "adm/core/check.h"

namespace adm::vision {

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
  if (stage_ == 0) {
    if (measured) {
      x_[0] = z;
      x_[1] = 0;
      p_[0] = variance;
      p_[1] = p_[2] = 0;
      k_[0] = 1;
      stage_ = 1;
    }
    return x_[0];
  }
  if (stage_ == 1) {
    if (!measured) return x_[0];
    if (dt == 0) {  // a second measurement of the same instant: their weighted mean
      const double w = p_[0] / (p_[0] + variance);
      x_[0] += w * (z - x_[0]);
      p_[0] = w * variance;
      k_[0] = w;
      return x_[0];
    }
    // Two-point differencing: position z, velocity (z - z0) / dt.
    const double r0 = p_[0];
    x_[1] = (z - x_[0]) / dt;
    x_[0] = z;
    p_[0] = variance;
    p_[1] = variance / dt;
    p_[2] = (variance + r0) / (dt * dt);
    k_[0] = 1;
    k_[1] = 1 / dt;
    stage_ = 2;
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
