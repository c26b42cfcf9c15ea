// `adm demo` as a user runs it: every file it lists is written, its images are real renders,
// the glTF file loads back with its morph targets, the model JSON is loadable by adm refine.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "adm/io/gltf.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/mesh/build.h"
#include "adm/render/image.h"
#include "support/run_command.h"

namespace {

using Result = adm::test::CommandResult;

Result run(const std::string& args, const std::string& env = "") {
  return adm::test::run_command(std::string(ADM_CLI) + " " + args, env);
}

// The demo runs once for the whole suite (small renders, few frames).
class Demo : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::temp_directory_path() / ("adm-demo-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    // ADM_PROGRESS=1: the progress bar, which a terminal would show, in the captured output.
    result_ = run("demo --out " + dir_.string() + " --size 160 --frames 6", "ADM_PROGRESS=1 ");
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }
  static nlohmann::json report() {
    std::ifstream in(dir_ / "report.json");
    return nlohmann::json::parse(in);
  }
  static std::filesystem::path dir_;
  static Result result_;
};
std::filesystem::path Demo::dir_;
Result Demo::result_;

// Background pixels (the corner pixel's colour) that the background around the picture does
// not reach (4-connected): what shows through holes in the surface.
std::size_t see_through(const adm::render::Image& img) {
  const auto bg = img.pixel(0, 0);
  const auto w = static_cast<std::size_t>(img.width), h = static_cast<std::size_t>(img.height);
  std::vector<char> reached(w * h, 0);
  std::deque<std::pair<int, int>> queue;
  const auto visit = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    char& r = reached[static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x)];
    if (r || img.pixel(x, y) != bg) return;
    r = 1;
    queue.emplace_back(x, y);
  };
  for (int x = 0; x < img.width; ++x) {
    visit(x, 0);
    visit(x, img.height - 1);
  }
  for (int y = 0; y < img.height; ++y) {
    visit(0, y);
    visit(img.width - 1, y);
  }
  while (!queue.empty()) {
    const auto [x, y] = queue.front();
    queue.pop_front();
    visit(x + 1, y);
    visit(x - 1, y);
    visit(x, y + 1);
    visit(x, y - 1);
  }
  std::size_t n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      n += img.pixel(x, y) == bg && !reached[static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x)];
  return n;
}

// Fraction of pixels that differ from the corner pixel (the background).
double coverage(const adm::render::Image& img) {
  const auto bg = img.pixel(0, 0);
  std::size_t n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += img.pixel(x, y) != bg;
  return double(n) / (double(img.width) * img.height);
}

TEST_F(Demo, RunsAndWritesEveryFileItLists) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  EXPECT_NE(result_.out.find("adm demo ["), std::string::npos) << "no progress shown:\n" << result_.out;
  EXPECT_NE(result_.out.find("10/10"), std::string::npos) << result_.out;
  for (const char* f : {"report.html", "report.json", "face.glb", "model/face.json", "model/face.base.obj",
                        "meshes/base.obj", "meshes/base-rbmt.obj", "meshes/uniform.obj", "meshes/normals.obj",
                        "meshes/contour.obj", "images/animation-strip-1.png", "images/animation-strip-2.png"})
    EXPECT_TRUE(std::filesystem::is_regular_file(dir_ / f)) << f;
  const auto j = report();
  std::set<std::string> images;
  for (const auto& row : j["figure2"])
    for (const auto& i : row["images"]) images.insert(i.get<std::string>());
  for (const auto& v : j["figure3"])
    for (const auto& c : v["cells"]) images.insert(c["image"].get<std::string>());
  for (const auto& f : j["animation"]) images.insert(f["image"].get<std::string>());
  EXPECT_EQ(images.size(), 5u * 4 + 4u * 5 + 6);
  std::ifstream html(dir_ / "report.html");
  const std::string page((std::istreambuf_iterator<char>(html)), {});
  for (const std::string& i : images) {
    EXPECT_TRUE(std::filesystem::is_regular_file(dir_ / "images" / i)) << i;
    EXPECT_NE(page.find("images/" + i), std::string::npos) << i << " is not in the report";
  }
  EXPECT_EQ(page.find("http"), std::string::npos) << "the report must be readable offline";
}

TEST_F(Demo, Figure2CountsFollowFromTheConstruction) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  const auto j = report();
  const auto& rows = j["figure2"];
  ASSERT_EQ(rows.size(), 5u);
  std::map<std::string, nlohmann::json> by;
  for (const auto& r : rows) by[r["row"].get<std::string>()] = r;
  const auto& conv = j["base_mesh"]["greedy"];
  EXPECT_EQ(by["base"]["triangles"], conv["faces_in"]);
  EXPECT_EQ(by["rbmt"]["triangles"], conv["faces_out"]);
  EXPECT_EQ(by["rbmt"]["vertices"], conv["vertices_out"]);
  // Uniform refinement to depth 4 multiplies the RBMT base's faces by 16.
  EXPECT_EQ(by["uniform"]["triangles"].get<std::size_t>(), 16 * by["rbmt"]["triangles"].get<std::size_t>());
  // Adaptive strategies need fewer faces than uniform on this face, contour fewest.
  EXPECT_LT(by["normals"]["triangles"].get<std::size_t>(), by["uniform"]["triangles"].get<std::size_t>());
  EXPECT_LT(by["contour"]["triangles"].get<std::size_t>(), by["normals"]["triangles"].get<std::size_t>());
  // Each strategy's adapt() timed cold (the run's first) and warm (more runs, their median).
  for (const char* r : {"uniform", "normals", "contour"}) {
    EXPECT_GT(by[r]["cold_seconds"].get<double>(), 0) << r;
    EXPECT_GT(by[r]["warm_seconds"].get<double>(), 0) << r;
    EXPECT_GE(by[r]["warm_runs"].get<int>(), 3) << r;
  }
  // The table says which is which.
  std::ifstream html(dir_ / "report.html");
  const std::string page((std::istreambuf_iterator<char>(html)), {});
  EXPECT_NE(page.find("<th>time, cold: first run (ms)</th>"), std::string::npos);
  EXPECT_NE(page.find("<th>time, warm: median of "), std::string::npos);
  // The OBJ files hold the meshes the table counts.
  const adm::Mesh contour = adm::io::read_mesh(dir_ / "meshes/contour.obj");
  EXPECT_EQ(contour.n_faces(), by["contour"]["triangles"].get<std::size_t>());
  EXPECT_EQ(contour.n_boundary_loops(), 4u);  // the silhouette, the mouth, the eyes
}

TEST_F(Demo, ImagesAreRealRendersOfTheFace) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  const auto j = report();
  for (const auto& row : j["figure2"]) {
    for (const auto& i : row["images"]) {
      const auto img = adm::render::read_png(dir_ / "images" / i.get<std::string>());
      EXPECT_EQ(img.width, 160);
      EXPECT_EQ(img.height, 160);
      const double c = coverage(img);
      // The face covers a good part of the frame, and not all of it.
      EXPECT_GT(c, 0.2) << i;
      EXPECT_LT(c, 0.9) << i;
      // The silhouette where expected: the image centre is face, the corners background.
      if (i.get<std::string>().find("-uv") == std::string::npos) {
        EXPECT_NE(img.pixel(img.width / 2, img.height / 2), img.pixel(0, 0)) << i;
        EXPECT_EQ(img.pixel(img.width - 1, img.height - 1), img.pixel(0, 0)) << i;
      }
    }
  }
  // Textured renders carry the photo's colours: many distinct colours, unlike flat shading.
  const auto tex = adm::render::read_png(dir_ / "images" / "fig2-contour-textured.png");
  std::set<std::uint32_t> colours;
  for (int y = 0; y < tex.height; ++y)
    for (int x = 0; x < tex.width; ++x) {
      const auto p = tex.pixel(x, y);
      colours.insert(std::uint32_t(p[0]) << 16 | std::uint32_t(p[1]) << 8 | p[2]);
    }
  EXPECT_GT(colours.size(), 1000u);
  // An open jaw changes the picture below the mouth, not above the eyes.
  const auto neutral = adm::render::read_png(dir_ / "images" / "fig3-hopper-neutral.png");
  const auto open = adm::render::read_png(dir_ / "images" / "fig3-hopper-jaw-open.png");
  ASSERT_EQ(neutral.width, open.width);
  // (Re-adaptation retriangulates everywhere, which shifts shading by a few levels: count only
  // clear changes.)
  std::size_t top = 0, bottom = 0;
  for (int y = 0; y < neutral.height; ++y)
    for (int x = 0; x < neutral.width; ++x) {
      const auto a = neutral.pixel(x, y), b = open.pixel(x, y);
      int d = 0;
      for (std::size_t c = 0; c < 3; ++c) d += std::abs(int(a[c]) - int(b[c]));
      if (d > 60) (y < neutral.height / 4 ? top : bottom)++;
    }
  EXPECT_GT(bottom, 100u);
  EXPECT_LT(top, bottom / 20 + 5);
}

TEST_F(Demo, RendersAreTheSizeAskedForWithLargeDefaults) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  // --size 160: Figure 2 and Figure 3 at 160, the animation frames at a third.
  const auto j = report();
  EXPECT_EQ(j["render_sizes"]["figure2"], 160);
  EXPECT_EQ(j["render_sizes"]["figure3"], 160);
  EXPECT_EQ(j["render_sizes"]["animation"], 160 / 3);
  for (const auto& v : j["figure3"])
    for (const auto& c : v["cells"]) {
      const auto img = adm::render::read_png(dir_ / "images" / c["image"].get<std::string>());
      EXPECT_EQ(img.width, 160) << c["image"];
      EXPECT_EQ(img.height, 160) << c["image"];
    }
  for (const auto& f : j["animation"]) {
    const auto img = adm::render::read_png(dir_ / "images" / f["image"].get<std::string>());
    EXPECT_EQ(img.width, 160 / 3) << f["image"];
  }
  // The default: every figure at least 768 px, so the frames at least 256.
  const Result help = run("demo --help");
  ASSERT_EQ(help.code, 0) << help.out;
  // The help's line "--size INT:INT in [64 - 2048]=768": the number after the '=' on it.
  const std::size_t at = help.out.find("--size INT");
  ASSERT_NE(at, std::string::npos) << help.out;
  const std::size_t eq = help.out.find('=', at), eol = help.out.find('\n', at);
  ASSERT_TRUE(eq != std::string::npos && eq < eol) << help.out;
  const int size = std::stoi(help.out.substr(eq + 1));
  EXPECT_GE(size, 768);
  EXPECT_GE(size / 3, 256);
}

TEST_F(Demo, TheFaceHasNoSeeThroughHolesItsEyesClosedItsOpenMouthDark) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  // Every render of the surface (not the (u,v) domain, which has the holes): the background
  // shows only around the face, never through its eyes or its mouth.
  const auto j = report();
  std::vector<std::string> surfaces;
  for (const auto& row : j["figure2"])
    for (const auto& i : row["images"])
      if (i.get<std::string>().find("-uv") == std::string::npos) surfaces.push_back(i);
  for (const auto& v : j["figure3"])
    for (const auto& c : v["cells"]) surfaces.push_back(c["image"]);
  for (const auto& f : j["animation"]) surfaces.push_back(f["image"]);
  for (const std::string& i : surfaces)
    EXPECT_EQ(see_through(adm::render::read_png(dir_ / "images" / i)), 0u) << i;
  // The open jaw shows a dark mouth: many more near-black pixels than the closed one.
  const auto dark = [&](const std::string& file) {
    const auto img = adm::render::read_png(dir_ / "images" / file);
    std::size_t n = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const auto p = img.pixel(x, y);
        n += p[0] < 40 && p[1] < 40 && p[2] < 40;
      }
    return n;
  };
  EXPECT_GT(dark("fig3-canonical-jaw-open.png"), dark("fig3-canonical-neutral.png") + 100);
}

TEST_F(Demo, GltfIsTheShownFaceItsEyesClosedItsMouthACavityTheJawCarries) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  const adm::io::GltfMesh g = adm::io::read_gltf(dir_ / "face.glb");
  ASSERT_EQ(g.colors.size(), g.positions.size());
  const auto gj = report()["gltf"];
  EXPECT_EQ(g.triangles.size(), gj["triangles"].get<std::size_t>());
  EXPECT_GT(gj["eye_triangles"].get<std::size_t>(), 0u);
  EXPECT_GT(gj["cavity_triangles"].get<std::size_t>(), 0u);
  // Its vertices at the same place made one, the face is a disk bounded by its silhouette: no
  // hole at the eyes or the mouth.
  std::map<std::array<float, 3>, std::uint32_t> at;
  std::vector<std::uint32_t> id;
  std::vector<adm::Vec3> points;
  for (const auto& p : g.positions) {
    const auto [it, added] = at.try_emplace({p.x(), p.y(), p.z()}, static_cast<std::uint32_t>(points.size()));
    if (added) points.push_back(p.cast<double>());
    id.push_back(it->second);
  }
  std::vector<std::array<std::uint32_t, 3>> triangles;
  for (const auto& t : g.triangles) triangles.push_back({id[t[0]], id[t[1]], id[t[2]]});
  const adm::Mesh welded = adm::build_mesh(points, triangles);
  EXPECT_EQ(welded.n_boundary_loops(), 1u);
  // The mouth's cavity: dark vertices, which the jaw's morph target moves.
  const auto jaw = std::find_if(g.morph_targets.begin(), g.morph_targets.end(),
                                [](const auto& t) { return t.name == "jaw_open"; });
  ASSERT_NE(jaw, g.morph_targets.end());
  std::size_t dark = 0, moved = 0;
  for (std::size_t v = 0; v < g.positions.size(); ++v)
    if (g.colors[v].maxCoeff() < 0.5f) {
      ++dark;
      moved += jaw->position_deltas[v].norm() > 0.5f;
    }
  EXPECT_GT(dark, 20u);
  EXPECT_GT(moved, dark / 4);
}

TEST_F(Demo, GltfLoadsBackWithAMorphTargetPerMuscle) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  const adm::io::GltfMesh g = adm::io::read_gltf(dir_ / "face.glb");
  const std::vector<std::string> expected = {"brow_raise_right", "brow_raise_left", "smile_right", "smile_left",
                                             "stretch_right",    "stretch_left",    "jaw_open"};
  ASSERT_EQ(g.morph_targets.size(), expected.size());
  for (std::size_t k = 0; k < expected.size(); ++k) {
    EXPECT_EQ(g.morph_targets[k].name, expected[k]);
    ASSERT_EQ(g.morph_targets[k].position_deltas.size(), g.positions.size());
    float largest = 0;
    for (const auto& d : g.morph_targets[k].position_deltas) largest = std::max(largest, d.norm());
    EXPECT_GT(largest, 0.3f) << expected[k] << " moves nothing";
  }
  EXPECT_FALSE(g.texture_png.empty());
  EXPECT_EQ(g.uv.size(), g.positions.size());
  EXPECT_EQ(g.triangles.size(), report()["gltf"]["triangles"].get<std::size_t>());
}

TEST_F(Demo, TheModelJsonIsLoadableByAdmRefine) {
  ASSERT_EQ(result_.code, 0) << result_.out;
  const adm::Model m = adm::io::load_model(dir_ / "model/face.json");
  EXPECT_NO_THROW((void)m.parameter("jaw_open"));
  // It names its base polyhedron, beside it, so adm refine needs no --base.
  EXPECT_EQ(m.base(), dir_ / "model/face.base.obj");
  EXPECT_TRUE(adm::io::read_mesh(m.base()).has_attribute<adm::Vertex>("v:uv"));
  const std::string out = (dir_ / "refined.obj").string();
  const Result r = run("refine " + (dir_ / "model/face.json").string() +
                       " --strategy contour --avg-error 2e-3 --max-level 5 --param jaw_open=0.5 --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_GT(adm::io::read_mesh(out).n_faces(), 792u);
}

TEST(DemoErrors, AnUnwritableOutputIsARuntimeFailureWithAMessage) {
  const Result r = run("demo --out /proc/adm-demo-cannot-exist --frames 1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("/proc/adm-demo-cannot-exist"), std::string::npos) << r.out;
  const Result bad = run("demo --size 5");
  EXPECT_EQ(bad.code, 2) << bad.out;
  // Not a terminal, not forced: no progress bar on stderr; forced: the bar's first step.
  const Result quiet = run("demo --out /proc/adm-demo-cannot-exist --frames 1", "ADM_PROGRESS= ");
  EXPECT_EQ(quiet.out.find("adm demo ["), std::string::npos) << quiet.out;
  const Result shown = run("demo --out /proc/adm-demo-cannot-exist --frames 1", "ADM_PROGRESS=1 ");
  EXPECT_NE(shown.out.find("adm demo ["), std::string::npos) << shown.out;
}

}  // namespace
