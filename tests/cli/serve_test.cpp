// adm serve's logic without HTTP (apps/adm/server.h): request validation, the binary mesh,
// the adaptive states under concurrent requests, which paths map to static files, the photo
// list, and fitting the face to landmarks (POST /api/fit).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <thread>

#include "adm/face/base_mesh.h"
#include "adm/face/face_data.h"
#include "adm/face/face_model.h"
#include "adm/face/face_surface.h"
#include "adm/io/model_io.h"
#include "adm/mesh/build.h"
#include "adm/vision/fit.h"
#include "adm/vision/synthetic.h"
#include "server.h"

namespace {

namespace fs = std::filesystem;
using adm::serve::RequestError;
using adm::serve::Variant;
using adm::serve::Viewer;
using nlohmann::json;

/// The unit square as n x n cells, (u,v) = (x, y).
adm::Mesh square(int n) {
  std::vector<adm::Vec3> p;
  std::vector<std::array<std::uint32_t, 3>> t;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) p.emplace_back(double(i) / n, double(j) / n, 0);
  auto id = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      t.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      t.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  adm::Mesh m = adm::build_mesh(p, t);
  auto uv = m.add_attribute<adm::Vertex, adm::Vec2>("v:uv");
  for (adm::Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
  return m;
}

std::vector<Variant> bumps(const std::string& texture = "") {
  Variant v;
  v.name = "bumps";
  v.model = std::make_shared<const adm::Model>(adm::io::load_model(fs::path(ADM_EXAMPLES_DIR) / "models" / "bumps.json"));
  v.base = square(4);
  v.texture = texture;
  std::vector<Variant> variants;
  variants.push_back(std::move(v));
  return variants;
}

struct Decoded {
  std::uint32_t version = 0, nv = 0, nf = 0;
  json stats;
  std::vector<float> positions, normals, uv, colours;
  std::vector<std::uint32_t> indices;
};

Decoded decode(const std::string& bytes) {
  Decoded d;
  EXPECT_EQ(bytes.substr(0, 4), "ADMM");
  std::uint32_t header[4];
  std::memcpy(header, bytes.data() + 4, sizeof header);
  d.version = header[0];
  d.nv = header[1];
  d.nf = header[2];
  const std::size_t s = header[3];
  EXPECT_EQ(s % 4, 0u);
  d.stats = json::parse(bytes.substr(adm::serve::kMeshHeaderBytes, s));
  EXPECT_EQ(bytes.size(), adm::serve::kMeshHeaderBytes + s + 4 * (11 * std::size_t{d.nv} + 3 * std::size_t{d.nf}));
  const char* at = bytes.data() + adm::serve::kMeshHeaderBytes + s;
  auto take = [&at](auto& out, std::size_t n) {
    out.resize(n);
    std::memcpy(out.data(), at, 4 * n);
    at += 4 * n;
  };
  take(d.positions, 3 * std::size_t{d.nv});
  take(d.normals, 3 * std::size_t{d.nv});
  take(d.uv, 2 * std::size_t{d.nv});
  take(d.colours, 3 * std::size_t{d.nv});
  take(d.indices, 3 * std::size_t{d.nf});
  return d;
}

/// A contour request holding `faces` faces.
std::string detail_budget(long long faces) { return json{{"budget", faces}}.dump(); }

/// The field a refused request names (empty if it was accepted).
std::string refused_field(Viewer& viewer, const std::string& body) {
  try {
    (void)viewer.adapt(body);
  } catch (const RequestError& e) {
    EXPECT_EQ(e.status(), 400);
    EXPECT_NE(std::string(e.what()).find(e.field()), std::string::npos) << e.what();
    return e.field();
  }
  return "";
}

TEST(Serve, DescribeListsParametersStrategiesAndCaps) {
  adm::serve::ViewerLimits limits;
  limits.max_faces = 1234;
  limits.max_level = 9;
  Viewer viewer(bumps(), limits);
  const json d = viewer.describe();
  ASSERT_EQ(d["variants"].size(), 1u);
  EXPECT_EQ(d["variants"][0]["name"], "bumps");
  EXPECT_EQ(d["variants"][0]["has_texture"], false);
  EXPECT_EQ(d["parameters"].size(), 3u);
  EXPECT_EQ(d["parameters"][0]["name"], "bump");
  EXPECT_EQ(d["caps"]["max_faces"], 1234);
  EXPECT_EQ(d["caps"]["max_level"], 9);
  std::vector<std::string> names;
  for (const json& s : d["strategies"]) names.push_back(s["name"]);
  EXPECT_EQ(names, (std::vector<std::string>{"contour", "normals", "uniform", "view", "contour+view"}));
}

TEST(Serve, RefusedRequestsNameTheirField) {
  Viewer viewer(bumps());
  EXPECT_EQ(refused_field(viewer, "{"), "body");
  EXPECT_EQ(refused_field(viewer, "null"), "body");
  EXPECT_EQ(refused_field(viewer, R"({"extra": 1})"), "extra");
  EXPECT_EQ(refused_field(viewer, R"({"variant": "nobody"})"), "variant");
  EXPECT_EQ(refused_field(viewer, R"({"params": {"jaw": 0}})"), "params.jaw");
  EXPECT_EQ(refused_field(viewer, R"({"params": {"bump": 2}})"), "params.bump");
  EXPECT_EQ(refused_field(viewer, R"({"params": {"bump": 1e999}})"), "body");  // overflows a double
  EXPECT_EQ(refused_field(viewer, R"({"strategy": "nope"})"), "strategy");
  EXPECT_EQ(refused_field(viewer, R"({"thresholds": {"depth": 3}})"), "thresholds.depth");
  EXPECT_EQ(refused_field(viewer, R"({"strategy": "uniform", "thresholds": {"depth": 1.5}})"), "thresholds.depth");
  EXPECT_EQ(refused_field(viewer, R"({"thresholds": {"avg_error": 0}})"), "thresholds");
  EXPECT_EQ(refused_field(viewer, R"({"max_level": 25})"), "max_level");
  EXPECT_EQ(refused_field(viewer, R"({"max_faces": 0})"), "max_faces");
  EXPECT_EQ(viewer.n_states(), 0u) << "a refused request builds no state";
}

TEST(Serve, TheMeshFormatHoldsTheAdaptedMesh) {
  Viewer viewer(bumps());
  const Decoded a = decode(viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 2}})"));
  EXPECT_EQ(a.version, 2u);
  EXPECT_EQ(a.version, adm::serve::kMeshFormatVersion);
  EXPECT_EQ(a.stats["faces"], a.nf);
  EXPECT_EQ(a.stats["vertices"], a.nv);
  // Not a face: the mesh alone, untinted.
  EXPECT_EQ(a.stats["surface_faces"], a.nf);
  EXPECT_EQ(a.stats["eye_triangles"], 0);
  EXPECT_EQ(a.stats["cavity_triangles"], 0);
  for (float c : a.colours) ASSERT_EQ(c, 1.0f);
  EXPECT_EQ(a.stats["incremental"], false);
  for (std::uint32_t i : a.indices) ASSERT_LT(i, a.nv);
  for (std::size_t k = 0; k < a.nv; ++k) {
    const float n = std::hypot(a.normals[3 * k], a.normals[3 * k + 1], a.normals[3 * k + 2]);
    EXPECT_NEAR(n, 1.0f, 1e-5f);
  }
  // A closed disk: V - E + F = 1, with E = (3F + boundary edges) / 2. Count boundary edges
  // as the directed edges without a twin.
  std::set<std::pair<std::uint32_t, std::uint32_t>> directed;
  for (std::size_t f = 0; f < a.nf; ++f)
    for (int c = 0; c < 3; ++c) directed.emplace(a.indices[3 * f + std::size_t(c)], a.indices[3 * f + std::size_t(c + 1) % 3]);
  std::size_t boundary = 0;
  for (const auto& [x, y] : directed) boundary += directed.contains({y, x}) ? 0u : 1u;
  const std::size_t edges = (3 * std::size_t{a.nf} + boundary) / 2;
  EXPECT_EQ(static_cast<long long>(a.nv) - static_cast<long long>(edges) + a.nf, 1);
  // One more uniform level doubles the faces [GVV §5.2.1].
  const Decoded b = decode(viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 3}})"));
  EXPECT_EQ(b.nf, 2 * a.nf);
}

TEST(Serve, ASliderMoveReadaptsTheSameStateIncrementally) {
  Viewer viewer(bumps());
  const Decoded a = decode(viewer.adapt(R"({"params": {"bump": 0.2}})"));
  const Decoded b = decode(viewer.adapt(R"({"params": {"bump": 0.9}})"));
  EXPECT_EQ(a.stats["incremental"], false);
  EXPECT_EQ(b.stats["incremental"], true);
  EXPECT_EQ(b.stats["parameters"]["bump"], 0.9);
  EXPECT_NE(a.positions, b.positions);
  EXPECT_EQ(viewer.n_states(), 1u);
  // Same q again: adaptation at a fixed q changes nothing.
  const Decoded c = decode(viewer.adapt(R"({"params": {"bump": 0.9}})"));
  EXPECT_EQ(c.stats["splits"], 0);
  EXPECT_EQ(c.stats["welds"], 0);
  EXPECT_EQ(c.positions, b.positions);
}

TEST(Serve, StatesAreBoundedLeastRecentlyUsedFirst) {
  adm::serve::ViewerLimits limits;
  limits.max_states = 2;
  Viewer viewer(bumps(), limits);
  (void)viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 1}})");
  (void)viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 2}})");
  (void)viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 1}})");  // depth 1 used last
  (void)viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 3}})");  // drops depth 2
  EXPECT_EQ(viewer.n_states(), 2u);
  EXPECT_EQ(decode(viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 1}})")).stats["incremental"], true);
  EXPECT_EQ(decode(viewer.adapt(R"({"strategy": "uniform", "thresholds": {"depth": 2}})")).stats["incremental"], false);
}

TEST(Serve, ConcurrentRequestsEachGetTheirOwnAnswer) {
  adm::serve::ViewerLimits limits;
  limits.max_states = 2;  // so states are also dropped while others use them
  Viewer viewer(bumps(), limits);
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 6; ++i) {
        const double bump = (t * 6 + i) / 24.0;
        const std::string strategy = (i + t) % 3 == 0 ? "normals" : (i + t) % 3 == 1 ? "contour" : "uniform";
        const json body{{"strategy", strategy}, {"params", {{"bump", bump}}}};
        const Decoded d = decode(viewer.adapt(body.dump()));
        if (d.stats["parameters"]["bump"] != bump || d.stats["strategy"] != strategy || d.nf == 0) ++failures;
        for (std::uint32_t k : d.indices)
          if (k >= d.nv) ++failures;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_LE(viewer.n_states(), 2u);
}

TEST(Serve, VariantsAreChecked) {
  auto two = bumps();
  two.push_back(two[0]);
  EXPECT_THROW(Viewer(std::move(two)), adm::InvalidInput);  // duplicate name
  auto slash = bumps();
  slash[0].name = "a/b";
  EXPECT_THROW(Viewer(std::move(slash)), adm::InvalidInput);
  EXPECT_THROW(Viewer(bumps("/nonexistent/texture.png")), adm::InvalidInput);
  auto bad_q = bumps();
  bad_q[0].q = {5, 0, 0};
  EXPECT_THROW(Viewer(std::move(bad_q)), adm::InvalidInput);
  EXPECT_THROW(Viewer(std::vector<Variant>{}), adm::InvalidInput);
}

/// A request's "pose" and "camera" (fit.json's members) for a camera at `eye` looking at
/// `target`, +y roughly up, with a vertical field of view over a width x height viewport.
json camera_at(const adm::Vec3& eye, const adm::Vec3& target, double fov_degrees = 40, int width = 320,
               int height = 240) {
  const adm::Vec3 z = (eye - target).normalized();  // the camera looks down -z
  adm::Vec3 up(0, 1, 0);
  if (std::abs(z.dot(up)) > 0.95) up = adm::Vec3(1, 0, 0);
  const adm::Vec3 x = up.cross(z).normalized(), y = z.cross(x);
  json rotation = json::array();
  for (const adm::Vec3* row : {&x, &y, &z}) rotation.push_back({(*row)[0], (*row)[1], (*row)[2]});
  const adm::Vec3 t(-x.dot(eye), -y.dot(eye), -z.dot(eye));
  const double focal = 0.5 * height / std::tan(0.5 * fov_degrees * std::numbers::pi / 180);
  return {{"pose", {{"rotation", rotation}, {"translation", {t[0], t[1], t[2]}}}},
          {"camera", {{"focal", focal}, {"cx", 0.5 * width}, {"cy", 0.5 * height}, {"width", width}, {"height", height}}}};
}

/// `base` with `patch` merged in (json::merge_patch: a null member removes it).
std::string with(json base, const json& patch) {
  base.merge_patch(patch);
  return base.dump();
}

TEST(ServeView, DescribeListsTheViewStrategies) {
  Viewer viewer(bumps());
  const json d = viewer.describe();
  std::map<std::string, json> strategies;
  for (const json& s : d["strategies"]) strategies[s["name"]] = s;
  ASSERT_TRUE(strategies.contains("view"));
  ASSERT_TRUE(strategies.contains("contour+view"));
  EXPECT_EQ(strategies["view"]["needs_camera"], true);
  EXPECT_EQ(strategies["contour+view"]["needs_camera"], true);
  EXPECT_EQ(strategies["contour"]["needs_camera"], false);
  EXPECT_EQ(strategies["view"]["thresholds"][0]["name"], "pixels");
  EXPECT_EQ(strategies["view"]["thresholds"][0]["default"], 1.0);
}

TEST(ServeView, CameraMembersAreCheckedNamingTheField) {
  Viewer viewer(bumps());
  const json view = [] {
    json j = camera_at({0.5, 0.5, 2}, {0.5, 0.5, 0});
    j["strategy"] = "view";
    return j;
  }();
  EXPECT_EQ(refused_field(viewer, R"({"strategy": "view"})"), "camera");
  EXPECT_EQ(refused_field(viewer, R"({"strategy": "contour+view"})"), "camera");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", nullptr}})), "camera");  // a pose alone
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", nullptr}})), "pose");      // a camera alone
  {
    json j = view;
    j["pose"] = 3;
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose");
  }
  {
    json j = view;
    j["pose"]["rotation"] = "I";
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.rotation");
  }
  {
    json j = view;
    j["pose"]["rotation"][1] = {0, 1};
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.rotation[1]");
  }
  {
    json j = view;
    j["pose"]["rotation"][0][2] = "0";
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.rotation[0][2]");
  }
  {
    json j = view;  // a reflection: orthogonal, det -1
    j["pose"]["rotation"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, -1}};
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.rotation");
  }
  {
    json j = view;  // not orthogonal
    j["pose"]["rotation"] = {{1, 0.1, 0}, {0, 1, 0}, {0, 0, 1}};
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.rotation");
  }
  {
    json j = view;
    j["pose"]["translation"] = {0, 0};
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.translation");
  }
  {
    json j = view;
    j["pose"]["translation"][2] = nullptr;
    EXPECT_EQ(refused_field(viewer, j.dump()), "pose.translation[2]");
  }
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"scale", 0}}}})), "pose.scale");
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"scale", -2}}}})), "pose.scale");
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"scale", "2"}}}})), "pose.scale");
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"scale", 2e6}}}})), "pose.scale");
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"spin", 2}}}})), "pose.spin");
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"translation", nullptr}}}})), "pose.translation");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"focal", 0}}}})), "camera.focal");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"focal", -100}}}})), "camera.focal");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"cx", "mid"}}}})), "camera.cx");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"cy", nullptr}}}})), "camera.cy");  // missing
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"width", 0}}}})), "camera.width");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"width", 8193}}}})), "camera.width");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"height", 240.5}}}})), "camera.height");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"near", 0}}}})), "camera.near");
  EXPECT_EQ(refused_field(viewer, with(view, {{"camera", {{"fov", 40}}}})), "camera.fov");
  // Non-finite numbers cannot be written in JSON; one too large for a double is not JSON.
  EXPECT_EQ(refused_field(viewer, R"({"strategy": "view", "pose": {"rotation": [[1,0,0],[0,1,0],[0,0,1]],
      "translation": [0, 0, -1e999]}, "camera": {"focal": 300, "cx": 160, "cy": 120, "width": 320, "height": 240}})"),
            "body");
  {
    std::string message;
    try {
      (void)viewer.adapt(with(view, {{"camera", {{"width", 0}}}}));
    } catch (const RequestError& e) {
      message = e.what();
    }
    EXPECT_NE(message.find("camera.width"), std::string::npos) << message;
    EXPECT_NE(message.find("outside [1, 8192]"), std::string::npos) << message;
  }
  EXPECT_EQ(viewer.n_states(), 0u) << "a refused request builds no state";
  // fit.json's informational members are accepted (and ignored), so a fit's pose and camera
  // can be posted as they are; a camera is accepted (and unused) by the other strategies.
  EXPECT_EQ(refused_field(viewer, with(view, {{"pose", {{"yaw", 3}, {"pitch", 1}, {"roll", 0}, {"scale", 1},
                                                         {"scale_std", nullptr}, {"rotation_std", {1, 1, 1}}}},
                                              {"camera", {{"focal_std", nullptr}, {"estimated", true},
                                                          {"vertical_fov_degrees", 40}, {"near", 0.01}}}})),
            "");
  EXPECT_EQ(refused_field(viewer, with(view, {{"strategy", "contour"}})), "");
}

/// Faces of the decoded mesh whose centroid's (u,v) is within r of uv.
std::size_t faces_near(const Decoded& d, double u, double v, double r) {
  std::size_t n = 0;
  for (std::size_t f = 0; f < d.stats["faces"].get<std::size_t>(); ++f) {
    double cu = 0, cv = 0;
    for (std::size_t c = 0; c < 3; ++c) {
      cu += d.uv[2 * d.indices[3 * f + c]] / 3.0;
      cv += d.uv[2 * d.indices[3 * f + c] + 1] / 3.0;
    }
    n += std::hypot(cu - u, cv - v) < r ? 1u : 0u;
  }
  return n;
}

TEST(ServeView, APoseScaleIsFoldedIntoTheTranslationAsReadCameraDoes) {
  // fit.json's X = s R p + t: the camera of (R, t, s) is the camera of (R, t / s, 1), the
  // reading vision::read_camera gives `adm refine --camera` (CameraIo tests).
  const adm::Vec3 bump(0.35, 0.6, 0.1);
  json plain = camera_at(bump + adm::Vec3(0, -0.3, 0.6), bump);
  plain["strategy"] = "view";
  plain["thresholds"] = {{"pixels", 0.5}};
  json scaled = plain;
  scaled["pose"]["scale"] = 2.0;
  for (auto& x : scaled["pose"]["translation"]) x = 2.0 * x.get<double>();  // t / 2 is the plain one
  Viewer a(bumps()), b(bumps()), c(bumps());
  const Decoded p = decode(a.adapt(plain.dump()));
  const Decoded q = decode(b.adapt(scaled.dump()));
  EXPECT_EQ(q.nf, p.nf);
  EXPECT_EQ(q.indices, p.indices);
  EXPECT_EQ(q.positions, p.positions);
  // Without the scale the doubled translation is another camera, twice as far: coarser.
  json unscaled = scaled;
  unscaled["pose"].erase("scale");
  EXPECT_LT(decode(c.adapt(unscaled.dump())).nf, p.nf);
}

TEST(ServeView, AMovingCameraReadaptsOneStateIncrementally) {
  Viewer viewer(bumps());
  // The bump at (u,v) = (0.35, 0.6), seen from afar, then from close by.
  const adm::Vec3 bump(0.35, 0.6, 0.1);
  json far = camera_at(bump + adm::Vec3(0, -1.5, 3), bump);
  far["strategy"] = "view";
  far["thresholds"] = {{"pixels", 0.5}};
  json near = camera_at(bump + adm::Vec3(0, -0.15, 0.3), bump);
  near["strategy"] = "view";
  near["thresholds"] = {{"pixels", 0.5}};
  const Decoded a = decode(viewer.adapt(far.dump()));
  EXPECT_EQ(a.stats["incremental"], false);
  EXPECT_EQ(a.stats["view"]["moved"], false);
  const Decoded b = decode(viewer.adapt(near.dump()));
  EXPECT_EQ(b.stats["incremental"], true) << "the camera is not part of the setting";
  EXPECT_EQ(b.stats["view"]["moved"], true);
  EXPECT_GT(b.stats["view"]["splits"].get<std::size_t>(), 0u);
  EXPECT_EQ(viewer.n_states(), 1u);
  const std::size_t near_a = faces_near(a, 0.35, 0.6, 0.1), near_b = faces_near(b, 0.35, 0.6, 0.1);
  EXPECT_GT(near_b, 2 * near_a) << "zoomed in on the bump: " << near_a << " -> " << near_b << " faces near it";
  // The same camera again: nothing moves.
  const Decoded c = decode(viewer.adapt(near.dump()));
  EXPECT_EQ(c.stats["view"]["moved"], false);
  EXPECT_EQ(c.stats["splits"], 0);
  EXPECT_EQ(c.stats["welds"], 0);
  EXPECT_EQ(c.positions, b.positions);
  // Back out: the detail near the bump goes (welds).
  const Decoded d = decode(viewer.adapt(far.dump()));
  EXPECT_GT(d.stats["view"]["welds"].get<std::size_t>(), 0u);
  EXPECT_LT(faces_near(d, 0.35, 0.6, 0.1), near_b);
  // Looking away from the surface: everything outside the view goes back to the base.
  json away = camera_at(bump + adm::Vec3(0, 0, 3), bump + adm::Vec3(0, 0, 6));
  away["strategy"] = "view";
  away["thresholds"] = {{"pixels", 0.5}};
  const Decoded e = decode(viewer.adapt(away.dump()));
  EXPECT_EQ(e.stats["faces"], e.stats["base_faces"]);
  // A parameter and the camera at once: both in one request, on the same state.
  json moved = near;
  moved["params"] = {{"bump", 0.9}};
  const Decoded f = decode(viewer.adapt(moved.dump()));
  EXPECT_EQ(f.stats["incremental"], true);
  EXPECT_EQ(f.stats["parameters"]["bump"], 0.9);
  EXPECT_GT(faces_near(f, 0.35, 0.6, 0.1), faces_near(e, 0.35, 0.6, 0.1));
  EXPECT_EQ(viewer.n_states(), 1u);
  // contour+view refines at least where the contour does, and more where the camera looks.
  json both = near;
  both["strategy"] = "contour+view";
  both["thresholds"] = {{"pixels", 0.5}, {"avg_error", 1e-3}};
  const Decoded g = decode(viewer.adapt(both.dump()));
  const Decoded h = decode(viewer.adapt(R"({"strategy": "contour", "thresholds": {"avg_error": 1e-3}})"));
  EXPECT_GE(g.nf, h.nf);
  EXPECT_GT(faces_near(g, 0.35, 0.6, 0.1), faces_near(h, 0.35, 0.6, 0.1));
}

TEST(ServeView, ClientsWithDifferentCamerasShareOneStateOneRequestAtATime) {
  Viewer viewer(bumps());
  const adm::Vec3 bump(0.35, 0.6, 0.1);
  std::vector<std::string> bodies;
  for (int k = 0; k < 4; ++k) {
    json j = camera_at(bump + adm::Vec3(0.1 * k, -0.3 - 0.3 * k, 0.5 + 0.6 * k), bump);
    j["strategy"] = "view";
    j["budget"] = k % 2 == 0 ? 0 : 1500;
    bodies.push_back(j.dump());
  }
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 6; ++i) {
        const std::size_t k = static_cast<std::size_t>((t + i) % 4);
        const Decoded d = decode(viewer.adapt(bodies[k]));
        const double faces = d.stats["faces"].get<double>();
        if (d.nf == 0 || (k % 2 == 1 && std::abs(faces - 1500) > 2)) ++failures;
      }
    });
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(viewer.n_states(), 1u) << "the cameras and budgets share the one setting";
}

TEST(ServeBudget, TheBudgetIsCheckedAndHeld) {
  adm::serve::ViewerLimits limits;
  limits.max_faces = 20000;
  Viewer viewer(bumps(), limits);
  EXPECT_EQ(refused_field(viewer, R"({"budget": 1.5})"), "budget");
  EXPECT_EQ(refused_field(viewer, R"({"budget": -2})"), "budget");
  EXPECT_EQ(refused_field(viewer, R"({"budget": "many"})"), "budget");
  EXPECT_EQ(refused_field(viewer, R"({"budget": 20001})"), "budget");
  EXPECT_EQ(refused_field(viewer, R"({"budget": 2000, "max_faces": 1000})"), "budget");
  EXPECT_EQ(refused_field(viewer, R"({"budget": 10})"), "budget") << "below the base's 32 faces";
  const auto faces = [](const Decoded& d) { return d.stats["faces"].get<double>(); };
  for (const int n : {500, 3000, 1200}) {
    const Decoded d = decode(viewer.adapt(detail_budget(n)));
    EXPECT_NEAR(faces(d), n, 2) << "budget " << n;
    EXPECT_EQ(d.stats["budget"], n);
  }
  EXPECT_EQ(viewer.n_states(), 1u) << "the budget is not part of the setting";
  // Off again: the thresholds decide.
  const Decoded off = decode(viewer.adapt(R"({"budget": 0})"));
  EXPECT_EQ(off.stats["budget"], 0);
  EXPECT_EQ(off.stats["incremental"], true);
  // A budget with the view strategy, the camera moving: held at every step.
  const adm::Vec3 bump(0.35, 0.6, 0.1);
  for (int step = 0; step < 4; ++step) {
    json j = camera_at(bump + adm::Vec3(0.2 * step, -1.0 + 0.2 * step, 2.0 - 0.4 * step), bump);
    j["strategy"] = "view";
    j["budget"] = 2000;
    const Decoded d = decode(viewer.adapt(j.dump()));
    EXPECT_NEAR(faces(d), 2000, 2) << "step " << step;
  }
  // The uniform strategy with a budget: the budget rules.
  EXPECT_NEAR(faces(decode(viewer.adapt(R"({"strategy": "uniform", "budget": 700})"))), 700, 2);
}

TEST(Serve, StaticPathsStayInsideTheRoot) {
  const fs::path base = fs::temp_directory_path() / ("adm-serve-" + std::to_string(::getpid()));
  const fs::path root = base / "web";
  fs::create_directories(root / "sub");
  std::ofstream(root / "index.html") << "index";
  std::ofstream(root / "sub" / "a.js") << "a";
  std::ofstream(root / ".env") << "dot";
  std::ofstream(base / "secret.txt") << "secret";
  fs::create_symlink(base / "secret.txt", root / "leak.txt");
  fs::create_directory_symlink(base, root / "up");
  fs::create_symlink(root / "sub" / "a.js", root / "alias.js");
  const fs::path real = fs::canonical(root);
  using adm::serve::resolve_static;
  EXPECT_EQ(resolve_static(root, "/"), real / "index.html");
  EXPECT_EQ(resolve_static(root, "/index.html"), real / "index.html");
  EXPECT_EQ(resolve_static(root, "/sub/a.js"), real / "sub" / "a.js");
  EXPECT_EQ(resolve_static(root, "/alias.js"), real / "sub" / "a.js");  // a symlink that stays inside
  for (const char* p : {"/../secret.txt", "/sub/../../secret.txt", "/..", "/sub/..", "/./index.html", "//index.html",
                        "/sub//a.js", "/leak.txt", "/up/secret.txt", "/.env", "/sub",
                        "/sub/", "/missing", "index.html", "", "/sub\\..\\..\\secret.txt"})
    EXPECT_EQ(resolve_static(root, p), std::nullopt) << p;
  EXPECT_EQ(resolve_static(root, std::string_view("/index.html\0.png", 16)), std::nullopt);
  EXPECT_EQ(resolve_static(root, (base / "secret.txt").string()), std::nullopt);  // taken relative to the root
  fs::remove_all(base);
}

// ---- the API: Host, Origin, Content-Type (docs/viewer.md, "Security") -------------------------

using adm::serve::Api;
using adm::serve::ApiRequest;
using adm::serve::ApiResponse;

/// A web root of its own for the API tests.
struct WebRoot {
  fs::path dir = fs::temp_directory_path() / ("adm-serve-api-" + std::to_string(::getpid()));
  WebRoot() {
    fs::create_directories(dir);
    std::ofstream(dir / "index.html") << "<title>root</title>";
  }
  ~WebRoot() { fs::remove_all(dir); }
};

adm::serve::ServeOptions api_options(const WebRoot& root, const std::string& host = "127.0.0.1") {
  adm::serve::ServeOptions o;
  o.host = host;
  o.port = 8080;
  o.web_root = root.dir;
  return o;
}

ApiRequest get(const std::string& path, const std::string& host, const std::string& origin = "") {
  ApiRequest r;
  r.method = "GET";
  r.path = path;
  r.host = host;
  r.origin = origin;
  return r;
}

ApiRequest post_adapt(const std::string& host, const std::string& content_type, const std::string& origin = "") {
  ApiRequest r;
  r.method = "POST";
  r.path = "/api/adapt";
  r.host = host;
  r.origin = origin;
  r.content_type = content_type;
  r.body = R"({"strategy": "uniform", "thresholds": {"depth": 1}})";
  return r;
}

std::string field_of(const ApiResponse& r) {
  const json j = json::parse(r.body, nullptr, false);
  return j.is_object() && j.contains("field") ? j["field"].get<std::string>() : "";
}

bool has_header(const ApiResponse& r, const std::string& name) {
  return std::any_of(r.headers.begin(), r.headers.end(), [&](const auto& h) { return h.first == name; });
}

TEST(ServeApi, AForgedHostIsRefusedAgainstDnsRebinding) {
  WebRoot root;
  Viewer viewer(bumps());
  Api api(viewer, api_options(root));
  for (const char* host : {"127.0.0.1:8080", "localhost:8080", "LocalHost:8080"})
    EXPECT_EQ(api.handle(get("/api/model", host)).status, 200) << host;
  // A rebinding page's requests name its own host; a wrong port or no Host is refused too.
  for (const char* host : {"evil.example:8080", "evil.example", "127.0.0.1:9999", "127.0.0.1", "", "127.0.0.1:80x",
                           "[::1]:8080", "localhost:8080.evil.example", "127.0.0.1:8080:1"}) {
    const ApiResponse r = api.handle(get("/api/model", host));
    EXPECT_EQ(r.status, 403) << host;
    EXPECT_EQ(field_of(r), "host") << host;
  }
  EXPECT_EQ(api.handle(get("/", "evil.example:8080")).status, 403);  // static files too
  EXPECT_EQ(api.handle(post_adapt("evil.example:8080", "application/json")).status, 403);
  // The port actually bound counts once set.
  api.set_port(41234);
  EXPECT_EQ(api.handle(get("/api/model", "127.0.0.1:41234")).status, 200);
  EXPECT_EQ(api.handle(get("/api/model", "127.0.0.1:8080")).status, 403);
}

TEST(ServeApi, NamesAndAddressesAllowedBesidesTheBoundOne) {
  WebRoot root;
  Viewer viewer(bumps());
  adm::serve::ServeOptions o = api_options(root, "0.0.0.0");
  o.allowed_hosts = {"Viewer.LAN"};
  Api api(viewer, o);
  // Bound to every interface: any address of the machine, localhost, and the names allowed.
  for (const char* host : {"192.168.1.7:8080", "[fe80::1]:8080", "localhost:8080", "viewer.lan:8080"})
    EXPECT_EQ(api.handle(get("/api/model", host)).status, 200) << host;
  for (const char* host : {"evil.example:8080", "viewer.lan:8081", "lan:8080"})
    EXPECT_EQ(api.handle(get("/api/model", host)).status, 403) << host;
}

TEST(ServeApi, NoCorsHeadersUnlessTheOriginIsAllowed) {
  WebRoot root;
  Viewer viewer(bumps());
  {
    Api api(viewer, api_options(root));
    const ApiResponse r = api.handle(get("/api/model", "127.0.0.1:8080", "http://evil.example"));
    EXPECT_EQ(r.status, 200);  // a GET is answered (the browser keeps it from the page) ...
    EXPECT_FALSE(has_header(r, "Access-Control-Allow-Origin"));  // ... without CORS headers
    // A cross-origin POST or preflight is refused; the page's own origin may post.
    const ApiResponse p = api.handle(post_adapt("127.0.0.1:8080", "application/json", "http://evil.example"));
    EXPECT_EQ(p.status, 403);
    EXPECT_EQ(field_of(p), "origin");
    ApiRequest preflight = get("/api/adapt", "127.0.0.1:8080", "http://evil.example");
    preflight.method = "OPTIONS";
    EXPECT_EQ(api.handle(preflight).status, 403);
    EXPECT_EQ(api.handle(post_adapt("127.0.0.1:8080", "application/json", "http://127.0.0.1:8080")).status, 200);
  }
  adm::serve::ServeOptions o = api_options(root);
  o.allow_origin = "http://localhost:3000";
  Api api(viewer, o);
  const ApiResponse r = api.handle(get("/api/model", "127.0.0.1:8080", "http://localhost:3000"));
  ASSERT_TRUE(has_header(r, "Access-Control-Allow-Origin"));
  EXPECT_FALSE(has_header(api.handle(get("/api/model", "127.0.0.1:8080", "http://evil.example")),
                          "Access-Control-Allow-Origin"));
  ApiRequest preflight = get("/api/adapt", "127.0.0.1:8080", "http://localhost:3000");
  preflight.method = "OPTIONS";
  const ApiResponse pre = api.handle(preflight);
  EXPECT_EQ(pre.status, 204);
  EXPECT_TRUE(has_header(pre, "Access-Control-Allow-Methods"));
  EXPECT_TRUE(has_header(pre, "Access-Control-Allow-Headers"));
  const ApiResponse p = api.handle(post_adapt("127.0.0.1:8080", "application/json", "http://localhost:3000"));
  EXPECT_EQ(p.status, 200);
  EXPECT_TRUE(has_header(p, "Access-Control-Allow-Origin"));
}

TEST(ServeApi, PostsNeedAJsonContentTypeSoAFormCannotPost) {
  WebRoot root;
  Viewer viewer(bumps());
  Api api(viewer, api_options(root));
  // What an HTML form or a "simple" cross-site request can send: refused before the body is read.
  for (const char* type : {"text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", "",
                           "application/jsonp", "application/json-patch+json"}) {
    const ApiResponse r = api.handle(post_adapt("127.0.0.1:8080", type));
    EXPECT_EQ(r.status, 415) << type;
    EXPECT_EQ(field_of(r), "content-type") << type;
  }
  for (const char* type : {"application/json", "application/json; charset=utf-8", "Application/JSON"})
    EXPECT_EQ(api.handle(post_adapt("127.0.0.1:8080", type)).status, 200) << type;
  ApiRequest fit = post_adapt("127.0.0.1:8080", "text/plain");
  fit.path = "/api/fit";
  EXPECT_EQ(api.handle(fit).status, 415);
}

TEST(ServeApi, EveryRouteAnswersAndNothingThrows) {
  WebRoot root;
  Viewer viewer(bumps());
  Api api(viewer, api_options(root));
  EXPECT_EQ(api.handle(get("/", "127.0.0.1:8080")).status, 200);
  EXPECT_EQ(api.handle(get("/api/adapt", "127.0.0.1:8080")).status, 405);
  EXPECT_EQ(api.handle(get("/api/nothing", "127.0.0.1:8080")).status, 404);
  EXPECT_EQ(api.handle(get("/api/texture/bumps", "127.0.0.1:8080")).status, 404);
  ApiRequest del = get("/api/adapt", "127.0.0.1:8080");
  del.method = "DELETE";
  EXPECT_EQ(api.handle(del).status, 405);
  // Messages quoting bytes that are not UTF-8 (found by fuzz_serve) are still JSON.
  for (const ApiResponse& r : {api.handle(get("/api/photos/\xff\xfe", "127.0.0.1:8080")),
                               api.handle(get("/api/model", "\xa6\xf0:8080"))}) {
    EXPECT_TRUE(r.status == 404 || r.status == 403) << r.status;
    EXPECT_TRUE(json::parse(r.body, nullptr, false).is_object()) << r.body;
  }
  ApiRequest bad = post_adapt("127.0.0.1:8080", "application/json");
  bad.body = "{\"params\": " + std::string(100'000, '[') + std::string(100'000, ']') + "}";
  const ApiResponse deep = api.handle(bad);
  EXPECT_EQ(deep.status, 400);
  EXPECT_NE(deep.body.find("nested deeper"), std::string::npos) << deep.body;
}

// ---- POST /api/fit -----------------------------------------------------------------------------

/// The face's variants with their landmarks (over a small square base: fit() never adapts),
/// then bumps, which is not a face. Built once for the suite.
struct FaceViewer {
  adm::face::FaceData data = adm::face::load_face_data(fs::path(ADM_DATA_DIR) / "face");
  adm::face::FaceModels models = adm::face::build_face_models(data);
  std::unique_ptr<Viewer> viewer;
  std::shared_ptr<const adm::vision::LandmarkModel> canonical, pca;

  FaceViewer() {
    std::vector<Variant> variants;
    for (const adm::face::FaceVariant& f : models.variants) {
      Variant v;
      v.name = f.name;
      v.model = f.model;
      v.base = square(2);
      auto fit = std::make_shared<adm::serve::FitTarget>();
      fit->landmarks = std::make_shared<const adm::vision::LandmarkModel>(f.model, data);
      fit->triangles = data.open_triangles;
      if (f.name == "canonical") canonical = fit->landmarks;
      if (f.name == "pca") pca = fit->landmarks;
      v.fit = std::move(fit);
      variants.push_back(std::move(v));
    }
    for (Variant& v : bumps()) variants.push_back(std::move(v));
    viewer = std::make_unique<Viewer>(std::move(variants));
  }
  static FaceViewer& get() {
    static FaceViewer f;
    return f;
  }
};

TEST(ServeFace, TheFaceIsSentWithItsEyesClosedAndItsMouthLinedWithADarkCavity) {
  // Hopper over the face's base, as adm serve has it, and the same without the openings.
  const FaceViewer& fv = FaceViewer::get();
  Variant shown;
  shown.name = "hopper";
  shown.model = fv.models.variant("hopper").model;
  shown.base = adm::face::face_base_mesh(fv.data).rbmt;
  shown.openings = std::make_shared<const adm::face::FaceOpenings>(adm::face::face_openings(fv.data));
  Variant bare = shown;
  bare.name = "bare";
  bare.openings = nullptr;
  std::vector<Variant> variants;
  variants.push_back(std::move(shown));
  variants.push_back(std::move(bare));
  Viewer viewer(std::move(variants));
  const std::string request = R"("strategy": "uniform", "thresholds": {"depth": 1}, "params": {"jaw_open": 0.8}})";
  const Decoded a = decode(viewer.adapt(R"({"variant": "hopper", )" + request));
  const Decoded b = decode(viewer.adapt(R"({"variant": "bare", )" + request));
  // The same mesh first (stats count it), then the eyes' triangles over its vertices and the
  // cavity's own vertices and triangles.
  ASSERT_EQ(a.stats["vertices"], b.nv);
  ASSERT_EQ(a.stats["faces"], b.nf);
  EXPECT_EQ(a.stats["surface_vertices"], a.nv);
  EXPECT_EQ(a.stats["surface_faces"], a.nf);
  const std::size_t eyes = a.stats["eye_triangles"], cavity = a.stats["cavity_triangles"];
  EXPECT_GT(eyes, 10u);
  EXPECT_GT(cavity, 10u);
  EXPECT_EQ(std::size_t{a.nf}, b.nf + eyes + cavity);
  EXPECT_GT(a.nv, b.nv);
  EXPECT_TRUE(std::equal(b.positions.begin(), b.positions.end(), a.positions.begin()));
  EXPECT_TRUE(std::equal(b.uv.begin(), b.uv.end(), a.uv.begin()));
  EXPECT_TRUE(std::equal(b.indices.begin(), b.indices.end(), a.indices.begin()));
  for (std::size_t f = b.nf; f < b.nf + eyes; ++f)
    for (int c = 0; c < 3; ++c) EXPECT_LT(a.indices[3 * f + std::size_t(c)], b.nv) << "eye triangle " << f;
  for (std::size_t k = 0; k < 3 * std::size_t{a.nv}; ++k) {
    if (k < 3 * std::size_t{b.nv}) {
      ASSERT_EQ(a.colours[k], 1.0f) << k;
    } else {
      ASSERT_LT(a.colours[k], 0.75f) << k;  // the cavity: dark
    }
  }
  for (std::size_t k = 0; k < a.nv; ++k)
    EXPECT_NEAR(std::hypot(a.normals[3 * k], a.normals[3 * k + 1], a.normals[3 * k + 2]), 1.0f, 1e-5f);
}

/// A synthetic case on the canonical face: known pose and expression, no noise.
adm::vision::SyntheticCase synthetic_case(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  adm::vision::SyntheticOptions o;
  o.max_yaw = 20;
  o.max_pitch = 10;
  o.max_roll = 10;
  o.expression_max = 0.6;
  return adm::vision::synthesize(*FaceViewer::get().canonical, o, rng);
}

// ---- POST /api/track ---------------------------------------------------------------------------

std::string track_body(const std::string& session, double time, const std::string& landmarks,
                       const std::string& more = "") {
  return R"({"session": ")" + session + R"(", "time": )" + std::to_string(time) + R"(, "landmarks": )" + landmarks +
         more + "}";
}

/// The face's variants over the face's own base (tracking adapts the mesh, which the square
/// base of FaceViewer cannot carry), with these limits.
std::unique_ptr<Viewer> face_track_viewer(const adm::serve::ViewerLimits& limits = {}) {
  FaceViewer& fv = FaceViewer::get();
  static const adm::Mesh base = adm::face::face_base_mesh(fv.data).rbmt;
  std::vector<Variant> variants;
  for (const Variant& v : fv.viewer->variants()) {
    if (!v.fit) continue;
    variants.push_back(v);
    variants.back().base = base;
  }
  return std::make_unique<Viewer>(std::move(variants), limits);
}

/// The status and field of a refused frame (0 and "" if it was served).
std::pair<int, std::string> refused_track(Viewer& viewer, const std::string& body) {
  try {
    (void)viewer.track(body);
  } catch (const RequestError& e) {
    return {e.status(), e.field()};
  }
  return {0, ""};
}

TEST(ServeTrack, TracksAStillFaceToItsTruthAndRetargetsTheExpressionToTheVariantShown) {
  FaceViewer& fv = FaceViewer::get();
  ASSERT_NE(fv.pca, nullptr);
  std::mt19937_64 rng(11);
  adm::vision::SyntheticOptions o;
  o.max_yaw = 15;
  o.expression_max = 0.6;
  const auto truth = adm::vision::synthesize(*fv.pca, o, rng);
  const std::string landmarks = adm::vision::format_landmarks(truth.landmarks);
  const std::unique_ptr<Viewer> viewer = face_track_viewer();
  Decoded d;
  for (int i = 0; i < 12; ++i)
    d = decode(viewer->track(track_body("still", i / 30.0, landmarks,
                                           R"(, "variant": "hopper", "strategy": "uniform", "thresholds": {"depth": 1})")));
  const json& t = d.stats["track"];
  EXPECT_EQ(t["tracking_variant"], "pca") << "the face with an identity tracks anyone";
  EXPECT_EQ(t["frames"], 12);
  EXPECT_EQ(t["frames_tracked"], 12);
  EXPECT_EQ(d.stats["variant"], "hopper");
  const adm::Model& tracking = fv.pca->model();
  const adm::Model& hopper = *fv.models.variant("hopper").model;
  std::size_t shared = 0;
  for (std::size_t k = 0; k < tracking.parameters().size(); ++k) {
    const std::string& name = tracking.parameters()[k].name;
    // A noise-free, still face: the filtered estimate is the fit's, which is the truth.
    EXPECT_NEAR(t["parameters"][name].get<double>(), truth.q[k], 0.05) << name;
    const bool hopper_has = std::any_of(hopper.parameters().begin(), hopper.parameters().end(),
                                        [&](const adm::Parameter& p) { return p.name == name; });
    EXPECT_EQ(t["applied"].contains(name), hopper_has) << name;
    if (!hopper_has) continue;
    ++shared;
    EXPECT_EQ(t["applied"][name], d.stats["parameters"][name]) << name << ": the mesh is the tracked expression's";
  }
  EXPECT_GE(shared, 5u);
  EXPECT_FALSE(t["applied"].contains("pca_0"));
}

TEST(ServeTrack, KeepsAtMostMaxSessionsAndRefusesBadFramesNamingTheField) {
  adm::serve::ViewerLimits limits;
  limits.max_sessions = 2;
  const std::unique_ptr<Viewer> owned = face_track_viewer(limits);
  Viewer& viewer = *owned;
  const std::string landmarks = adm::vision::format_landmarks(synthetic_case(5).landmarks);
  const std::string small = R"(, "strategy": "uniform", "thresholds": {"depth": 1})";
  for (const char* s : {"a", "b", "c"}) (void)viewer.track(track_body(s, 1, landmarks, small));
  EXPECT_EQ(viewer.n_sessions(), 2u);
  // "a" was the least recently used: dropped, so an earlier time starts it anew.
  EXPECT_EQ(decode(viewer.track(track_body("a", 0.5, landmarks, small))).stats["track"]["frames"], 1);
  EXPECT_EQ(refused_track(viewer, track_body("a", 0.5, landmarks, small)), std::make_pair(400, std::string("time")));
  EXPECT_EQ(refused_track(viewer, track_body("a", 0.5, landmarks, small + R"(, "reset": true)")),
            std::make_pair(0, std::string()));
  EXPECT_EQ(refused_track(viewer, track_body("", 2, landmarks)), std::make_pair(400, std::string("session")));
  EXPECT_EQ(refused_track(viewer, track_body("a", std::nan(""), landmarks)).first, 400);  // "nan" is not JSON
  EXPECT_EQ(refused_track(viewer, track_body("a", 3, "{}")).second.rfind("landmarks", 0), 0u);
  EXPECT_EQ(refused_track(viewer, R"({"session": "a", "landmarks": null})"), std::make_pair(400, std::string("time")));
  EXPECT_EQ(refused_track(viewer, track_body("a", 4, "null", R"(, "max_faces": 0)")),
            std::make_pair(400, std::string("max_faces")));
  // No face in the frame: reported, the mesh still comes.
  const Decoded lost = decode(viewer.track(track_body("a", 5, "null", small)));
  EXPECT_EQ(lost.stats["track"]["tracked"], false);
  // The view strategy tracks too, with the page's camera (the face from 50 cm), and a budget.
  const std::string camera = camera_at({0, 0, 50}, {0, 0, 0}, 35, 320, 240).dump();
  const std::string view = R"(, "strategy": "view", "thresholds": {"pixels": 4}, "budget": 3000, )" +
                           camera.substr(1, camera.size() - 2);
  EXPECT_EQ(refused_track(viewer, track_body("a", 6, landmarks, R"(, "strategy": "view")")),
            std::make_pair(400, std::string("camera")));
  const Decoded seen = decode(viewer.track(track_body("a", 7, landmarks, view)));
  EXPECT_EQ(seen.stats["strategy"], "view");
  EXPECT_EQ(seen.stats["track"]["tracked"], true);
  EXPECT_NEAR(seen.stats["faces"].get<double>(), 3000, 2);
  // A server without a face cannot track.
  Viewer plain(bumps());
  EXPECT_EQ(refused_track(plain, track_body("a", 0, landmarks)), std::make_pair(409, std::string("variant")));
  EXPECT_EQ(refused_track(plain, track_body("a/b", 0, landmarks)), std::make_pair(400, std::string("session")));
}

using Query = std::multimap<std::string, std::string>;

/// The status and field of a refused fit (0 and "" if it was accepted).
std::pair<int, std::string> refused_fit(const std::string& body, const Query& query = {{"variant", "canonical"}}) {
  try {
    (void)FaceViewer::get().viewer->fit(body, query);
  } catch (const RequestError& e) {
    return {e.status(), e.field()};
  }
  return {0, ""};
}

TEST(ServeFit, FitsTheVariantAndAnswersWhatThePageDraws) {
  const auto truth = synthetic_case(7);
  const std::string body = adm::vision::format_landmarks(truth.landmarks);
  const json a = json::parse(FaceViewer::get().viewer->fit(body, {{"variant", "canonical"}}));
  EXPECT_EQ(a["format"], "adm-fit");
  EXPECT_EQ(a["variant"], "canonical");
  EXPECT_EQ(a["landmarks_used"], 468);
  EXPECT_LT(a["residuals"]["nme"].get<double>(), 1e-3);
  EXPECT_EQ(a["fitted"].size(), 468u);
  const auto& model = FaceViewer::get().canonical->model();
  ASSERT_EQ(a["parameters"].size(), model.parameters().size());
  for (std::size_t k = 0; k < model.parameters().size(); ++k) {
    const auto& p = model.parameters()[k];
    const double x = a["parameters"][p.name].get<double>();
    EXPECT_GE(x, p.min) << p.name;
    EXPECT_LE(x, p.max) << p.name;  // in range: the page's sliders take them as they are
    EXPECT_NEAR(x, truth.q[k], 0.05) << p.name;
  }
  ASSERT_EQ(a["triangles"].size(), FaceViewer::get().data.open_triangles.size());
  for (const json& t : a["triangles"])
    for (const json& i : t) ASSERT_LT(i.get<std::size_t>(), 468u);
  EXPECT_GE(a["server_seconds"].get<double>(), a["solver"]["seconds"].get<double>());
}

TEST(ServeFit, DefaultsToTheFirstVariantAndHoldsWhatIsNotFree) {
  const auto truth = synthetic_case(11);
  const std::string body = adm::vision::format_landmarks(truth.landmarks);
  EXPECT_EQ(json::parse(FaceViewer::get().viewer->fit(body))["variant"], "canonical");
  // The pose and camera only: the expression stays at the defaults, the pca face's identity too.
  const json a = json::parse(FaceViewer::get().viewer->fit(body, {{"variant", "pca"}, {"free", "pose,camera"}}));
  EXPECT_EQ(a["variant"], "pca");
  const auto& pca = *FaceViewer::get().models.variant("pca").model;
  for (std::size_t k = 0; k < pca.parameters().size(); ++k)
    EXPECT_EQ(a["parameters"][pca.parameters()[k].name].get<double>(), pca.defaults()[k]) << pca.parameters()[k].name;
  std::vector<std::string> free = a["free"];
  EXPECT_TRUE(std::find(free.begin(), free.end(), "jaw_open") == free.end());
}

TEST(ServeFit, RefusedFitsNameTheirField) {
  const auto truth = synthetic_case(3);
  json good = json::parse(adm::vision::format_landmarks(truth.landmarks));
  const auto with = [&](const std::function<void(json&)>& edit) {
    json j = good;
    edit(j);
    return j.dump();
  };
  using R = std::pair<int, std::string>;
  EXPECT_EQ(refused_fit("{"), (R{400, "body"}));
  EXPECT_EQ(refused_fit("[1]"), (R{400, "body"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j["points"].erase(j["points"].begin()); })), (R{400, "body.points"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j["points"][3][0] = "NaN"; })), (R{400, "body.points[3][0]"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j["points"][5] = json::array({1}); })), (R{400, "body.points[5]"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j["scheme"] = "dlib-68"; })), (R{400, "body.scheme"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j["version"] = 2; })), (R{400, "body.version"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j.erase("image"); })), (R{400, "body"}));
  EXPECT_EQ(refused_fit(with([](json& j) { j["image"]["width"] = 0; })), (R{400, "body.image"}));
  EXPECT_EQ(refused_fit(with([](json& j) {
              for (std::size_t i = 5; i < 468; ++i) j["points"][i] = nullptr;
            })),
            (R{400, "body.points"}));
  // The message carries the JSON path.
  try {
    (void)FaceViewer::get().viewer->fit(with([](json& j) { j["points"][3][1] = true; }), {{"variant", "canonical"}});
    ADD_FAILURE() << "accepted a boolean coordinate";
  } catch (const RequestError& e) {
    EXPECT_NE(std::string(e.what()).find("$.points[3][1]"), std::string::npos) << e.what();
  }
  const std::string body = good.dump();
  EXPECT_EQ(refused_fit(body, {{"variant", "nobody"}}), (R{400, "variant"}));
  EXPECT_EQ(refused_fit(body, {{"variant", "bumps"}}), (R{409, "variant"}));
  EXPECT_EQ(refused_fit(body, {{"free", "pose,colour"}}), (R{400, "free"}));
  EXPECT_EQ(refused_fit(body, {{"free", ""}}), (R{400, "free"}));
  EXPECT_EQ(refused_fit(body, {{"loss", "huber"}}), (R{400, "loss"}));
  EXPECT_EQ(refused_fit(body, {{"variant", "canonical"}, {"variant", "pca"}}), (R{400, "variant"}));
  // Holding the pose needs a pose to hold: the fitter refuses, named by the query.
  EXPECT_EQ(refused_fit(body, {{"free", "expression"}}), (R{400, "free"}));
}

TEST(ServeFit, DescribeSaysWhichVariantsCanBeFitted) {
  const json d = FaceViewer::get().viewer->describe();
  for (const json& v : d["variants"]) EXPECT_EQ(v["can_fit"], v["name"] != "bumps") << v["name"];
  EXPECT_TRUE(FaceViewer::get().viewer->can_fit());
  EXPECT_FALSE(Viewer(bumps()).can_fit());
  // Landmarks on another variant's model are refused.
  auto wrong = bumps();
  auto fit = std::make_shared<adm::serve::FitTarget>();
  fit->landmarks = FaceViewer::get().canonical;
  wrong[0].fit = fit;
  EXPECT_THROW(Viewer(std::move(wrong)), adm::InvalidInput);
}

TEST(ServeFit, ConcurrentFitsEachGetTheirOwnAnswer) {
  std::vector<std::string> bodies;
  for (std::uint64_t seed = 20; seed < 24; ++seed)
    bodies.push_back(adm::vision::format_landmarks(synthetic_case(seed).landmarks));
  std::vector<json> answers(bodies.size());
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < bodies.size(); ++i)
    threads.emplace_back([&, i] { answers[i] = json::parse(FaceViewer::get().viewer->fit(bodies[i])); });
  for (auto& t : threads) t.join();
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const json a = json::parse(FaceViewer::get().viewer->fit(bodies[i]));  // alone
    EXPECT_LT(answers[i]["residuals"]["nme"].get<double>(), 1e-3);
    EXPECT_NEAR(answers[i]["pose"]["yaw"].get<double>(), a["pose"]["yaw"].get<double>(), 1e-6);
  }
}

TEST(ServePhotos, ListsImagesOnly) {
  const fs::path dir = fs::temp_directory_path() / ("adm-photos-" + std::to_string(::getpid()));
  fs::create_directories(dir / "sub.png");
  for (const char* f : {"a.png", "B.JPG", "c.jpeg", "notes.txt", ".hidden.png", "space name.png"})
    std::ofstream(dir / f) << "x";
  const auto photos = adm::serve::list_photos(dir);
  std::vector<std::string> names;
  for (const auto& [name, path] : photos) names.push_back(name);
  EXPECT_EQ(names, (std::vector<std::string>{"B.JPG", "a.png", "c.jpeg"}));
  EXPECT_TRUE(adm::serve::list_photos(dir / "missing").empty());
  EXPECT_TRUE(adm::serve::list_photos("").empty());
  fs::remove_all(dir);
  const auto shipped = adm::serve::list_photos(fs::path(ADM_DATA_DIR) / "face" / "photos");
  EXPECT_TRUE(shipped.contains("grace_hopper.jpg") && shipped.contains("astronaut.png"));
}

}  // namespace
