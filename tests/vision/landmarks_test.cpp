// The adm-landmarks v1 format: round trips, and every malformed file refused with its JSON path.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "adm/core/error.h"
#include "adm/vision/landmarks.h"

namespace {

using namespace adm;
using namespace adm::vision;

std::string points_json(std::size_t n, const std::string& entry = "[1.5, 2.25, -0.5]") {
  std::string s = "[";
  for (std::size_t i = 0; i < n; ++i) s += (i ? ", " : "") + entry;
  return s + "]";
}

std::string doc(const std::string& points, const std::string& extra = "") {
  return R"({"format": "adm-landmarks", "version": 1, "scheme": "mediapipe-468",
             "image": {"width": 640, "height": 480, "file": "photo.png"}, )" +
         extra + R"("points": )" + points + "}";
}

void expect_refused(const std::string& text, const std::string& fragment) {
  try {
    (void)parse_landmarks(text, "test.json");
    ADD_FAILURE() << "accepted: " << text.substr(0, 200);
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.json"), std::string::npos) << e.what();
  }
}

TEST(Landmarks, ParsesTheDocumentedFormat) {
  std::string pts = "[";
  for (std::size_t i = 0; i < kMediaPipeLandmarks; ++i) {
    if (i) pts += ", ";
    pts += i % 7 == 0 ? "null" : (i % 2 ? "[10, 20]" : "[10, 20, -3]");
  }
  pts += "]";
  const Landmarks l = parse_landmarks(doc(pts), "test.json");
  EXPECT_EQ(l.image_width, 640);
  EXPECT_EQ(l.image_height, 480);
  EXPECT_EQ(l.image_file, "photo.png");
  EXPECT_EQ(l.units, LandmarkUnits::kPixels);
  ASSERT_EQ(l.points.size(), kMediaPipeLandmarks);
  EXPECT_FALSE(l.points[0].present);
  EXPECT_TRUE(l.points[1].present);
  EXPECT_FALSE(l.points[1].has_z);
  EXPECT_TRUE(l.points[2].has_z);
  EXPECT_EQ(l.points[2].position, Vec3(10, 20, -3));
  EXPECT_EQ(l.n_present(), kMediaPipeLandmarks - (kMediaPipeLandmarks + 6) / 7);
}

TEST(Landmarks, RoundTripIsExact) {
  Landmarks l = parse_landmarks(doc(points_json(kMediaPipeLandmarks)), "x");
  l.points[5].position = Vec3(0.1 + 0.2, 1.0 / 3.0, 2e-17);
  l.points[6].present = false;
  l.detector = "test";
  l.faces = 2;
  l.box = std::array<double, 4>{1, 2, 3, 4.5};
  l.score = 0.875;
  const auto path = std::filesystem::temp_directory_path() / "adm_landmarks_roundtrip.json";
  write_landmarks(path, l);
  const Landmarks r = read_landmarks(path);
  std::filesystem::remove(path);
  ASSERT_EQ(r.points.size(), l.points.size());
  for (std::size_t i = 0; i < l.points.size(); ++i) {
    EXPECT_EQ(r.points[i].present, l.points[i].present);
    if (l.points[i].present) {
      EXPECT_EQ(r.points[i].position, l.points[i].position);
    }
  }
  EXPECT_EQ(r.detector, "test");
  EXPECT_EQ(r.faces, 2);
  EXPECT_EQ(*r.box, *l.box);
  EXPECT_EQ(*r.score, 0.875);
}

TEST(Landmarks, RefusesMalformedFilesNamingThePath) {
  expect_refused("{not json", "not valid JSON");
  expect_refused("[1, 2]", "expected an object");
  expect_refused(doc(points_json(467)), "$.points: 467 entries");
  expect_refused(doc(points_json(469)), "469 entries");
  expect_refused(doc(points_json(kMediaPipeLandmarks, "[1, \"a\"]")), "$.points[0][1]");
  expect_refused(doc(points_json(kMediaPipeLandmarks, "[1]")), "$.points[0]");
  expect_refused(doc(points_json(kMediaPipeLandmarks, "[1, 2, 3, 4]")), "$.points[0]");
  expect_refused(doc(points_json(kMediaPipeLandmarks, "[1e400, 2]")), "1e400");
  expect_refused(doc(points_json(kMediaPipeLandmarks, "null")), "0 landmarks are present");
  std::string s = doc(points_json(kMediaPipeLandmarks));
  expect_refused(std::string(s).replace(s.find("mediapipe-468"), 13, "ibug-68"), "unknown scheme \"ibug-68\"");
  expect_refused(std::string(s).replace(s.find("adm-landmarks"), 13, "adm-model"), "$.format");
  expect_refused(std::string(s).replace(s.find("\"version\": 1"), 12, "\"version\": 2"), "version 2");
  expect_refused(std::string(s).replace(s.find("\"width\": 640"), 12, "\"width\": 0"), "$.image");
  expect_refused(std::string(s).replace(s.find("\"width\": 640"), 12, "\"width\": 1e5"), "$.image.width");
  expect_refused(R"({"format": "adm-landmarks", "version": 1, "scheme": "mediapipe-468", "points": )" +
                     points_json(kMediaPipeLandmarks) + "}",
                 "missing member \"image\"");
  expect_refused(R"({"format": "adm-landmarks", "version": 1, "image": {"width": 1, "height": 1}, "points": [] })",
                 "missing member \"scheme\"");
  expect_refused(doc(points_json(kMediaPipeLandmarks), R"("units": "mm", )"), "unknown units");
  // cm points need z.
  expect_refused(doc(points_json(kMediaPipeLandmarks, "[1, 2]"), R"("units": "cm", )"), "need x, y and z");
}

TEST(Landmarks, ADocumentNested100000DeepIsRefusedWhileParsing) {
  const std::string deep = R"({"format": "adm-landmarks", "points": )" + std::string(100'000, '[') +
                           std::string(100'000, ']') + "}";
  try {
    (void)parse_landmarks(deep, "deep");
    ADD_FAILURE() << "accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("nested deeper than " + std::to_string(kMaxLandmarksJsonDepth)),
              std::string::npos)
        << e.what();
  }
}

TEST(Landmarks, MissingFileIsAnIOError) {
  EXPECT_THROW((void)read_landmarks("/nonexistent/landmarks.json"), IOError);
}

}  // namespace
