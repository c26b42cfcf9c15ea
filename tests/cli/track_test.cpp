// adm track as a user runs it, on a short video adm animate rendered: track.json against its
// documented schema (docs/vision.md, "track.json"), the expression following the path, the
// glTF animation read back with the weights and the pose of track.json at its keyframes, the
// overlay video and the report; a truncated video tracked up to its cut and said so; bad input
// exits 2 naming the file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "adm/io/gltf.h"
#include "adm/video/video.h"
#include "support/run_command.h"

namespace {

namespace fs = std::filesystem;
using adm::test::CommandResult;
using nlohmann::json;

CommandResult run(const std::string& args) { return adm::test::run_command(std::string(ADM_CLI) + " " + args); }

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

// 1.2 s: still, the jaw opening and the smile rising while the head turns, then still again.
const char* kPath = R"({"fps": 30, "size": [320, 240], "camera": {"vertical_fov_degrees": 63},
  "keyframes": [
    {"time": 0.0, "parameters": {"jaw_open": 0.0, "smile_left": 0.0, "smile_right": 0.0},
     "pose": {"yaw": 0, "pitch": 0, "roll": 0, "translation": [0, 0, -24]}},
    {"time": 0.3, "parameters": {"jaw_open": 0.0, "smile_left": 0.0, "smile_right": 0.0}, "pose": {"yaw": 0}},
    {"time": 0.8, "parameters": {"jaw_open": 0.9, "smile_left": 0.8, "smile_right": 0.8}, "pose": {"yaw": 15}},
    {"time": 1.2, "parameters": {"jaw_open": 0.9, "smile_left": 0.8, "smile_right": 0.8}, "pose": {"yaw": 15}}]})";

class Track : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("adm_track_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "path.json") << kPath;
    const CommandResult a = run("animate hopper --path " + (dir_ / "path.json").string() + " --out " +
                                (dir_ / "face.mp4").string() + " --truth " + (dir_ / "truth.json").string());
    ASSERT_EQ(a.code, 0) << a.out;
    tracked_ = run("track " + (dir_ / "face.mp4").string() + " --model hopper --out " + (dir_ / "out").string());
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static inline fs::path dir_;
  static inline CommandResult tracked_;
};

TEST_F(Track, TrackJsonFollowsItsSchema) {
  ASSERT_EQ(tracked_.code, 0) << tracked_.out;
  const json j = read_json(dir_ / "out" / "track.json");
  EXPECT_EQ(j["format"], "adm-track");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["video"]["width"], 320);
  EXPECT_EQ(j["video"]["height"], 240);
  EXPECT_EQ(j["model"], "hopper");
  EXPECT_EQ(j["strategy"], "contour");
  EXPECT_EQ(j["appearance"], true) << "Hopper has her texture: --appearance auto uses it";
  EXPECT_TRUE(j["detector"].is_string());
  const json truth = read_json(dir_ / "truth.json");
  const json& frames = j["frames"];
  ASSERT_EQ(frames.size(), truth["frames"].size());
  const std::vector<std::string> stages = {"decode", "detect", "fit", "filter", "adapt"};
  std::size_t tracked = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    SCOPED_TRACE(i);
    const json& f = frames[i];
    EXPECT_EQ(f["index"], i);
    EXPECT_NEAR(f["time"].get<double>(), truth["frames"][i]["time"].get<double>(), 1e-3);
    ASSERT_TRUE(f["tracked"].is_boolean());
    EXPECT_TRUE(f["status"].is_string());
    if (f["tracked"].get<bool>()) ++tracked;
    if (f["tracked"].get<bool>()) {
      EXPECT_EQ(f["status"].get<std::string>().rfind("tracked", 0), 0u);
      ASSERT_TRUE(f["parameters"].is_object());
      for (const auto& [name, value] : truth["frames"][i]["parameters"].items()) {
        ASSERT_TRUE(f["parameters"].contains(name)) << name;
        EXPECT_TRUE(f["parameters"][name].is_number());
        EXPECT_TRUE(f["std"].contains(name)) << name;
      }
      for (const char* k : {"yaw", "pitch", "roll", "yaw_std", "pitch_std", "roll_std"})
        EXPECT_TRUE(f["pose"][k].is_number()) << k;
      EXPECT_EQ(f["pose"]["translation"].size(), 3u);
      EXPECT_EQ(f["pose"]["translation_std"].size(), 3u);
      EXPECT_GT(f["rms"].get<double>(), 0);
      ASSERT_TRUE(f["appearance"].is_object());
      EXPECT_GT(f["appearance"]["points"].get<int>(), 100);
      EXPECT_GT(f["appearance"]["sigma"].get<double>(), 0);
      EXPECT_GE(f["appearance"]["steps"].get<int>(), 0);
      EXPECT_GT(f["mesh"]["vertices"].get<int>(), 0);
      EXPECT_GT(f["mesh"]["faces"].get<int>(), 0);
    }
    for (const std::string& s : stages) EXPECT_GE(f["seconds"][s].get<double>(), 0) << s;
    EXPECT_GE(f["seconds"]["work_cpu"].get<double>(), 0);  // CPU time: no more than the clock allows
    EXPECT_LE(f["seconds"]["work_cpu"].get<double>(),
              1.5 * (f["seconds"]["fit"].get<double>() + f["seconds"]["filter"].get<double>() +
                     f["seconds"]["adapt"].get<double>()) + 0.002);
  }
  EXPECT_GE(tracked, frames.size() - 1) << "a rendered face in view all along";
  EXPECT_EQ(j["summary"]["frames"], frames.size());
  EXPECT_EQ(j["summary"]["tracked"], tracked);
}

// The detector's landmarks on renders are biased (BENCHMARKS.md: the smile under an open jaw
// reads mostly as nothing), so no tight bound here: the jaw must open with the truth and the
// head turn toward the path's yaw.
TEST_F(Track, FollowsThePath) {
  ASSERT_EQ(tracked_.code, 0) << tracked_.out;
  const json j = read_json(dir_ / "out" / "track.json");
  const json& frames = j["frames"];
  const json& first = frames[5];
  const json& last = frames[frames.size() - 2];
  ASSERT_TRUE(first["tracked"].get<bool>() && last["tracked"].get<bool>());
  EXPECT_GT(last["parameters"]["jaw_open"].get<double>() - first["parameters"]["jaw_open"].get<double>(), 0.3);
  EXPECT_NEAR(first["pose"]["yaw"].get<double>(), 0, 6);
  EXPECT_NEAR(last["pose"]["yaw"].get<double>(), 15, 6);
}

// The texture cue (--appearance, on by default for a person with a texture) against the
// landmarks alone, on a video of the model itself: at the path's last keyframe (held for 0.4 s)
// the jaw, the smiles and the head's turn are those of the truth, which the landmarks alone
// miss (the smile under an open jaw, the brows: BENCHMARKS.md, "Tracking a video").
TEST_F(Track, TheTextureCueRecoversWhatTheLandmarksMiss) {
  ASSERT_EQ(tracked_.code, 0) << tracked_.out;
  const CommandResult off = run("track " + (dir_ / "face.mp4").string() +
                                " --model hopper --appearance off --no-overlay --out " + (dir_ / "off").string());
  ASSERT_EQ(off.code, 0) << off.out;
  const json on_j = read_json(dir_ / "out" / "track.json"), off_j = read_json(dir_ / "off" / "track.json");
  const json truth = read_json(dir_ / "truth.json");
  EXPECT_EQ(off_j["appearance"], false);
  const std::size_t i = on_j["frames"].size() - 2;
  const json& on = on_j["frames"][i];
  const json& landmarks_only = off_j["frames"][i];
  ASSERT_TRUE(on["tracked"].get<bool>() && landmarks_only["tracked"].get<bool>());
  EXPECT_TRUE(landmarks_only["appearance"].is_null());
  double on_error = 0, off_error = 0;
  for (const char* k : {"jaw_open", "smile_left", "smile_right"}) {
    const double t = truth["frames"][i]["parameters"][k].get<double>();
    EXPECT_NEAR(on["parameters"][k].get<double>(), t, 0.1) << k;
    on_error = std::max(on_error, std::abs(on["parameters"][k].get<double>() - t));
    off_error = std::max(off_error, std::abs(landmarks_only["parameters"][k].get<double>() - t));
  }
  EXPECT_GT(off_error, 2 * on_error) << "the landmarks alone do as well: the test shows nothing";
  EXPECT_NEAR(on["pose"]["yaw"].get<double>(), 15, 1.5);
  // A face without a texture of its own cannot have the cue asked for.
  const CommandResult pca = run("track " + (dir_ / "face.mp4").string() +
                                " --model pca --appearance on --max-frames 2 --no-overlay --out " +
                                (dir_ / "bad-appearance").string());
  EXPECT_EQ(pca.code, 2) << pca.out;
  EXPECT_NE(pca.out.find("--appearance"), std::string::npos) << pca.out;
}

TEST_F(Track, GlbAnimationHasTheWeightsAndPoseOfTrackJson) {
  ASSERT_EQ(tracked_.code, 0) << tracked_.out;
  const json j = read_json(dir_ / "out" / "track.json");
  const adm::io::GltfMesh g = adm::io::read_gltf(dir_ / "out" / "track.glb");
  ASSERT_EQ(g.animations.size(), 1u);
  const adm::io::GltfAnimation& a = g.animations[0];
  ASSERT_FALSE(g.morph_targets.empty());
  EXPECT_FALSE(g.texture_png.empty()) << "Hopper's texture";
  std::vector<const json*> shown;
  for (const json& f : j["frames"])
    if (f["parameters"].is_object()) shown.push_back(&f);
  ASSERT_EQ(a.times.size(), shown.size());
  const std::size_t T = g.morph_targets.size();
  ASSERT_EQ(a.weights.size(), shown.size() * T);
  const double t0 = (*shown[0])["time"].get<double>();
  for (std::size_t i = 0; i < shown.size(); ++i) {
    SCOPED_TRACE(i);
    const json& f = *shown[i];
    EXPECT_NEAR(a.times[i], f["time"].get<double>() - t0, 1e-5);
    // A weight is the parameter's offset from its default: differences between keyframes are
    // the parameter's differences.
    for (std::size_t k = 0; k < T; ++k) {
      const std::string& name = g.morph_targets[k].name;
      ASSERT_TRUE(f["parameters"].contains(name)) << name;
      const double dq = f["parameters"][name].get<double>() - (*shown[0])["parameters"][name].get<double>();
      EXPECT_NEAR(a.weights[i * T + k] - a.weights[k], dq, 1e-5) << name;
    }
    // The rotation: R = Rz(roll) Ry(yaw) Rx(pitch) of the frame's angles.
    const double d = std::numbers::pi / 180;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(f["pose"]["roll"].get<double>() * d, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(f["pose"]["yaw"].get<double>() * d, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(f["pose"]["pitch"].get<double>() * d, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    const Eigen::Vector4f& q = a.rotations[i];
    const Eigen::Matrix3d Rq = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
    EXPECT_LT((R - Rq).norm(), 1e-5);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(a.translations[i][c], f["pose"]["translation"][static_cast<std::size_t>(c)].get<double>(), 1e-4);
  }
}

TEST_F(Track, WritesTheOverlayVideoAndTheReport) {
  ASSERT_EQ(tracked_.code, 0) << tracked_.out;
  adm::video::VideoReader overlay(dir_ / "out" / "overlay.mp4");
  EXPECT_EQ(overlay.info().width, 320);
  EXPECT_EQ(overlay.info().height, 240);
  adm::video::Frame frame;
  std::size_t n = 0;
  while (overlay.read(frame)) ++n;
  EXPECT_EQ(n, read_json(dir_ / "out" / "track.json")["frames"].size());
  std::ifstream in(dir_ / "out" / "report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_EQ(html.find("https://"), std::string::npos) << "the report is offline";
  // Every strip image it names exists.
  std::size_t at = 0, images = 0;
  while ((at = html.find("<img src=\"", at)) != std::string::npos) {
    at += 10;
    const std::string file = html.substr(at, html.find('"', at) - at);
    EXPECT_TRUE(fs::exists(dir_ / "out" / file)) << file;
    ++images;
  }
  EXPECT_GT(images, 0u);
}

TEST_F(Track, ATruncatedVideoIsTrackedToItsCutAndSaysSo) {
  const fs::path cut = dir_ / "cut.mp4";
  {
    std::ifstream in(dir_ / "face.mp4", std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  const CommandResult r = run("track " + cut.string() + " --model hopper --no-overlay --out " + (dir_ / "cut").string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("truncated"), std::string::npos) << r.out;
  const json j = read_json(dir_ / "cut" / "track.json");
  EXPECT_GT(j["frames"].size(), 0u);
  EXPECT_LT(j["frames"].size(), read_json(dir_ / "truth.json")["frames"].size());
  EXPECT_TRUE(j["summary"]["warning"].is_string());
}

TEST_F(Track, TheTextureCriterionAndABudgetShapeTheMeshAndItIsMeasured) {
  const fs::path out = dir_ / "textured";
  const CommandResult r = run("track " + (dir_ / "face.mp4").string() +
                              " --model hopper --strategy contour+texture --budget 3000 --measure-mesh --max-frames 8"
                              " --no-overlay --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const json j = read_json(out / "track.json");
  EXPECT_EQ(j["strategy"], "contour+texture");
  for (const json& f : j["frames"]) {
    if (f["mesh"]["faces"].get<std::size_t>() == 0) continue;  // no fit yet
    EXPECT_GE(f["mesh"]["faces"].get<std::size_t>() + 2, 3000u);  // N - 1 or N, within the issue's +-2
    EXPECT_LE(f["mesh"]["faces"].get<std::size_t>(), 3002u);
    // A mesh of 3,000 faces is within a few pixels of the model at this size (the face spans
    // about 200 px), at the landmarks and weighted by the texture's detail.
    for (const char* k : {"landmark_px", "texture_px"}) {
      ASSERT_TRUE(f["mesh"]["error"][k].is_number()) << k;
      EXPECT_GE(f["mesh"]["error"][k].get<double>(), 0) << k;
      EXPECT_LT(f["mesh"]["error"][k].get<double>(), 3) << k;
    }
  }
  EXPECT_TRUE(j["summary"]["mesh"]["error_median"]["texture_px"].is_number());
  // The canonical face has no texture.
  const CommandResult c = run("track " + (dir_ / "face.mp4").string() +
                              " --model canonical --strategy texture --max-frames 2 --no-overlay --out " +
                              (dir_ / "bad-texture").string());
  EXPECT_EQ(c.code, 2) << c.out;
  EXPECT_NE(c.out.find("has no texture"), std::string::npos) << c.out;
}

TEST_F(Track, BadInputExitsTwoNamingTheFile) {
  const fs::path text = dir_ / "not-a-video.mp4";
  std::ofstream(text) << "this is not a video\n";
  CommandResult r = run("track " + text.string() + " --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("not-a-video.mp4"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir_ / "bad" / "track.json"));

  r = run("track " + (dir_ / "missing.mp4").string() + " --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("missing.mp4"), std::string::npos) << r.out;

  fs::create_directories(dir_ / "empty");
  r = run("track " + (dir_ / "empty").string() + " --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;

  r = run("track " + (dir_ / "face.mp4").string() + " --strategy best --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--strategy"), std::string::npos) << r.out;
  r = run("track " + (dir_ / "face.mp4").string() + " --filter kalmann --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--filter"), std::string::npos) << r.out;
  r = run("track " + (dir_ / "face.mp4").string() + " --appearance maybe --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--appearance"), std::string::npos) << r.out;
  r = run("track " + (dir_ / "face.mp4").string() + " --threads -1 --out " + (dir_ / "bad").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--threads"), std::string::npos) << r.out;
}

}  // namespace
