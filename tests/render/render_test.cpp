#include <GL/osmesa.h>
#include <gtest/gtest.h>
#include <png.h>

#include <cmath>
#include <numbers>
#include <random>
#include <thread>

#include "adm/core/error.h"
#include "adm/render/image.h"
#include "adm/render/render.h"
#include "io/io_test_util.h"

#if defined(__SANITIZE_ADDRESS__)
// Mesa 22.3's OSMesa leaks 320 bytes once per process, even for a context created and
// destroyed at once; LeakSanitizer would fail every test that renders.
extern "C" const char* __lsan_default_suppressions() { return "leak:libOSMesa.so\n"; }
#endif

namespace adm::render {
namespace {

using Rgba = std::array<std::uint8_t, 4>;

// The square [-h, h]² in the plane z, uv = the unit square, cut along the diagonal from
// (-h, -h) to (h, h) (or the other diagonal).
TriangleMesh square(float h, float z = 0, bool other_diagonal = false) {
  TriangleMesh m;
  m.positions = {{-h, -h, z}, {h, -h, z}, {h, h, z}, {-h, h, z}};
  m.uv = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  if (other_diagonal)
    m.triangles = {{0, 1, 3}, {1, 2, 3}};
  else
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

TriangleMesh uv_sphere(float r, int n_lon, int n_lat) {
  TriangleMesh m;
  for (int i = 0; i <= n_lat; ++i)
    for (int j = 0; j <= n_lon; ++j) {
      const double theta = std::numbers::pi * i / n_lat, phi = 2 * std::numbers::pi * j / n_lon;
      m.positions.emplace_back(static_cast<float>(r * std::sin(theta) * std::cos(phi)),
                               static_cast<float>(r * std::cos(theta)),
                               static_cast<float>(r * std::sin(theta) * std::sin(phi)));
      m.uv.emplace_back(static_cast<float>(j) / static_cast<float>(n_lon),
                        1 - static_cast<float>(i) / static_cast<float>(n_lat));
    }
  const auto id = [&](int i, int j) { return static_cast<std::uint32_t>(i * (n_lon + 1) + j); };
  for (int i = 0; i < n_lat; ++i)
    for (int j = 0; j < n_lon; ++j) {
      if (i > 0) m.triangles.push_back({id(i, j), id(i, j + 1), id(i + 1, j)});
      if (i < n_lat - 1) m.triangles.push_back({id(i, j + 1), id(i + 1, j + 1), id(i + 1, j)});
    }
  return m;
}

// The box [0, a] x [0, b] x [0, c], outward counter-clockwise triangles.
TriangleMesh cuboid(float a, float b, float c) {
  TriangleMesh m;
  for (int k = 0; k < 8; ++k)
    m.positions.emplace_back(k & 1 ? a : 0.0f, k & 2 ? b : 0.0f, k & 4 ? c : 0.0f);
  const std::array<std::array<std::uint32_t, 4>, 6> quads = {
      {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}}};
  for (const auto& q : quads) {
    m.triangles.push_back({q[0], q[1], q[2]});
    m.triangles.push_back({q[0], q[2], q[3]});
  }
  return m;
}

// An n x n grid over [-1, 1]², two triangles a cell.
TriangleMesh grid(int n) {
  TriangleMesh m;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j)
      m.positions.emplace_back(-1 + 2 * static_cast<float>(j) / static_cast<float>(n),
                               -1 + 2 * static_cast<float>(i) / static_cast<float>(n), 0.0f);
  const auto id = [&](int i, int j) { return static_cast<std::uint32_t>(i * (n + 1) + j); };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      m.triangles.push_back({id(i, j), id(i, j + 1), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i + 1, j)});
    }
  return m;
}

Rgba to_bytes(const Color& c) {
  const auto b = [](float x) { return static_cast<std::uint8_t>(std::lround(x * 255)); };
  return {b(c.r), b(c.g), b(c.b), b(c.a)};
}

std::size_t count_not(const Image& image, const Rgba& background) {
  std::size_t n = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) n += image.pixel(x, y) != background;
  return n;
}

double luminance(const Rgba& p) { return 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]; }

// Bounding box (x0, y0, x1, y1), inclusive, of the pixels that are not `background`.
std::array<int, 4> content_box(const Image& image, const Rgba& background) {
  std::array<int, 4> box = {image.width, image.height, -1, -1};
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (image.pixel(x, y) != background) box = {std::min(box[0], x), std::min(box[1], y), std::max(box[2], x),
                                                  std::max(box[3], y)};
  return box;
}

RenderOptions black_background() {
  RenderOptions o;
  o.background = {0, 0, 0, 1};
  return o;
}

// ---- geometry of the framing and the coverage -------------------------------------------

TEST(Render, SquareFacingTheCameraCoversItsProjection) {
  // The square fills the height inside the margins; the image keeps square pixels, so in a
  // wide image it is centred horizontally.
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{100, 100}, {160, 100}}) {
    RenderOptions o = black_background();
    o.width = w;
    o.height = h;
    o.margin = 0.1f;
    const Image image = render(square(2), o);
    ASSERT_EQ(image.width, w);
    ASSERT_EQ(image.height, h);
    const double side = 0.8 * h, x0 = (w - side) / 2, y0 = 0.1 * h;
    const Rgba bg = to_bytes(o.background);
    const Rgba inside = image.pixel(w / 2, h / 2);
    EXPECT_NE(inside, bg);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double cx = x + 0.5, cy = y + 0.5;
        const double d = std::max(std::max(x0 - cx, cx - (x0 + side)), std::max(y0 - cy, cy - (y0 + side)));
        if (d < -1) {
          EXPECT_EQ(image.pixel(x, y), inside) << x << ", " << y;  // flat, facing the camera
        } else if (d > 1) {
          EXPECT_EQ(image.pixel(x, y), bg) << x << ", " << y;
        }
      }
    EXPECT_NEAR(static_cast<double>(count_not(image, bg)), side * side, 4 * side);
  }
}

// The pinhole camera (RenderOptions::camera) puts a model point where adm::vision::project
// does: x = cx + f X / (-Z), y = cy - f Y / (-Z) with X = R p + t, pixels from the top-left
// corner. A square tilted 50 degrees away (strong foreshortening) off the optical axis, the
// principal point off the image's centre: each projected corner is inside the drawn region a
// pixel and a half toward the quadrilateral's centre and outside it as far the other way, and
// the bounding box of the pixels it touches is the corners' within a pixel.
TEST(Render, PinholeCameraMatchesTheProjectionFormula) {
  RenderOptions o = black_background();
  o.width = 160;
  o.height = 120;
  o.supersample = 4;
  o.surface = {1, 1, 1, 1};
  o.ambient = 1;
  o.specular = 0;
  PinholeCamera c;
  c.focal = 140;
  c.cx = 72.3;
  c.cy = 52.8;
  c.rotation = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(-0.87, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  c.translation = {0.6, -0.4, -8};
  o.camera = c;
  const TriangleMesh quad = square(2);
  const Image image = render(quad, o);
  std::vector<Eigen::Vector2d> corners;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const Eigen::Vector3f& p : quad.positions) {
    const Eigen::Vector3d X = c.rotation * p.cast<double>() + c.translation;
    corners.emplace_back(c.cx + c.focal * X.x() / -X.z(), c.cy - c.focal * X.y() / -X.z());
    centre += corners.back() / 4;
  }
  // Perspective, not an orthographic view: the near edge (y = -2, tilted toward the camera)
  // is drawn longer than the far one.
  EXPECT_GT((corners[1] - corners[0]).norm(), 1.3 * (corners[2] - corners[3]).norm());
  const auto covered = [&](const Eigen::Vector2d& x) {
    const int i = static_cast<int>(std::floor(x.x())), j = static_cast<int>(std::floor(x.y()));
    EXPECT_TRUE(i >= 0 && i < image.width && j >= 0 && j < image.height) << x.transpose();
    return luminance(image.pixel(std::clamp(i, 0, image.width - 1), std::clamp(j, 0, image.height - 1))) > 127;
  };
  Eigen::AlignedBox2d drawn, projected;
  for (const Eigen::Vector2d& x : corners) {
    projected.extend(x);
    const Eigen::Vector2d in = (centre - x).normalized();
    EXPECT_TRUE(covered(x + 1.5 * in)) << "corner " << x.transpose();
    EXPECT_FALSE(covered(x - 1.5 * in)) << "corner " << x.transpose();
  }
  // Every pixel with any coverage (one sample of 16 is 16 / 255), by its edges.
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (luminance(image.pixel(x, y)) > 8) {
        drawn.extend(Eigen::Vector2d(x, y));
        drawn.extend(Eigen::Vector2d(x + 1, y + 1));
      }
  EXPECT_NEAR(drawn.min().x(), projected.min().x(), 1.0);
  EXPECT_NEAR(drawn.min().y(), projected.min().y(), 1.0);
  EXPECT_NEAR(drawn.max().x(), projected.max().x(), 1.0);
  EXPECT_NEAR(drawn.max().y(), projected.max().y(), 1.0);

  // To a fraction of a pixel: the coverage's area and centroid (white on black, unlit, box-
  // filtered: a pixel's value is its covered fraction) are the projected quadrilateral's.
  double area = 0, covered_sum = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero(), drawn_centroid = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < 4; ++k) {
    const Eigen::Vector2d &p = corners[k], &q = corners[(k + 1) % 4];
    const double cross = p.x() * q.y() - q.x() * p.y();
    area += cross / 2;
    centroid += (p + q) * cross / 6;
  }
  centroid /= area;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const double w = image.pixel(x, y)[1] / 255.0;
      covered_sum += w;
      drawn_centroid += w * Eigen::Vector2d(x + 0.5, y + 0.5);
    }
  drawn_centroid /= covered_sum;
  EXPECT_NEAR(covered_sum, std::abs(area), 0.01 * std::abs(area));
  EXPECT_LT((drawn_centroid - centroid).norm(), 0.1) << drawn_centroid.transpose() << " vs " << centroid.transpose();

  // Behind the camera nothing is drawn.
  PinholeCamera behind = c;
  behind.translation.z() = 8;
  o.camera = behind;
  EXPECT_EQ(count_not(render(quad, o), to_bytes(o.background)), 0u);
}

TEST(Render, SphereIsALitDisc) {
  const TriangleMesh sphere = uv_sphere(3, 96, 48);
  RenderOptions o = black_background();
  o.width = o.height = 200;
  o.margin = 0.1f;
  o.light_direction = {1, 0, 1};  // from the right
  const Rgba bg = to_bytes(o.background);
  const Image right_lit = render(sphere, o);
  const double radius = 0.8 * 200 / 2;
  EXPECT_NEAR(static_cast<double>(count_not(right_lit, bg)), std::numbers::pi * radius * radius,
              2 * std::numbers::pi * radius);

  o.light_direction = {-1, 0, 1};
  const Image left_lit = render(sphere, o);
  // Mean brightness of the disc's right half minus its left half.
  const auto right_minus_left = [&](const Image& image) {
    double sum[2] = {0, 0};
    int n[2] = {0, 0};
    for (int y = 0; y < 200; ++y)
      for (int x = 0; x < 200; ++x) {
        if (image.pixel(x, y) == bg || x == 100 || x == 99) continue;
        const int side = x >= 100 ? 1 : 0;
        sum[side] += luminance(image.pixel(x, y));
        ++n[side];
      }
    return sum[1] / n[1] - sum[0] / n[0];
  };
  EXPECT_GT(right_minus_left(right_lit), 40);
  EXPECT_LT(right_minus_left(left_lit), -40);
  // The point facing the light is brighter than the one facing away.
  EXPECT_GT(luminance(right_lit.pixel(100 + 50, 100)), luminance(right_lit.pixel(100 - 50, 100)) + 60);
}

TEST(Render, BothSidesOfATriangleAreDrawnAndLit) {
  RenderOptions o = black_background();
  o.width = o.height = 32;
  TriangleMesh back = square(1);
  for (auto& t : back.triangles) std::swap(t[1], t[2]);  // facing away from the camera
  back.normals.assign(4, Eigen::Vector3f(0, 0, -1));
  const Image front_image = render(square(1), o), back_image = render(back, o);
  EXPECT_EQ(front_image.rgba, back_image.rgba);  // the back is lit with the flipped normal
}

TEST(Render, UVStyleDrawsTheUnitSquareVUp) {
  RenderOptions o;
  o.style = Style::kUV;
  o.width = o.height = 100;
  o.margin = 0;
  o.surface = {0.6f, 0.8f, 1.0f, 1};  // exact in 8 bits: 153, 204, 255
  const Rgba bg = to_bytes(o.background);
  TriangleMesh lower_left;
  lower_left.positions.assign(3, Eigen::Vector3f::Zero());  // kUV ignores positions
  lower_left.uv = {{0, 0}, {1, 0}, {0, 1}};
  lower_left.triangles = {{0, 1, 2}};
  const Image image = render(lower_left, o);
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) {
      const double u = (x + 0.5) / 100, v = 1 - (y + 0.5) / 100;
      const double d = (u + v - 1) / std::sqrt(2.0) * 100;  // pixels beyond the hypotenuse
      if (d < -2) {
        EXPECT_NE(image.pixel(x, y), bg) << x << ", " << y;
      } else if (d > 2) {
        EXPECT_EQ(image.pixel(x, y), bg) << x << ", " << y;
      }
    }
  EXPECT_NEAR(static_cast<double>(count_not(image, bg)), 5000, 2 * 100 * std::sqrt(2.0));
  EXPECT_EQ(image.pixel(25, 75), to_bytes(o.surface));  // the fill, flat, away from edges

  // A triangle near v = 1 is at the top of the image.
  TriangleMesh top = lower_left;
  top.uv = {{0.2f, 0.8f}, {0.8f, 0.8f}, {0.5f, 1.0f}};
  const Image top_image = render(top, o);
  const auto box = content_box(top_image, bg);
  EXPECT_EQ(box[1], 0);
  EXPECT_LE(box[3], 21);
  EXPECT_NEAR(box[0], 20, 1);
  EXPECT_NEAR(box[2], 79, 1);
  EXPECT_NEAR(static_cast<double>(count_not(top_image, bg)), 0.5 * 60 * 20, 2 * (60 + 2 * 36));
}

TEST(Render, TexturedSquareShowsTheCheckerInItsQuadrants) {
  // Top row (v > 1/2): red, green; bottom row: blue, white.
  Image checker{2, 2, {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255}};
  RenderOptions o;
  o.style = Style::kTextured;
  o.texture = &checker;
  o.width = o.height = 100;
  o.margin = 0;
  const Image image = render(square(1), o);
  const auto dominant = [](const Rgba& p) {
    const int m = *std::max_element(p.begin(), p.begin() + 3), n = *std::min_element(p.begin(), p.begin() + 3);
    if (n > 0.8 * m) return 3;  // white (grey)
    return static_cast<int>(std::max_element(p.begin(), p.begin() + 3) - p.begin());
  };
  EXPECT_EQ(dominant(image.pixel(25, 25)), 0);  // top left: red
  EXPECT_EQ(dominant(image.pixel(75, 25)), 1);  // top right: green
  EXPECT_EQ(dominant(image.pixel(25, 75)), 2);  // bottom left: blue
  EXPECT_EQ(dominant(image.pixel(75, 75)), 3);  // bottom right: white
  EXPECT_GT(image.pixel(25, 25)[0], 150);

  o.style = Style::kTexturedWireframe;
  o.wire = {0, 0, 0, 1};
  o.line_width = 2;
  const Image wired = render(square(1), o);
  EXPECT_EQ(dominant(wired.pixel(75, 25)), 1);
  EXPECT_LT(luminance(wired.pixel(49, 50)), 60);  // its centre is on the diagonal
}

TEST(Render, WireframeDrawsTheVisibleEdgesOnly) {
  RenderOptions o;
  o.style = Style::kShadedWireframe;
  o.width = o.height = 100;
  o.margin = 0.1f;
  o.wire = {1, 0, 0, 1};
  o.surface = {0.6f, 0.6f, 0.6f, 1};
  o.line_width = 3;
  // Red over the grey surface (whose channels are equal), for the pixels a line crosses.
  const auto is_wire = [](const Rgba& p) { return p[0] > p[1] + 80; };
  // A square in front, and behind it a same-size square cut along the other diagonal.
  TriangleMesh mesh = square(1);
  const TriangleMesh behind = square(1, -1, true);
  for (const auto& p : behind.positions) mesh.positions.push_back(p);
  for (const auto& t : behind.triangles) mesh.triangles.push_back({t[0] + 4, t[1] + 4, t[2] + 4});
  mesh.uv.clear();
  const Image image = render(mesh, o);
  int on_front = 0, on_back = 0, n = 0;
  for (double t = 0.1; t <= 0.9; t += 0.01, ++n) {
    const int x = static_cast<int>(10 + 80 * t);
    on_front += is_wire(image.pixel(x, static_cast<int>(90 - 80 * t)));  // (-1,-1) to (1,1)
    if (std::abs(t - 0.5) > 0.05) on_back += is_wire(image.pixel(x, static_cast<int>(10 + 80 * t)));
  }
  EXPECT_GE(on_front, n * 9 / 10);
  EXPECT_EQ(on_back, 0);
  EXPECT_TRUE(is_wire(image.pixel(10, 50)));   // the left boundary edge
  EXPECT_FALSE(is_wire(image.pixel(70, 70)));  // inside a triangle
  EXPECT_FALSE(is_wire(image.pixel(30, 30)));
}

TEST(Render, VertexColorsTintTheSurfaceAndTheTexture) {
  // The square's left half white, its right half dark: the two triangles of square(1, 0, true)
  // are the lower-left and the upper-right halves of the other diagonal; colour by vertex x.
  TriangleMesh mesh = square(1);
  for (const auto& p : mesh.positions) mesh.colors.emplace_back(p.x() < 0 ? Eigen::Vector3f(1, 1, 1) : Eigen::Vector3f(0.1f, 0.1f, 0.1f));
  const Image white{1, 1, {255, 255, 255, 255}};
  for (const Style style : {Style::kShaded, Style::kTextured, Style::kUV}) {
    RenderOptions o;
    o.style = style;
    o.texture = &white;
    o.width = o.height = 100;
    o.margin = 0;
    o.surface = {0.8f, 0.8f, 0.8f, 1};
    const Image plain = render(square(1), o), tinted = render(mesh, o);
    // Toward the left edge the tint is near white, toward the right near 0.1: interpolated.
    EXPECT_NEAR(luminance(tinted.pixel(2, 50)), luminance(plain.pixel(2, 50)), 8) << int(style);
    EXPECT_LT(luminance(tinted.pixel(97, 50)), 0.2 * luminance(plain.pixel(97, 50))) << int(style);
    EXPECT_GT(luminance(tinted.pixel(25, 50)), luminance(tinted.pixel(75, 50))) << int(style);
  }
  TriangleMesh wrong = mesh;
  wrong.colors.pop_back();
  ADM_EXPECT_INVALID(render(wrong, RenderOptions{}), "3 colors for 4 positions");
  wrong = mesh;
  wrong.colors[1].z() = 1.5f;
  ADM_EXPECT_INVALID(render(wrong, RenderOptions{}), "color 1");
}

TEST(Render, WireTrianglesLimitsTheWireframeToTheFirstTriangles) {
  // Two squares side by side; the wireframe of the first one's triangles only.
  TriangleMesh mesh = square(1);
  TriangleMesh right = square(1);
  for (auto& p : right.positions) mesh.positions.push_back(p + Eigen::Vector3f(2, 0, 0));
  for (const auto& t : right.triangles) mesh.triangles.push_back({t[0] + 4, t[1] + 4, t[2] + 4});
  mesh.uv.clear();
  RenderOptions o;
  o.style = Style::kShadedWireframe;
  o.width = 200;
  o.height = 100;
  o.margin = 0;
  o.wire = {1, 0, 0, 1};
  o.surface = {0.6f, 0.6f, 0.6f, 1};
  o.line_width = 3;
  const auto is_wire = [](const Rgba& p) { return p[0] > p[1] + 80; };
  const auto diagonal_wire = [&](const Image& image, int x0) {  // along the square's diagonal
    int n = 0;
    for (int k = 20; k <= 80; k += 5) n += is_wire(image.pixel(x0 + k, 100 - k));
    return n;
  };
  const Image all = render(mesh, o);
  EXPECT_GE(diagonal_wire(all, 0), 12);
  EXPECT_GE(diagonal_wire(all, 100), 12);
  o.wire_triangles = 2;
  const Image first = render(mesh, o);
  EXPECT_GE(diagonal_wire(first, 0), 12);
  EXPECT_EQ(diagonal_wire(first, 100), 0);
  EXPECT_FALSE(is_wire(first.pixel(150, 50)));  // the second square is still drawn, unwired
  EXPECT_NE(first.pixel(150, 50), to_bytes(o.background));
}

TEST(Render, ThreeQuarterViewShowsTheSideAndStaysInside) {
  const TriangleMesh box = cuboid(2, 1, 0.5f);
  RenderOptions o = black_background();
  o.width = o.height = 200;
  o.margin = 0.1f;
  const Rgba bg = to_bytes(o.background);
  const Image front = render(box, o);
  o.view = kThreeQuarterView;
  const Image three_quarter = render(box, o);

  std::size_t differing = 0;
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) differing += front.pixel(x, y) != three_quarter.pixel(x, y);
  EXPECT_GT(differing, 2000u);

  // Width-limited in both: the content spans the 160 pixels between the margins and is as
  // high as the box's projected aspect allows: 1 / 2 from the front, 1 / (2 cos 35° + 0.5
  // sin 35°) at yaw 35°.
  const double yaw = 35 * std::numbers::pi / 180;
  const double side_aspect = 1 / (2 * std::cos(yaw) + 0.5 * std::sin(yaw));
  for (const auto& [image, aspect] :
       std::vector<std::pair<const Image*, double>>{{&front, 0.5}, {&three_quarter, side_aspect}}) {
    const auto b = content_box(*image, bg);
    EXPECT_NEAR(b[0], 20, 1);
    EXPECT_NEAR(b[2], 179, 1);
    EXPECT_NEAR(b[3] - b[1] + 1, 160 * aspect, 2);
    EXPECT_NEAR((b[1] + b[3] + 1) / 2.0, 100, 1);
  }
  // Seen from the top (pitch 90°) the box is 2 wide and 0.5 deep.
  o.view = {0, 90};
  const auto b = content_box(render(box, o), bg);
  EXPECT_NEAR(b[2] - b[0] + 1, 160, 2);
  EXPECT_NEAR(b[3] - b[1] + 1, 40, 2);
}

TEST(Render, FixedFramingSharesTheCamera) {
  RenderOptions o = black_background();
  o.width = o.height = 100;
  o.margin = 0;
  o.fit_box = Eigen::AlignedBox3f(Eigen::Vector3f(-2, -2, 0), Eigen::Vector3f(2, 2, 0));
  const Rgba bg = to_bytes(o.background);
  const auto big = content_box(render(square(2), o), bg);
  const Image small_image = render(square(1), o);
  const auto small = content_box(small_image, bg);
  EXPECT_EQ(big, (std::array<int, 4>{0, 0, 99, 99}));
  EXPECT_EQ(small, (std::array<int, 4>{25, 25, 74, 74}));
  EXPECT_EQ(count_not(small_image, bg), 2500u);
  // Without the box each square fills the image.
  o.fit_box.reset();
  EXPECT_EQ(content_box(render(square(1), o), bg), big);
}

TEST(Render, MillionTriangles) {
  const TriangleMesh mesh = grid(708);  // 1,002,528 triangles
  ASSERT_GT(mesh.triangles.size(), 1'000'000u);
  RenderOptions o = black_background();
  o.width = o.height = 128;
  o.margin = 0.125f;
  o.supersample = 1;
  EXPECT_EQ(count_not(render(mesh, o), to_bytes(o.background)), 96u * 96u);
}

TEST(Render, DenseWireframeCoversTheSquare) {
  RenderOptions o = black_background();
  o.width = o.height = 128;
  o.margin = 0.125f;
  o.supersample = 1;
  o.style = Style::kShadedWireframe;
  o.wire = {1, 0, 0, 1};
  // The boundary edges, on pixel boundaries, may spill one pixel out.
  const std::size_t n = count_not(render(grid(200), o), to_bytes(o.background));
  EXPECT_GE(n, 96u * 96u);
  EXPECT_LE(n, 98u * 98u);
}

TEST(Render, ConcurrentCallsAgreeWithSerialOnes) {
  const TriangleMesh sphere = uv_sphere(1, 48, 24);
  std::vector<RenderOptions> options(4);
  for (std::size_t k = 0; k < options.size(); ++k) {
    options[k].width = options[k].height = 64 + 16 * static_cast<int>(k);
    options[k].view = {10.0f * static_cast<float>(k), 5};
    options[k].style = k % 2 ? Style::kShadedWireframe : Style::kShaded;
  }
  std::vector<Image> serial, concurrent(options.size());
  for (const auto& o : options) serial.push_back(render(sphere, o));
  EXPECT_EQ(OSMesaGetCurrentContext(), nullptr);  // released before returning
  std::vector<std::thread> threads;
  for (std::size_t k = 0; k < options.size(); ++k)
    threads.emplace_back([&, k] {
      for (int repeat = 0; repeat < 3; ++repeat) concurrent[k] = render(sphere, options[k]);
    });
  for (auto& t : threads) t.join();
  for (std::size_t k = 0; k < options.size(); ++k) EXPECT_EQ(concurrent[k].rgba, serial[k].rgba) << k;
}

TEST(Render, EmptyMeshIsTheBackground) {
  RenderOptions o;
  o.width = 8;
  o.height = 4;
  o.background = {0.2f, 0.4f, 0.6f, 0.0f};
  const Image image = render(TriangleMesh{}, o);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) EXPECT_EQ(image.pixel(x, y), to_bytes(o.background));
}

TEST(Render, VertexNormalsAreAreaWeighted) {
  // Two triangles at vertex 0: a large one in z = 0 and a small one in x = 0.
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {0, 0, 1}, {0, -1, 0}};
  m.triangles = {{0, 1, 2}, {0, 3, 4}};
  const auto n = vertex_normals(m);
  // Areas 8 and 1/2, normals +z and +x: (0.5, 0, 8) normalised.
  EXPECT_TRUE(n[0].isApprox(Eigen::Vector3f(0.5f, 0, 8).normalized()));
  EXPECT_TRUE(n[1].isApprox(Eigen::Vector3f::UnitZ()));
  EXPECT_TRUE(n[3].isApprox(Eigen::Vector3f::UnitX()));
}

// ---- invalid input -----------------------------------------------------------------------

TEST(Render, InvalidInputNamesTheElement) {
  RenderOptions o;
  o.width = o.height = 16;
  TriangleMesh bad_index = square(1);
  bad_index.triangles[1][2] = 7;
  ADM_EXPECT_INVALID(render(bad_index, o), "triangle 1 corner 2 is vertex 7, but the mesh has 4 vertices");
  TriangleMesh nan = square(1);
  nan.positions[2].y() = std::numeric_limits<float>::quiet_NaN();
  ADM_EXPECT_INVALID(render(nan, o), "position 2");
  TriangleMesh inf_uv = square(1);
  inf_uv.uv[3].x() = std::numeric_limits<float>::infinity();
  ADM_EXPECT_INVALID(render(inf_uv, o), "uv 3");
  TriangleMesh short_normals = square(1);
  short_normals.normals.assign(3, Eigen::Vector3f::UnitZ());
  ADM_EXPECT_INVALID(render(short_normals, o), "3 normals for 4 positions");
  TriangleMesh no_uv = square(1);
  no_uv.uv.clear();
  EXPECT_NO_THROW(render(no_uv, o));  // kShaded needs no uv
  o.style = Style::kUV;
  ADM_EXPECT_INVALID(render(no_uv, o), "kUV needs uv");
  o.style = Style::kTextured;
  ADM_EXPECT_INVALID(render(square(1), o), "needs RenderOptions::texture");
  Image broken{2, 2, std::vector<std::uint8_t>(15)};
  o.texture = &broken;
  ADM_EXPECT_INVALID(render(square(1), o), "texture: rgba holds 15 bytes");
  const Image texture{1, 1, {255, 255, 255, 255}};
  o.texture = &texture;
  ADM_EXPECT_INVALID(render(no_uv, o), "kTextured* needs uv");
  o.style = Style::kShaded;

  const auto with = [&](auto change) {
    RenderOptions changed = o;
    change(changed);
    return changed;
  };
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.width = 0; })), "image size 0 x 16");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.height = 9000; })), "16 x 9000");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.supersample = 0; })), "supersample is 0");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.width = 8000; })), "lower RenderOptions::supersample");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.margin = 0.5f; })), "margin is 0.5");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.line_width = 0; })), "line_width is 0");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.wire.g = 2; })), "wire is (");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.light_direction.setZero(); })), "light_direction");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.view.yaw_degrees = NAN; })), "view angles");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.fit_box = Eigen::AlignedBox3f(); })), "fit_box");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) { p.camera = PinholeCamera{}; })), "focal length is 0");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) {
                       p.camera = PinholeCamera{.focal = 100, .rotation = 2 * Eigen::Matrix3d::Identity()};
                     })),
                     "not a rotation matrix");
  ADM_EXPECT_INVALID(render(square(1), with([](auto& p) {
                       p.camera = PinholeCamera{.focal = 100, .cx = NAN};
                     })),
                     "principal point");
}

// ---- PNG ---------------------------------------------------------------------------------

Image random_image(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  Image image{w, h, std::vector<std::uint8_t>(4 * static_cast<std::size_t>(w) * static_cast<std::size_t>(h))};
  for (auto& b : image.rgba) b = static_cast<std::uint8_t>(rng() & 0xff);
  return image;
}

TEST(Png, RoundTrip) {
  const test::TempDir dir;
  const Image image = random_image(37, 23, 1);
  write_png(dir / "a.png", image);
  const Image back = read_png(dir / "a.png");
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.rgba, image.rgba);
}

TEST(Png, ReadsGrayAndPaletteAsRgba) {
  const test::TempDir dir;
  png_image gray{};
  gray.version = PNG_IMAGE_VERSION;
  gray.width = 3;
  gray.height = 2;
  gray.format = PNG_FORMAT_GRAY;
  const std::array<std::uint8_t, 6> levels = {0, 50, 100, 150, 200, 250};
  ASSERT_TRUE(png_image_write_to_file(&gray, (dir / "gray.png").c_str(), 0, levels.data(), 0, nullptr));
  const Image g = read_png(dir / "gray.png");
  ASSERT_EQ(g.width, 3);
  ASSERT_EQ(g.height, 2);
  for (int k = 0; k < 6; ++k) {
    const std::uint8_t l = levels[static_cast<std::size_t>(k)];
    EXPECT_EQ(g.pixel(k % 3, k / 3), (Rgba{l, l, l, 255})) << k;
  }

  png_image palette{};
  palette.version = PNG_IMAGE_VERSION;
  palette.width = 2;
  palette.height = 2;
  palette.format = PNG_FORMAT_RGB_COLORMAP;
  palette.colormap_entries = 3;
  const std::array<std::uint8_t, 9> colormap = {10, 20, 30, 200, 100, 0, 5, 250, 128};
  const std::array<std::uint8_t, 4> indices = {0, 1, 2, 1};
  ASSERT_TRUE(png_image_write_to_file(&palette, (dir / "palette.png").c_str(), 0, indices.data(), 0, colormap.data()));
  const Image p = read_png(dir / "palette.png");
  for (int k = 0; k < 4; ++k) {
    const auto c = static_cast<std::size_t>(3 * indices[static_cast<std::size_t>(k)]);
    EXPECT_EQ(p.pixel(k % 2, k / 2), (Rgba{colormap[c], colormap[c + 1], colormap[c + 2], 255})) << k;
  }
}

TEST(Png, ErrorsNameTheFile) {
  const test::TempDir dir;
  const auto expect = [](auto error, const std::filesystem::path& file, const std::string& fragment) {
    try {
      read_png(file);
      ADD_FAILURE() << "no exception for " << file;
    } catch (const decltype(error)& e) {
      EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect(IOError(""), dir / "missing.png", "No such file");
  expect(IOError(""), dir.path(), "directory");
  test::write_text(dir / "garbage.png", "this is not an image at all");
  expect(InvalidInput(""), dir / "garbage.png", "not a PNG");
  write_png(dir / "good.png", random_image(40, 40, 2));
  test::write_text(dir / "truncated.png", test::read_text(dir / "good.png").substr(0, 100));
  expect(InvalidInput(""), dir / "truncated.png", "corrupt PNG");
}

TEST(Png, WriteIsAtomic) {
  const test::TempDir dir;
  const auto good = dir / "good.png";
  write_png(good, random_image(4, 4, 3));
  const std::string before = test::read_text(good);

  try {
    write_png(dir / "no-such-dir" / "x.png", random_image(4, 4, 4));
    ADD_FAILURE() << "no exception";
  } catch (const IOError& e) {
    EXPECT_NE(std::string(e.what()).find("no-such-dir"), std::string::npos) << e.what();
  }
  {
    const test::FileSizeLimit limit(1000);  // the noise image compresses to ~16 KB
    EXPECT_THROW(write_png(good, random_image(64, 64, 5)), IOError);
  }
  ADM_EXPECT_INVALID(write_png(good, Image{4, 4, std::vector<std::uint8_t>(63)}), good.string());
  EXPECT_EQ(test::read_text(good), before);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1);  // no temporary left
}

}  // namespace
}  // namespace adm::render
