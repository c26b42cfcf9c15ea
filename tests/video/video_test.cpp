// adm::video: round trips through each container, the error contracts, truncated and corrupt
// files, the writer's atomicity.
#include "adm/video/video.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "adm/core/error.h"
#include "adm/render/image.h"

namespace {

namespace fs = std::filesystem;
using adm::render::Image;
using adm::video::Frame;
using adm::video::VideoReader;
using adm::video::VideoWriter;
using adm::video::WriterOptions;

constexpr int kW = 64, kH = 48, kFrames = 20;
constexpr double kFps = 30;

// A smooth, moving colour pattern: lossy codecs keep it well, so a PSNR bound is meaningful.
Image pattern(int w, int h, int i) {
  Image im;
  im.width = w;
  im.height = h;
  im.rgba.resize(4 * static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  const double pi = 3.14159265358979323846;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = static_cast<double>(x) / w, v = static_cast<double>(y) / h, t = i / 20.0;
      auto* p = im.rgba.data() + 4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x));
      p[0] = static_cast<std::uint8_t>(std::lround(128 + 90 * std::sin(2 * pi * (u + t))));
      p[1] = static_cast<std::uint8_t>(std::lround(128 + 90 * std::cos(2 * pi * (v - t))));
      p[2] = static_cast<std::uint8_t>(std::lround(40 + 150 * u * v));
      p[3] = 255;
    }
  return im;
}

// Over R, G, B.
double psnr(const Image& a, const Image& b) {
  double se = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < a.rgba.size(); ++k) {
    if (k % 4 == 3) continue;
    const double d = double(a.rgba[k]) - double(b.rgba[k]);
    se += d * d;
    ++n;
  }
  const double mse = se / static_cast<double>(n);
  return mse == 0 ? 99 : 10 * std::log10(255.0 * 255.0 / mse);
}

int max_difference(const Image& a, const Image& b) {
  int m = 0;
  for (std::size_t k = 0; k < a.rgba.size(); ++k) m = std::max(m, std::abs(int(a.rgba[k]) - int(b.rgba[k])));
  return m;
}

class VideoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("adm_video_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Writes kFrames pattern frames; false (with the reason in skip_) if the encoder is missing.
  bool write(const fs::path& p, int w = kW, int h = kH, const WriterOptions& o = {}) {
    try {
      VideoWriter writer(p, w, h, o);
      for (int i = 0; i < kFrames; ++i) writer.write(pattern(w, h, i));
      writer.close();
    } catch (const adm::InvalidInput& e) {
      if (std::string(e.what()).find("no encoder") == std::string::npos) throw;
      skip_ = e.what();
      return false;
    }
    return true;
  }

  std::vector<Frame> read_all(const fs::path& p, std::string* warning = nullptr) {
    VideoReader reader(p);
    std::vector<Frame> frames;
    Frame f;
    while (reader.read(f)) frames.push_back(f);
    if (warning) *warning = reader.warning();
    return frames;
  }

  // Only the files a test made (no temporaries left behind).
  std::vector<std::string> listing() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

  void round_trip(const std::string& ext, double min_psnr, int max_diff) {
    const fs::path p = dir_ / ("v" + ext);
    if (!write(p)) GTEST_SKIP() << skip_;
    VideoReader reader(p);
    EXPECT_EQ(reader.info().width, kW);
    EXPECT_EQ(reader.info().height, kH);
    EXPECT_NEAR(reader.info().fps, kFps, 1e-6);
    if (reader.info().frames >= 0) {
      EXPECT_EQ(reader.info().frames, kFrames);
    }
    Frame f;
    int n = 0;
    while (reader.read(f)) {
      ASSERT_LT(n, kFrames);
      EXPECT_EQ(f.index, n);
      EXPECT_NEAR(f.time, n / kFps, 1e-3) << "frame " << n;  // WebM stamps are in milliseconds
      ASSERT_EQ(f.image.width, kW);
      ASSERT_EQ(f.image.height, kH);
      ASSERT_EQ(f.image.rgba.size(), 4u * kW * kH);
      const Image want = pattern(kW, kH, n);
      EXPECT_GE(psnr(f.image, want), min_psnr) << ext << " frame " << n;
      if (max_diff >= 0) {
        EXPECT_LE(max_difference(f.image, want), max_diff) << ext << " frame " << n;
      }
      for (std::size_t k = 3; k < f.image.rgba.size(); k += 4) ASSERT_EQ(f.image.rgba[k], 255);
      ++n;
    }
    EXPECT_EQ(n, kFrames);
    EXPECT_EQ(reader.warning(), "");
    EXPECT_EQ(listing(), std::vector<std::string>{"v" + ext});
  }

  // Writes, cuts the file to `fraction` of its size, reads: either the header or the first frame
  // is gone (a clear InvalidInput naming the file; not allowed with `must_read`) or some frames
  // then a warning.
  void truncated(const std::string& ext, double fraction, bool must_read = false) {
    const fs::path p = dir_ / ("t" + ext);
    if (!write(p)) GTEST_SKIP() << skip_;
    const auto size = fs::file_size(p);
    fs::resize_file(p, static_cast<std::uintmax_t>(static_cast<double>(size) * fraction));
    try {
      std::string warning;
      const std::vector<Frame> frames = read_all(p, &warning);
      std::cout << ext << " cut to " << fraction << ": " << frames.size() << " frames; " << warning << "\n";
      EXPECT_GT(frames.size(), 0u);
      EXPECT_LT(frames.size(), static_cast<std::size_t>(kFrames));
      EXPECT_NE(warning.find("truncated or corrupt after frame " + std::to_string(frames.size() - 1)), std::string::npos)
          << warning;
      EXPECT_NE(warning.find(p.string()), std::string::npos) << warning;
      for (std::size_t i = 0; i < frames.size(); ++i) EXPECT_GE(psnr(frames[i].image, pattern(kW, kH, int(i))), 25);
    } catch (const adm::InvalidInput& e) {
      std::cout << ext << " cut to " << fraction << ": " << e.what() << "\n";
      EXPECT_FALSE(must_read) << e.what();
      EXPECT_NE(std::string(e.what()).find("truncated or corrupt"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    }
  }

  fs::path dir_;
  std::string skip_;
};

// Lossy codecs: a PSNR bound on the smooth pattern (20 dB is a badly broken frame; these codecs
// at CRF 20 keep it well above 30). Y4M is 4:4:4 limited-range YUV: only the RGB -> YUV -> RGB
// rounding (steps of 255/219 and 255/224) is lost, at most 2 levels per channel plus one for
// the matrix's own rounding.
TEST_F(VideoTest, RoundTripMp4) { round_trip(".mp4", 30, -1); }
TEST_F(VideoTest, RoundTripWebm) { round_trip(".webm", 30, -1); }
TEST_F(VideoTest, RoundTripAvi) { round_trip(".avi", 30, -1); }
TEST_F(VideoTest, RoundTripY4m) { round_trip(".y4m", 40, 3); }

TEST_F(VideoTest, OddSizesWhereTheFormatAllowsThem) {
  for (const std::string ext : {".avi", ".y4m"}) {
    const fs::path p = dir_ / ("odd" + ext);
    ASSERT_TRUE(write(p, 63, 47)) << skip_;
    const std::vector<Frame> frames = read_all(p);
    ASSERT_EQ(frames.size(), static_cast<std::size_t>(kFrames));
    EXPECT_EQ(frames[0].image.width, 63);
    EXPECT_EQ(frames[0].image.height, 47);
  }
  // 4:2:0 encoders reject them, naming the size, before any file exists.
  try {
    VideoWriter w(dir_ / "odd.mp4", 63, 47);
    FAIL() << "an odd size was accepted for .mp4";
  } catch (const adm::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("63 x 47"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("even"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "odd.mp4"));
}

TEST_F(VideoTest, PngFolderExactInNaturalOrder) {
  const fs::path folder = dir_ / "frames";
  fs::create_directories(folder);
  // Names whose natural order differs from their byte order; a file to ignore; a hidden one.
  for (int i = 0; i < 12; ++i) {
    std::string name = "f";  // appended, not a chain of + (GCC 12's -Wrestrict false positive)
    name += std::to_string(i);
    name += ".png";
    adm::render::write_png(folder / name, pattern(kW, kH, i));
  }
  std::ofstream(folder / "notes.txt") << "not a frame";
  std::ofstream(folder / ".hidden.png") << "not a frame either";
  adm::video::ReaderOptions o;
  o.folder_fps = 12.5;
  VideoReader reader(folder, o);
  EXPECT_EQ(reader.info().frames, 12);
  EXPECT_EQ(reader.info().container, "folder");
  EXPECT_EQ(reader.info().codec, "png");
  EXPECT_EQ(reader.info().fps, 12.5);
  Frame f;
  int n = 0;
  while (reader.read(f)) {
    EXPECT_EQ(f.index, n);
    EXPECT_DOUBLE_EQ(f.time, n / 12.5);
    EXPECT_EQ(f.image.rgba, pattern(kW, kH, n).rgba) << "frame " << n;
    ++n;
  }
  EXPECT_EQ(n, 12);
  EXPECT_EQ(reader.warning(), "");
}

TEST_F(VideoTest, FolderWithACorruptFrameStopsBeforeIt) {
  const fs::path folder = dir_ / "frames";
  fs::create_directories(folder);
  for (int i = 0; i < 5; ++i) adm::render::write_png(folder / ("f" + std::to_string(i) + ".png"), pattern(kW, kH, i));
  fs::resize_file(folder / "f3.png", fs::file_size(folder / "f3.png") / 2);  // its header stays
  std::string warning;
  const std::vector<Frame> frames = read_all(folder, &warning);
  EXPECT_EQ(frames.size(), 3u);
  EXPECT_NE(warning.find("truncated or corrupt after frame 2"), std::string::npos) << warning;
}

TEST_F(VideoTest, MissingFileIsAnIOError) {
  EXPECT_THROW(VideoReader{dir_ / "nosuch.mp4"}, adm::IOError);
}

TEST_F(VideoTest, TextFileNamedMp4IsInvalid) {
  const fs::path p = dir_ / "text.mp4";
  std::ofstream(p) << "this is not a video, only some text\nwith a second line\n";
  try {
    VideoReader r(p);
    FAIL() << "a text file was read as a video";
  } catch (const adm::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
  }
}

TEST_F(VideoTest, EmptyFolderAndFolderWithoutImagesAreInvalid) {
  fs::create_directories(dir_ / "empty");
  EXPECT_THROW(VideoReader{dir_ / "empty"}, adm::InvalidInput);
  fs::create_directories(dir_ / "other");
  std::ofstream(dir_ / "other" / "a.txt") << "x";
  EXPECT_THROW(VideoReader{dir_ / "other"}, adm::InvalidInput);
}

TEST_F(VideoTest, FolderOfMixedSizesIsInvalid) {
  const fs::path folder = dir_ / "mixed";
  fs::create_directories(folder);
  adm::render::write_png(folder / "a1.png", pattern(kW, kH, 0));
  adm::render::write_png(folder / "a2.png", pattern(kW + 2, kH, 1));
  try {
    VideoReader r(folder);
    FAIL() << "frames of differing sizes were accepted";
  } catch (const adm::InvalidInput& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("differing sizes"), std::string::npos) << m;
    EXPECT_NE(m.find("a2.png"), std::string::npos) << m;
  }
}

TEST_F(VideoTest, TruncatedMp4) { truncated(".mp4", 0.5); }
TEST_F(VideoTest, TruncatedWebm) { truncated(".webm", 0.5); }
TEST_F(VideoTest, TruncatedY4m) { truncated(".y4m", 0.5, /*must_read=*/true); }  // fixed-size frames
TEST_F(VideoTest, TruncatedAvi) { truncated(".avi", 0.5, /*must_read=*/true); }  // intra-only MJPEG
TEST_F(VideoTest, TruncatedNearTheEnd) {
  for (const std::string ext : {".mp4", ".webm", ".avi", ".y4m"}) truncated(ext, 0.9, /*must_read=*/true);
}

// The header gone: a clear error naming the file.
TEST_F(VideoTest, Mp4CutBeforeItsFirstFrame) {
  const fs::path p = dir_ / "cut.mp4";
  ASSERT_TRUE(write(p)) << skip_;
  fs::resize_file(p, 40);
  EXPECT_THROW(VideoReader{p}, adm::InvalidInput);
}

TEST_F(VideoTest, UnclosedWriterLeavesNothing) {
  {
    VideoWriter w(dir_ / "gone.mp4", kW, kH);
    for (int i = 0; i < 3; ++i) w.write(pattern(kW, kH, i));
  }
  EXPECT_EQ(listing(), std::vector<std::string>{});
}

TEST_F(VideoTest, FailingWriteKeepsTheGoodFile) {
  const fs::path p = dir_ / "good.mp4";
  ASSERT_TRUE(write(p)) << skip_;
  std::ifstream in(p, std::ios::binary);
  const std::string before((std::istreambuf_iterator<char>(in)), {});
  {
    VideoWriter w(p, kW, kH);
    w.write(pattern(kW, kH, 0));
    EXPECT_THROW(w.write(pattern(kW + 2, kH, 1)), adm::InvalidInput);  // the wrong size
  }
  std::ifstream again(p, std::ios::binary);
  const std::string after((std::istreambuf_iterator<char>(again)), {});
  EXPECT_EQ(before, after);
  EXPECT_EQ(listing(), std::vector<std::string>{"good.mp4"});
  EXPECT_EQ(read_all(p).size(), static_cast<std::size_t>(kFrames));
}

TEST_F(VideoTest, WriterRejectsBadArguments) {
  EXPECT_THROW(VideoWriter(dir_ / "a.xyz", kW, kH), adm::InvalidInput);
  EXPECT_THROW(VideoWriter(dir_ / "a.mp4", 0, kH), adm::InvalidInput);
  EXPECT_THROW(VideoWriter(dir_ / "a.mp4", adm::render::kMaxImageSide + 2, kH), adm::InvalidInput);
  WriterOptions o;
  o.fps = 0;
  EXPECT_THROW(VideoWriter(dir_ / "a.mp4", kW, kH, o), adm::InvalidInput);
  o.fps = std::nan("");
  EXPECT_THROW(VideoWriter(dir_ / "a.mp4", kW, kH, o), adm::InvalidInput);
  o = {};
  o.codec = "no-such-encoder";
  EXPECT_THROW(VideoWriter(dir_ / "a.mp4", kW, kH, o), adm::InvalidInput);
  EXPECT_THROW(VideoWriter(dir_ / "no" / "such" / "dir.mp4", kW, kH), adm::IOError);
  EXPECT_EQ(listing(), std::vector<std::string>{});
}

// WriterOptions::pixel_format: a 4:2:0 Y4M (what Chromium's fake camera reads), its header
// saying so and its frames reading back at the size written, the chroma halved (a smooth
// pattern keeps its PSNR); an unknown format, or one the encoder does not take, is refused.
TEST_F(VideoTest, AY4mIn420WhenAsked) {
  const fs::path p = dir_ / "420.y4m";
  WriterOptions o;
  o.pixel_format = "yuv420p";
  {
    VideoWriter w(p, kW, kH, o);
    for (int i = 0; i < 3; ++i) w.write(pattern(kW, kH, i));
    w.close();
  }
  std::ifstream in(p, std::ios::binary);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("YUV4MPEG2 ", 0), 0u) << header;
  EXPECT_NE(header.find(" C420"), std::string::npos) << header;
  // A 4:2:0 frame is 1.5 bytes a pixel: "FRAME\n" and the planes, after the header line.
  EXPECT_EQ(fs::file_size(p), header.size() + 1 + 3 * (6 + std::uintmax_t{kW} * kH * 3 / 2));
  const std::vector<Frame> frames = read_all(p);
  ASSERT_EQ(frames.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_GE(psnr(frames[std::size_t(i)].image, pattern(kW, kH, i)), 30);
  o.pixel_format = "no-such-format";
  EXPECT_THROW(VideoWriter(dir_ / "x.y4m", kW, kH, o), adm::InvalidInput);
  o.pixel_format = "yuv444p";
  o.codec = "mjpeg";
  EXPECT_THROW(VideoWriter(dir_ / "x.avi", kW, kH, o), adm::InvalidInput);  // mjpeg takes yuvj*
  EXPECT_FALSE(fs::exists(dir_ / "x.y4m"));
}

TEST_F(VideoTest, WriteAfterCloseIsALogicError) {
  VideoWriter w(dir_ / "c.y4m", kW, kH);
  w.write(pattern(kW, kH, 0));
  w.close();
  EXPECT_THROW(w.write(pattern(kW, kH, 1)), std::logic_error);
  EXPECT_THROW(w.close(), std::logic_error);
  EXPECT_EQ(read_all(dir_ / "c.y4m").size(), 1u);
}

// Adversarial input (ASan runs this): random bytes named .mp4 throw InvalidInput, never crash;
// a valid file with random bytes overwritten in its middle reads or throws, never crashes.
TEST_F(VideoTest, RandomBytesNeverCrash) {
  std::mt19937_64 rng(14);
  for (int trial = 0; trial < 24; ++trial) {
    const fs::path p = dir_ / "random.mp4";
    const std::size_t n = std::uniform_int_distribution<std::size_t>(1, 1 << 15)(rng);
    std::string bytes(n, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xFF);
    std::ofstream(p, std::ios::binary) << bytes;
    EXPECT_THROW(VideoReader{p}, adm::InvalidInput) << "trial " << trial;
  }
  for (const std::string ext : {".mp4", ".webm", ".avi", ".y4m"}) {
    const fs::path good = dir_ / ("good" + ext);
    if (!write(good)) continue;
    std::ifstream in(good, std::ios::binary);
    const std::string original((std::istreambuf_iterator<char>(in)), {});
    // Cut inside the header: InvalidInput (the input's fault), never IOError.
    for (const std::size_t cut : {std::size_t{8}, std::size_t{24}, std::size_t{50}, std::size_t{100}, std::size_t{200}, std::size_t{400}, std::size_t{1000}}) {
      if (cut >= original.size()) continue;
      const fs::path p = dir_ / ("cut" + ext);
      std::ofstream(p, std::ios::binary | std::ios::trunc) << original.substr(0, cut);
      try {
        VideoReader r(p);
        Frame f;
        while (r.read(f)) {
        }
      } catch (const adm::InvalidInput&) {
      }
    }
    for (int trial = 0; trial < 6; ++trial) {
      std::string bytes = original;
      const int flips = 1 + trial * 8;
      for (int k = 0; k < flips; ++k) {
        const std::size_t at = std::uniform_int_distribution<std::size_t>(0, bytes.size() - 1)(rng);
        bytes[at] = static_cast<char>(rng() & 0xFF);
      }
      const fs::path p = dir_ / ("mutated" + ext);
      std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
      try {
        VideoReader r(p);
        Frame f;
        int frames = 0;
        while (r.read(f) && frames < 10 * kFrames) {
          EXPECT_EQ(f.image.rgba.size(), 4u * static_cast<std::size_t>(f.image.width) * static_cast<std::size_t>(f.image.height));
          ++frames;
        }
      } catch (const adm::InvalidInput&) {
      }
    }
  }
}

}  // namespace
