// The adm command as a user runs it: output, JSON, exit codes, error messages.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "adm/field/grid_field.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/render/image.h"
#include "support/run_command.h"

namespace {

using Result = adm::test::CommandResult;

Result run(const std::string& args) { return adm::test::run_command(std::string(ADM_CLI) + " " + args); }

const std::string kFace = std::string(ADM_DATA_DIR) + "/face/canonical_face_468.obj";

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("adm-cli-" + std::to_string(::getpid()) + "-" + name);
}

TEST(Cli, InfoPrintsCountsAndTopology) {
  const Result r = run("info " + kFace);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("vertices              468"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("faces                 898"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("boundary loops        1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("uv                    yes"), std::string::npos) << r.out;
}

TEST(Cli, InfoJsonIsOneObjectWithTheDocumentedKeys) {
  const Result r = run("info --json " + kFace);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vertices"], 468);
  EXPECT_EQ(j["faces"], 898);
  EXPECT_EQ(j["edges"], 1365);  // V - E + F = 1 for a disk
  EXPECT_EQ(j["boundary_loops"], 1);
  EXPECT_EQ(j["euler_characteristic"], 1);
  EXPECT_EQ(j["has_uv"], true);
  EXPECT_EQ(j["manifold"], true);
}

TEST(Cli, SplitRefinesAndWritesAFileInfoCanRead) {
  const auto out = temp("split.ply");
  const Result r = run("split " + kFace + " --rounds 2 --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  // Each round splits every edge: F' = F + 2 E_interior + E_boundary = 4 F for a triangle mesh.
  EXPECT_EQ(j["faces"], 16 * 898);
  const Result info = run("info --json " + out.string());
  ASSERT_EQ(info.code, 0) << info.out;
  const auto k = nlohmann::json::parse(info.out);
  EXPECT_EQ(k["faces"], 16 * 898);
  EXPECT_EQ(k["euler_characteristic"], 1);
  EXPECT_EQ(k["boundary_loops"], 1);
  std::filesystem::remove(out);
}

TEST(Cli, BadInputExitsWithTwoAndAMessage) {
  const auto bad = temp("bad.obj");
  std::ofstream(bad) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
  Result r = run("info " + bad.string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find(bad.string() + ":4: face refers to vertex 9"), std::string::npos) << r.out;
  r = run("info /nonexistent/mesh.obj");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("cannot open '/nonexistent/mesh.obj'"), std::string::npos) << r.out;
  r = run("info");
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("frobnicate");
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("split " + kFace + " --rounds 99 --out x.obj");
  EXPECT_EQ(r.code, 2) << r.out;
  std::filesystem::remove(bad);
}

TEST(Cli, AFailedSplitLeavesTheExistingOutputAlone) {
  const auto out = temp("keep.obj");
  std::ofstream(out) << "precious";
  const Result r = run("split /nonexistent.obj --out " + out.string());
  EXPECT_EQ(r.code, 2);
  std::ifstream in(out);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "precious");
  std::filesystem::remove(out);
}

TEST(Cli, HelpDocumentsTheSubcommands) {
  const Result r = run("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("info"), std::string::npos);
  EXPECT_NE(r.out.find("split"), std::string::npos);
  const Result s = run("split --help");
  EXPECT_EQ(s.code, 0);
  EXPECT_NE(s.out.find("Example"), std::string::npos) << s.out;
}

}  // namespace

namespace {

TEST(Cli, SvgDrawsEveryFaceAndEdge) {
  const auto out = temp("face.svg");
  const Result r = run("svg " + kFace + " --space uv --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream in(out);
  const std::string svg{std::istreambuf_iterator<char>(in), {}};
  std::size_t paths = 0;
  for (std::size_t p = svg.find("<path"); p != std::string::npos; p = svg.find("<path", p + 1)) ++paths;
  EXPECT_EQ(paths, 898u + 1365u);  // one per face, one per edge
  EXPECT_EQ(svg.rfind("</svg>\n"), svg.size() - 7);
  std::filesystem::remove(out);
}

TEST(Cli, SvgInUVNeedsTextureCoordinates) {
  const auto mesh = temp("nouv.obj");
  std::ofstream(mesh) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  Result r = run("svg " + mesh.string() + " --out " + temp("x.svg").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no (u,v) coordinates"), std::string::npos) << r.out;
  r = run("svg " + mesh.string() + " --space xy --out " + temp("x.svg").string());
  EXPECT_EQ(r.code, 0) << r.out;
  r = run("svg " + mesh.string() + " --space sideways --out " + temp("x.svg").string());
  EXPECT_EQ(r.code, 2) << r.out;
  std::filesystem::remove(mesh);
  std::filesystem::remove(temp("x.svg"));
}

}  // namespace

namespace {

TEST(Cli, RbmtThenUniformRefineGivesSixteenTimesTheFaces) {
  const auto base = temp("rbmt.obj"), stats = temp("rbmt.json"), refined = temp("r4.obj"), rstats = temp("r4.json");
  for (const char* method : {"greedy", "matching"}) {
    Result r = run("rbmt " + kFace + " --method " + method + " --out " + base.string() + " --stats " + stats.string());
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream sin(stats);
    const auto s = nlohmann::json::parse(sin);
    const std::size_t k = s["interior_splits"], b = s["boundary_splits"], u = s["face_splits"];
    EXPECT_EQ(s["faces_in"], 898);
    EXPECT_EQ(2 * k + b + u, 898u);
    EXPECT_EQ(s["faces_out"], 4 * k + 2 * b + 3 * u);
    EXPECT_EQ(s["vertices_out"], 468 + k + b + u);
    r = run("refine " + base.string() + " --uniform 4 --out " + refined.string() + " --stats " + rstats.string());
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream rin(rstats);
    const auto t = nlohmann::json::parse(rin);
    EXPECT_EQ(t["converted"], false) << "the RBMT file was converted again";
    EXPECT_EQ(t["faces"], 16 * s["faces_out"].get<std::size_t>());
    EXPECT_EQ(t["max_level"], 4);
  }
  for (const auto& p : {base, stats, refined, rstats}) std::filesystem::remove(p);
}

TEST(Cli, RefineConvertsAPlainMeshFirstAndRejectsBadDepths) {
  const auto out = temp("plain.ply");
  Result r = run("refine " + kFace + " --uniform 1 --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["converted"], true);
  EXPECT_EQ(j["faces"], 2 * j["conversion"]["faces_out"].get<std::size_t>());
  EXPECT_EQ(run("refine " + kFace + " --uniform 99 --out " + out.string()).code, 2);
  EXPECT_EQ(run("rbmt " + kFace + " --method magic --out " + out.string()).code, 2);
  std::filesystem::remove(out);
}

TEST(Cli, ClosedMeshesWithoutUVConvertWithThreeDimensionalLengths) {
  const auto cube = temp("cube.obj"), out = temp("cube-rbmt.obj");
  std::ofstream(cube) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                         "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\n"
                         "f 4 1 5\nf 4 5 8\n";
  const Result r = run("rbmt " + cube.string() + " --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["faces_out"], 24);  // 12 faces pair up: every face costs exactly 2
  const Result info = run("info --json " + out.string());
  EXPECT_EQ(nlohmann::json::parse(info.out)["euler_characteristic"], 2);
  std::filesystem::remove(cube);
  std::filesystem::remove(out);
}

}  // namespace

namespace {

const std::string kBumps = std::string(ADM_EXAMPLES_DIR) + "/models/bumps.json";

TEST(Cli, RefineAModelWithEveryStrategyWritesTheMeshAndTheStats) {
  std::map<std::string, std::size_t> faces;
  for (const std::string strategy : {"uniform", "normals", "contour"}) {
    const auto out = temp("bumps-" + strategy + ".obj"), stats = temp("bumps-" + strategy + ".json");
    const Result r = run("refine " + kBumps + " --strategy " + strategy + " --param ridge=0.5 --param dent=1 --out " +
                         out.string() + " --stats " + stats.string());
    ASSERT_EQ(r.code, 0) << r.out;
    const auto j = nlohmann::json::parse(std::ifstream(stats));
    for (const char* key : {"vertices", "faces", "max_level", "field_evaluations", "seconds", "stop"})
      EXPECT_TRUE(j.contains(key)) << strategy << ": " << key;
    EXPECT_EQ(j["strategy"], strategy);
    EXPECT_EQ(j["stop"], "converged") << strategy;
    EXPECT_EQ(j["parameters"]["ridge"], 0.5);
    EXPECT_EQ(j["parameters"]["bump"], 0.5);  // the model's default
    const Result info = run("info --json " + out.string());
    ASSERT_EQ(info.code, 0) << info.out;
    EXPECT_EQ(nlohmann::json::parse(info.out)["faces"], j["faces"]);
    faces[strategy] = j["faces"];
    std::filesystem::remove(out);
    std::filesystem::remove(stats);
  }
  // --depth 4 from the RBMT base: exactly 16 x its faces.
  EXPECT_EQ(faces["uniform"], 64u * 16u);
}

TEST(Cli, RefineAModelReportsTheLimitThatStoppedIt) {
  const auto out = temp("limit.obj");
  Result r = run("refine " + kBumps + " --strategy contour --avg-error 1e-6 --max-faces 2000 --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["stop"], "max_faces");
  EXPECT_LE(j["faces"].get<std::size_t>(), 2000u);
  r = run("refine " + kBumps + " --strategy contour --avg-error 1e-6 --max-level 6 --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["stop"], "max_level");
  EXPECT_EQ(j["max_level"], 6);
  std::filesystem::remove(out);
}

TEST(Cli, RefineAModelRejectsBadParametersAndFilesWithExitCodeTwo) {
  const auto out = temp("bad.obj");
  std::ofstream(out) << "# a good file that must survive\n";
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {"--param nope=1", "unknown parameter 'nope'"},
      {"--param bump=3", "'bump' = 3 is outside its range [0, 1]"},
      {"--param bump", "expected NAME=VALUE"},
      {"--param bump=abc", "is not a finite number"},
      {"--strategy sideways", "sideways"},
      {"--uniform 2", "--strategy uniform --depth"},
  };
  for (const Case& c : cases) {
    const Result r = run("refine " + kBumps + " " + c.args + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << ": " << r.out;
  }
  Result r = run("refine /nonexistent/model.json --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("/nonexistent/model.json"), std::string::npos) << r.out;
  const auto broken = temp("broken.json");
  std::ofstream(broken) << "{\"format\": \"adm-model\", \"version\": 1,\n \"parameters\": [}\n";
  r = run("refine " + broken.string() + " --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("broken.json:2:"), std::string::npos) << r.out;
  std::ifstream in(out);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), "# a good file that must survive\n");
  std::filesystem::remove(out);
  std::filesystem::remove(broken);
}

// adm serve refuses bad input before it binds a port (its HTTP side: tests/browser/).
TEST(Cli, ServeRefusesBadInputBeforeListening) {
  Result r = run("serve /nonexistent/model.json --port 0");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("/nonexistent/model.json"), std::string::npos) << r.out;
  r = run("serve " + kBumps + " --port 0 --web-root /nonexistent/web");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("/nonexistent/web"), std::string::npos) << r.out;
  r = run("serve " + kBumps + " --port 0 --texture /nonexistent/t.png");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("/nonexistent/t.png"), std::string::npos) << r.out;
  r = run("serve " + kBumps + " --port 70000");
  EXPECT_EQ(r.code, 2) << r.out;
}

// ---- adm refine with the criteria beyond the paper: view, combinations, a budget ------------

/// An adm-camera (or, with fit = true, an adm-fit) document for a camera above the bumps sheet
/// (which lies in z ~ 0 over [0,1]^2, facing +z) at `distance`, looking straight down at
/// (x, y): R = I, t = (-x, -y, -distance).
std::string sheet_camera(double x, double y, double distance, bool fit = false) {
  const int w = 320, h = 240;
  const double focal = 0.5 * h / std::tan(20.0 * 3.14159265358979 / 180);  // 40 degrees vertical
  nlohmann::json j{{"format", fit ? "adm-fit" : "adm-camera"},
                   {"version", 1},
                   {"pose", {{"rotation", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}, {"translation", {-x, -y, -distance}}}},
                   {"camera", {{"focal", focal}, {"cx", 0.5 * w}, {"cy", 0.5 * h}, {"width", w}, {"height", h}}}};
  if (fit) {
    j["units"] = "px";
    j["parameters"] = nlohmann::json::object();
    j["pose"]["scale"] = 1;
  }
  return j.dump();
}

struct ArgsCase {
  std::string args, message;
};

/// Faces of an OBJ whose centroid (x, y) lies in [x0, x1] x [y0, y1].
std::size_t faces_in(const std::filesystem::path& obj, double x0, double x1, double y0, double y1) {
  const adm::Mesh m = adm::io::read_mesh(obj);
  std::size_t n = 0;
  for (adm::Face f : m.faces()) {
    adm::Vec3 c = adm::Vec3::Zero();
    for (adm::Vertex v : m.vertices(f)) c += m.point(v) / 3;
    n += c.x() >= x0 && c.x() <= x1 && c.y() >= y0 && c.y() <= y1;
  }
  return n;
}

TEST(Cli, RefineWithTheViewStrategyRefinesWhatTheCameraSees) {
  const auto cam_far = temp("far.json"), cam_near = temp("near.json"), out = temp("view.obj");
  std::ofstream(cam_far) << sheet_camera(0.5, 0.5, 2.5);
  std::ofstream(cam_near) << sheet_camera(0.2, 0.2, 0.25);  // sees about [0.11, 0.29] x [0.13, 0.27]
  const std::string args = "refine " + kBumps + " --param ridge=0.8 --param dent=1 --strategy view --pixels 0.5 --json ";
  Result r = run(args + "--camera " + cam_far.string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["strategy"], "view");
  EXPECT_EQ(j["stop"], "converged");
  const std::size_t far_corner = faces_in(out, 0.1, 0.3, 0.1, 0.3);
  r = run(args + "--camera " + cam_near.string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  j = nlohmann::json::parse(r.out);
  // Closer, the same region spans more pixels: finer there...
  EXPECT_GT(faces_in(out, 0.1, 0.3, 0.1, 0.3), 2 * far_corner);
  // ...and what the camera does not see is at the base: the RBMT unit square's 64 faces put
  // 4 in a quarter-side square, up to 8 where the restriction of the hierarchy forces a split.
  EXPECT_LE(faces_in(out, 0.75, 1.0, 0.75, 1.0), 8u);
  for (const auto& p : {cam_far, cam_near, out}) std::filesystem::remove(p);
}

TEST(Cli, RefineReadsTheCameraOfAFitAndCombinesCriteria) {
  const auto cam = temp("cam.json"), fit = temp("fit.json"), out = temp("combined.obj");
  std::ofstream(cam) << sheet_camera(0.5, 0.5, 1.2);
  std::ofstream(fit) << sheet_camera(0.5, 0.5, 1.2, true);
  const std::string args = "refine " + kBumps + " --param ridge=0.8 --json --out " + out.string() + " ";
  std::map<std::string, std::size_t> faces;
  for (const std::string& s : std::vector<std::string>{"view --camera " + cam.string(), "view --camera " + fit.string(),
                                                       "contour --avg-error 2e-3",
                                                       "contour+view --avg-error 2e-3 --camera " + cam.string()}) {
    const Result r = run(args + "--strategy " + s);
    ASSERT_EQ(r.code, 0) << s << ": " << r.out;
    faces[s] = nlohmann::json::parse(r.out)["faces"];
  }
  // The fit's pose and camera are the same camera: the same mesh.
  EXPECT_EQ(faces["view --camera " + cam.string()], faces["view --camera " + fit.string()]);
  // The combination refines what either asks for.
  const std::size_t combined = faces["contour+view --avg-error 2e-3 --camera " + cam.string()];
  EXPECT_GE(combined, faces["view --camera " + cam.string()]);
  EXPECT_GE(combined, faces["contour --avg-error 2e-3"]);
  for (const auto& p : {cam, fit, out}) std::filesystem::remove(p);
}

TEST(Cli, RefineWithABudgetKeepsThatManyFaces) {
  const auto cam = temp("budget-cam.json"), out = temp("budget.obj");
  std::ofstream(cam) << sheet_camera(0.5, 0.5, 1.2);
  for (const std::string& s : std::vector<std::string>{"contour --avg-error 1e-5", "view --camera " + cam.string()}) {
    for (const std::size_t n : {300u, 1500u}) {
      const Result r = run("refine " + kBumps + " --param ridge=0.8 --json --strategy " + s + " --budget " +
                           std::to_string(n) + " --out " + out.string());
      ASSERT_EQ(r.code, 0) << s << ": " << r.out;
      const auto j = nlohmann::json::parse(r.out);
      EXPECT_EQ(j["budget"], n);
      const std::size_t faces = j["faces"];
      EXPECT_GE(faces + 2, n) << s;  // N - 1 or N (adapt_budget), within the issue's +-2
      EXPECT_LE(faces, n + 2) << s;
      EXPECT_EQ(faces_in(out, -1, 2, -1, 2), faces);
    }
  }
  for (const auto& p : {cam, out}) std::filesystem::remove(p);
}

TEST(Cli, RefineWithTheTextureStrategyRefinesWhereTheImageHasDetail) {
  // A grey texture with one black disc at (u,v) = (0.25, 0.75): texel (u W, (1 - v) H).
  adm::render::Image img;
  img.width = img.height = 256;
  img.rgba.assign(4u * 256u * 256u, 160);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x) {
      const double du = (x + 0.5) / 256 - 0.25, dv = 1 - (y + 0.5) / 256 - 0.75;
      auto* p = &img.rgba[4u * (256u * unsigned(y) + unsigned(x))];
      if (du * du + dv * dv < 0.04 * 0.04) p[0] = p[1] = p[2] = 0;
      p[3] = 255;
    }
  const auto tex = temp("texture.png"), out = temp("texture.obj");
  adm::render::write_png(tex, img);
  Result r = run("refine " + kBumps + " --strategy texture --texture " + tex.string() +
                 " --texture-threshold 0.2 --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["strategy"], "texture");
  // The sheet's (x, y) is its (u,v): the disc's square is refined, the opposite one is not.
  const std::size_t disc = faces_in(out, 0.15, 0.35, 0.65, 0.85), far = faces_in(out, 0.65, 0.85, 0.15, 0.35);
  EXPECT_GT(disc, 4 * far) << disc << " faces at the disc, " << far << " far from it";
  EXPECT_LE(far, 8u);  // the base's 64 faces put about 4 there; the restriction may force a few
  // Combined with contour: at least what either asks for.
  r = run("refine " + kBumps + " --strategy contour+texture --texture " + tex.string() +
          " --texture-threshold 0.2 --json --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_GE(faces_in(out, 0.15, 0.35, 0.65, 0.85), disc);
  // Errors: no image, an image for another strategy, a file that is not an image.
  const ArgsCase cases[] = {
      {"--strategy texture", "needs an image: --texture"},
      {"--strategy contour --texture " + tex.string(), "--texture applies to the texture strategy"},
      {"--strategy texture --texture /nonexistent/t.png", "/nonexistent/t.png"},
      {"--strategy texture --texture " + kBumps, "is not a PNG or JPEG image"},
  };
  for (const ArgsCase& c : cases) {
    r = run("refine " + kBumps + " " + c.args + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << ": " << r.out;
  }
  std::filesystem::remove(tex);
  std::filesystem::remove(out);
}

TEST(Cli, RefineRefusesBadViewAndBudgetOptionsWithExitCodeTwo) {
  const auto out = temp("bad-view.obj"), cam = temp("bad-cam.json"), good = temp("good-cam.json");
  std::ofstream(out) << "# a good file that must survive\n";
  std::ofstream(good) << sheet_camera(0.5, 0.5, 1.2);
  {
    auto j = nlohmann::json::parse(sheet_camera(0.5, 0.5, 1.2));
    j["camera"]["width"] = 0;
    std::ofstream(cam) << j.dump();
  }
  const ArgsCase cases[] = {
      {"--strategy view", "needs a camera: --camera"},
      {"--strategy contour --camera " + good.string(), "--camera applies to the view strategy"},
      {"--strategy view --camera /nonexistent/cam.json", "/nonexistent/cam.json"},
      {"--strategy view --camera " + cam.string(), cam.string() + ": $.camera.width: 0 pixels"},
      {"--strategy contour+contour", "'contour' is named twice"},
      {"--strategy contour+sideways", "unknown strategy 'sideways'"},
      {"--strategy contour --budget 10", "--budget 10"},
      {"--strategy contour --budget 5000 --max-faces 1000", "exceeds --max-faces"},
      {"--strategy view --camera " + good.string() + " --pixels 0", "--pixels"},
  };
  for (const ArgsCase& c : cases) {
    const Result r = run("refine " + kBumps + " " + c.args + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << ": " << r.out;
  }
  const Result r = run("refine " + kFace + " --uniform 1 --budget 100 --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("apply to models"), std::string::npos) << r.out;
  std::ifstream in(out);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), "# a good file that must survive\n");
  for (const auto& p : {out, cam, good}) std::filesystem::remove(p);
}

}  // namespace

namespace {

TEST(Cli, EverySubcommandsHelpDocumentsItsOptionsWithAnExample) {
  const Result top = run("--help");
  ASSERT_EQ(top.code, 0) << top.out;
  EXPECT_NE(top.out.find("Examples:"), std::string::npos) << top.out;
  for (const char* sub : {"info", "split", "svg", "rbmt", "refine", "demo", "serve"}) {
    EXPECT_NE(top.out.find(sub), std::string::npos) << sub << " missing from adm --help";
    const Result r = run(std::string(sub) + " --help");
    EXPECT_EQ(r.code, 0) << sub << ": " << r.out;
    EXPECT_NE(r.out.find("Example"), std::string::npos) << sub << " --help has no example:\n" << r.out;
    EXPECT_NE(r.out.find("adm " + std::string(sub)), std::string::npos) << sub << ": the example runs adm " << sub;
  }
}

TEST(Cli, EverySubcommandThatWritesAcceptsJson) {
  const auto out = temp("json-out");
  std::filesystem::create_directories(out);
  const std::string face = kFace;
  const std::vector<std::string> commands = {
      "split " + face + " --out " + (out / "s.obj").string() + " --json",
      "svg " + face + " --out " + (out / "s.svg").string() + " --json",
      "rbmt " + face + " --out " + (out / "r.obj").string() + " --json",
      "refine " + (out / "r.obj").string() + " --uniform 1 --out " + (out / "u.obj").string() + " --json"};
  for (const std::string& c : commands) {
    const Result r = run(c);
    ASSERT_EQ(r.code, 0) << c << ": " << r.out;
    EXPECT_TRUE(nlohmann::json::accept(r.out)) << c << " printed:\n" << r.out;
  }
  std::filesystem::remove_all(out);
}

}  // namespace

namespace {

// A model that is undefined at (u,v) = (0, 0): a 9 x 9 bilinear geometry image with that
// corner sample masked (as a face's rest field is masked off the face), plus a bump.
adm::Model cornerless_model() {
  std::vector<adm::Vec3> samples;
  std::vector<std::uint8_t> mask(81, 1);
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j) samples.emplace_back(j / 8.0, i / 8.0, 0);
  mask[0] = 0;
  adm::Model m;
  const auto k = m.add_parameter({"lift", 0, 0, 1, "raises the middle"});
  m.add_vector(m.add_constant(std::make_shared<adm::GridField>(9, 9, std::move(samples),
                                                                adm::Interpolation::kBilinear, std::move(mask))),
               k, adm::constant_field(adm::Vec3(0, 0, 1)));
  return m;
}

// The square [lo, hi]^2 as two triangles, with (u,v) = (x, y).
void write_square(const std::filesystem::path& path, double lo, double hi) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path);
  for (const auto& [u, v] : {std::pair{lo, lo}, {hi, lo}, {hi, hi}, {lo, hi}})
    out << "v " << u << ' ' << v << " 0\nvt " << u << ' ' << v << '\n';
  out << "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
}

// Every (u,v) of a mesh file lies in [lo, hi]^2.
::testing::AssertionResult uv_within(const std::filesystem::path& mesh, double lo, double hi) {
  const adm::Mesh m = adm::io::read_mesh(mesh);
  const auto uv = m.find_attribute<adm::Vertex, adm::Vec2>("v:uv");
  if (!uv) return ::testing::AssertionFailure() << mesh << " has no (u,v)";
  for (adm::Vertex v : m.vertices()) {
    const adm::Vec2 p = (*uv)[v];
    if (p.x() < lo || p.x() > hi || p.y() < lo || p.y() > hi)
      return ::testing::AssertionFailure() << "(u,v) = " << p.transpose() << " outside [" << lo << ", " << hi << "]^2";
  }
  return ::testing::AssertionSuccess();
}

TEST(Cli, AModelIsRefinedOverTheBaseItsFileNames) {
  const auto dir = temp("model-base");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "model");
  write_square(dir / "meshes/middle.obj", 0.25, 0.75);
  write_square(dir / "meshes/quarter.obj", 0.5, 0.75);
  // The model file names its base by hand, relative to itself.
  adm::io::save_model(cornerless_model(), dir / "model/face.json");
  auto json = nlohmann::ordered_json::parse(std::ifstream(dir / "model/face.json"));
  json["base"] = "../meshes/middle.obj";
  std::ofstream(dir / "model/face.json") << json.dump(2);
  const std::string model = (dir / "model/face.json").string(), out = (dir / "out.obj").string();

  // No --base: the model's own. Uniform depth 2 doubles the RBMT base's faces twice.
  Result r = run("refine " + model + " --strategy uniform --depth 2 --json --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["faces"].get<std::size_t>(), 4 * j["base_faces"].get<std::size_t>());
  EXPECT_TRUE(uv_within(out, 0.25, 0.75));
  // --base wins over the file's.
  r = run("refine " + model + " --base " + (dir / "meshes/quarter.obj").string() +
          " --strategy uniform --depth 2 --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(uv_within(out, 0.5, 0.75));
  // From another directory, the relative "base" is still found next to the model.
  r = adm::test::run_command("cd / && " + std::string(ADM_CLI) + " refine " + model +
                             " --strategy uniform --depth 1 --out " + out);
  EXPECT_EQ(r.code, 0) << r.out;

  // A base that is not there: the model file and the missing mesh are named, for both commands.
  std::filesystem::rename(dir / "meshes/middle.obj", dir / "meshes/moved.obj");
  for (const std::string& command :
       {"refine " + model + " --out " + out, "serve " + model + " --port 0 --web-root /nonexistent/web"}) {
    r = run(command);
    EXPECT_EQ(r.code, 2) << command << ": " << r.out;
    EXPECT_NE(r.out.find(model), std::string::npos) << command << ": " << r.out;
    EXPECT_NE(r.out.find("middle.obj"), std::string::npos) << command << ": " << r.out;
    EXPECT_NE(r.out.find("\"base\""), std::string::npos) << command << ": " << r.out;
  }
  std::filesystem::remove_all(dir);
}

TEST(Cli, AModelUndefinedOnTheDefaultBaseSaysToGiveOne) {
  const auto dir = temp("no-base");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  adm::io::save_model(cornerless_model(), dir / "m.json");  // names no base: the unit square
  const std::string model = (dir / "m.json").string();
  for (const std::string& command : {"refine " + model + " --strategy contour --out " + (dir / "o.obj").string(),
                                     "serve " + model + " --port 0 --web-root /nonexistent/web"}) {
    const Result r = run(command);
    EXPECT_EQ(r.code, 2) << command << ": " << r.out;
    for (const char* part : {"undefined at (u,v) = (0, 0)", "unit square", "--base"})
      EXPECT_NE(r.out.find(part), std::string::npos) << command << ": '" << part << "' not in " << r.out;
    EXPECT_NE(r.out.find(model), std::string::npos) << command << ": " << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "o.obj"));
  write_square(dir / "middle.obj", 0.25, 0.75);
  const Result r = run("refine " + model + " --base " + (dir / "middle.obj").string() + " --out " +
                       (dir / "o.obj").string());
  EXPECT_EQ(r.code, 0) << r.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, AMistypedCommandIsNamedWithTheNearestOne) {
  struct Case {
    std::string args, typed, nearest;  // nearest "": no suggestion
  };
  const Case cases[] = {{"refin x.obj", "refin", "refine"},
                        {"nosuch file.obj", "nosuch", ""},
                        {"fitt --help", "fitt", "fit"},
                        {"--help rfeine", "rfeine", "refine"},
                        {"SVG x.obj", "SVG", "svg"}};
  for (const Case& c : cases) {
    const Result r = run(c.args);
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find("unknown command '" + c.typed + "'"), std::string::npos) << c.args << ": " << r.out;
    if (c.nearest.empty())
      EXPECT_EQ(r.out.find("did you mean"), std::string::npos) << c.args << ": " << r.out;
    else
      EXPECT_NE(r.out.find("did you mean '" + c.nearest + "'?"), std::string::npos) << c.args << ": " << r.out;
    for (const char* command : {"info", "split", "svg", "rbmt", "refine", "demo", "serve", "detect", "fit"})
      EXPECT_NE(r.out.find(command), std::string::npos) << c.args << ": " << command << " not listed in " << r.out;
    EXPECT_EQ(r.out.find("Usage:"), std::string::npos) << c.args << ": printed the help\n" << r.out;
  }
  // A known command still runs, with options before it.
  EXPECT_EQ(run("--version").code, 0);
  EXPECT_EQ(run("info --json " + kFace).code, 0);
}

}  // namespace
