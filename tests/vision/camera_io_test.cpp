// Camera files (vision/camera_io.h): the adm-camera document round-trips, a fit.json's camera
// is the fit's own (its pixels are the fit's projection), and bad documents are refused naming
// the JSON path.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "adm/core/error.h"
#include "adm/vision/camera.h"
#include "adm/vision/camera_io.h"
#include "adm/vision/fit_io.h"

namespace adm::vision {
namespace {

ViewCamera sample_camera() {
  ViewCamera c;
  c.rotation = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  c.translation = Vec3(1.25, -2.5, -47.125);
  c.focal = 812.3456789012345;
  c.cx = 319.5;
  c.cy = 241.25;
  c.width = 640;
  c.height = 480;
  c.near = 0.5;
  return c;
}

FitResult pixel_fit() {
  FitResult r;
  r.units = LandmarkUnits::kPixels;
  r.pose.rotation = Eigen::AngleAxisd(-0.4, Vec3(0.2, 1, 0.1).normalized()).toRotationMatrix();
  r.pose.translation = Vec3(-0.5, 1.5, -60);
  r.angles = angles_from_rotation(r.pose.rotation);
  r.camera = Camera::from_fov(512, 384, 50);
  r.camera.cx = 250.5;
  return r;
}

std::string expect_invalid(const std::string& text) {
  try {
    (void)parse_camera(text, "cam.json");
  } catch (const InvalidInput& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted: " << text;
  return {};
}

TEST(CameraIo, AnAdmCameraDocumentReadsBackTheSameCamera) {
  const ViewCamera c = sample_camera();
  const ViewCamera r = parse_camera(format_camera(c));
  EXPECT_EQ(r.rotation, c.rotation);
  EXPECT_EQ(r.translation, c.translation);
  EXPECT_EQ(r.focal, c.focal);
  EXPECT_EQ(r.cx, c.cx);
  EXPECT_EQ(r.cy, c.cy);
  EXPECT_EQ(r.width, c.width);
  EXPECT_EQ(r.height, c.height);
  EXPECT_EQ(r.near, c.near);
}

TEST(CameraIo, AFitsCameraProjectsItsPointsWhereTheFitDoes) {
  const FitResult fit = pixel_fit();
  const ViewCamera c = parse_camera(format_fit(fit), "fit.json");
  EXPECT_EQ(c.width, 512);
  EXPECT_EQ(c.height, 384);
  for (const Vec3& p : {Vec3(0, 0, 0), Vec3(5, -3, 2), Vec3(-7, 6, -4)}) {
    const Vec2 expected = project(fit.camera, fit.pose, p);
    EXPECT_LT((c.pixel(c.to_camera(p)) - expected).norm(), 1e-9) << p.transpose();
  }
}

TEST(CameraIo, APoseScaleIsFoldedIntoTheTranslationKeepingThePixels) {
  const ViewCamera c = sample_camera();
  nlohmann::json j = nlohmann::json::parse(format_camera(c));
  const double s = 2.5;
  // X = s R p + t' with t' = s t: the same pixels as R p + t.
  for (auto& x : j["pose"]["translation"]) x = x.get<double>() * s;
  j["pose"]["scale"] = s;
  const ViewCamera r = parse_camera(j.dump());
  for (const Vec3& p : {Vec3(0, 0, 0), Vec3(3, 1, -2)})
    EXPECT_LT((r.pixel(r.to_camera(p)) - c.pixel(c.to_camera(p))).norm(), 1e-9);
}

TEST(CameraIo, BadDocumentsAreRefusedNamingThePath) {
  const nlohmann::json good = nlohmann::json::parse(format_camera(sample_camera()));
  auto with = [&](const char* ptr, const nlohmann::json& value) {
    nlohmann::json j = good;
    j[nlohmann::json::json_pointer(ptr)] = value;
    return j.dump();
  };
  auto without = [&](const char* ptr) {
    nlohmann::json j = good;
    const nlohmann::json::json_pointer p(ptr);
    j[p.parent_pointer()].erase(p.back());
    return j.dump();
  };
  EXPECT_NE(expect_invalid("{").find("cam.json: $: not valid JSON"), std::string::npos);
  EXPECT_NE(expect_invalid("[1]").find("$: expected an object"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/format", "adm-landmarks")).find("$.format"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/version", 2)).find("$.version"), std::string::npos);
  EXPECT_NE(expect_invalid(without("/pose")).find("missing member \"pose\""), std::string::npos);
  EXPECT_NE(expect_invalid(without("/camera/focal")).find("$.camera: missing member \"focal\""), std::string::npos);
  EXPECT_NE(expect_invalid(with("/camera/focal", "800")).find("$.camera.focal: expected a number"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/camera/focal", -1.0)).find("focal"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/camera/width", 0)).find("$.camera.width: 0 pixels"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/camera/height", 100000)).find("$.camera.height"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/camera/width", 640.5)).find("$.camera.width: expected an integer"),
            std::string::npos);
  EXPECT_NE(expect_invalid(with("/pose/translation/2", nullptr)).find("$.pose.translation[2]"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/pose/rotation/1", nlohmann::json::array({1, 2}))).find("$.pose.rotation[1]"),
            std::string::npos);
  EXPECT_NE(expect_invalid(with("/pose/rotation/0/0", 2.0)).find("rotation"), std::string::npos);  // not a rotation
  EXPECT_NE(expect_invalid(with("/pose/scale", 0.0)).find("$.pose.scale"), std::string::npos);
  EXPECT_NE(expect_invalid(with("/near", -1.0)).find("near"), std::string::npos);
  // A non-finite number cannot be written as JSON; one beyond a double's range is refused.
  std::string text = good.dump();
  text.replace(text.find("\"cx\":") + 5, 5, "1e999");
  EXPECT_FALSE(expect_invalid(text).empty());
  std::string deep = "{\"format\":\"adm-camera\",\"version\":1,\"pose\":";
  for (int k = 0; k < 20; ++k) deep += "[";
  EXPECT_NE(expect_invalid(deep).find("nested deeper"), std::string::npos);
}

TEST(CameraIo, AFitOf3DPointsHasNoCamera) {
  FitResult fit = pixel_fit();
  fit.units = LandmarkUnits::kCentimetres;
  EXPECT_NE(expect_invalid(format_fit(fit)).find("has no camera"), std::string::npos);
}

TEST(CameraIo, AMissingFileIsAnIOErrorNamingIt) {
  const std::filesystem::path missing = std::filesystem::temp_directory_path() / "adm-no-such-camera.json";
  try {
    (void)read_camera(missing);
    FAIL() << "read a missing file";
  } catch (const IOError& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos);
  }
}

}  // namespace
}  // namespace adm::vision
