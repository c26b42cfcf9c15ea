#include "adm/render/render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "adm/core/check.h"
#include "rasterize.h"

namespace adm::render {

namespace {

static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float) && sizeof(Eigen::Vector2f) == 2 * sizeof(float),
              "OpenGL reads the position, normal and uv vectors as packed float arrays");
static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(std::uint32_t),
              "OpenGL reads the triangles as a packed index array");

constexpr int kMaxSupersample = 8;

// The arrays as packed floats. The per-vertex loops below index these instead of using
// Eigen expressions, which are slow unoptimised (debug and sanitizer builds run 1M-triangle
// meshes too).
template <class Vector>
const float* flat(const std::vector<Vector>& v) {
  return v.empty() ? nullptr : v.front().data();
}

bool all_finite(const float* x, std::size_t n) {
  for (std::size_t k = 0; k < n; ++k)
    if (!std::isfinite(x[k])) return false;
  return true;
}
constexpr float kMaxLineWidth = 32;

bool is_textured(Style s) { return s == Style::kTextured || s == Style::kTexturedWireframe; }
bool has_wire(Style s) { return s == Style::kUV || s == Style::kShadedWireframe || s == Style::kTexturedWireframe; }

void check_unit(float x, const char* name) {
  ADM_CHECK(std::isfinite(x) && x >= 0 && x <= 1, "adm::render: RenderOptions::", name, " is ", x,
            "; it must be in [0, 1]");
}

void check_color(const Color& c, const char* name) {
  ADM_CHECK(std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b) && std::isfinite(c.a) && c.r >= 0 &&
                c.r <= 1 && c.g >= 0 && c.g <= 1 && c.b >= 0 && c.b <= 1 && c.a >= 0 && c.a <= 1,
            "adm::render: RenderOptions::", name, " is (", c.r, ", ", c.g, ", ", c.b, ", ", c.a,
            "); each channel must be in [0, 1]");
}

void check_options(const RenderOptions& o) {
  ADM_CHECK(o.width >= 1 && o.width <= kMaxImageSide && o.height >= 1 && o.height <= kMaxImageSide,
            "adm::render: the image size ", o.width, " x ", o.height, " is not in 1 .. ", kMaxImageSide, " per side");
  ADM_CHECK(o.supersample >= 1 && o.supersample <= kMaxSupersample, "adm::render: RenderOptions::supersample is ",
            o.supersample, "; it must be in 1 .. ", kMaxSupersample);
  ADM_CHECK(o.width <= kMaxImageSide / o.supersample && o.height <= kMaxImageSide / o.supersample,
            "adm::render: a ", o.width, " x ", o.height, " image supersampled ", o.supersample,
            " times renders more than ", kMaxImageSide, " samples per side; lower RenderOptions::supersample");
  ADM_CHECK(std::isfinite(o.margin) && o.margin >= 0 && o.margin < 0.5f, "adm::render: RenderOptions::margin is ",
            o.margin, "; it must be in [0, 0.5)");
  ADM_CHECK(std::isfinite(o.view.yaw_degrees) && std::isfinite(o.view.pitch_degrees),
            "adm::render: the view angles (yaw ", o.view.yaw_degrees, ", pitch ", o.view.pitch_degrees,
            ") must be finite");
  check_color(o.background, "background");
  check_color(o.surface, "surface");
  check_color(o.wire, "wire");
  ADM_CHECK(std::isfinite(o.line_width) && o.line_width > 0 && o.line_width <= kMaxLineWidth,
            "adm::render: RenderOptions::line_width is ", o.line_width, "; it must be in (0, ", kMaxLineWidth, "]");
  ADM_CHECK(o.light_direction.allFinite() && o.light_direction.squaredNorm() > 0,
            "adm::render: RenderOptions::light_direction (", o.light_direction.transpose(),
            ") must be finite and non-zero");
  check_unit(o.ambient, "ambient");
  check_unit(o.specular, "specular");
  if (o.fit_box)
    ADM_CHECK(!o.fit_box->isEmpty() && o.fit_box->min().allFinite() && o.fit_box->max().allFinite(),
              "adm::render: RenderOptions::fit_box [", o.fit_box->min().transpose(), "] .. [",
              o.fit_box->max().transpose(), "] must be finite and not empty");
  if (o.camera) {
    const PinholeCamera& c = *o.camera;
    ADM_CHECK(std::isfinite(c.focal) && c.focal > 0, "adm::render: RenderOptions::camera's focal length is ", c.focal,
              "; it must be finite and positive (pixels)");
    ADM_CHECK(std::isfinite(c.cx) && std::isfinite(c.cy), "adm::render: RenderOptions::camera's principal point (",
              c.cx, ", ", c.cy, ") must be finite");
    ADM_CHECK(c.translation.allFinite(), "adm::render: RenderOptions::camera's translation (",
              c.translation.transpose(), ") must be finite");
    ADM_CHECK(c.rotation.allFinite() &&
                  (c.rotation.transpose() * c.rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-6 &&
                  c.rotation.determinant() > 0,
              "adm::render: RenderOptions::camera's rotation is not a rotation matrix");
  }
  if (is_textured(o.style)) {
    ADM_CHECK(o.texture != nullptr, "adm::render: a textured style needs RenderOptions::texture");
    validate(*o.texture, "adm::render: RenderOptions::texture");
  }
}

void check_indices(const TriangleMesh& mesh) {
  const std::size_t n = mesh.positions.size();
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f)
    for (std::size_t k = 0; k < 3; ++k)
      ADM_CHECK(mesh.triangles[f][k] < n, "adm::render: triangle ", f, " corner ", k, " is vertex ",
                mesh.triangles[f][k], ", but the mesh has ", n, " vertices");
}

void check_mesh(const TriangleMesh& mesh, Style style) {
  const std::size_t n = mesh.positions.size();
  ADM_CHECK(mesh.normals.empty() || mesh.normals.size() == n, "adm::render: the mesh has ", mesh.normals.size(),
            " normals for ", n, " positions (give one per vertex, or none)");
  ADM_CHECK(mesh.uv.empty() || mesh.uv.size() == n, "adm::render: the mesh has ", mesh.uv.size(), " uv for ", n,
            " positions (give one per vertex, or none)");
  ADM_CHECK(!(style == Style::kUV || is_textured(style)) || mesh.uv.size() == n,
            "adm::render: the style ", style == Style::kUV ? "kUV" : "kTextured*", " needs uv for the ", n,
            " vertices, the mesh has ", mesh.uv.size());
  const float* positions = flat(mesh.positions);
  for (std::size_t v = 0; v < n; ++v)
    ADM_CHECK(all_finite(positions + 3 * v, 3), "adm::render: position ", v, " (", mesh.positions[v].transpose(),
              ") is not finite");
  const float* normals = flat(mesh.normals);
  for (std::size_t v = 0; v < mesh.normals.size(); ++v)
    ADM_CHECK(all_finite(normals + 3 * v, 3), "adm::render: normal ", v, " (", mesh.normals[v].transpose(),
              ") is not finite");
  ADM_CHECK(mesh.colors.empty() || mesh.colors.size() == n, "adm::render: the mesh has ", mesh.colors.size(),
            " colors for ", n, " positions (give one per vertex, or none)");
  const float* colors = flat(mesh.colors);
  for (std::size_t v = 0; v < mesh.colors.size(); ++v)
    for (std::size_t c = 0; c < 3; ++c)
      ADM_CHECK(std::isfinite(colors[3 * v + c]) && colors[3 * v + c] >= 0 && colors[3 * v + c] <= 1,
                "adm::render: color ", v, " (", mesh.colors[v].transpose(), ") is not in [0, 1]");
  const float* uv = flat(mesh.uv);
  for (std::size_t v = 0; v < mesh.uv.size(); ++v)
    ADM_CHECK(all_finite(uv + 2 * v, 2), "adm::render: uv ", v, " (", mesh.uv[v].transpose(), ") is not finite");
  check_indices(mesh);
}

// Each undirected edge once (a wire drawn twice would be the same pixels, but twice the work).
// Of the first n_triangles only.
std::vector<std::uint32_t> unique_edges(const TriangleMesh& mesh, std::size_t n_triangles) {
  n_triangles = std::min(n_triangles, mesh.triangles.size());
  std::vector<std::uint64_t> keys;
  keys.reserve(3 * n_triangles);
  for (std::size_t f = 0; f < n_triangles; ++f)
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& t = mesh.triangles[f];
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      if (a != b) keys.push_back(std::uint64_t{std::min(a, b)} << 32 | std::max(a, b));
    }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  std::vector<std::uint32_t> edges(2 * keys.size());
  for (std::size_t e = 0; e < keys.size(); ++e) {
    edges[2 * e] = static_cast<std::uint32_t>(keys[e] >> 32);
    edges[2 * e + 1] = static_cast<std::uint32_t>(keys[e]);
  }
  return edges;
}

using Matrix4 = std::array<float, 16>;  // column-major, as OpenGL reads it

Matrix4 rotation_matrix(const Eigen::Matrix3d& r) {
  Matrix4 m{};
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) m[static_cast<std::size_t>(4 * j + i)] = static_cast<float>(r(i, j));
  m[15] = 1;
  return m;
}

// glOrtho(l, r, b, t, n, f).
Matrix4 ortho(double l, double r, double b, double t, double n, double f) {
  Matrix4 m{};
  m[0] = static_cast<float>(2 / (r - l));
  m[5] = static_cast<float>(2 / (t - b));
  m[10] = static_cast<float>(-2 / (f - n));
  m[12] = static_cast<float>(-(r + l) / (r - l));
  m[13] = static_cast<float>(-(t + b) / (t - b));
  m[14] = static_cast<float>(-(f + n) / (f - n));
  m[15] = 1;
  return m;
}

// The orthographic window showing the eye-space rectangle `content` (x, y) inside the
// margins, centred, with square pixels; depth covers [z_min, z_max] (z toward the viewer).
Matrix4 frame(const Eigen::AlignedBox2d& content, double z_min, double z_max, const RenderOptions& o) {
  const double w = o.width, h = o.height, fill = 1 - 2 * double{o.margin};
  const Eigen::Vector2d size = content.sizes();
  double scale = std::max(size.x() / (fill * w), size.y() / (fill * h));  // units per pixel
  if (!(scale > 0)) scale = std::max({size.x(), size.y(), z_max - z_min, 1.0}) / std::min(w, h);
  const Eigen::Vector2d c = content.center();
  const double pad = 1e-3 * std::max({size.x(), size.y(), z_max - z_min, scale});
  return ortho(c.x() - scale * w / 2, c.x() + scale * w / 2, c.y() - scale * h / 2, c.y() + scale * h / 2,
               -(z_max + pad), -(z_min - pad));
}

// The rigid transform [R t] as a modelview matrix.
Matrix4 rigid_matrix(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  Matrix4 m = rotation_matrix(r);
  for (int i = 0; i < 3; ++i) m[static_cast<std::size_t>(12 + i)] = static_cast<float>(t(i));
  return m;
}

// The pinhole camera's projection: eye (camera) coordinates to clip coordinates such that the
// viewport's pixel is x = cx + f X / (-Z), y = cy - f Y / (-Z) in an image of w x h pixels with
// y down (the viewport covers the whole, supersampled, image; rows are flipped by downsample),
// and depth over [n, f_far] in front of the camera.
Matrix4 pinhole(const PinholeCamera& c, double w, double h, double n, double f_far) {
  Matrix4 m{};
  m[0] = static_cast<float>(2 * c.focal / w);
  m[8] = static_cast<float>(1 - 2 * c.cx / w);
  m[5] = static_cast<float>(2 * c.focal / h);
  m[9] = static_cast<float>(2 * c.cy / h - 1);
  m[10] = static_cast<float>(-(f_far + n) / (f_far - n));
  m[14] = static_cast<float>(-2 * f_far * n / (f_far - n));
  m[11] = -1;
  return m;
}

// Box filter of s x s samples per pixel; the render is bottom row first, the image top first.
Image downsample(const std::vector<std::uint8_t>& samples, int width, int height, int s) {
  Image image{width, height, std::vector<std::uint8_t>(4 * static_cast<std::size_t>(width) *
                                                       static_cast<std::size_t>(height))};
  const auto sw = static_cast<std::size_t>(width) * static_cast<std::size_t>(s);
  const auto sh = static_cast<std::size_t>(height) * static_cast<std::size_t>(s);
  const auto ss = static_cast<std::size_t>(s);
  const std::size_t n = ss * ss;
  for (std::size_t y = 0; y < static_cast<std::size_t>(height); ++y)
    for (std::size_t x = 0; x < static_cast<std::size_t>(width); ++x)
      for (std::size_t c = 0; c < 4; ++c) {
        std::size_t sum = 0;
        for (std::size_t dy = 0; dy < ss; ++dy) {
          const std::size_t row = sh - 1 - (y * ss + dy);
          for (std::size_t dx = 0; dx < ss; ++dx) sum += samples[4 * (row * sw + x * ss + dx) + c];
        }
        image.rgba[4 * (y * static_cast<std::size_t>(width) + x) + c] = static_cast<std::uint8_t>((sum + n / 2) / n);
      }
  return image;
}

}  // namespace

std::vector<Eigen::Vector3f> vertex_normals(const TriangleMesh& mesh) {
  check_indices(mesh);
  const float* p = flat(mesh.positions);
  std::vector<double> sum(3 * mesh.positions.size(), 0.0);
  for (const auto& t : mesh.triangles) {
    const float *a = p + 3 * std::size_t{t[0]}, *b = p + 3 * std::size_t{t[1]}, *c = p + 3 * std::size_t{t[2]};
    const double e[3] = {double{b[0]} - a[0], double{b[1]} - a[1], double{b[2]} - a[2]};
    const double f[3] = {double{c[0]} - a[0], double{c[1]} - a[1], double{c[2]} - a[2]};
    // e x f: twice the area, along the normal.
    const double n[3] = {e[1] * f[2] - e[2] * f[1], e[2] * f[0] - e[0] * f[2], e[0] * f[1] - e[1] * f[0]};
    for (const std::uint32_t v : t)
      for (std::size_t k = 0; k < 3; ++k) sum[3 * std::size_t{v} + k] += n[k];
  }
  std::vector<Eigen::Vector3f> normals(mesh.positions.size(), Eigen::Vector3f::UnitZ());
  for (std::size_t v = 0; v < normals.size(); ++v) {
    const double* n = sum.data() + 3 * v;
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (len > 0 && std::isfinite(len))
      normals[v] = {static_cast<float>(n[0] / len), static_cast<float>(n[1] / len), static_cast<float>(n[2] / len)};
  }
  return normals;
}

Eigen::AlignedBox3f bounding_box(const TriangleMesh& mesh) {
  Eigen::AlignedBox3f box;
  for (const auto& p : mesh.positions) box.extend(p);
  return box;
}

Image render(const TriangleMesh& mesh, const RenderOptions& o) {
  check_options(o);
  check_mesh(mesh, o.style);

  const int s = o.supersample;
  internal::DrawList f;
  f.width = o.width * s;
  f.height = o.height * s;
  f.n_vertices = mesh.positions.size();
  f.triangles = mesh.triangles.empty() ? nullptr : mesh.triangles.front().data();
  f.n_triangles = mesh.triangles.size();
  f.background = o.background;
  f.surface = o.surface;
  f.wire = o.wire;
  f.line_width = o.line_width * static_cast<float>(s);
  const Eigen::Vector3f light = o.light_direction.normalized();
  f.light = {light.x(), light.y(), light.z()};
  f.ambient = o.ambient;
  f.specular = o.specular;

  std::vector<std::uint32_t> edges;
  if (has_wire(o.style)) edges = unique_edges(mesh, o.wire_triangles);
  f.edges = edges.data();
  f.n_edges = edges.size() / 2;

  std::vector<Eigen::Vector3f> computed_normals;
  if (o.style == Style::kUV) {
    f.vertex_size = 2;
    f.vertices = flat(mesh.uv);
    f.fill = internal::Fill::kFlat;
    f.depth_test = false;
    f.colors = flat(mesh.colors);
    f.modelview = rotation_matrix(Eigen::Matrix3d::Identity());
    f.projection = frame(Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1)), -1, 1, o);
  } else {
    f.vertex_size = 3;
    f.vertices = flat(mesh.positions);
    if (mesh.normals.empty()) computed_normals = vertex_normals(mesh);
    const auto& normals = mesh.normals.empty() ? computed_normals : mesh.normals;
    f.normals = flat(normals);
    f.colors = flat(mesh.colors);
    f.fill = internal::Fill::kLit;
    if (is_textured(o.style)) {
      f.fill = internal::Fill::kLitTextured;
      f.uv = flat(mesh.uv);
      f.texture = o.texture;
    }
  }
  if (o.style != Style::kUV && o.camera) {
    // Perspective: eye = R p + t, depth over the vertices in front of the camera.
    const PinholeCamera& c = *o.camera;
    f.modelview = rigid_matrix(c.rotation, c.translation);
    const Eigen::RowVector3d r2 = c.rotation.row(2);
    double d_min = std::numeric_limits<double>::infinity(), d_max = 0;
    for (const Eigen::Vector3f& p : mesh.positions) {
      const double d = -(r2.dot(p.cast<double>()) + c.translation.z());  // distance along the view axis
      if (d > 0) d_min = std::min(d_min, d);
      d_max = std::max(d_max, d);
    }
    if (!(d_max > 0)) d_min = d_max = 1;  // nothing in front: nothing drawn
    const double n = std::max(0.5 * d_min, 1e-6 * d_max), far = 1.5 * d_max + n;
    f.projection = pinhole(c, o.width, o.height, n, far);
  } else if (o.style != Style::kUV) {
    // Eye = R p with R = Rx(pitch) Ry(-yaw): the camera direction (sin yaw cos pitch,
    // sin pitch, cos yaw cos pitch) maps to +z.
    constexpr double kRadians = std::numbers::pi / 180;
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(o.view.pitch_degrees * kRadians, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(-o.view.yaw_degrees * kRadians, Eigen::Vector3d::UnitY()))
                                  .toRotationMatrix();
    f.modelview = rotation_matrix(r);
    double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min, y_min = x_min, y_max = x_max;
    double z_min = x_min, z_max = x_max;
    double rm[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) rm[i][j] = r(i, j);
    const auto add = [&](const float* q, bool frames) {
      double e[3];
      for (int i = 0; i < 3; ++i) e[i] = rm[i][0] * q[0] + rm[i][1] * q[1] + rm[i][2] * q[2];
      if (frames) {
        x_min = std::min(x_min, e[0]);
        x_max = std::max(x_max, e[0]);
        y_min = std::min(y_min, e[1]);
        y_max = std::max(y_max, e[1]);
      }
      z_min = std::min(z_min, e[2]);
      z_max = std::max(z_max, e[2]);
    };
    const float* positions = flat(mesh.positions);
    for (std::size_t v = 0; v < mesh.positions.size(); ++v) add(positions + 3 * v, !o.fit_box);
    if (o.fit_box)
      for (int k = 0; k < 8; ++k) {
        const Eigen::Vector3f corner = o.fit_box->corner(static_cast<Eigen::AlignedBox3f::CornerType>(k));
        add(corner.data(), true);
      }
    Eigen::AlignedBox2d content(Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
    if (x_min <= x_max) content = Eigen::AlignedBox2d(Eigen::Vector2d(x_min, y_min), Eigen::Vector2d(x_max, y_max));
    if (!(z_min <= z_max)) z_min = z_max = 0;
    f.projection = frame(content, z_min, z_max, o);
  }
  if (f.n_vertices == 0) f.n_triangles = f.n_edges = 0;  // nothing to draw, no arrays to point at

  return downsample(internal::rasterize(f), o.width, o.height, s);
}

}  // namespace adm::render
