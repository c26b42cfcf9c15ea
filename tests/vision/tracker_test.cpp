// adm::vision::Tracker on synthetic landmark sequences with a known truth: jitter on a still
// head against fitting each frame alone, following a moving expression, the pooled identity,
// loss of track and recovery, bad input.
#include "adm/vision/tracker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>

#include "adm/core/error.h"
#include "adm/face/face_model.h"
#include "adm/vision/synthetic.h"

namespace {

using namespace adm;
using namespace adm::vision;

const LandmarkModel& pca() {
  static const face::FaceData data = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
  static const face::FaceModels models = face::build_face_models(data, {.geometry_image = 256});
  static const LandmarkModel lm(models.variant("pca").model, data);
  return lm;
}

std::size_t index_of(const std::string& name) {
  const auto& ps = pca().model().parameters();
  for (std::size_t k = 0; k < ps.size(); ++k)
    if (ps[k].name == name) return k;
  ADD_FAILURE() << name;
  return 0;
}

// A frame of a known truth: the model's points at q seen at `pose`, with 1 px noise.
Landmarks frame(const SyntheticCase& like, const std::vector<double>& q, const Pose& pose, std::mt19937_64& rng) {
  SyntheticCase c;
  c.camera = like.camera;
  c.pose = pose;
  c.q = q;
  const std::vector<Vec3> p = pca().points(q);
  for (const Vec3& x : p) c.points.push_back(pose.rotation * x + pose.translation);
  SyntheticOptions so;
  so.noise = 1;
  return observe(c, so, rng);
}

SyntheticCase start(std::mt19937_64& rng) {
  SyntheticOptions so;
  so.noise = 1;
  so.max_yaw = 15, so.max_pitch = 10, so.max_roll = 5;
  so.min_iod = so.max_iod = 100;
  so.expression_min = 0.3, so.expression_max = 0.7;
  return synthesize(pca(), so, rng);
}

double sd(const std::vector<double>& v) {
  double m = 0, s = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

TEST(Tracker, StillHeadJitterIsAThirdOfFittingEachFrameAlone) {
  std::mt19937_64 rng(11);
  const SyntheticCase truth = start(rng);
  Tracker tracker(pca());
  const std::size_t smile = index_of("smile_left");
  std::vector<double> raw, filtered, yaw_raw, yaw_filtered;
  for (int f = 0; f < 90; ++f) {
    const Landmarks l = frame(truth, truth.q, truth.pose, rng);
    const TrackedFrame t = tracker.track(&l, f / 30.0);
    ASSERT_TRUE(t.tracked) << f << ": " << t.status;
    if (f < 30) continue;  // the filter's and the identity pool's start
    const FitResult alone = fit(pca(), l);
    raw.push_back(alone.q[smile]);
    filtered.push_back(t.q[smile]);
    yaw_raw.push_back(alone.angles.yaw);
    yaw_filtered.push_back(t.angles.yaw);
  }
  // The IMM filter's still model dominates on a still head: at least 3x less jitter than
  // fitting each frame alone (the tracking issue's target).
  EXPECT_LT(sd(filtered), sd(raw) / 3) << sd(filtered) << " vs " << sd(raw);
  EXPECT_LT(sd(yaw_filtered), sd(yaw_raw) / 3) << sd(yaw_filtered) << " vs " << sd(yaw_raw);
}

TEST(Tracker, FollowsAMovingExpressionAndPoolsTheIdentity) {
  std::mt19937_64 rng(12);
  const SyntheticCase truth = start(rng);
  TrackerOptions o;
  o.identity_frames = 20;
  Tracker tracker(pca(), o);
  const std::size_t jaw = index_of("jaw_open"), brow = index_of("brow_raise_right");
  const auto& ps = pca().model().parameters();
  double se = 0;
  int n = 0;
  for (int f = 0; f < 120; ++f) {
    const double t = f / 30.0;
    std::vector<double> q = truth.q;
    // The jaw opens and closes over 2 s; the brow rises over 4 s.
    q[jaw] = ps[jaw].min + (ps[jaw].max - ps[jaw].min) * 0.5 * (1 - std::cos(std::numbers::pi * t));
    q[brow] = ps[brow].min + (ps[brow].max - ps[brow].min) * std::min(1.0, t / 4);
    const Landmarks l = frame(truth, q, truth.pose, rng);
    const TrackedFrame out = tracker.track(&l, t);
    ASSERT_TRUE(out.tracked) << f << ": " << out.status;
    EXPECT_EQ(out.identity_held, f >= 20) << f;
    if (f >= 10) {
      for (std::size_t k : {jaw, brow}) {
        const double e = (out.q[k] - q[k]) / (ps[k].max - ps[k].min);
        se += e * e;
        ++n;
      }
    }
  }
  EXPECT_LT(std::sqrt(se / n), 0.08);
  ASSERT_TRUE(tracker.identity().has_value());
  for (std::size_t j = 0; j < pca().identity_parameters().size(); ++j)
    EXPECT_NEAR((*tracker.identity())[j], truth.q[pca().identity_parameters()[j]], 0.15) << j;
}

TEST(Tracker, ReportsLossAndRecoversOnTheNextDetection) {
  std::mt19937_64 rng(13);
  const SyntheticCase truth = start(rng);
  Tracker tracker(pca());
  int f = 0;
  for (; f < 30; ++f) {
    const Landmarks l = frame(truth, truth.q, truth.pose, rng);
    ASSERT_TRUE(tracker.track(&l, f / 30.0).tracked);
  }
  // The face leaves for 0.6 s: lost every frame, the estimate predicted.
  for (; f < 48; ++f) {
    const TrackedFrame t = tracker.track(nullptr, f / 30.0);
    EXPECT_FALSE(t.tracked);
    EXPECT_EQ(t.status, "lost: no face");
  }
  // It returns, moved: tracked again at once, from a new closed-form start.
  Pose moved = truth.pose;
  moved.translation += Vec3(3, -2, 0);
  const Landmarks back = frame(truth, truth.q, moved, rng);
  const TrackedFrame t = tracker.track(&back, f / 30.0);
  EXPECT_TRUE(t.tracked) << t.status;
  EXPECT_NEAR(t.pose.translation.x(), moved.translation.x(), 0.5);
}

// Through a loss every filter gives an estimate: the Kalman filters predict, the 1-euro filter
// and no filter hold the last one (the mesh is re-adapted at it, so it must be a valid parameter
// vector: a NaN there was an error in adm track --filter none on a face that leaves the frame).
TEST(Tracker, EveryFilterGivesAnEstimateThroughALoss) {
  for (const TrackFilter kind : {TrackFilter::kImm, TrackFilter::kKalman, TrackFilter::kOneEuro, TrackFilter::kNone}) {
    std::mt19937_64 rng(21);
    const SyntheticCase truth = start(rng);
    TrackerOptions o;
    o.filter = kind;
    Tracker tracker(pca(), o);
    TrackedFrame last;
    int f = 0;
    for (; f < 10; ++f) {
      const Landmarks l = frame(truth, truth.q, truth.pose, rng);
      last = tracker.track(&l, f / 30.0);
      ASSERT_TRUE(last.tracked) << static_cast<int>(kind);
    }
    for (; f < 14; ++f) {  // lost for less than reset_seconds: the estimate goes on
      const TrackedFrame t = tracker.track(nullptr, f / 30.0);
      EXPECT_FALSE(t.tracked);
      ASSERT_EQ(t.q.size(), last.q.size());
      const auto& ps = pca().model().parameters();
      for (std::size_t k = 0; k < t.q.size(); ++k) {
        EXPECT_TRUE(std::isfinite(t.q[k]) && t.q[k] >= ps[k].min && t.q[k] <= ps[k].max)
            << static_cast<int>(kind) << " " << ps[k].name << " " << t.q[k];
        if (kind == TrackFilter::kNone || kind == TrackFilter::kOneEuro) {
          EXPECT_EQ(t.q[k], last.q[k]) << ps[k].name;
        }
      }
      EXPECT_TRUE(t.pose.translation.allFinite() && t.pose.rotation.allFinite()) << static_cast<int>(kind);
      if (kind == TrackFilter::kNone) {
        EXPECT_EQ(t.pose.translation, last.pose.translation);
      }
    }
  }
}

TEST(Tracker, LosesTrackOnAResidualFarAboveNormal) {
  std::mt19937_64 rng(14);
  const SyntheticCase truth = start(rng);
  Tracker tracker(pca());
  for (int f = 0; f < 20; ++f) {
    const Landmarks l = frame(truth, truth.q, truth.pose, rng);
    ASSERT_TRUE(tracker.track(&l, f / 30.0).tracked);
  }
  // Every landmark scattered by 30 px: no face model explains it.
  Landmarks l = frame(truth, truth.q, truth.pose, rng);
  std::normal_distribution<double> N(0, 30);
  for (Landmark& m : l.points) m.position.head<2>() += Vec2(N(rng), N(rng));
  const TrackedFrame t = tracker.track(&l, 20 / 30.0);
  EXPECT_FALSE(t.tracked);
  EXPECT_NE(t.status.find("residual"), std::string::npos) << t.status;
  // And the next good frame is tracked again (warm from the last accepted fit).
  const Landmarks good = frame(truth, truth.q, truth.pose, rng);
  EXPECT_TRUE(tracker.track(&good, 21 / 30.0).tracked);
}

// A fit cut short by its iteration limit is kept while its residual is normal: with two
// iterations per frame the warm-started fits still track a still head, and say they stopped.
TEST(Tracker, KeepsAFitStoppedAtItsIterationLimit) {
  std::mt19937_64 rng(5);
  const SyntheticCase truth = start(rng);
  TrackerOptions o;
  o.fit.max_iterations = 2;
  Tracker tracker(pca(), o);
  std::size_t at_limit = 0;
  for (int f = 0; f < 20; ++f) {
    const Landmarks l = frame(truth, truth.q, truth.pose, rng);
    const TrackedFrame t = tracker.track(&l, f / 30.0);
    ASSERT_TRUE(t.tracked) << f << ": " << t.status;
    if (!t.fit.converged) {
      ++at_limit;
      EXPECT_EQ(t.status, "tracked (the fit stopped at its iteration limit)");
    }
  }
  EXPECT_GT(at_limit, 0u) << "two iterations must stop some fits short";
}

// warm_iterations bounds the warm-started fits only: the first frame's (from the closed-form
// start) runs to convergence, the later ones stop at the bound and go on from each other.
TEST(Tracker, WarmIterationsBoundTheWarmStartedFitsOnly) {
  std::mt19937_64 rng(6);
  const SyntheticCase truth = start(rng);
  TrackerOptions o;
  o.warm_iterations = 1;
  Tracker tracker(pca(), o);
  for (int f = 0; f < 10; ++f) {
    const Landmarks l = frame(truth, truth.q, truth.pose, rng);
    const TrackedFrame t = tracker.track(&l, f / 30.0);
    ASSERT_TRUE(t.tracked) << f << ": " << t.status;
    if (f == 0) {
      EXPECT_GT(t.fit.iterations, 1) << "the cold fit is not bounded";
    } else {
      EXPECT_LE(t.fit.iterations, 1) << f;
    }
  }
}

TEST(Tracker, RefusesBadInput) {
  TrackerOptions o;
  o.lost_factor = 0.5;
  EXPECT_THROW(Tracker(pca(), o), InvalidInput);
  o = {};
  o.warm_iterations = -1;
  EXPECT_THROW(Tracker(pca(), o), InvalidInput);
  o = {};
  o.expression_drift = -1;
  EXPECT_THROW(Tracker(pca(), o), InvalidInput);
  o = {};
  o.fit.covariance = false;  // the Kalman filter needs the fit's variances
  EXPECT_THROW(Tracker(pca(), o), InvalidInput);
  o.filter = TrackFilter::kOneEuro;
  EXPECT_NO_THROW(Tracker(pca(), o));
  Tracker tracker(pca());
  tracker.track(nullptr, 1.0);
  EXPECT_THROW(tracker.track(nullptr, 1.0), InvalidInput);
  EXPECT_THROW(tracker.track(nullptr, 0.5), InvalidInput);
}

}  // namespace
