// The tracking filters against their theory: the Kalman filter's steady state against the
// alpha-beta filter's closed form (Kalata's tracking index), its error variance on a truth that
// follows its motion model, and the 1-euro filter's frequency response.
#include "adm/vision/filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <random>

#include "adm/core/check.h"

namespace {

using adm::vision::KalmanFilter;
using adm::vision::OneEuroFilter;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The steady-state alpha-beta gains of the discrete white-noise acceleration model for the
// tracking index lambda = s_a dt^2 / s_v (Bar-Shalom, Li & Kirubarajan, eqs. 6.5.2-6.5.3), and
// the updated covariance they imply.
struct AlphaBeta {
  double alpha, beta, p00, p01, p11;
};
AlphaBeta alpha_beta(double sa, double sv, double dt) {
  const double l = sa * dt * dt / sv, root = std::sqrt(l * l + 8 * l);
  AlphaBeta out{};
  out.alpha = -(l * l + 8 * l - (l + 4) * root) / 8;
  out.beta = (l * l + 4 * l - l * root) / 4;
  const double r = sv * sv;
  out.p00 = out.alpha * r;
  out.p01 = out.beta * r / dt;
  out.p11 = out.beta * (out.alpha - out.beta / 2) / (1 - out.alpha) * r / (dt * dt);
  return out;
}

TEST(KalmanFilter, SteadyStateIsTheAlphaBetaFilter) {
  for (const double sa : {0.5, 5.0, 50.0}) {
    const double sv = 0.05, dt = 1.0 / 30;
    KalmanFilter f(sa);
    for (int k = 0; k < 2000; ++k) f.update(0.3, sv * sv, dt);
    const AlphaBeta ab = alpha_beta(sa, sv, dt);
    EXPECT_NEAR(f.gain_position(), ab.alpha, 1e-9 * std::max(1.0, ab.alpha)) << sa;
    EXPECT_NEAR(f.gain_velocity() * dt, ab.beta, 1e-9 * std::max(1.0, ab.beta)) << sa;
    EXPECT_NEAR(f.p00(), ab.p00, 1e-9 * ab.p00) << sa;
    EXPECT_NEAR(f.p01(), ab.p01, 1e-9 * std::abs(ab.p01)) << sa;
    EXPECT_NEAR(f.p11(), ab.p11, 1e-7 * ab.p11) << sa;
    EXPECT_NEAR(f.position(), 0.3, 1e-12);
  }
}

TEST(KalmanFilter, ErrorVarianceMatchesItsCovariance) {
  // A truth that follows the motion model: the filter's error variance is its p00, and its
  // error is smaller than the raw measurement's by the factor alpha.
  const double sa = 4, sv = 0.05, dt = 1.0 / 30;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0, 1);
  KalmanFilter f(sa);
  double x = 0.5, v = 0, se = 0, sz = 0;
  int count = 0;
  for (int k = 0; k < 200000; ++k) {
    const double a = sa * n01(rng);
    x += dt * v + dt * dt / 2 * a;
    v += dt * a;
    const double z = x + sv * n01(rng);
    const double e = f.update(z, sv * sv, dt) - x;
    if (k >= 1000) {
      se += e * e;
      sz += (z - x) * (z - x);
      ++count;
    }
  }
  const double var = se / count, ratio = var / f.p00();
  EXPECT_NEAR(ratio, 1.0, 0.05);
  EXPECT_NEAR(var / (sz / count), alpha_beta(sa, sv, dt).alpha, 0.05 * alpha_beta(sa, sv, dt).alpha);
}

TEST(KalmanFilter, InitialisesByTwoPointDifferencingAndPredictsThroughGaps) {
  KalmanFilter f(1);
  EXPECT_FALSE(f.initialised());
  EXPECT_EQ(f.update(kNaN, 0, 0.1), 0.0);  // nothing yet
  EXPECT_FALSE(f.initialised());
  EXPECT_EQ(f.update(1.0, 0.01, 0.1), 1.0);
  EXPECT_TRUE(f.initialised());
  EXPECT_EQ(f.update(kNaN, 0, 0.1), 1.0);  // a position only: held
  EXPECT_DOUBLE_EQ(f.update(1.5, 0.01, 0.5), 1.5);
  EXPECT_DOUBLE_EQ(f.velocity(), 1.0);
  EXPECT_DOUBLE_EQ(f.p11(), 0.02 / 0.25);
  // A gap: the prediction follows the velocity and its variance grows.
  const double p = f.p00();
  EXPECT_DOUBLE_EQ(f.update(kNaN, 0, 0.5), 2.0);
  EXPECT_GT(f.p00(), p);
  f.reset();
  EXPECT_FALSE(f.initialised());
}

TEST(KalmanFilter, RefusesBadInput) {
  EXPECT_THROW(KalmanFilter{-1}, adm::InvalidInput);
  EXPECT_THROW(KalmanFilter{kNaN}, adm::InvalidInput);
  KalmanFilter f(1);
  EXPECT_THROW(f.update(1, 0, 0.1), adm::InvalidInput);
  EXPECT_THROW(f.update(1, -1, 0.1), adm::InvalidInput);
  EXPECT_THROW(f.update(1, 0.1, -0.1), adm::InvalidInput);
  EXPECT_THROW(f.update(1, 0.1, kNaN), adm::InvalidInput);
  EXPECT_FALSE(f.initialised());  // nothing changed
}

// The 1-euro filter with beta = 0 is the exponential smoother y += a (x - y), whose response at
// angular frequency w is a / (1 - (1 - a) e^{-i w dt}); at its cut-off, for a small step, 1/sqrt 2.
double measured_gain(double cutoff, double frequency, double dt) {
  OneEuroFilter f(cutoff, 0);
  double peak = 0;
  const int n = static_cast<int>(20 / (frequency * dt));
  for (int k = 0; k < n; ++k) {
    const double y = f.update(std::sin(2 * std::numbers::pi * frequency * k * dt), dt);
    if (k > n / 2) peak = std::max(peak, std::abs(y));
  }
  return peak;
}

TEST(OneEuroFilter, WithoutBetaIsALowPassAtItsCutoff) {
  const double dt = 1.0 / 1000, fc = 2;
  for (const double f : {0.5, 2.0, 8.0}) {
    const double a = OneEuroFilter::smoothing(fc, dt), w = 2 * std::numbers::pi * f;
    const double theory = std::abs(a / (1.0 - (1 - a) * std::exp(std::complex<double>(0, -w * dt))));
    EXPECT_NEAR(measured_gain(fc, f, dt), theory, 0.01 * theory) << f;
  }
  EXPECT_NEAR(measured_gain(fc, fc, dt), 1 / std::sqrt(2.0), 0.01);
}

TEST(OneEuroFilter, BetaCutsTheLagOnARamp) {
  // On a ramp x = s t the exponential smoother lags by s tau; a speed-dependent cut-off shrinks it.
  const double dt = 1.0 / 30, s = 2;
  OneEuroFilter slow(1, 0), fast(1, 0.5);
  double ls = 0, lf = 0;
  for (int k = 0; k < 300; ++k) {
    const double x = s * k * dt;
    ls = x - slow.update(x, dt);
    lf = x - fast.update(x, dt);
  }
  const double a = OneEuroFilter::smoothing(1, dt);
  EXPECT_NEAR(ls, s * dt * (1 - a) / a, 1e-9);  // the smoother's steady lag on a ramp
  EXPECT_LT(lf, 0.5 * ls);
  EXPECT_GT(lf, 0);
}

TEST(OneEuroFilter, HoldsThroughMissingSamplesAndRefusesBadInput) {
  EXPECT_THROW((OneEuroFilter{0, 0}), adm::InvalidInput);
  EXPECT_THROW((OneEuroFilter{1, -1}), adm::InvalidInput);
  EXPECT_THROW((OneEuroFilter{1, 0, 0}), adm::InvalidInput);
  OneEuroFilter f(1, 0);
  EXPECT_EQ(f.update(kNaN, 0), 0.0);
  EXPECT_FALSE(f.initialised());
  EXPECT_EQ(f.update(3, 0), 3.0);
  EXPECT_EQ(f.update(kNaN, 0.1), 3.0);
  EXPECT_THROW(f.update(4, 0), adm::InvalidInput);
  EXPECT_EQ(f.update(3, 0.1), 3.0);  // a constant passes unchanged
}

}  // namespace

namespace {

using adm::vision::ImmFilter;

// The random walk's Kalman filter (x_{k+1} = x_k + w, var w = q; z = x + v, var v = r) in its
// steady state: the predicted variance m solves m = m r / (m + r) + q, so
// m = (q + sqrt(q^2 + 4 q r)) / 2, the gain m / (m + r) and the updated variance m r / (m + r).
struct RandomWalk {
  double gain, p00;
};
RandomWalk random_walk(double q, double r) {
  const double m = (q + std::sqrt(q * q + 4 * q * r)) / 2;
  return {m / (m + r), m * r / (m + r)};
}

// With (almost) no switching, the still model on a still signal evolves alone and wins: the
// IMM filter's covariance is the random walk's steady state, in closed form. A still model
// with no velocity: its output on a constant does not drift.
TEST(ImmFilter, StillModelIsTheRandomWalksKalmanFilter) {
  for (const double drift : {0.002, 0.01, 0.05}) {
    const double sv = 0.01, dt = 1.0 / 30;
    ImmFilter imm(drift, 20, 1e-12);
    for (int k = 0; k < 20000; ++k) imm.update(0.4, sv * sv, dt);
    const RandomWalk rw = random_walk(drift * drift * dt, sv * sv);
    EXPECT_GT(1 - imm.moving_probability(), 0.999) << drift;
    EXPECT_NEAR(imm.p00(), rw.p00, 1e-3 * rw.p00) << drift;
    EXPECT_NEAR(imm.position(), 0.4, 1e-12) << drift;
  }
}

// A still signal, then a ramp: the IMM filter smooths the still part as its still model alone
// does (the random walk's filter, written out here) and follows the ramp as its moving model
// does, with the default switching rate.
TEST(ImmFilter, SmoothsWhenStillAndFollowsWhenMoving) {
  const double sv = 0.03, dt = 1.0 / 30, still = 0.01, moving = 20;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0, 1);
  ImmFilter imm(still, moving);
  KalmanFilter fast(moving);
  double slow = 0, slow_p = -1;  // the random walk's filter: position, variance (< 0: empty)
  double es_imm = 0, es_slow = 0, es_fast = 0, er_imm = 0, er_slow = 0, er_fast = 0;
  int ns = 0, nr = 0;
  double moving_probability_still = 0;
  for (int k = 0; k < 600; ++k) {
    const double t = k * dt;
    const double truth = t < 10 ? 0.5 : 0.5 + 0.8 * (t - 10);  // a ramp of 0.8 per second from 10 s
    if (truth > 1.3) break;
    const double z = truth + sv * n01(rng);
    const double a = imm.update(z, sv * sv, dt), f = fast.update(z, sv * sv, dt);
    if (slow_p < 0) {
      slow = z;
      slow_p = sv * sv;
    } else {
      const double m = slow_p + still * still * dt, g = m / (m + sv * sv);
      slow += g * (z - slow);
      slow_p = m * (1 - g);
    }
    if (t >= 2 && t < 10) {
      es_imm += (a - truth) * (a - truth);
      es_slow += (slow - truth) * (slow - truth);
      es_fast += (f - truth) * (f - truth);
      moving_probability_still += imm.moving_probability();
      ++ns;
    }
    if (t >= 10.2) {
      er_imm += (a - truth) * (a - truth);
      er_slow += (slow - truth) * (slow - truth);
      er_fast += (f - truth) * (f - truth);
      ++nr;
    }
  }
  ASSERT_GT(ns, 0);
  ASSERT_GT(nr, 0);
  // Still: the moving model is improbable, the error near the still model's alone and far
  // below the moving model's.
  EXPECT_LT(moving_probability_still / ns, 0.1);
  EXPECT_LT(std::sqrt(es_imm / ns), 1.15 * std::sqrt(es_slow / ns));
  EXPECT_LT(std::sqrt(es_imm / ns), std::sqrt(es_fast / ns) / 3);
  // Moving: near the moving model's error and far below the still model's lag.
  EXPECT_LT(std::sqrt(er_imm / nr), 1.1 * std::sqrt(er_fast / nr));
  EXPECT_LT(std::sqrt(er_imm / nr), 0.2 * std::sqrt(er_slow / nr));
}

TEST(ImmFilter, RefusesBadInput) {
  EXPECT_THROW((ImmFilter{-1, 1}), adm::InvalidInput);
  EXPECT_THROW((ImmFilter{1, -1}), adm::InvalidInput);
  EXPECT_THROW((ImmFilter{kNaN, 1}), adm::InvalidInput);
  EXPECT_THROW((ImmFilter{1, 2, 0}), adm::InvalidInput);
  ImmFilter f(1, 2);
  EXPECT_THROW(f.update(1, 0, 0.1), adm::InvalidInput);
  EXPECT_THROW(f.update(1, 1, -1), adm::InvalidInput);
  EXPECT_FALSE(f.initialised());
}

}  // namespace
