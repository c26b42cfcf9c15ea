// adm::video::FaceRenderer agrees with adm::vision::project (one camera convention), and the
// path sampler follows the path format's specification.
#include "adm/video/face_render.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "adm/face/face_model.h"
#include "adm/video/animation.h"

#if defined(__SANITIZE_ADDRESS__)
// Mesa 22.3's OSMesa leaks 320 bytes once per process (as in tests/render/render_test.cpp).
extern "C" const char* __lsan_default_suppressions() { return "leak:libOSMesa.so\n"; }
#endif

namespace {

using namespace adm;

struct Box {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
};

// The face's silhouette in the render (pixels not the background) against the landmarks'
// projections, with an off-centre, turned pose: a flipped axis or a wrong focal length would
// move or scale one box against the other.
TEST(FaceRender, SilhouetteMatchesTheProjectedLandmarks) {
  const face::FaceData data = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
  const face::FaceModels models = face::build_face_models(data);
  const auto& model = models.variant("canonical").model;
  video::FaceRenderOptions o;
  o.width = 160;
  o.height = 120;
  o.supersample = 1;
  o.background = {0, 0, 1, 1};  // pure blue: the shaded grey face never is
  const video::FaceRenderer renderer(model, data, nullptr, o);
  const vision::Camera camera = vision::Camera::from_fov(o.width, o.height);
  vision::Pose pose;
  pose.rotation = vision::rotation_from_angles({20, -10, 5});
  pose.translation = Vec3(6, 3, -45);
  const std::vector<double> q = model->defaults();
  const render::Image im = renderer.render(q, camera, pose);
  Box drawn;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const auto p = im.pixel(x, y);
      if (p[0] == 0 && p[1] == 0 && p[2] == 255) continue;
      drawn.x0 = std::min(drawn.x0, x + 0.0), drawn.x1 = std::max(drawn.x1, x + 1.0);
      drawn.y0 = std::min(drawn.y0, y + 0.0), drawn.y1 = std::max(drawn.y1, y + 1.0);
    }
  Box projected;
  for (const Vec2& uv : data.uv) {
    const Vec2 x = vision::project(camera, pose, model->eval(q, uv));
    projected.x0 = std::min(projected.x0, x.x()), projected.x1 = std::max(projected.x1, x.x());
    projected.y0 = std::min(projected.y0, x.y()), projected.y1 = std::max(projected.y1, x.y());
  }
  // The landmarks span the face's outline, the mesh reaches a little beyond (the domain's margin):
  // within 2 pixels.
  EXPECT_NEAR(drawn.x0, projected.x0, 2);
  EXPECT_NEAR(drawn.x1, projected.x1, 2);
  EXPECT_NEAR(drawn.y0, projected.y0, 2);
  EXPECT_NEAR(drawn.y1, projected.y1, 2);
  // The face is off-centre to the right and up (+x, +y in camera coordinates: the image's right and top).
  EXPECT_GT(0.5 * (drawn.x0 + drawn.x1), o.width / 2.0);
  EXPECT_LT(0.5 * (drawn.y0 + drawn.y1), o.height / 2.0);
  EXPECT_THROW((void)renderer.render(std::vector<double>(q.size() + 1, 0.0), camera, pose), InvalidInput);
}

// The shipped ground-truth paths do what the tracking measurements need: every muscle through its
// whole range, a second still, yaw to +-30 and pitch to +-15 degrees; the variant with the face
// out of the frame (entirely: no landmark inside the image) for at least half a second.
TEST(AnimationPath, ShippedTrackingPaths) {
  const face::FaceData data = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
  const face::FaceModels models = face::build_face_models(data);
  const Model& model = *models.variant("hopper").model;
  for (const char* name : {"tracking.json", "tracking-leave.json"}) {
    const video::AnimationPath path = video::read_path(std::filesystem::path(ADM_DATA_DIR) / "paths" / name);
    const video::PathSampler s(path, model);
    const double fps = path.fps.value_or(30);
    const std::int64_t n = s.frame_count(fps);
    const vision::Camera camera = path.camera.camera(640, 480);
    std::vector<double> lo(model.parameters().size(), 1e9), hi(lo.size(), -1e9);
    double yaw_lo = 0, yaw_hi = 0, pitch_lo = 0, pitch_hi = 0, still = 0, run = 0, out = 0, out_run = 0;
    video::PathState prev = s.at(0);
    for (std::int64_t i = 0; i < n; ++i) {
      const video::PathState st = s.at(static_cast<double>(i) / fps);
      for (std::size_t k = 0; k < lo.size(); ++k) lo[k] = std::min(lo[k], st.q[k]), hi[k] = std::max(hi[k], st.q[k]);
      yaw_lo = std::min(yaw_lo, st.angles.yaw), yaw_hi = std::max(yaw_hi, st.angles.yaw);
      pitch_lo = std::min(pitch_lo, st.angles.pitch), pitch_hi = std::max(pitch_hi, st.angles.pitch);
      const bool same = i > 0 && st.q == prev.q && st.translation == prev.translation &&
                        st.angles.yaw == prev.angles.yaw && st.angles.pitch == prev.angles.pitch;
      run = same ? run + 1 / fps : 0;
      still = std::max(still, run);
      bool any_inside = false;
      for (const Vec2& uv : data.uv) {
        const Vec3 X = st.pose().rotation * model.eval(st.q, uv) + st.translation;
        const Vec2 x = vision::project(camera, X);
        any_inside |= X.z() < 0 && x.x() >= 0 && x.y() >= 0 && x.x() < 640 && x.y() < 480;
      }
      out_run = any_inside ? 0 : out_run + 1 / fps;
      out = std::max(out, out_run);
      prev = st;
    }
    for (const std::string& m : face::muscle_parameters(models.muscles)) {
      EXPECT_EQ(lo[model.parameter(m)], 0) << name << " " << m;
      EXPECT_EQ(hi[model.parameter(m)], 1) << name << " " << m;
    }
    EXPECT_EQ(yaw_lo, -30) << name;
    EXPECT_EQ(yaw_hi, 30) << name;
    EXPECT_EQ(pitch_lo, -15) << name;
    EXPECT_EQ(pitch_hi, 15) << name;
    EXPECT_GE(still, 1 - 1e-9) << name;
    EXPECT_GE(s.duration(), 10) << name;
    EXPECT_LE(s.duration(), 20) << name;
    if (std::string(name) == "tracking-leave.json") {
      EXPECT_GE(out + 1 / fps, 0.5 - 1e-9) << name;  // frames spaced 1/fps: the run of empty frames spans out + 1/fps
    } else {
      EXPECT_EQ(out, 0) << name;
    }
  }
}

TEST(AnimationPath, SamplesAtKeyframesExactlyLinearBetweenHeldOutside) {
  Model m;
  m.add_parameter({"a", 0, 0, 1, ""});
  m.add_parameter({"b", 0.25, -1, 1, ""});
  const video::AnimationPath p = video::parse_path(
      R"({"keyframes": [{"time": 0.5, "parameters": {"a": 0.5}},
                        {"time": 1.5, "parameters": {"b": 1}, "pose": {"yaw": 30, "translation": [1, 2, -30]}},
                        {"time": 2.0, "parameters": {"a": 1}}]})",
      "p.json");
  const video::PathSampler s(p, m);
  EXPECT_EQ(s.duration(), 2.0);
  EXPECT_EQ(s.frame_count(30), 61);  // 0, 1/30, ..., 2
  EXPECT_EQ(s.frame_count(4), 9);
  const video::PathState k0 = s.at(0.5), k1 = s.at(1.5), k2 = s.at(2.0);
  EXPECT_EQ(k0.q, (std::vector<double>{0.5, 0.25}));  // b: the model's default
  EXPECT_EQ(k0.translation, video::kDefaultPathTranslation);
  EXPECT_EQ(k1.q, (std::vector<double>{0.5, 1.0}));   // a held
  EXPECT_EQ(k1.angles.yaw, 30);
  EXPECT_EQ(k2.q, (std::vector<double>{1.0, 1.0}));
  EXPECT_EQ(k2.translation, Vec3(1, 2, -30));         // held
  EXPECT_EQ(s.at(0).q, k0.q);                          // before the first: held
  EXPECT_EQ(s.at(9).q, k2.q);                          // after the last: held
  const video::PathState mid = s.at(1.0);
  EXPECT_NEAR(mid.q[1], 0.25 + 0.5 * 0.75, 1e-15);
  EXPECT_NEAR(mid.angles.yaw, 15, 1e-15);
  EXPECT_NEAR(mid.translation.z(), -40 + 0.5 * 10, 1e-15);
  EXPECT_NEAR(s.at(1.75).q[0], 0.75, 1e-15);
  EXPECT_TRUE(mid.pose().rotation.isApprox(vision::rotation_from_angles({15, 0, 0})));

  const auto bad = [&](const char* text, const char* expect) {
    try {
      const video::PathSampler x(video::parse_path(text, "bad.json"), m);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
  };
  bad(R"({"keyframes": [{"time": 0, "parameters": {"c": 1}}]})", "keyframe 0: unknown parameter \"c\"");
  bad(R"({"keyframes": [{"time": 0}, {"time": 1, "parameters": {"b": -2}}]})", "keyframe 1: parameter \"b\"");
  bad(R"({"keyframes": [{"time": -1}]})", "keyframe 0");
  bad(R"({"keyframes": [{"time": 0}], "camera": {"focal": 500, "vertical_fov_degrees": 60}})", "camera");
  bad(R"({"keyframes": [{"time": 0}], "fps": 0})", "fps");
  bad(R"({"keyframes": [{"time": 0}], "size": [640.5, 480]})", "size");
  bad(R"({"keyframes": [{"time": 0, "pose": {"translation": [0, 0]}}]})", "keyframe 0");
  bad(R"({"keyframes": [{"time": 0}], "extra": 1})", "unknown key \"extra\"");
  bad(R"([1, 2])", "object");
}

TEST(AnimationPath, CameraFromTheFieldOfViewOrTheFocalLength) {
  const video::AnimationPath a = video::parse_path(R"({"keyframes": [{"time": 0}]})", "a");
  const vision::Camera c = a.camera.camera(640, 480);
  EXPECT_NEAR(c.vertical_fov_degrees(), vision::kDefaultVerticalFovDegrees, 1e-9);
  EXPECT_EQ(c.cx, 320);
  EXPECT_EQ(c.cy, 240);
  const video::AnimationPath b =
      video::parse_path(R"({"camera": {"focal": 500, "cy": 200}, "keyframes": [{"time": 0}]})", "b");
  const vision::Camera d = b.camera.camera(640, 480);
  EXPECT_EQ(d.focal, 500);
  EXPECT_EQ(d.cx, 320);
  EXPECT_EQ(d.cy, 200);
}

}  // namespace
