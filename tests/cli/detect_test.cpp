// adm detect as a user runs it: the landmarks file, the JSON summary, exit codes and messages.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "adm/render/image.h"
#include "adm/vision/landmarks.h"
#include "support/run_command.h"

namespace {

using Result = adm::test::CommandResult;

const std::filesystem::path kPhotos = std::filesystem::path(ADM_DATA_DIR) / "face" / "photos";
const std::filesystem::path kAstronaut = kPhotos / "astronaut.png";
const std::filesystem::path kHopper = kPhotos / "grace_hopper.jpg";

/// stdout and stderr together.
Result run(const std::string& args, const std::string& prefix = "") {
  return adm::test::run_command(std::string(ADM_CLI) + " " + args, prefix);
}
/// stdout only.
Result run_stdout(const std::string& args) {
  std::string command = "( ";  // appended piecewise: GCC 12 warns (-Wrestrict) on a + chain here
  command.append(ADM_CLI).append(" ").append(args).append(" 2>/dev/null )");
  return adm::test::run_command(command);
}

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("adm-cli-detect-" + std::to_string(::getpid()) + "-" + name);
}

std::string quoted(const std::filesystem::path& p) {
  std::string q = "'";
  q.append(p.string()).append("'");
  return q;
}

void write_bytes(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(CliDetect, WritesAnAdmLandmarksFileAndAJsonSummary) {
  const auto out = temp("hopper.json");
  const Result r = run_stdout("detect " + quoted(kHopper) + " --out " + quoted(out) + " --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["faces"], 1);
  EXPECT_EQ(j["landmarks"], 468);
  EXPECT_EQ(j["width"], 512);
  EXPECT_EQ(j["height"], 600);
  EXPECT_EQ(j["output"], out.string());
  EXPECT_GT(j["seconds_load"].get<double>(), 0);

  // The file, as the format says (docs/landmarks.md) ...
  const auto f = nlohmann::json::parse(read_bytes(out));
  EXPECT_EQ(f["format"], "adm-landmarks");
  EXPECT_EQ(f["version"], 1);
  EXPECT_EQ(f["scheme"], "mediapipe-468");
  EXPECT_EQ(f["image"]["width"], 512);
  EXPECT_EQ(f["image"]["height"], 600);
  ASSERT_EQ(f["points"].size(), 468u);
  EXPECT_EQ(f["points"][0].size(), 3u);
  EXPECT_EQ(f["faces"], 1);
  // ... and as adm::vision reads it. The image is named relative to the file's directory.
  const adm::vision::Landmarks lm = adm::vision::read_landmarks(out);
  EXPECT_EQ(lm.n_present(), 468u);
  EXPECT_EQ(std::filesystem::weakly_canonical(out.parent_path() / lm.image_file),
            std::filesystem::weakly_canonical(kHopper));
  std::filesystem::remove(out);
}

TEST(CliDetect, DefaultOutputIsTheImagesNameInTheCurrentDirectory) {
  const auto dir = temp("cwd");
  std::filesystem::create_directories(dir);
  const Result r = run("detect " + quoted(std::filesystem::absolute(kAstronaut)), "cd " + quoted(dir) + " && ");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("468 landmarks"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::is_regular_file(dir / "astronaut.landmarks.json")) << r.out;
  std::filesystem::remove_all(dir);
}

TEST(CliDetect, SeveralFacesTakesTheLargestAndSaysSo) {
  // Hopper at full size beside the astronaut at half size, on one canvas.
  const adm::render::Image h = adm::render::read_image(kHopper), a = adm::render::read_image(kAstronaut);
  adm::render::Image both{h.width + a.width / 2, h.height, {}};
  both.rgba.assign(4 * static_cast<std::size_t>(both.width) * static_cast<std::size_t>(both.height), 255);
  const auto put = [&](int x, int y, std::array<std::uint8_t, 4> c) {
    std::copy(c.begin(), c.end(),
              both.rgba.begin() + static_cast<std::ptrdiff_t>(
                                      4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(both.width) +
                                           static_cast<std::size_t>(x))));
  };
  for (int y = 0; y < h.height; ++y)
    for (int x = 0; x < h.width; ++x) put(x, y, h.pixel(x, y));
  for (int y = 0; y < a.height / 2; ++y)
    for (int x = 0; x < a.width / 2; ++x) put(h.width + x, 100 + y, a.pixel(2 * x, 2 * y));
  const auto image = temp("two-faces.png");
  const auto out = temp("two-faces.json");
  adm::render::write_png(image, both);
  const Result r = run("detect " + quoted(image) + " --out " + quoted(out));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("2 faces found; the landmarks are the largest one's"), std::string::npos) << r.out;
  const adm::vision::Landmarks lm = adm::vision::read_landmarks(out);
  EXPECT_EQ(lm.faces, 2);
  ASSERT_TRUE(lm.box.has_value());
  EXPECT_LT((*lm.box)[2], h.width) << "the landmarks are Hopper's, the larger face";
  std::filesystem::remove(image);
  std::filesystem::remove(out);
}

TEST(CliDetect, NoFaceIsBadInput) {
  const auto image = temp("blank.png");
  adm::render::Image blank{200, 150, std::vector<std::uint8_t>(4 * 200 * 150, 200)};
  adm::render::write_png(image, blank);
  const auto out = temp("blank.json");
  const Result r = run("detect " + quoted(image) + " --out " + quoted(out));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no face found in " + image.string()), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(out));
  std::filesystem::remove(image);
}

TEST(CliDetect, FilesThatAreNotImagesAreBadInputNamingTheFile) {
  const std::string png = read_bytes(kAstronaut), jpeg = read_bytes(kHopper);
  const std::vector<std::pair<std::filesystem::path, std::string>> cases{
      {temp("notes.png"), "hello, not an image\n"},
      {temp("truncated.png"), png.substr(0, png.size() / 3)},
      {temp("truncated.jpg"), jpeg.substr(0, jpeg.size() / 3)},
  };
  for (const auto& [path, bytes] : cases) {
    write_bytes(path, bytes);
    const Result r = run("detect " + quoted(path) + " --out " + quoted(temp("never.json")));
    EXPECT_EQ(r.code, 2) << path << ": " << r.out;
    EXPECT_NE(r.out.find(path.string()), std::string::npos) << r.out;
    std::filesystem::remove(path);
  }
  const Result missing = run("detect " + quoted(temp("missing.png")));
  EXPECT_EQ(missing.code, 2) << missing.out;
  EXPECT_NE(missing.out.find("missing.png"), std::string::npos) << missing.out;
  EXPECT_FALSE(std::filesystem::exists(temp("never.json")));
}

TEST(CliDetect, AMissingDetectorIsARuntimeFailureSayingWhatToRun) {
  const Result no_node = run("detect " + quoted(kHopper) + " --out " + quoted(temp("x.json")),
                             "ADM_NODE=/nonexistent/node ");
  EXPECT_EQ(no_node.code, 1) << no_node.out;
  EXPECT_NE(no_node.out.find("scripts/setup"), std::string::npos) << no_node.out;
  const Result no_files = run("detect " + quoted(kHopper) + " --out " + quoted(temp("x.json")),
                              "ADM_DETECTOR_DIR=/nonexistent/detector ");
  EXPECT_EQ(no_files.code, 1) << no_files.out;
  EXPECT_NE(no_files.out.find("scripts/setup"), std::string::npos) << no_files.out;
  EXPECT_NE(no_files.out.find("/nonexistent/detector"), std::string::npos) << no_files.out;
}

}  // namespace
