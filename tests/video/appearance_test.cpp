// adm::vision::AppearanceModel against renders of the model itself (adm::video::FaceRenderer):
// the image is the model's texture drawn where the model is, so the joint objective's minimum
// is the truth whatever the landmarks' bias, and a picture without texture leaves the
// landmark fit where it was.
#include "adm/vision/appearance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "adm/face/face_model.h"
#include "adm/render/image.h"
#include "adm/video/face_render.h"
#include "adm/vision/fit.h"
#include "adm/vision/tracker.h"

// (OSMesa's leak is suppressed for this executable in face_render_test.cpp.)

namespace {

using namespace adm;

struct Scene {
  face::FaceData data = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
  face::FaceModels models = face::build_face_models(data);
  std::shared_ptr<const Model> model = models.variant("hopper").model;
  render::Image texture = render::read_image(models.variant("hopper").texture);
  vision::LandmarkModel lm{model, data};
  vision::Camera camera = vision::Camera::from_fov(640, 480);

  std::vector<double> q(const std::map<std::string, double>& values) const {
    std::vector<double> out = model->defaults();
    for (const auto& [name, v] : values) out[model->parameter(name)] = v;
    return out;
  }

  // The landmarks of the model at q in pose, with Gaussian noise (pixels).
  vision::Landmarks landmarks(const std::vector<double>& qs, const vision::Pose& pose, double noise) const {
    std::mt19937 rng(7);
    std::normal_distribution<double> n(0, noise);
    vision::Landmarks l;
    l.image_width = camera.width;
    l.image_height = camera.height;
    l.points.resize(lm.size());
    const std::vector<Vec3> p = lm.points(qs);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec2 x = vision::project(camera, pose, p[i]);
      l.points[i].present = true;
      l.points[i].position = Vec3(x.x() + n(rng), x.y() + n(rng), 0);
    }
    return l;
  }
};

const Scene& scene() {
  static const Scene s;
  return s;
}

vision::RgbaView view(const render::Image& im) { return {im.width, im.height, im.rgba}; }

vision::FitResult fit_landmarks(const Scene& s, const vision::Landmarks& l) {
  vision::FitOptions o;
  o.focal = s.camera.focal;
  return vision::fit(s.lm, l, o);
}

// The detector's kind of error, made on purpose: landmarks of another expression (the brows
// down, half the smile, less jaw) and a head turned 2 degrees further. The landmark fit then
// reports that expression and pose; the texture, drawn at the truth, brings them back.
TEST(Appearance, RefinementUndoesTheLandmarksBias) {
  const Scene& s = scene();
  const std::vector<double> truth = s.q({{"brow_raise_left", 0.7}, {"brow_raise_right", 0.7}, {"smile_left", 0.6},
                                         {"smile_right", 0.6}, {"jaw_open", 0.4}});
  const std::vector<double> biased = s.q({{"smile_left", 0.3}, {"smile_right", 0.3}, {"jaw_open", 0.25}});
  vision::Pose pose;
  pose.rotation = vision::rotation_from_angles({12, -6, 3});
  pose.translation = Vec3(1.5, -1, -42);
  vision::Pose off = pose;
  off.rotation = vision::rotation_from_angles({14, -4, 3});

  video::FaceRenderOptions ro;
  ro.width = s.camera.width;
  ro.height = s.camera.height;
  const video::FaceRenderer renderer(s.model, s.data, &s.texture, ro);
  const render::Image image = renderer.render(truth, s.camera, pose);
  const vision::Landmarks l = s.landmarks(biased, off, 0.5);
  const vision::FitResult f = fit_landmarks(s, l);
  ASSERT_TRUE(f.converged) << f.termination;

  const vision::AppearanceModel am(s.lm, s.data, view(s.texture));
  vision::AppearanceModel::Report report;
  const vision::FitResult r = am.refine(f, l, view(image), nullptr, &report);
  EXPECT_GT(report.points_used, am.uv().size() / 2);
  EXPECT_GT(report.steps, 0);

  const auto error = [&](const vision::FitResult& x) {
    double e = 0;
    for (std::size_t k : s.lm.expression_parameters()) e = std::max(e, std::abs(x.q[k] - truth[k]));
    return e;
  };
  // The landmark fit is as biased as its landmarks (so the test can fail) ...
  EXPECT_GT(error(f), 0.3);
  EXPECT_GT(vision::rotation_angle_degrees(f.pose.rotation, pose.rotation), 1.5);
  // ... and the refinement is not.
  EXPECT_LT(error(r), 0.08);
  EXPECT_LT(vision::rotation_angle_degrees(r.pose.rotation, pose.rotation), 0.5);
  EXPECT_LT((r.pose.translation - pose.translation).norm(), 0.5);
  // What refine() keeps: the identity and its standard deviations, a given focal length.
  for (std::size_t k : s.lm.identity_parameters()) {
    EXPECT_EQ(r.q[k], f.q[k]);
    EXPECT_EQ(r.q_std[k], f.q_std[k]);
  }
  EXPECT_EQ(r.camera.focal, f.camera.focal);
  // What it estimates anew: the standard deviations of its unknowns.
  for (std::size_t k : s.lm.expression_parameters()) {
    EXPECT_TRUE(std::isfinite(r.q_std[k]) && r.q_std[k] > 0) << k;
  }
  EXPECT_TRUE(std::isfinite(r.angles_std.yaw) && r.angles_std.yaw > 0);
  EXPECT_TRUE(std::isfinite(r.translation_std.z()) && r.translation_std.z() > 0);
  // The residuals it reports are its own solution's.
  const vision::Landmarks refit = s.landmarks(r.q, r.pose, 0);
  for (std::size_t i = 0; i < l.points.size(); i += 50)
    EXPECT_NEAR(r.residual[i], (refit.points[i].position - l.points[i].position).head<2>().norm(), 1e-6) << i;
}

// A picture with no texture (a flat grey) gives the texture term no gradient: the joint
// minimum is the landmarks', where the fit already is.
TEST(Appearance, AFlatImageLeavesTheLandmarkFit) {
  const Scene& s = scene();
  vision::Pose pose;
  pose.rotation = vision::rotation_from_angles({-8, 4, 0});
  pose.translation = Vec3(0, 0, -40);
  const vision::Landmarks l = s.landmarks(s.q({{"jaw_open", 0.5}}), pose, 0.3);
  const vision::FitResult f = fit_landmarks(s, l);
  render::Image grey{s.camera.width, s.camera.height, {}};
  grey.rgba.assign(4 * static_cast<std::size_t>(grey.width * grey.height), 128);
  const vision::AppearanceModel am(s.lm, s.data, view(s.texture));
  const vision::FitResult r = am.refine(f, l, view(grey));
  for (std::size_t k : s.lm.expression_parameters()) EXPECT_NEAR(r.q[k], f.q[k], 0.01) << k;
  EXPECT_LT(vision::rotation_angle_degrees(r.pose.rotation, f.pose.rotation), 0.05);
}

// The tracker with the cue: frames of a turning head whose landmarks carry the same bias every
// frame (the brows unseen, a third of the smile). Filtered, the landmarks alone would settle
// on the bias; refined, each frame's measurement is the truth, and so is the track. Frames
// without an image are not refined.
TEST(Appearance, TheTrackerFollowsTheTextureNotTheLandmarksBias) {
  const Scene& s = scene();
  const std::vector<double> truth =
      s.q({{"brow_raise_left", 0.8}, {"brow_raise_right", 0.8}, {"smile_left", 0.6}, {"smile_right", 0.6}});
  const std::vector<double> biased = s.q({{"smile_left", 0.2}, {"smile_right", 0.2}});
  video::FaceRenderOptions ro;
  ro.width = s.camera.width;
  ro.height = s.camera.height;
  const video::FaceRenderer renderer(s.model, s.data, &s.texture, ro);
  const vision::AppearanceModel am(s.lm, s.data, view(s.texture));
  vision::TrackerOptions o;
  o.fit.focal = s.camera.focal;
  o.fit.solver = vision::FitSolver::kDense;
  o.identity_frames = 4;
  o.appearance = &am;
  vision::Tracker tracker(s.lm, o);
  vision::TrackedFrame last;
  for (int f = 0; f < 12; ++f) {
    vision::Pose pose;
    pose.rotation = vision::rotation_from_angles({2.0 * f, -3, 0});
    pose.translation = Vec3(0, 0, -40);
    const render::Image image = renderer.render(truth, s.camera, pose);
    const vision::Landmarks l = s.landmarks(biased, pose, 0.5);
    const vision::RgbaView v = view(image);
    last = tracker.track(&l, f / 30.0, f == 5 ? nullptr : &v);
    ASSERT_TRUE(last.tracked) << f << ": " << last.status;
    EXPECT_EQ(last.refined, f != 5) << f;
    if (f >= 6) {
      EXPECT_LT(vision::rotation_angle_degrees(last.pose.rotation, pose.rotation), 0.5) << f;
    }
  }
  for (std::size_t k : s.lm.expression_parameters())
    EXPECT_NEAR(last.q[k], truth[k], 0.08) << s.model->parameters()[k].name;
}

TEST(Appearance, BadInputIsNamed) {
  const Scene& s = scene();
  const auto throws = [](auto&& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << "no exception, expected one naming " << what;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  vision::AppearanceOptions o;
  o.weight = -1;
  throws([&] { vision::AppearanceModel(s.lm, s.data, view(s.texture), o); }, "weight");
  o = {};
  o.blur_px = {};
  throws([&] { vision::AppearanceModel(s.lm, s.data, view(s.texture), o); }, "blur_px");
  o = {};
  o.points = 10;
  throws([&] { vision::AppearanceModel(s.lm, s.data, view(s.texture), o); }, "points");
  const std::vector<std::uint8_t> none;
  throws([&] { vision::AppearanceModel(s.lm, s.data, vision::RgbaView{0, 0, none}); }, "texture");

  const vision::AppearanceModel am(s.lm, s.data, view(s.texture));
  vision::Pose pose;
  const vision::Landmarks l = s.landmarks(s.model->defaults(), pose, 0.3);
  const vision::FitResult f = fit_landmarks(s, l);
  render::Image small{320, 240, std::vector<std::uint8_t>(4 * 320 * 240, 0)};
  throws([&] { (void)am.refine(f, l, view(small)); }, "320 x 240");
}

}  // namespace
