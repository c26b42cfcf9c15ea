// adm::vision's fitting, against synthetic ground truth (the model's own landmark points seen
// by a known camera): recovery, robustness, invariances, the derivatives the solver uses, the
// reported uncertainty, bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <filesystem>
#include <random>
#include <ctime>

#include "adm/core/error.h"
#include "adm/face/face_model.h"
#include "adm/vision/fit.h"
#include "adm/vision/synthetic.h"

namespace {

using namespace adm;
using namespace adm::vision;

const face::FaceData& data() {
  static const face::FaceData d = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
  return d;
}
const face::FaceModels& models() {
  static const face::FaceModels m = face::build_face_models(data(), {.geometry_image = 256});
  return m;
}
const LandmarkModel& pca() {
  static const LandmarkModel lm(models().variant("pca").model, data());
  return lm;
}

double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b, const std::vector<std::size_t>& ks) {
  double e = 0;
  for (std::size_t k : ks) e = std::max(e, std::abs(a[k] - b[k]));
  return e;
}

TEST(LandmarkModel, RolesFollowTheData) {
  const LandmarkModel& lm = pca();
  ASSERT_EQ(lm.size(), kMediaPipeLandmarks);
  // The mirror pairing is an involution that maps the outer eye corners onto each other and
  // keeps the midline (nose tip 1, chin 152) in place.
  for (std::size_t i = 0; i < lm.size(); ++i) EXPECT_EQ(lm.mirror_of()[lm.mirror_of()[i]], i);
  EXPECT_EQ(lm.mirror_of()[33], 263u);
  EXPECT_EQ(lm.mirror_of()[61], 291u);
  EXPECT_EQ(lm.mirror_of()[1], 1u);
  EXPECT_EQ(lm.mirror_of()[152], 152u);
  std::size_t silhouette = 0;
  for (bool s : lm.is_silhouette()) silhouette += s ? 1 : 0;
  EXPECT_EQ(silhouette, 36u);
  const Model& m = lm.model();
  EXPECT_EQ(lm.identity_parameters().size(), 2u);
  EXPECT_EQ(lm.identity_parameters().size() + lm.expression_parameters().size(), m.parameters().size());
  EXPECT_EQ(lm.mirror_parameter()[m.parameter("smile_left")], m.parameter("smile_right"));
  EXPECT_EQ(lm.mirror_parameter()[m.parameter("jaw_open")], m.parameter("jaw_open"));
}

TEST(Camera, AnglesRoundTripAndFieldOfView) {
  const Camera c = Camera::from_fov(640, 480);
  EXPECT_NEAR(c.vertical_fov_degrees(), kDefaultVerticalFovDegrees, 1e-12);
  EXPECT_DOUBLE_EQ(c.cx, 320);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-80, 80);
  for (int i = 0; i < 100; ++i) {
    const YawPitchRoll a{U(rng), U(rng), U(rng)};
    const Eigen::Matrix3d R = rotation_from_angles(a);
    const YawPitchRoll b = angles_from_rotation(R);
    EXPECT_NEAR(a.yaw, b.yaw, 1e-9);
    EXPECT_NEAR(a.pitch, b.pitch, 1e-9);
    EXPECT_NEAR(a.roll, b.roll, 1e-9);
    EXPECT_NEAR(rotation_angle_degrees(R, rotation_from_angles(b)), 0, 1e-6);
  }
  // Positive yaw turns the nose (+z) toward the image's right (+x).
  const Vec3 nose = rotation_from_angles({30, 0, 0}) * Vec3::UnitZ();
  EXPECT_GT(nose.x(), 0);
  // A point above the optical axis projects above the image centre.
  EXPECT_LT(project(c, Vec3(0, 1, -10)).y(), c.cy);
}

// The noise-free case: the model reproduces the landmarks exactly, so the fit must too.
TEST(Fit, RecoversKnownParametersWithoutNoise) {
  std::mt19937_64 rng(11);
  SyntheticOptions so;
  so.expression_min = 0.05;  // away from the bounds, where the solution is an interior minimum
  so.expression_max = 0.95;
  for (int trial = 0; trial < 12; ++trial) {
    const SyntheticCase c = synthesize(pca(), so, rng);
    const FitResult r = fit(pca(), c.landmarks);
    EXPECT_TRUE(r.converged) << r.termination;
    EXPECT_LT(r.rms, 0.01) << "trial " << trial;
    for (std::size_t k = 0; k < c.q.size(); ++k)
      EXPECT_NEAR(r.q[k], c.q[k], 1e-4) << "trial " << trial << " " << r.names[k] << " (" << r.termination << ")";
    EXPECT_LT(rotation_angle_degrees(r.pose.rotation, c.pose.rotation), 1e-4 * 180 / 3.141592653589793);
    EXPECT_NEAR(r.camera.focal / c.camera.focal, 1.0, 1e-4);
    EXPECT_LT((r.pose.translation - c.pose.translation).norm(), 1e-4 * c.pose.translation.norm());
  }
}

struct Errors {
  double muscle = 0, rotation = 0, nme = 0;
};

Errors errors(const SyntheticCase& c, const FitResult& r) {
  Errors e;
  e.muscle = max_abs_diff(r.q, c.q, pca().expression_parameters());
  e.rotation = rotation_angle_degrees(r.pose.rotation, c.pose.rotation);
  // NME against the noise-free landmarks (the truth), over the IOD.
  double ss = 0;
  for (std::size_t i = 0; i < c.points.size(); ++i) ss += (r.fitted[i] - project(c.camera, c.points[i])).squaredNorm();
  const double iod = (project(c.camera, c.points[33]) - project(c.camera, c.points[263])).norm();
  e.nme = std::sqrt(ss / static_cast<double>(c.points.size())) / iod;
  return e;
}

// sigma = 1 px: the accuracy targets, as medians over random faces (the benchmark
// reports the full distribution over 1,000).
TEST(Fit, OnePixelNoiseMeetsTheTargets) {
  std::mt19937_64 rng(5);
  SyntheticOptions so;
  so.noise = 1;
  std::vector<double> muscle, rotation, nme;
  for (int trial = 0; trial < 24; ++trial) {
    const SyntheticCase c = synthesize(pca(), so, rng);
    const FitResult r = fit(pca(), c.landmarks);
    const Errors e = errors(c, r);
    muscle.push_back(e.muscle);
    rotation.push_back(e.rotation);
    nme.push_back(e.nme);
    EXPECT_NEAR(r.sigma, 1.0, 0.25) << "the MAD estimate of the noise";
  }
  const auto med = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  EXPECT_LE(med(muscle), 0.05);
  EXPECT_LE(med(rotation), 0.5);
  EXPECT_LE(med(nme), 0.01);
}

TEST(Fit, OutliersCostAtMostTwiceTheCleanError) {
  std::mt19937_64 rng(8);
  SyntheticOptions clean;
  clean.noise = 1;
  SyntheticOptions dirty = clean;
  dirty.outlier_fraction = 0.2;
  double clean_rot = 0, dirty_rot = 0, clean_mus = 0, dirty_mus = 0, clean_nme = 0, dirty_nme = 0;
  for (int trial = 0; trial < 16; ++trial) {
    const SyntheticCase c = synthesize(pca(), clean, rng);
    const Errors a = errors(c, fit(pca(), c.landmarks));
    const Errors b = errors(c, fit(pca(), observe(c, dirty, rng)));
    clean_rot += a.rotation, dirty_rot += b.rotation;
    clean_mus += a.muscle, dirty_mus += b.muscle;
    clean_nme += a.nme, dirty_nme += b.nme;
  }
  EXPECT_LE(dirty_rot, 2 * clean_rot);
  EXPECT_LE(dirty_mus, 2 * clean_mus);
  EXPECT_LE(dirty_nme, 2 * clean_nme);
}

// A scaled image (landmarks and size times 2) is the same photo: the same expression, identity
// and pose, twice the focal length. A padded image (the face shifted by d and the image grown
// by 2 d, so the principal point stays on the same spot of the face) is the same photo too. A
// cropped one (shifted, same size) moves the principal point: a slightly different view.
TEST(Fit, ScaledAndShiftedImagesGiveTheSameExpression) {
  std::mt19937_64 rng(21);
  SyntheticOptions so;
  so.noise = 0.5;
  so.max_yaw = 20;
  so.expression_min = 0.1;
  so.expression_max = 0.9;
  for (int trial = 0; trial < 4; ++trial) {
    const SyntheticCase c = synthesize(pca(), so, rng);
    const FitResult a = fit(pca(), c.landmarks);
    Landmarks scaled = c.landmarks;
    scaled.image_width *= 2;
    scaled.image_height *= 2;
    for (auto& p : scaled.points) p.position.head<2>() *= 2;
    const FitResult b = fit(pca(), scaled);
    for (std::size_t k = 0; k < a.q.size(); ++k) EXPECT_NEAR(a.q[k], b.q[k], 1e-5) << a.names[k];
    EXPECT_NEAR(b.camera.focal / a.camera.focal, 2.0, 1e-5);
    EXPECT_LT(rotation_angle_degrees(a.pose.rotation, b.pose.rotation), 1e-4);

    Landmarks padded = c.landmarks;
    padded.image_width += 2 * 100;
    padded.image_height += 2 * 60;
    for (auto& p : padded.points) p.position.head<2>() += Vec2(100, 60);
    FitOptions same_focal;
    same_focal.focal = a.camera.focal;  // the padded image's field of view is larger
    const FitResult s = fit(pca(), padded, same_focal);
    FitOptions o;
    o.focal = a.camera.focal;
    const FitResult a_f = fit(pca(), c.landmarks, o);
    for (std::size_t k = 0; k < a.q.size(); ++k) EXPECT_NEAR(a_f.q[k], s.q[k], 1e-5) << a.names[k];

    Landmarks cropped = c.landmarks;
    for (auto& p : cropped.points) p.position.head<2>() += Vec2(6, -4);
    const FitResult t = fit(pca(), cropped);
    EXPECT_LE(max_abs_diff(a.q, t.q, pca().expression_parameters()), 0.05);
  }
}

// A mirrored image shows the mirrored face: left and right muscles swap, yaw and roll change
// sign. The model is mirror-symmetric only approximately (the data's faces are real), so the
// truth is a symmetric-enough case: the canonical person, expression drawn freely.
TEST(Fit, MirroredImageSwapsLeftAndRight) {
  static const LandmarkModel canonical(models().variant("canonical").model, data());
  std::mt19937_64 rng(4);
  SyntheticOptions so;
  so.max_yaw = 25;
  so.expression_min = 0.1;
  so.expression_max = 0.9;
  for (int trial = 0; trial < 4; ++trial) {
    const SyntheticCase c = synthesize(canonical, so, rng);
    const FitResult a = fit(canonical, c.landmarks);
    const FitResult b = fit(canonical, mirror(c.landmarks, canonical.mirror_of()));
    for (std::size_t k = 0; k < a.q.size(); ++k)
      EXPECT_NEAR(b.q[canonical.mirror_parameter()[k]], a.q[k], 0.03) << a.names[k];
    EXPECT_NEAR(b.angles.yaw, -a.angles.yaw, 0.5);
    EXPECT_NEAR(b.angles.roll, -a.angles.roll, 0.5);
    EXPECT_NEAR(b.angles.pitch, a.angles.pitch, 0.5);
  }
}

TEST(Fit, JacobiansMatchCentralDifferences) {
  std::mt19937_64 rng(2);
  SyntheticOptions so;
  so.noise = 1;
  so.depth = true;
  const SyntheticCase c = synthesize(pca(), so, rng);
  const FitResult r = fit(pca(), c.landmarks);
  const vision::detail::JacobianCheck j = vision::detail::check_fit_jacobians(pca(), c.landmarks, FitOptions{}, r);
  EXPECT_GE(j.blocks, 1u);
  EXPECT_LT(j.pose_camera, 1e-5);
  // The model's samples are float32: central differences of them are good to about 1e-3.
  EXPECT_LT(j.model, 1e-2);
  // The dense solver's rows in the tangent space and its gradient of the robust objective.
  EXPECT_LT(j.tangent_pose_camera, 1e-5);
  EXPECT_LT(j.tangent_model, 1e-2);
  EXPECT_LT(j.gradient, 1e-3);
  EXPECT_LT(j.curvature, 1e-10);
  // 3D points (cm): the similarity's blocks.
  Landmarks cm = c.landmarks;
  cm.units = LandmarkUnits::kCentimetres;
  cm.image_width = cm.image_height = 0;
  for (std::size_t i = 0; i < cm.points.size(); ++i) cm.points[i].position = c.points[i];
  // Noise-free: sigma is at its floor, where the model's step (1e-3, float samples) would reach
  // into the robust loss's flat part; without the loss the derivatives are the plain chain.
  FitOptions plain;
  plain.loss = RobustLoss::kNone;
  const FitResult r3 = fit(pca(), cm, plain);
  const vision::detail::JacobianCheck j3 = vision::detail::check_fit_jacobians(pca(), cm, plain, r3);
  EXPECT_LT(j3.pose_camera, 1e-5);
  EXPECT_LT(j3.model, 1e-2);
  EXPECT_LT(j3.tangent_pose_camera, 1e-5);
  EXPECT_LT(j3.tangent_model, 1e-2);
  EXPECT_LT(j3.gradient, 1e-3);
  EXPECT_LT(j3.curvature, 1e-10);
}

// Both solvers minimise the same objective. At the same sigma and from the same start, where
// the minimum is inside the bounds they reach the same solution, to a small fraction of its
// standard deviation (with depth, with Cauchy's loss, for 3D points); where parameters sit at
// their bounds or the model cannot fit the data (the identity held away from the truth), the
// dense solver's objective is at most Ceres's (whose projected steps creep along the bounds).
TEST(Fit, DenseAndCeresSolversAgree) {
  std::mt19937_64 rng(23);
  struct Variant {
    const char* name;
    SyntheticOptions so;
    FitOptions o;
    bool centimetres = false;
    bool interior = true;
  };
  std::vector<Variant> variants;
  SyntheticOptions noisy;
  noisy.noise = 1;
  noisy.expression_min = 0.1;
  noisy.expression_max = 0.9;
  FitOptions at_sigma;
  at_sigma.sigma = 1;
  variants.push_back({"sigma 1 px", noisy, at_sigma});
  SyntheticOptions depth = noisy;
  depth.depth = true;
  variants.push_back({"with depth", depth, at_sigma});
  FitOptions cauchy = at_sigma;
  cauchy.loss = RobustLoss::kCauchy;
  variants.push_back({"Cauchy", noisy, cauchy});
  FitOptions cm_sigma;
  cm_sigma.sigma = 0.02;
  variants.push_back({"3D points", noisy, cm_sigma, true});
  SyntheticOptions at_bounds = noisy;
  at_bounds.expression_min = at_bounds.expression_max = 0;
  variants.push_back({"muscles at 0", at_bounds, at_sigma, false, false});
  FitOptions held = at_sigma;
  held.free_identity = false;
  held.fixed["smile_left"] = 0.4;
  variants.push_back({"identity held, a muscle given", noisy, held, false, false});
  for (const Variant& v : variants)
    for (int trial = 0; trial < 3; ++trial) {
      SCOPED_TRACE(std::string(v.name) + ", trial " + std::to_string(trial));
      const SyntheticCase c = synthesize(pca(), v.so, rng);
      Landmarks obs = c.landmarks;
      if (v.centimetres) {
        obs.units = LandmarkUnits::kCentimetres;
        obs.image_width = obs.image_height = 0;
        std::normal_distribution<double> n(0, 0.02);
        for (std::size_t i = 0; i < obs.points.size(); ++i) {
          obs.points[i].has_z = true;
          obs.points[i].position = c.points[i] + Vec3(n(rng), n(rng), n(rng));
        }
      }
      FitOptions oc = v.o, od = v.o;
      oc.solver = FitSolver::kCeres;
      od.solver = FitSolver::kDense;
      const FitResult rc = fit(pca(), obs, oc);
      const FitResult rd = fit(pca(), obs, od);
      EXPECT_EQ(rc.solver, "ceres");
      EXPECT_EQ(rd.solver, "dense");
      ASSERT_TRUE(rc.converged) << rc.termination;
      ASSERT_TRUE(rd.converged) << rd.termination;
      // The tolerances: a relative cost change of 1e-6 for both.
      EXPECT_LE(rd.cost, rc.cost * (1 + 2e-6)) << rc.termination << "; " << rd.termination;
      for (std::size_t k = 0; k < rc.q.size(); ++k) {
        if (!rc.q_free[k]) {
          EXPECT_EQ(rd.q[k], rc.q[k]) << rc.names[k];
          continue;
        }
        EXPECT_GE(rd.q[k], pca().model().parameters()[k].min);
        EXPECT_LE(rd.q[k], pca().model().parameters()[k].max);
        if (!v.interior) continue;
        EXPECT_NEAR(rd.q[k], rc.q[k], 0.05 * rc.q_std[k]) << rc.names[k];
        EXPECT_NEAR(rd.q_std[k], rc.q_std[k], 0.05 * rc.q_std[k]) << rc.names[k];
      }
      if (v.interior) {
        EXPECT_LT(rotation_angle_degrees(rd.pose.rotation, rc.pose.rotation), 0.05 * rc.rotation_std.norm());
        EXPECT_NEAR(rd.cost, rc.cost, 2e-6 * rc.cost);
      }
    }
}

TEST(Fit, ThreeDimensionalPointsGiveTheSimilarity) {
  std::mt19937_64 rng(9);
  SyntheticOptions so;
  so.expression_min = 0.05;
  so.expression_max = 0.95;
  for (int trial = 0; trial < 4; ++trial) {
    const SyntheticCase c = synthesize(pca(), so, rng);
    Landmarks cm;
    cm.units = LandmarkUnits::kCentimetres;
    cm.points.resize(c.points.size());
    const double scale = 1.7;
    for (std::size_t i = 0; i < cm.points.size(); ++i) {
      cm.points[i].present = true;
      cm.points[i].has_z = true;
      cm.points[i].position = scale * c.points[i] + Vec3(1, 2, 3);
    }
    const FitResult r = fit(pca(), cm);
    EXPECT_LT(r.rms, 1e-4);
    EXPECT_NEAR(r.scale, scale, 1e-4);
    for (std::size_t k = 0; k < c.q.size(); ++k) EXPECT_NEAR(r.q[k], c.q[k], 1e-4) << r.names[k];
    EXPECT_LT(rotation_angle_degrees(r.pose.rotation, c.pose.rotation), 1e-3);
  }
}

TEST(Fit, DepthAndMissingLandmarks) {
  std::mt19937_64 rng(14);
  SyntheticOptions so;
  so.depth = true;
  so.expression_min = 0.05;
  so.expression_max = 0.95;
  const SyntheticCase c = synthesize(pca(), so, rng);
  Landmarks l = c.landmarks;
  for (std::size_t i = 0; i < l.points.size(); i += 3) l.points[i].present = false;  // a third missing
  const FitResult r = fit(pca(), l);
  EXPECT_EQ(r.n_used, l.n_present());
  EXPECT_LT(r.rms, 0.01);
  for (std::size_t k = 0; k < c.q.size(); ++k) EXPECT_NEAR(r.q[k], c.q[k], 1e-4) << r.names[k];
  EXPECT_TRUE(std::isnan(r.residual[0]));
  EXPECT_GT(r.depth_scale, 0);
}

TEST(Fit, HeldGroupsAndGivenValuesStayPut) {
  std::mt19937_64 rng(6);
  SyntheticOptions so;
  so.noise = 0.5;
  const SyntheticCase c = synthesize(pca(), so, rng);
  FitOptions o;
  o.free_identity = false;
  o.fixed["smile_left"] = 0.25;
  o.focal = c.camera.focal;
  const FitResult r = fit(pca(), c.landmarks, o);
  EXPECT_EQ(r.parameter("smile_left"), 0.25);
  EXPECT_EQ(r.parameter("pca_0"), 0.0);
  EXPECT_EQ(r.camera.focal, c.camera.focal);
  EXPECT_TRUE(std::isnan(r.q_std[pca().model().parameter("pca_0")]));
  EXPECT_TRUE(std::isnan(r.focal_std));
  EXPECT_FALSE(std::isnan(r.q_std[pca().model().parameter("smile_right")]));
  // Holding the pose at the truth.
  FitOptions p;
  p.free_pose = false;
  p.pose = c.pose;
  const FitResult rp = fit(pca(), c.landmarks, p);
  EXPECT_TRUE(rp.pose.rotation.isApprox(c.pose.rotation));
  EXPECT_EQ(rp.pose.translation, c.pose.translation);
  // Expression bounds hold whatever the data says.
  for (std::size_t k : pca().expression_parameters()) {
    EXPECT_GE(r.q[k], pca().model().parameters()[k].min);
    EXPECT_LE(r.q[k], pca().model().parameters()[k].max);
  }
}

TEST(Fit, WarmStartReachesTheColdSolution) {
  std::mt19937_64 rng(17);
  SyntheticOptions so;
  so.noise = 1;
  const SyntheticCase c = synthesize(pca(), so, rng);
  const FitResult cold = fit(pca(), c.landmarks);
  FitOptions w;
  w.warm_start = &cold;
  const FitResult warm = fit(pca(), c.landmarks, w);
  for (std::size_t k = 0; k < cold.q.size(); ++k) EXPECT_NEAR(warm.q[k], cold.q[k], 1e-5) << cold.names[k];
  EXPECT_TRUE(warm.converged) << warm.termination;
  EXPECT_LT(warm.iterations, cold.iterations);
  EXPECT_EQ(warm.solver, "dense");  // FitSolver::kAuto: the dense solver for a warm start
  EXPECT_EQ(cold.solver, "ceres");
  // Tracking: the next frame, the head and the expression moved a little; the warm fit from
  // the previous frame by either solver lands where a cold fit does.
  SyntheticCase next = c;
  next.pose.rotation = rotation_from_angles({2, -1, 0.5}) * c.pose.rotation;
  next.pose.translation += Vec3(0.3, -0.2, 0.5);
  for (std::size_t k : pca().expression_parameters())
    next.q[k] = std::clamp(next.q[k] + 0.05, pca().model().parameters()[k].min, pca().model().parameters()[k].max);
  const std::vector<Vec3> p = pca().points(next.q);
  for (std::size_t i = 0; i < p.size(); ++i) next.points[i] = next.pose.rotation * p[i] + next.pose.translation;
  next.landmarks = observe(next, so, rng);
  const FitResult next_cold = fit(pca(), next.landmarks);
  for (FitSolver solver : {FitSolver::kDense, FitSolver::kCeres}) {
    FitOptions o;
    o.warm_start = &cold;
    o.solver = solver;
    const FitResult r = fit(pca(), next.landmarks, o);
    ASSERT_TRUE(r.converged) << r.termination;
    for (std::size_t k = 0; k < r.q.size(); ++k)
      EXPECT_NEAR(r.q[k], next_cold.q[k], 0.05 * next_cold.q_std[k]) << r.solver << " " << r.names[k];
    EXPECT_LT(rotation_angle_degrees(r.pose.rotation, next_cold.pose.rotation), 0.05 * next_cold.rotation_std.norm());
  }
}

// The reported standard deviations against the spread of the estimates over repeated noise
// draws of one truth (the parameters away from their bounds, where the covariance applies).
TEST(Fit, ReportedStandardDeviationsMatchTheSpread) {
  std::mt19937_64 rng(31);
  SyntheticOptions so;
  so.noise = 1;
  so.expression_min = 0.3;
  so.expression_max = 0.7;
  so.identity_sd = 0.5;
  so.min_iod = so.max_iod = 120;
  const SyntheticCase c = synthesize(pca(), so, rng);
  const std::size_t P = c.q.size();
  const int draws = 60;
  std::vector<double> mean(P, 0), m2(P, 0), reported(P, 0);
  for (int d = 0; d < draws; ++d) {
    const FitResult r = fit(pca(), observe(c, so, rng));
    for (std::size_t k = 0; k < P; ++k) {
      mean[k] += r.q[k];
      m2[k] += r.q[k] * r.q[k];
      reported[k] += r.q_std[k] / draws;
    }
  }
  for (std::size_t k = 0; k < P; ++k) {
    const double m = mean[k] / draws;
    const double spread = std::sqrt(std::max(0.0, m2[k] / draws - m * m) * draws / (draws - 1));
    EXPECT_GT(reported[k], spread / 1.5) << pca().model().parameters()[k].name;
    EXPECT_LT(reported[k], spread * 1.5) << pca().model().parameters()[k].name;
  }
}

TEST(Fit, RefusesBadInput) {
  std::mt19937_64 rng(1);
  const SyntheticCase c = synthesize(pca(), {}, rng);
  Landmarks few = c.landmarks;
  for (std::size_t i = 5; i < few.points.size(); ++i) few.points[i].present = false;
  EXPECT_THROW((void)fit(pca(), few), InvalidInput);
  Landmarks wrong = c.landmarks;
  wrong.scheme = "ibug-68";
  EXPECT_THROW((void)fit(pca(), wrong), InvalidInput);
  Landmarks short_list = c.landmarks;
  short_list.points.resize(100);
  EXPECT_THROW((void)fit(pca(), short_list), InvalidInput);
  FitOptions o;
  o.fixed["no_such_muscle"] = 0.5;
  EXPECT_THROW((void)fit(pca(), c.landmarks, o), InvalidInput);
  o.fixed = {{"smile_left", 3.0}};
  EXPECT_THROW((void)fit(pca(), c.landmarks, o), InvalidInput);
  FitOptions hold;
  hold.free_pose = false;
  EXPECT_THROW((void)fit(pca(), c.landmarks, hold), InvalidInput);
  FitOptions bad_focal;
  bad_focal.focal = -3;
  EXPECT_THROW((void)fit(pca(), c.landmarks, bad_focal), InvalidInput);
  FitOptions bad_weights;
  bad_weights.weights.assign(10, 1.0);
  EXPECT_THROW((void)fit(pca(), c.landmarks, bad_weights), InvalidInput);
  Landmarks nan = c.landmarks;
  nan.points[3].position.x() = std::nan("");
  EXPECT_THROW((void)fit(pca(), nan), InvalidInput);
}

}  // namespace
