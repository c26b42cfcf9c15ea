// adm::vision::Detector (the Node.js face-mesh worker) and adm::render::read_image, on the
// two shipped portraits: the network finds the people of individual_*_468.obj, which were
// made by the same network from the same photos (data/face/NOTICE.md).
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "adm/render/image.h"
#include "adm/vision/detector.h"
#include "adm/vision/landmarks.h"

namespace {

using adm::render::Image;
using adm::vision::Detection;
using adm::vision::Detector;
using adm::vision::DetectorOptions;
using adm::vision::RgbaView;

const std::filesystem::path kData = ADM_DATA_DIR;
const std::filesystem::path kAstronaut = kData / "face" / "photos" / "astronaut.png";
const std::filesystem::path kHopper = kData / "face" / "photos" / "grace_hopper.jpg";
constexpr std::size_t kRightEyeOuter = 33, kLeftEyeOuter = 263;

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("adm-detect-" + std::to_string(::getpid()) + "-" + name);
}

std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void write_bytes(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

RgbaView view(const Image& image) { return {image.width, image.height, image.rgba}; }

Image mirrored(const Image& image) {
  Image m = image;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      for (int c = 0; c < 4; ++c)
        m.rgba[4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) + static_cast<std::size_t>(x)) +
               static_cast<std::size_t>(c)] =
            image.rgba[4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                            static_cast<std::size_t>(image.width - 1 - x)) +
                       static_cast<std::size_t>(c)];
  return m;
}

/// The vertices of an OBJ file, in order.
Eigen::Matrix3Xd obj_vertices(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::vector<Eigen::Vector3d> v;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("v ", 0) != 0) continue;
    std::istringstream s(line.substr(2));
    Eigen::Vector3d x;
    s >> x.x() >> x.y() >> x.z();
    v.push_back(x);
  }
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = v[i];
  return m;
}

/// The detector's points in a right-handed frame with +y up and +z toward the viewer, as the
/// individuals are: (x, -y, -z) (image y is down; MediaPipe's z is smaller when closer).
Eigen::Matrix3Xd model_frame(const adm::vision::Landmarks& lm) {
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(lm.points.size()));
  for (std::size_t i = 0; i < lm.points.size(); ++i) {
    const auto& p = lm.points[i].position;
    m.col(static_cast<Eigen::Index>(i)) = Eigen::Vector3d(p.x(), -p.y(), -p.z());
  }
  return m;
}

/// The RMS distance after the best similarity (rotation, uniform scale, translation: Umeyama)
/// from `from` to `to`, as a fraction of `to`'s inter-ocular distance (33-263).
double aligned_nme(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to) {
  const Eigen::Matrix4d T = Eigen::umeyama(from, to, true);
  const Eigen::Matrix3Xd moved = (T.topLeftCorner<3, 3>() * from).colwise() + T.topRightCorner<3, 1>();
  const double rms = std::sqrt((moved - to).colwise().squaredNorm().mean());
  return rms / (to.col(kRightEyeOuter) - to.col(kLeftEyeOuter)).norm();
}

// One worker for the suite: the model load is paid once.
class DetectorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { detector_ = std::make_unique<Detector>(); }
  static void TearDownTestSuite() { detector_.reset(); }
  static Detector& detector() { return *detector_; }

  static void expect_valid_detection(const Detection& d, const Image& image, const std::string& name) {
    SCOPED_TRACE(name);
    const auto& lm = d.landmarks;
    EXPECT_EQ(d.faces, 1);
    EXPECT_EQ(lm.faces, 1);
    EXPECT_EQ(lm.scheme, adm::vision::kMediaPipeScheme);
    EXPECT_EQ(lm.units, adm::vision::LandmarkUnits::kPixels);
    EXPECT_EQ(lm.image_width, image.width);
    EXPECT_EQ(lm.image_height, image.height);
    EXPECT_EQ(lm.detector, adm::vision::kDetectorName);
    ASSERT_EQ(lm.points.size(), adm::vision::kMediaPipeLandmarks);
    EXPECT_EQ(lm.n_present(), adm::vision::kMediaPipeLandmarks);
    for (std::size_t i = 0; i < lm.points.size(); ++i) {
      const auto& p = lm.points[i];
      ASSERT_TRUE(p.present && p.has_z) << i;
      ASSERT_TRUE(p.position.allFinite()) << i;
      EXPECT_GT(p.position.x(), 0) << i;
      EXPECT_LT(p.position.x(), image.width) << i;
      EXPECT_GT(p.position.y(), 0) << i;
      EXPECT_LT(p.position.y(), image.height) << i;
    }
    ASSERT_TRUE(lm.box.has_value());
    const auto& b = *lm.box;
    EXPECT_LT(b[0], b[2]);
    EXPECT_LT(b[1], b[3]);
    // The box is the landmarks' bounding box.
    double x0 = 1e300, x1 = -1e300;
    for (const auto& p : lm.points) x0 = std::min(x0, p.position.x()), x1 = std::max(x1, p.position.x());
    EXPECT_DOUBLE_EQ(b[0], x0);
    EXPECT_DOUBLE_EQ(b[2], x1);
    ASSERT_TRUE(lm.score.has_value());
    EXPECT_GE(*lm.score, 0.5);
    EXPECT_LE(*lm.score, 1.0);
    EXPECT_GE(d.seconds_detect, 0);
    EXPECT_GT(d.seconds_mesh, 0);
    // The outer eye corners: the subject's right eye (33) is on the image's left.
    EXPECT_LT(lm.points[kRightEyeOuter].position.x(), lm.points[kLeftEyeOuter].position.x());
  }

 private:
  static inline std::unique_ptr<Detector> detector_;
};

TEST_F(DetectorTest, LoadsTheModelsOnce) {
  EXPECT_GT(detector().load_seconds(), 0);
  EXPECT_LT(detector().load_seconds(), 30);
}

TEST_F(DetectorTest, FindsOneFaceIn468PointsOnBothPortraits) {
  for (const auto& path : {kAstronaut, kHopper}) {
    const Image image = adm::render::read_image(path);
    const Detection d = detector().detect(view(image), path.string());
    expect_valid_detection(d, image, path.string());
  }
}

// The individuals are the same network's (x, y, z) on the same photos, similarity-aligned in
// 3D to the canonical face (so the head's pose was rotated away: a 2D similarity of the image
// points would not match them). A 3D similarity must take the detector's points onto them
// closely, and much more closely than onto the other person.
TEST_F(DetectorTest, MatchesTheShippedIndividualsAfterASimilarity) {
  const Eigen::Matrix3Xd astronaut_obj = obj_vertices(kData / "face" / "individual_astronaut_468.obj");
  const Eigen::Matrix3Xd hopper_obj = obj_vertices(kData / "face" / "individual_hopper_468.obj");
  ASSERT_EQ(astronaut_obj.cols(), 468);
  ASSERT_EQ(hopper_obj.cols(), 468);
  const Image astronaut = adm::render::read_image(kAstronaut);
  const Image hopper = adm::render::read_image(kHopper);
  const Eigen::Matrix3Xd a = model_frame(detector().detect(view(astronaut), "astronaut").landmarks);
  const Eigen::Matrix3Xd h = model_frame(detector().detect(view(hopper), "hopper").landmarks);

  const double own_a = aligned_nme(a, astronaut_obj), own_h = aligned_nme(h, hopper_obj);
  const double cross_a = aligned_nme(a, hopper_obj), cross_h = aligned_nme(h, astronaut_obj);
  RecordProperty("nme_astronaut", std::to_string(own_a));
  RecordProperty("nme_hopper", std::to_string(own_h));
  RecordProperty("nme_astronaut_vs_hopper", std::to_string(cross_a));
  RecordProperty("nme_hopper_vs_astronaut", std::to_string(cross_h));
  EXPECT_LT(own_a, 0.015) << "astronaut vs her individual";
  EXPECT_LT(own_h, 0.015) << "Hopper vs her individual";
  EXPECT_GT(cross_a, 2 * own_a) << "astronaut vs Hopper's individual: " << cross_a;
  EXPECT_GT(cross_h, 2 * own_h) << "Hopper vs the astronaut's individual: " << cross_h;
}

TEST_F(DetectorTest, ABlankImageHasNoFace) {
  Image blank{320, 240, std::vector<std::uint8_t>(4 * 320 * 240, 0)};
  for (std::size_t i = 3; i < blank.rgba.size(); i += 4) blank.rgba[i] = 255;
  try {
    (void)detector().detect(view(blank), "blank.png");
    FAIL() << "expected InvalidInput";
  } catch (const adm::InvalidInput& e) {
    EXPECT_STREQ(e.what(), "no face found in blank.png");
  }
  // The worker goes on after a frame without a face.
  const Image astronaut = adm::render::read_image(kAstronaut);
  EXPECT_EQ(detector().detect(view(astronaut)).faces, 1);
}

// Tracking: the previous frame's landmarks replace the face detector. On the same photo the
// landmarks agree with the full pipeline's (the refinements converge to the same crop); on the
// photo shifted by a few pixels they follow it; where there is no face the full pipeline runs
// and finds none.
TEST_F(DetectorTest, TracksFromThePreviousLandmarks) {
  const Image image = adm::render::read_image(kAstronaut);
  const Detection full = detector().detect(view(image), "astronaut");
  EXPECT_FALSE(full.tracked);
  adm::vision::DetectRequest request;
  request.previous = &full.landmarks;
  const Detection again = detector().detect(view(image), "astronaut", request);
  expect_valid_detection(again, image, "tracked astronaut");
  EXPECT_TRUE(again.tracked);
  EXPECT_EQ(again.seconds_detect, 0);
  const double iod = (full.landmarks.points[kRightEyeOuter].position - full.landmarks.points[kLeftEyeOuter].position)
                         .head<2>()
                         .norm();
  ASSERT_GT(iod, 0);
  double mean = 0;
  for (std::size_t i = 0; i < full.landmarks.points.size(); ++i)
    mean += (again.landmarks.points[i].position - full.landmarks.points[i].position).head<2>().norm();
  mean /= static_cast<double>(full.landmarks.points.size());
  EXPECT_LT(mean, 0.02 * iod) << "tracked vs detected, mean distance in px";

  // Shift the photo 6 px right and 4 px down: the landmarks follow.
  constexpr int kDx = 6, kDy = 4;
  Image shifted{image.width, image.height, std::vector<std::uint8_t>(image.rgba.size(), 255)};
  const auto W = static_cast<std::size_t>(image.width);
  for (int y = kDy; y < image.height; ++y)
    for (int x = kDx; x < image.width; ++x) {
      const auto from = image.pixel(x - kDx, y - kDy);
      const std::size_t at = 4 * (static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x));
      std::copy(from.begin(), from.end(), shifted.rgba.begin() + static_cast<std::ptrdiff_t>(at));
    }
  const Detection moved = detector().detect(view(shifted), "shifted", request);
  EXPECT_TRUE(moved.tracked);
  adm::Vec2 shift(0, 0);
  for (std::size_t i = 0; i < full.landmarks.points.size(); ++i)
    shift += (moved.landmarks.points[i].position - full.landmarks.points[i].position).head<2>();
  shift /= static_cast<double>(full.landmarks.points.size());
  EXPECT_NEAR(shift.x(), kDx, 1.0);
  EXPECT_NEAR(shift.y(), kDy, 1.0);

  Image blank{image.width, image.height, std::vector<std::uint8_t>(image.rgba.size(), 0)};
  for (std::size_t i = 3; i < blank.rgba.size(); i += 4) blank.rgba[i] = 255;
  EXPECT_THROW((void)detector().detect(view(blank), "blank", request), adm::InvalidInput);

  // Bad previous landmarks are bad input, and the worker goes on.
  adm::vision::Landmarks few = full.landmarks;
  few.points.resize(10);
  request.previous = &few;
  EXPECT_THROW((void)detector().detect(view(image), "astronaut", request), adm::InvalidInput);
  EXPECT_EQ(detector().detect(view(image)).faces, 1);
}

// Mirroring the photo mirrors the face: its box, and each eye corner lands on the other's.
TEST_F(DetectorTest, AMirroredPortraitGivesTheMirroredFace) {
  const Image image = adm::render::read_image(kAstronaut);
  const Detection d = detector().detect(view(image), "astronaut");
  const Detection m = detector().detect(view(mirrored(image)), "mirrored astronaut");
  expect_valid_detection(m, image, "mirrored");
  const auto& b = *d.landmarks.box;
  const auto& bm = *m.landmarks.box;
  const double W = image.width, size = b[2] - b[0];
  EXPECT_NEAR(bm[0], W - b[2], 0.03 * size);
  EXPECT_NEAR(bm[2], W - b[0], 0.03 * size);
  EXPECT_NEAR(bm[1], b[1], 0.03 * size);
  EXPECT_NEAR(bm[3], b[3], 0.03 * size);
  const auto& p = d.landmarks.points;
  const auto& q = m.landmarks.points;
  const double iod = (p[kRightEyeOuter].position - p[kLeftEyeOuter].position).head<2>().norm();
  for (const auto& [i, j] : {std::pair{kRightEyeOuter, kLeftEyeOuter}, std::pair{kLeftEyeOuter, kRightEyeOuter}}) {
    EXPECT_NEAR(q[i].position.x(), W - p[j].position.x(), 0.05 * iod) << i;
    EXPECT_NEAR(q[i].position.y(), p[j].position.y(), 0.05 * iod) << i;
  }
}

// The same photo at 4 times the size (each pixel a 4 x 4 block) gives the same landmarks in
// 4 times the pixels: the crops are resampled with a box filter, not point-sampled.
TEST_F(DetectorTest, AnEnlargedPortraitGivesTheSameLandmarksScaled) {
  constexpr int k = 4;
  const Image image = adm::render::read_image(kAstronaut);
  Image big{k * image.width, k * image.height, {}};
  big.rgba.resize(4 * static_cast<std::size_t>(big.width) * static_cast<std::size_t>(big.height));
  for (int y = 0; y < big.height; ++y)
    for (int x = 0; x < big.width; ++x) {
      const auto p = image.pixel(x / k, y / k);
      std::copy(p.begin(), p.end(),
                big.rgba.begin() + static_cast<std::ptrdiff_t>(
                                       4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(big.width) +
                                            static_cast<std::size_t>(x))));
    }
  const auto& p = detector().detect(view(image), "astronaut").landmarks.points;
  const auto& q = detector().detect(view(big), "astronaut x4").landmarks.points;
  const double iod = (p[kRightEyeOuter].position - p[kLeftEyeOuter].position).head<2>().norm();
  double ss = 0;
  for (std::size_t i = 0; i < p.size(); ++i) ss += (q[i].position.head<2>() / k - p[i].position.head<2>()).squaredNorm();
  EXPECT_LT(std::sqrt(ss / static_cast<double>(p.size())), 0.02 * iod);
}

TEST_F(DetectorTest, RejectsInvalidImagesWithoutLosingTheWorker) {
  std::vector<std::uint8_t> bytes(4 * 16 * 16, 0);
  const auto expect_invalid = [&](RgbaView v, const std::string& what) {
    try {
      (void)detector().detect(v, "frame");
      ADD_FAILURE() << "expected InvalidInput: " << what;
    } catch (const adm::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("frame"), std::string::npos) << e.what();
    }
  };
  expect_invalid({0, 16, bytes}, "zero width");
  expect_invalid({16, 8193, bytes}, "too tall");
  expect_invalid({16, 15, bytes}, "too many bytes");
  expect_invalid({16, 17, bytes}, "too few bytes");
  const Image hopper = adm::render::read_image(kHopper);
  EXPECT_EQ(detector().detect(view(hopper)).faces, 1);
}

TEST(Detector, MissingNodeSaysWhatToRun) {
  DetectorOptions o;
  o.node = "/nonexistent/adm-test/node";
  try {
    Detector d(o);
    FAIL() << "expected IOError";
  } catch (const adm::IOError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/nonexistent/adm-test/node"), std::string::npos) << m;
    EXPECT_NE(m.find("scripts/setup"), std::string::npos) << m;
  }
}

TEST(Detector, MissingFilesSayWhatToRun) {
  const auto dir = temp("empty-dir");
  std::filesystem::create_directories(dir);
  DetectorOptions o;
  o.directory = dir;
  try {
    Detector d(o);
    FAIL() << "expected IOError";
  } catch (const adm::IOError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(dir.string()), std::string::npos) << m;
    EXPECT_NE(m.find("detect.mjs"), std::string::npos) << m;
    EXPECT_NE(m.find("scripts/setup"), std::string::npos) << m;
  }
  std::filesystem::remove_all(dir);
}

// A "node" that exits at once, and one that answers with garbage: IOError, the child reaped
// (no hang, no zombie left for LSan or the next test).
TEST(Detector, AWorkerThatDiesOrTalksNonsenseIsAnIOError) {
  for (const char* fake : {"/bin/false", "/bin/cat"}) {
    DetectorOptions o;
    o.node = fake;
    o.timeout_seconds = 10;
    try {
      Detector d(o);
      ADD_FAILURE() << fake << ": expected IOError";
    } catch (const adm::IOError& e) {
      EXPECT_NE(std::string(e.what()).find(fake), std::string::npos) << e.what();
    }
  }
}

TEST(Detector, RejectsBadOptions) {
  DetectorOptions o;
  o.refinements = -1;
  EXPECT_THROW(Detector{o}, adm::InvalidInput);
  o.refinements = 3;
  o.timeout_seconds = 0;
  EXPECT_THROW(Detector{o}, adm::InvalidInput);
}

// ---- read_image ----------------------------------------------------------------------------

TEST(ReadImage, ReadsThePngAndTheJpegPortrait) {
  ::testing::internal::CaptureStderr();
  const Image a = adm::render::read_image(kAstronaut);
  const Image h = adm::render::read_image(kHopper);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(a.width, 512);
  EXPECT_EQ(a.height, 512);
  EXPECT_EQ(h.width, 512);
  EXPECT_EQ(h.height, 600);
  ASSERT_EQ(h.rgba.size(), 4u * 512 * 600);
  bool opaque = true, colour = false;
  for (std::size_t i = 0; i < h.rgba.size(); i += 4) {
    opaque = opaque && h.rgba[i + 3] == 255;
    colour = colour || h.rgba[i] != h.rgba[i + 1] || h.rgba[i + 1] != h.rgba[i + 2];
  }
  EXPECT_TRUE(opaque);
  EXPECT_TRUE(colour);
  // read_image is read_png on a PNG.
  EXPECT_EQ(a.rgba, adm::render::read_png(kAstronaut).rgba);
}

TEST(ReadImage, TellsTheFormatByContentNotByName) {
  const auto jpeg_named_png = temp("really-a-jpeg.png");
  const auto png_named_jpeg = temp("really-a-png.jpg");
  std::filesystem::copy_file(kHopper, jpeg_named_png, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(kAstronaut, png_named_jpeg, std::filesystem::copy_options::overwrite_existing);
  EXPECT_EQ(adm::render::read_image(jpeg_named_png).rgba, adm::render::read_image(kHopper).rgba);
  EXPECT_EQ(adm::render::read_image(png_named_jpeg).rgba, adm::render::read_image(kAstronaut).rgba);
  std::filesystem::remove(jpeg_named_png);
  std::filesystem::remove(png_named_jpeg);
}

void expect_invalid_image(const std::filesystem::path& p, const std::string& fragment) {
  ::testing::internal::CaptureStderr();
  try {
    (void)adm::render::read_image(p);
    ADD_FAILURE() << p << ": expected InvalidInput";
  } catch (const adm::InvalidInput& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(p.string()), std::string::npos) << m;
    EXPECT_NE(m.find(fragment), std::string::npos) << m;
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << "libjpeg / libpng must not print";
}

TEST(ReadImage, CorruptAndTruncatedFilesAreInvalidInputNamingTheFile) {
  const std::string jpeg = read_bytes(kHopper), png = read_bytes(kAstronaut);
  const auto text = temp("notes.jpg");
  write_bytes(text, "these are not pixels\n");
  expect_invalid_image(text, "is not a PNG or JPEG image");
  const auto empty = temp("empty.png");
  write_bytes(empty, "");
  expect_invalid_image(empty, "is not a PNG or JPEG image");

  // Cut inside the entropy-coded data, and right after the header's first markers.
  for (const std::size_t keep : {jpeg.size() / 2, jpeg.size() - 10, std::size_t{40}}) {
    const auto cut = temp("cut-" + std::to_string(keep) + ".jpg");
    write_bytes(cut, jpeg.substr(0, keep));
    expect_invalid_image(cut, "JPEG");
    std::filesystem::remove(cut);
  }
  for (const std::size_t keep : {png.size() / 2, std::size_t{40}}) {
    const auto cut = temp("cut-" + std::to_string(keep) + ".png");
    write_bytes(cut, png.substr(0, keep));
    expect_invalid_image(cut, "PNG");
    std::filesystem::remove(cut);
  }
  // The JPEG magic and garbage after it.
  const auto garbage = temp("garbage.jpg");
  write_bytes(garbage, std::string("\xFF\xD8\xFF\xE0", 4) + std::string(1000, '\x5A'));
  expect_invalid_image(garbage, "corrupt JPEG");
  std::filesystem::remove(text);
  std::filesystem::remove(empty);
  std::filesystem::remove(garbage);
}

TEST(ReadImage, AMissingFileIsAnIOError) {
  EXPECT_THROW((void)adm::render::read_image(temp("does-not-exist.png")), adm::IOError);
}

}  // namespace
