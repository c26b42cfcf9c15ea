// adm fit as a user runs it: a photo end to end (the detector, the fit, every output), a
// landmarks file, and bad input refused with exit code 2.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/render/image.h"
#include "adm/vision/landmarks.h"
#include "support/run_command.h"

namespace {

using Result = adm::test::CommandResult;

const std::filesystem::path kPhotos = std::filesystem::path(ADM_DATA_DIR) / "face" / "photos";

// Strings appended piecewise: GCC 12 warns (-Wrestrict) on some + chains.
Result run(const std::string& args) {
  std::string command(ADM_CLI);
  command.append(" ").append(args);
  return adm::test::run_command(command);
}

std::string cat(std::initializer_list<std::string> parts) {
  std::string s;
  for (const auto& p : parts) s.append(p);
  return s;
}

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / cat({"adm-cli-fit-", std::to_string(::getpid()), "-", name});
}

std::string quoted(const std::filesystem::path& p) {
  std::string q = "'";
  q.append(p.string()).append("'");
  return q;
}


nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// The fit of the Hopper portrait, shared by the tests below (one detector run), removed when
// the test process exits.
const std::filesystem::path& hopper_fit() {
  struct Fit {
    std::filesystem::path dir = temp("hopper");
    Fit() {
      const Result r = run(cat({"fit ", quoted(kPhotos / "grace_hopper.jpg"), " --out ", quoted(dir)}));
      EXPECT_EQ(r.code, 0) << r.out;
    }
    ~Fit() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  };
  static const Fit fit;
  return fit.dir;
}

TEST(CliFit, FitsAPhotoAndWritesEveryOutput) {
  const auto& dir = hopper_fit();
  const nlohmann::json fit = read_json(dir / "fit.json");
  EXPECT_EQ(fit["format"], "adm-fit");
  EXPECT_TRUE(fit["solver"]["converged"].get<bool>());
  // The issue's target on the shipped portraits: residual <= 3 % of the inter-ocular distance.
  EXPECT_LE(fit["residuals"]["nme"].get<double>(), 0.03);
  EXPECT_EQ(fit["residuals"]["used"], 468);
  EXPECT_EQ(fit["fitted"].size(), 468u);
  for (const char* name : {"smile_left", "jaw_open", "pca_0"}) {
    EXPECT_TRUE(fit["parameters"].contains(name)) << name;
    EXPECT_TRUE(fit["std"][name].is_number()) << name;
  }
  const adm::render::Image photo = adm::render::read_image(kPhotos / "grace_hopper.jpg");
  const adm::render::Image overlay = adm::render::read_png(dir / "overlay.png");
  EXPECT_EQ(overlay.width, photo.width);
  EXPECT_EQ(overlay.height, photo.height);
  EXPECT_NE(overlay.rgba, photo.rgba);  // something was drawn
  EXPECT_EQ(adm::vision::read_landmarks(dir / "landmarks.json").n_present(), 468u);
  EXPECT_GT(std::filesystem::file_size(dir / "mesh.obj"), 10000u);
  // face.glb: the fitted mesh as shown, with the mouth's dark cavity (and the eyes closed).
  const adm::io::GltfMesh glb = adm::io::read_gltf(dir / "face.glb");
  ASSERT_EQ(glb.colors.size(), glb.positions.size());
  std::size_t dark = 0;
  for (const auto& c : glb.colors) dark += c.maxCoeff() < 0.5f;
  EXPECT_GT(dark, 20u);
  EXPECT_GT(glb.positions.size(), adm::io::read_mesh(dir / "mesh.obj").n_vertices());
}

// The landmarks file adm fit wrote, fitted again with Hopper's own model and her identity held:
// the same photo, so the pose agrees with the PCA fit's.
TEST(CliFit, FitsALandmarksFileWithHeldGroups) {
  const auto& dir = hopper_fit();
  const auto out = temp("hopper-landmarks");
  const Result r = run(cat({"fit --landmarks ", quoted(dir / "landmarks.json"), " --model hopper --free pose,camera,expression --out ", quoted(out), " --json"}));
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json a = read_json(dir / "fit.json"), b = read_json(out / "fit.json");
  EXPECT_FALSE(b["parameters"].contains("pca_0"));
  EXPECT_NEAR(a["pose"]["yaw"].get<double>(), b["pose"]["yaw"].get<double>(), 3.0);
  EXPECT_NEAR(a["pose"]["roll"].get<double>(), b["pose"]["roll"].get<double>(), 3.0);
  EXPECT_TRUE(std::filesystem::exists(out / "overlay.png"));
  std::filesystem::remove_all(out);
}

TEST(CliFit, RefusesBadInput) {
  const auto out = temp("bad");
  const auto bad = temp("bad.json");
  {
    std::ofstream f(bad);
    f << R"({"format": "adm-landmarks", "version": 1, "scheme": "mediapipe-468",
            "image": {"width": 10, "height": 10}, "points": [[1, 2]]})";
  }
  Result r = run(cat({"fit --landmarks ", quoted(bad), " --out ", quoted(out)}));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("$.points"), std::string::npos) << r.out;
  r = run(cat({"fit --landmarks ", quoted(hopper_fit() / "landmarks.json"), " --free pose,mood --out ", quoted(out)}));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("mood"), std::string::npos) << r.out;
  r = run(cat({"fit --landmarks ", quoted(hopper_fit() / "landmarks.json"), " --model nobody --out ", quoted(out)}));
  EXPECT_EQ(r.code, 2) << r.out;
  r = run(cat({"fit ", quoted(bad), " --out ", quoted(out)}));  // not an image
  EXPECT_EQ(r.code, 2) << r.out;
  r = run(cat({"fit --landmarks /nonexistent.json --out ", quoted(out)}));
  EXPECT_EQ(r.code, 2) << r.out;
  r = run(cat({"fit --out ", quoted(out)}));  // neither an image nor landmarks
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_FALSE(std::filesystem::exists(out / "fit.json"));
  std::filesystem::remove(bad);
}

// --new-person: the photo becomes a face model of its own (the detected 3D landmarks with the
// fitted expression taken out, the same muscles) with the photo unwrapped as its texture.
// Refitting the same landmarks with it must find the same expression (the expression was not
// baked into the rest face) at a lower residual than the PCA face (it is this person's shape),
// and adm refine must load it.
TEST(CliFit, NewPersonFromAPhoto) {
  const auto& dir = hopper_fit();
  const auto out = temp("ada");
  Result r = run(cat({"fit --landmarks ", quoted(dir / "landmarks.json"), " --new-person ada --out ", quoted(out)}));
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"ada.json", "ada.png", "ada.base.obj"}) EXPECT_TRUE(std::filesystem::exists(out / f)) << f;
  const adm::Model model = adm::io::load_model(out / "ada.json");
  EXPECT_NO_THROW((void)model.parameter("smile_left"));
  EXPECT_NO_THROW((void)model.parameter("jaw_open"));
  const adm::render::Image tex = adm::render::read_png(out / "ada.png");
  ASSERT_EQ(tex.width, 512);
  ASSERT_EQ(tex.height, 512);
  const auto centre = tex.pixel(256, 200), corner = tex.pixel(2, 2);
  EXPECT_GT(int(centre[0]) + centre[1] + centre[2], 150);  // the face
  EXPECT_EQ(int(corner[0]) + corner[1] + corner[2], 0);    // black off the face

  const auto refit = temp("ada-refit");
  r = run(cat({"fit --landmarks ", quoted(dir / "landmarks.json"), " --model ", quoted(out / "ada.json"),
               " --free pose,camera,expression --out ", quoted(refit)}));
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json a = read_json(dir / "fit.json"), b = read_json(refit / "fit.json");
  EXPECT_LT(b["residuals"]["nme"].get<double>(), a["residuals"]["nme"].get<double>());
  for (const auto& [name, value] : b["parameters"].items())
    EXPECT_NEAR(value.get<double>(), a["parameters"][name].get<double>(), 0.05) << name;

  // ada.json names its base, so adm refine needs no --base.
  EXPECT_EQ(model.base(), out / "ada.base.obj");
  r = run(cat({"refine ", quoted(out / "ada.json"), " --strategy contour --out ", quoted(out / "refined.obj")}));
  EXPECT_EQ(r.code, 0) << r.out;
  std::filesystem::remove_all(out);
  std::filesystem::remove_all(refit);
}

TEST(CliFit, NewPersonNeedsThePhoto) {
  adm::vision::Landmarks l = adm::vision::read_landmarks(hopper_fit() / "landmarks.json");
  l.image_file.clear();
  const auto file = temp("no-photo.json");
  adm::vision::write_landmarks(file, l);
  const auto out = temp("no-photo");
  const Result r = run(cat({"fit --landmarks ", quoted(file), " --new-person ada --out ", quoted(out)}));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("needs the photo"), std::string::npos) << r.out;
  std::filesystem::remove(file);
}

}  // namespace
