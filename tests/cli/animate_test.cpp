// adm animate as a user runs it: the video it writes reads back, its --truth follows the path's
// specification (keyframe values exactly at keyframe times, linear between, held when left out),
// bad path files exit 2 naming the file and the keyframe and leave no output.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "adm/video/animation.h"
#include "adm/video/video.h"
#include "support/run_command.h"

namespace {

namespace fs = std::filesystem;
using adm::test::CommandResult;
using nlohmann::json;

CommandResult run(const std::string& args) { return adm::test::run_command(std::string(ADM_CLI) + " " + args); }

class Animate : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("adm_animate_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write_path(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  std::vector<std::string> listing() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }
  fs::path dir_;
};

// Three keyframes over 0.5 s; smile_left is left out of the second (held), the pose's yaw moves.
const char* kPath = R"({"fps": 30, "camera": {"vertical_fov_degrees": 63},
  "keyframes": [
    {"time": 0.0, "parameters": {"smile_left": 0.2, "jaw_open": 0.0},
     "pose": {"yaw": -10, "pitch": 4, "roll": 0, "translation": [0, 0, -40]}},
    {"time": 0.2, "parameters": {"jaw_open": 0.6}, "pose": {"yaw": 20}},
    {"time": 0.5, "parameters": {"smile_left": 1.0, "jaw_open": 0.3},
     "pose": {"yaw": 0, "pitch": -6, "translation": [2, -1, -45]}}]})";

TEST_F(Animate, WritesAVideoTheReaderReadsAndTheTruth) {
  const fs::path path = write_path("p.json", kPath);
  const fs::path out = dir_ / "a.mp4", truth = dir_ / "a.truth.json";
  const CommandResult r = run("animate hopper --path " + path.string() + " --out " + out.string() +
                              " --size 128x96 --truth " + truth.string());
  ASSERT_EQ(r.code, 0) << r.out;
  // 0.5 s at 30 fps: frames at 0, 1/30, ..., 15/30 = 0.5 (the last keyframe is on the grid).
  const int n = 16;
  adm::video::VideoReader reader(out);
  EXPECT_EQ(reader.info().width, 128);
  EXPECT_EQ(reader.info().height, 96);
  EXPECT_NEAR(reader.info().fps, 30, 1e-9);
  adm::video::Frame f;
  int frames = 0;
  while (reader.read(f)) {
    if (frames == 0) {  // the face is there: not a uniform background
      int lo = 255, hi = 0;
      for (std::size_t k = 0; k < f.image.rgba.size(); k += 4) lo = std::min<int>(lo, f.image.rgba[k]), hi = std::max<int>(hi, f.image.rgba[k]);
      EXPECT_GT(hi - lo, 40);
    }
    ++frames;
  }
  EXPECT_EQ(frames, n);
  EXPECT_EQ(reader.warning(), "");

  std::ifstream in(truth);
  const json t = json::parse(in);
  EXPECT_EQ(t["format"], "adm-animation-truth");
  ASSERT_EQ(t["frames"].size(), static_cast<std::size_t>(n));
  EXPECT_EQ(t["width"], 128);
  EXPECT_EQ(t["height"], 96);
  // The camera of a 63° vertical field of view on a 96-pixel-high image, centred.
  EXPECT_NEAR(t["camera"]["focal"].get<double>(), 48 / std::tan(31.5 * M_PI / 180), 1e-9);
  EXPECT_EQ(t["camera"]["cx"], 64.0);
  EXPECT_EQ(t["camera"]["cy"], 48.0);
  const auto& fr = t["frames"];
  const auto param = [&](int i, const char* name) { return fr[std::size_t(i)]["parameters"][name].get<double>(); };
  const auto pose = [&](int i, const char* name) { return fr[std::size_t(i)]["pose"][name].get<double>(); };
  const auto tr = [&](int i, int c) { return fr[std::size_t(i)]["pose"]["translation"][std::size_t(c)].get<double>(); };
  for (int i = 0; i < n; ++i) EXPECT_NEAR(fr[std::size_t(i)]["time"].get<double>(), i / 30.0, 1e-12);
  // At the keyframes (frames 0, 6, 15): exactly their values; left out: the previous keyframe's.
  EXPECT_EQ(param(0, "smile_left"), 0.2);
  EXPECT_EQ(param(0, "jaw_open"), 0.0);
  EXPECT_EQ(pose(0, "yaw"), -10);
  EXPECT_EQ(pose(0, "pitch"), 4);
  EXPECT_EQ(param(6, "smile_left"), 0.2);  // held
  EXPECT_EQ(param(6, "jaw_open"), 0.6);
  EXPECT_EQ(pose(6, "yaw"), 20);
  EXPECT_EQ(pose(6, "pitch"), 4);          // held
  EXPECT_EQ(tr(6, 2), -40);
  EXPECT_EQ(param(15, "smile_left"), 1.0);
  EXPECT_EQ(param(15, "jaw_open"), 0.3);
  EXPECT_EQ(pose(15, "pitch"), -6);
  EXPECT_EQ(tr(15, 0), 2);
  EXPECT_EQ(tr(15, 2), -45);
  // Untouched parameters stay at the model's defaults (the muscles' 0).
  EXPECT_EQ(param(9, "brow_raise_right"), 0.0);
  // Between: linear in time. Frame 3 (t = 0.1) halfway from keyframe 0 to 1; frame 10 (t = 1/3)
  // 4/9 of the way from keyframe 1 (0.2) to 2 (0.5).
  EXPECT_NEAR(param(3, "jaw_open"), 0.3, 1e-12);
  EXPECT_NEAR(pose(3, "yaw"), 5, 1e-12);
  const double s = (10 / 30.0 - 0.2) / 0.3;
  EXPECT_NEAR(param(10, "smile_left"), 0.2 + s * 0.8, 1e-12);
  EXPECT_NEAR(param(10, "jaw_open"), 0.6 + s * (0.3 - 0.6), 1e-12);
  EXPECT_NEAR(pose(10, "pitch"), 4 + s * (-6 - 4), 1e-12);
  EXPECT_NEAR(tr(10, 1), s * -1, 1e-12);
  // The rotation is a rotation and has the frame's angles' yaw: R = Rz Ry Rx, R(0,2) = sin(yaw) cos(pitch)...
  for (int i : {0, 3, 10}) {
    const auto& R = fr[std::size_t(i)]["pose"]["rotation"];
    const double yaw = pose(i, "yaw") * M_PI / 180;
    EXPECT_NEAR(-R[2][0].get<double>(), std::sin(yaw), 1e-9) << "frame " << i;  // roll 0: R(2,0) = -sin(yaw)
  }
  EXPECT_EQ(fr[0]["in_frame"], 1.0);
  EXPECT_EQ(listing(), (std::vector<std::string>{"a.mp4", "a.truth.json", "p.json"}));

  // adm::video::read_truth gives the same, with each frame's rotation made from its angles.
  const adm::video::AnimationTruth rt = adm::video::read_truth(truth);
  ASSERT_EQ(rt.frames.size(), static_cast<std::size_t>(n));
  EXPECT_EQ(rt.camera.width, 128);
  EXPECT_EQ(rt.camera.focal, t["camera"]["focal"].get<double>());
  const auto smile = static_cast<std::size_t>(
      std::find(rt.names.begin(), rt.names.end(), "smile_left") - rt.names.begin());
  ASSERT_LT(smile, rt.names.size());
  for (int i = 0; i < n; ++i) {
    const adm::video::TruthFrame& x = rt.frames[std::size_t(i)];
    EXPECT_EQ(x.index, i);
    EXPECT_EQ(x.q[smile], param(i, "smile_left"));
    EXPECT_TRUE(x.pose.rotation.isApprox(adm::vision::rotation_from_angles(x.angles), 1e-12)) << "frame " << i;
    EXPECT_EQ(x.pose.translation.z(), tr(i, 2));
  }
  EXPECT_THROW((void)adm::video::read_truth(path), adm::InvalidInput);  // a path is not a truth
}

TEST_F(Animate, AFaceOutOfTheFrameLeavesTheBackground) {
  const fs::path path = write_path("p.json", R"({"keyframes": [{"time": 0, "pose": {"translation": [500, 0, -40]}},
      {"time": 0.1, "pose": {"translation": [0, 0, 40]}}]})");  // beside, then behind the camera
  const fs::path out = dir_ / "empty.y4m", truth = dir_ / "t.json";
  const CommandResult r =
      run("animate canonical --path " + path.string() + " --out " + out.string() + " --size 64x48 --truth " + truth.string());
  ASSERT_EQ(r.code, 0) << r.out;
  adm::video::VideoReader reader(out);
  adm::video::Frame f;
  int frames = 0;
  while (reader.read(f)) {
    for (std::size_t k = 0; k < f.image.rgba.size(); k += 4)  // the background, 0.45 grey = 115, within Y4M's rounding
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(f.image.rgba[k + std::size_t(c)], 115, 3) << "frame " << frames;
    ++frames;
  }
  EXPECT_EQ(frames, 4);
  std::ifstream in(truth);
  const json t = json::parse(in);
  for (const auto& fr : t["frames"]) EXPECT_EQ(fr["in_frame"], 0.0);
}

TEST_F(Animate, NoiseHasTheGivenStandardDeviation) {
  const fs::path path = write_path("p.json", R"({"keyframes": [{"time": 0}]})");
  const fs::path clean = dir_ / "clean.y4m", noisy = dir_ / "noisy.y4m";
  ASSERT_EQ(run("animate hopper --path " + path.string() + " --out " + clean.string() + " --size 96x96").code, 0);
  ASSERT_EQ(run("animate hopper --path " + path.string() + " --out " + noisy.string() + " --size 96x96 --noise 6").code, 0);
  adm::video::VideoReader a(clean), b(noisy);
  adm::video::Frame fa, fb;
  ASSERT_TRUE(a.read(fa));
  ASSERT_TRUE(b.read(fb));
  double ss = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < fa.image.rgba.size(); ++k) {
    if (k % 4 == 3 || fa.image.rgba[k] < 30 || fa.image.rgba[k] > 225) continue;  // away from clamping
    const double d = double(fb.image.rgba[k]) - double(fa.image.rgba[k]);
    ss += d * d;
    ++n;
  }
  ASSERT_GT(n, 1000u);
  // sigma 6, plus Y4M's rounding on both sides (under a level each): within 20 %.
  EXPECT_NEAR(std::sqrt(ss / double(n)), 6, 1.2);
}

struct BadPath {
  const char* name;
  const char* text;
  const char* expect;  // in the message besides the file's name
};

TEST_F(Animate, BadPathsExitTwoNamingFileAndKeyframeAndLeaveNothing) {
  const std::vector<BadPath> cases = {
      {"malformed.json", R"({"keyframes": [{"time": 0},)", "malformed JSON"},
      {"times.json", R"({"keyframes": [{"time": 0}, {"time": 1}, {"time": 1}]})", "keyframe 2"},
      {"backwards.json", R"({"keyframes": [{"time": 0.5}, {"time": 0.25}]})", "keyframe 1"},
      {"unknown.json", R"({"keyframes": [{"time": 0}, {"time": 1, "parameters": {"smyle_left": 1}}]})", "keyframe 1"},
      {"nan.json", R"({"keyframes": [{"time": 0, "parameters": {"smile_left": NaN}}]})", "malformed JSON"},
      {"infinite.json", R"({"keyframes": [{"time": 0}, {"time": 1, "pose": {"yaw": 1e999}}]})", "overflow"},
      {"huge.json", R"({"keyframes": [{"time": 0}, {"time": 1, "pose": {"yaw": 1e300}}]})", "keyframe 1"},
      {"range.json", R"({"keyframes": [{"time": 0, "parameters": {"jaw_open": 1.5}}]})", "keyframe 0"},
      {"empty.json", R"({"keyframes": []})", "keyframes"},
      {"typo.json", R"({"keyframes": [{"time": 0, "pose": {"yaww": 3}}]})", "keyframe 0"},
      {"string.json", R"({"keyframes": [{"time": "0"}]})", "keyframe 0"},
  };
  for (const BadPath& c : cases) {
    const fs::path path = write_path(c.name, c.text);
    const fs::path out = dir_ / "out.mp4", truth = dir_ / "truth.json";
    const CommandResult r =
        run("animate hopper --path " + path.string() + " --out " + out.string() + " --size 64x48 --truth " + truth.string());
    EXPECT_EQ(r.code, 2) << c.name << ": " << r.out;
    EXPECT_NE(r.out.find(path.string()), std::string::npos) << c.name << ": " << r.out;
    EXPECT_NE(r.out.find(c.expect), std::string::npos) << c.name << ": " << r.out;
    EXPECT_FALSE(fs::exists(out)) << c.name;
    EXPECT_FALSE(fs::exists(truth)) << c.name;
  }
  // Only the path files: no output, no temporary.
  EXPECT_EQ(listing().size(), cases.size());
}

TEST_F(Animate, BadOptionsExitTwo) {
  const fs::path path = write_path("p.json", R"({"keyframes": [{"time": 0}]})");
  const std::string base = "animate hopper --path " + path.string() + " --out ";
  CommandResult r = run(base + (dir_ / "odd.mp4").string() + " --size 63x48");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("even"), std::string::npos) << r.out;
  r = run(base + (dir_ / "x.mp4").string() + " --size 64by48");
  EXPECT_EQ(r.code, 2) << r.out;
  r = run(base + (dir_ / "x.mp4").string() + " --noise -1");
  EXPECT_EQ(r.code, 2) << r.out;
  r = run(base + (dir_ / "x.txt").string());
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("animate nobody --path " + path.string() + " --out " + (dir_ / "x.mp4").string());
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("animate hopper --path " + (dir_ / "missing.json").string() + " --out " + (dir_ / "x.mp4").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_EQ(listing(), std::vector<std::string>{"p.json"});
}

}  // namespace
