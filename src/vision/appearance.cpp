#include "adm/vision/appearance.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numeric>

#include "adm/adapt/texture_criterion.h"
#include "adm/core/check.h"
#include "adm/mesh/build.h"

namespace adm::vision {

namespace {

float luminance(const std::uint8_t* p) {
  return (0.299f * float(p[0]) + 0.587f * float(p[1]) + 0.114f * float(p[2])) * (1.0f / 255.0f);
}

std::vector<float> gaussian_kernel(double sigma) {
  const int r = std::max(1, static_cast<int>(std::ceil(3 * sigma)));
  std::vector<float> k(static_cast<std::size_t>(2 * r + 1));
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[static_cast<std::size_t>(i + r)] = static_cast<float>(std::exp(-0.5 * i * i / (sigma * sigma)));
  for (float& v : k) v = static_cast<float>(v / sum);
  return k;
}

// A separable Gaussian blur of a w x h image, the edges clamped: rows, then columns a whole
// row at a time (contiguous, vectorised).
void blur(std::vector<float>& img, int w, int h, double sigma) {
  const std::vector<float> k = gaussian_kernel(sigma);
  const int r = static_cast<int>(k.size() / 2);
  const auto W = static_cast<std::size_t>(w);
  std::vector<float> line(W + 2 * static_cast<std::size_t>(r));
  for (int y = 0; y < h; ++y) {
    float* row = img.data() + static_cast<std::size_t>(y) * W;
    std::copy(row, row + W, line.begin() + r);
    std::fill(line.begin(), line.begin() + r, row[0]);
    std::fill(line.end() - r, line.end(), row[W - 1]);
    std::fill(row, row + W, 0.0f);
    for (std::size_t t = 0; t < k.size(); ++t) {  // a tap at a time over the row: vectorised
      const float kt = k[t];
      const float* in = line.data() + t;
      for (std::size_t x = 0; x < W; ++x) row[x] += kt * in[x];
    }
  }
  std::vector<float> out(img.size());
  for (int y = 0; y < h; ++y) {
    float* o = out.data() + static_cast<std::size_t>(y) * W;
    for (int t = -r; t <= r; ++t) {
      const float kt = k[static_cast<std::size_t>(t + r)];
      const float* in = img.data() + static_cast<std::size_t>(std::clamp(y + t, 0, h - 1)) * W;
      for (std::size_t x = 0; x < W; ++x) o[x] += kt * in[x];
    }
  }
  img.swap(out);
}

// A luminance crop of an image, blurred, with its gradient; bilinear lookups in image pixels.
struct Crop {
  int x0 = 0, y0 = 0, w = 0, h = 0;
  std::vector<float> v, gx, gy;

  Crop(const std::vector<float>& luma, int x0_, int y0_, int w_, int h_, double sigma)
      : x0(x0_), y0(y0_), w(w_), h(h_), v(luma) {
    blur(v, w, h, sigma);
    const auto n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    gx.assign(n, 0);
    gy.assign(n, 0);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        gx[idx(x, y)] = 0.5f * (v[idx(std::min(x + 1, w - 1), y)] - v[idx(std::max(x - 1, 0), y)]);
        gy[idx(x, y)] = 0.5f * (v[idx(x, std::min(y + 1, h - 1))] - v[idx(x, std::max(y - 1, 0))]);
      }
  }

  [[nodiscard]] std::size_t idx(int x, int y) const {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
  }

  // The value and gradient at image pixel (x, y) (pixel centres at integers); false outside.
  bool sample(double x, double y, double& value, double& dx, double& dy) const {
    const double fx = x - x0, fy = y - y0;
    if (!(fx >= 0 && fy >= 0 && fx < w - 1 && fy < h - 1)) return false;
    const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
    const double ax = fx - ix, ay = fy - iy;
    const std::size_t i = idx(ix, iy);
    const auto w_ = static_cast<std::size_t>(w);
    const auto bil = [&](const std::vector<float>& f) {
      return (1 - ay) * ((1 - ax) * f[i] + ax * f[i + 1]) + ay * ((1 - ax) * f[i + w_] + ax * f[i + w_ + 1]);
    };
    value = bil(v);
    dx = bil(gx);
    dy = bil(gy);
    return true;
  }
};

// H^-1 V H^-1, H^-1 by its eigen-decomposition without the directions H does not determine
// (eigenvalues below 1e-12 of the largest: no variance rather than an infinite one).
Eigen::MatrixXd sandwich(const Eigen::MatrixXd& H, const Eigen::MatrixXd& V) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
  if (eig.info() != Eigen::Success) return Eigen::MatrixXd::Constant(H.rows(), H.cols(), std::nan(""));
  const Eigen::VectorXd& ev = eig.eigenvalues();
  const double cut = 1e-12 * std::max(ev.maxCoeff(), 0.0);
  Eigen::VectorXd inv(ev.size());
  for (Eigen::Index i = 0; i < ev.size(); ++i) inv(i) = ev(i) > cut ? 1.0 / ev(i) : 0.0;
  const Eigen::MatrixXd Hinv = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
  return Hinv * V * Hinv;
}

double square(double x) { return x * x; }

// The weighted Jacobian's rows are written one at a time: row-major.
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

// The points' texture luminance at one image scale, per level of blur.
struct AppearanceModel::Template {
  double texels_per_pixel = 0;
  std::vector<std::vector<float>> t;  // [level][point]
};

AppearanceModel::AppearanceModel(const LandmarkModel& landmarks, const face::FaceData& data, const RgbaView& texture,
                                 AppearanceOptions options)
    : lm_(landmarks), o_(std::move(options)), sampled_(landmarks.model(), SampledModelOptions{1}) {
  ADM_CHECK(texture.width > 0 && texture.height > 0 &&
                texture.rgba.size() == 4 * static_cast<std::size_t>(texture.width) * static_cast<std::size_t>(texture.height),
            "appearance: the texture is empty or its size does not match its pixels");
  ADM_CHECK(o_.points >= 100 && o_.points <= 100000, "appearance: points ", o_.points, " is not in 100 .. 100000");
  ADM_CHECK(std::isfinite(o_.weight) && o_.weight >= 0, "appearance: weight ", o_.weight, " is not finite and >= 0");
  ADM_CHECK(!o_.blur_px.empty() && o_.blur_px.size() <= 8, "appearance: blur_px needs 1 .. 8 levels");
  for (double b : o_.blur_px) ADM_CHECK(std::isfinite(b) && b >= 0.5 && b <= 16, "appearance: blur ", b, " px is not in 0.5 .. 16");
  ADM_CHECK(o_.iterations >= 1 && o_.iterations <= 50, "appearance: iterations ", o_.iterations, " is not in 1 .. 50");
  ADM_CHECK(std::isfinite(o_.min_facing) && o_.min_facing >= 0 && o_.min_facing < 1, "appearance: min_facing ",
            o_.min_facing, " is not in [0, 1)");
  ADM_CHECK(std::isfinite(o_.loss_scale) && o_.loss_scale > 0, "appearance: loss_scale ", o_.loss_scale, " is not > 0");
  ADM_CHECK(std::isfinite(o_.silhouette_weight) && o_.silhouette_weight >= 0, "appearance: silhouette_weight ",
            o_.silhouette_weight, " is not finite and >= 0");
  ADM_CHECK(std::isfinite(o_.focal_prior_sd) && o_.focal_prior_sd > 0, "appearance: focal_prior_sd ", o_.focal_prior_sd,
            " is not finite and > 0");
  ADM_CHECK(std::isfinite(o_.vertical_fov_degrees) && o_.vertical_fov_degrees > 0 && o_.vertical_fov_degrees < 180,
            "appearance: vertical_fov_degrees ", o_.vertical_fov_degrees, " is not in (0, 180)");
  tw_ = texture.width;
  th_ = texture.height;
  texture_.resize(static_cast<std::size_t>(tw_) * static_cast<std::size_t>(th_));
  for (std::size_t i = 0; i < texture_.size(); ++i) texture_[i] = luminance(texture.rgba.data() + 4 * i);
  const Vec2 e0 = data.uv[LandmarkModel::kRightEyeOuter], e1 = data.uv[LandmarkModel::kLeftEyeOuter];
  texture_iod_ = std::hypot((e0.x() - e1.x()) * tw_, (e0.y() - e1.y()) * th_);
  ADM_CHECK(texture_iod_ > 4, "appearance: the texture is too small (", tw_, " x ", th_, ")");

  // Candidates: the texel centres inside the open face (the eyes and the mouth cut out), at
  // least `margin` texels inside the closed face's outline (whose texture borders on the
  // photo's background) and away from texels with alpha 0.
  const auto W = static_cast<std::size_t>(tw_), H = static_cast<std::size_t>(th_);
  // The faces' (u,v) triangles as a mesh, for texture_domain_mask (the texture criterion's).
  const auto mask = [&](const std::vector<std::array<std::uint32_t, 3>>& tris) {
    std::vector<Vec3> points;
    for (const Vec2& p : data.uv) points.emplace_back(p.x(), p.y(), 0);
    Mesh m = build_mesh(points, tris, {.keep_isolated_vertices = true});
    auto uv = m.add_attribute<Vertex, Vec2>("v:uv");
    for (Vertex v : m.vertices()) uv[v] = m.point(v).head<2>();
    return texture_domain_mask(m, tw_, th_);
  };
  std::vector<std::uint8_t> open = mask(data.open_triangles), closed = mask(data.triangles);
  for (std::size_t i = 0; i < W * H; ++i)
    if (texture.rgba[4 * i + 3] == 0) closed[i] = 0;
  // The selection's blur: a pixel and a half of a face whose eyes are 90 pixels apart.
  const double sel_sigma = std::max(1.0, 1.5 * texture_iod_ / 90.0);
  const int margin = static_cast<int>(std::ceil(3 * sel_sigma));
  {  // erode `closed` by `margin` (separable min over a square)
    std::vector<std::uint8_t> tmp(W * H);
    for (std::size_t y = 0; y < H; ++y)
      for (std::size_t x = 0; x < W; ++x) {
        std::uint8_t m = 1;
        for (int d = -margin; d <= margin && m; ++d) {
          const long xx = static_cast<long>(x) + d;
          m = (xx >= 0 && xx < tw_) ? std::min(m, closed[y * W + static_cast<std::size_t>(xx)]) : 0;
        }
        tmp[y * W + x] = m;
      }
    for (std::size_t y = 0; y < H; ++y)
      for (std::size_t x = 0; x < W; ++x) {
        std::uint8_t m = 1;
        for (int d = -margin; d <= margin && m; ++d) {
          const long yy = static_cast<long>(y) + d;
          m = (yy >= 0 && yy < th_) ? std::min(m, tmp[static_cast<std::size_t>(yy) * W + x]) : 0;
        }
        closed[y * W + x] = m;
      }
  }
  // The gradient magnitude of the blurred luminance.
  std::vector<float> blurred = texture_;
  blur(blurred, tw_, th_, sel_sigma);
  // Spread: a grid of cells of about two points' share of the face each keeps its most
  // textured candidate; the most textured cells are taken.
  std::size_t inside = 0;
  for (std::size_t i = 0; i < W * H; ++i) inside += (open[i] && closed[i]) ? 1u : 0u;
  ADM_CHECK(inside >= 100, "appearance: the texture has ", inside, " usable texels (100 needed)");
  const int cell = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(inside) / (2.0 * static_cast<double>(o_.points)))));
  struct Best {
    float g = -1;
    int x = 0, y = 0;
  };
  const int cw = (tw_ + cell - 1) / cell, ch = (th_ + cell - 1) / cell;
  std::vector<Best> best(static_cast<std::size_t>(cw) * static_cast<std::size_t>(ch));
  for (int y = 1; y < th_ - 1; ++y)
    for (int x = 1; x < tw_ - 1; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x);
      if (!(open[i] && closed[i])) continue;
      const float gx = 0.5f * (blurred[i + 1] - blurred[i - 1]), gy = 0.5f * (blurred[i + W] - blurred[i - W]);
      const float g = gx * gx + gy * gy;
      Best& b = best[static_cast<std::size_t>(y / cell) * static_cast<std::size_t>(cw) + static_cast<std::size_t>(x / cell)];
      if (g > b.g) b = {g, x, y};
    }
  std::vector<Best> cells;
  for (const Best& b : best)
    if (b.g > 0) cells.push_back(b);
  std::sort(cells.begin(), cells.end(), [](const Best& a, const Best& b) { return a.g > b.g; });
  cells.resize(std::min(cells.size(), o_.points));
  ADM_CHECK(cells.size() >= 100, "appearance: the texture has ", cells.size(), " textured points (100 needed)");
  for (const Best& b : cells) uv_.push_back({(b.x + 0.5) / tw_, 1 - (b.y + 0.5) / th_});

  std::vector<SampledModel::Slot> slots(uv_.size());
  std::iota(slots.begin(), slots.end(), SampledModel::Slot{0});
  sampled_.insert(slots, uv_);
  // Rest-shape normals: the model's tangents at its defaults by central differences in (u,v).
  const Model& model = lm_.model();
  const std::vector<double> q0 = model.defaults();
  const double h = 1e-3;
  normal_.resize(uv_.size());
  for (std::size_t j = 0; j < uv_.size(); ++j) {
    const Vec3 du = model.eval(q0, uv_[j] + Vec2(h, 0)) - model.eval(q0, uv_[j] - Vec2(h, 0));
    const Vec3 dv = model.eval(q0, uv_[j] + Vec2(0, h)) - model.eval(q0, uv_[j] - Vec2(0, h));
    Vec3 n = du.cross(dv);
    // Outward is toward the viewer (+z) on the face.
    if (n.z() < 0) n = -n;
    normal_[j] = n.norm() > 0 ? Vec3(n.normalized()) : Vec3::UnitZ();
  }
}

AppearanceModel::~AppearanceModel() = default;

std::shared_ptr<const AppearanceModel::Template> AppearanceModel::template_for(double texels_per_pixel) const {
  const std::lock_guard<std::mutex> lock(templates_mutex_);
  for (const auto& t : templates_)
    if (std::abs(std::log(t->texels_per_pixel / texels_per_pixel)) < 0.1) return t;
  if (templates_.size() >= 16) templates_.erase(templates_.begin());
  auto t = std::make_shared<Template>();
  t->texels_per_pixel = texels_per_pixel;
  const auto W = static_cast<std::size_t>(tw_);
  for (double b : o_.blur_px) {
    // The Gaussian of the image's blur in texels, separable: weights per column and per row.
    const double s = std::max(0.5, b * texels_per_pixel);
    const int r = static_cast<int>(std::ceil(3 * s));
    // A row's weighted sum in float (at most 2r + 1 terms: Eigen's vectorised dot product), the
    // rows' in double; the window's weight is the product of its two 1D sums.
    std::vector<float> wx(static_cast<std::size_t>(2 * r + 1));
    std::vector<double> wy(wx.size());
    std::vector<float> level(uv_.size());
    for (std::size_t j = 0; j < uv_.size(); ++j) {
      const double cx = uv_[j].x() * tw_ - 0.5, cy = (1 - uv_[j].y()) * th_ - 0.5;
      const int ix = static_cast<int>(std::lround(cx)), iy = static_cast<int>(std::lround(cy));
      const int x0 = std::max(0, ix - r), x1 = std::min(tw_ - 1, ix + r);
      const int y0 = std::max(0, iy - r), y1 = std::min(th_ - 1, iy + r);
      const auto nx = static_cast<std::size_t>(x1 - x0 + 1);
      double wxsum = 0, wysum = 0;
      for (std::size_t x = 0; x < nx; ++x) {
        wx[x] = static_cast<float>(std::exp(-0.5 * square((x0 + static_cast<double>(x) - cx) / s)));
        wxsum += wx[x];
      }
      for (int y = y0; y <= y1; ++y) {
        wy[static_cast<std::size_t>(y - y0)] = std::exp(-0.5 * square((y - cy) / s));
        wysum += wy[static_cast<std::size_t>(y - y0)];
      }
      double sum = 0;
      for (int y = y0; y <= y1; ++y) {
        const float* row = texture_.data() + static_cast<std::size_t>(y) * W + x0;
        const float rs = Eigen::Map<const Eigen::VectorXf>(row, static_cast<Eigen::Index>(nx))
                             .dot(Eigen::Map<const Eigen::VectorXf>(wx.data(), static_cast<Eigen::Index>(nx)));
        sum += wy[static_cast<std::size_t>(y - y0)] * rs;
      }
      level[j] = static_cast<float>(sum / (wxsum * wysum));
    }
    t->t.push_back(std::move(level));
  }
  templates_.push_back(t);
  return t;
}

FitResult AppearanceModel::refine(const FitResult& fit, const Landmarks& landmarks, const RgbaView& image,
                                  const FitResult* start, Report* report) const {
  const auto clock_start = std::chrono::steady_clock::now();
  const Model& model = lm_.model();
  const std::size_t P = model.parameters().size();
  ADM_CHECK(fit.units == LandmarkUnits::kPixels, "appearance: refine needs a pixel fit");
  ADM_CHECK(fit.q.size() == P && fit.q_free.size() == P, "appearance: the fit is of another model");
  ADM_CHECK(landmarks.points.size() == lm_.size(), "appearance: ", landmarks.points.size(), " landmarks for ",
            lm_.size());
  ADM_CHECK(image.width == landmarks.image_width && image.height == landmarks.image_height &&
                image.rgba.size() == 4 * static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height),
            "appearance: the image is ", image.width, " x ", image.height, ", the landmarks' ", landmarks.image_width,
            " x ", landmarks.image_height);
  ADM_CHECK(fit.fitted.size() == lm_.size(), "appearance: the fit has ", fit.fitted.size(), " fitted landmarks for ",
            lm_.size());
  FitResult out = fit;
  // A face whose eyes are under kMinIodPx apart has too few pixels for its texture to say more
  // than its landmarks: not refined.
  if (!(fit.iod >= kMinIodPx)) return out;

  // Unknowns: the rotation's increment (3, camera axes), the translation (3), the free
  // expression parameters.
  std::vector<std::size_t> ex;
  for (std::size_t k : lm_.expression_parameters())
    if (fit.q_free[k]) ex.push_back(k);
  // And log f where the fit estimated the focal length (tracking: until it is pooled and held).
  const bool free_focal = fit.focal_free;
  const auto fc = static_cast<Eigen::Index>(6 + ex.size());
  const Eigen::Index U = fc + (free_focal ? 1 : 0);

  // The crop: the fitted landmarks' box and a margin.
  double bx0 = 1e300, by0 = 1e300, bx1 = -1e300, by1 = -1e300;
  for (const Vec2& p : fit.fitted) {
    if (!p.allFinite()) continue;
    bx0 = std::min(bx0, p.x());
    by0 = std::min(by0, p.y());
    bx1 = std::max(bx1, p.x());
    by1 = std::max(by1, p.y());
  }
  // Far enough for the largest blur's support and a few pixels of motion.
  const double pad = 3 * *std::max_element(o_.blur_px.begin(), o_.blur_px.end()) + 8;
  if (!(bx0 <= bx1 && by0 <= by1)) return out;
  // Clamped in double before the conversion: a face far outside the image has far pixels.
  const auto clamp_to = [](double v, int lo, int hi) {
    return static_cast<int>(std::clamp(v, static_cast<double>(lo), static_cast<double>(hi)));
  };
  const int cx0 = clamp_to(std::floor(bx0 - pad), 0, image.width - 1);
  const int cy0 = clamp_to(std::floor(by0 - pad), 0, image.height - 1);
  const int cx1 = clamp_to(std::ceil(bx1 + pad), cx0 + 1, image.width);
  const int cy1 = clamp_to(std::ceil(by1 + pad), cy0 + 1, image.height);
  if (cx1 - cx0 < 8 || cy1 - cy0 < 8) return out;
  const std::int64_t cells_x = (cx1 - cx0 + 7) / 8;  // the covariance's clusters: 8 x 8 pixels

  const std::shared_ptr<const Template> tpl_ptr = template_for(texture_iod_ / fit.iod);
  const Template& tpl = *tpl_ptr;
  Camera cam = fit.camera;  // the state's focal length
  // The focal length's prior, as the fit's: log f ~ N(log f_0, s_f^2), f_0 of the default field
  // of view.
  const double focal_prior = Camera::from_fov(image.width, image.height, o_.vertical_fov_degrees).focal;
  const double sigma_l = fit.sigma > 0 ? fit.sigma : 1.0;
  const double k_l = fit.loss_scale > 0 ? fit.loss_scale : 1.345 * sigma_l;

  Eigen::Matrix3d R = fit.pose.rotation;
  Vec3 t = fit.pose.translation;
  std::vector<double> q = fit.q;
  ADM_CHECK(start == nullptr || start->q.size() == P, "appearance: the start is of another model");

  const std::size_t N = uv_.size(), L = lm_.size();
  std::vector<Vec3> pj(N), pl(L);
  std::vector<double> jac_j(3 * P * N), jac_l(3 * P * L);
  std::vector<double> lw(L);
  for (std::size_t i = 0; i < L; ++i) {
    lw[i] = landmarks.points[i].present ? (lm_.is_silhouette()[i] ? o_.silhouette_weight : 1.0) : 0.0;
  }

  int steps = 0;
  std::size_t used = 0;
  // The last linearisation: its weighted rows, residuals and their clusters.
  RowMatrix last_J;
  Eigen::VectorXd last_r;
  std::vector<std::int64_t> last_cluster;
  Eigen::Index last_rows = 0;
  double sigma_i = 0;
  Eigen::Vector4d light = Eigen::Vector4d::Zero();

  // The photometric residuals at a state, with the lighting solved for (weights w, or all 1).
  struct Photo {
    std::vector<double> r, ix, iy;
    std::vector<Vec3> X;
    std::vector<std::uint8_t> ok;
  };
  std::vector<float> luma(static_cast<std::size_t>(cx1 - cx0) * static_cast<std::size_t>(cy1 - cy0));
  for (int y = cy0; y < cy1; ++y)
    for (int x = cx0; x < cx1; ++x)
      luma[static_cast<std::size_t>(y - cy0) * static_cast<std::size_t>(cx1 - cx0) + static_cast<std::size_t>(x - cx0)] =
          luminance(image.rgba.data() + 4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                                             static_cast<std::size_t>(x)));
  for (std::size_t level = 0; level < o_.blur_px.size(); ++level) {
    const Crop crop(luma, cx0, cy0, cx1 - cx0, cy1 - cy0, o_.blur_px[level]);
    const std::vector<float>& T = tpl.t[level];
    std::vector<double> w_photo(N, 1.0);

    const auto photometric = [&](const Eigen::Matrix3d& Rs, const Vec3& ts, const std::vector<Vec3>& p, Photo& ph,
                                 const std::vector<double>& w, Eigen::Vector4d& l) {
      ph.r.assign(N, 0);
      ph.ix.assign(N, 0);
      ph.iy.assign(N, 0);
      ph.X.assign(N, Vec3::Zero());
      ph.ok.assign(N, 0);
      Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
      Eigen::Vector4d b = Eigen::Vector4d::Zero();
      std::vector<double> I(N, 0);
      std::vector<Eigen::Vector4d> a(N);
      for (std::size_t j = 0; j < N; ++j) {
        const Vec3 X = Rs * p[j] + ts;
        if (!(X.z() < -1e-6)) continue;
        const Vec3 n = Rs * normal_[j];
        if (-n.dot(X) / X.norm() < o_.min_facing) continue;
        const Vec2 x = project(cam, X);
        double v, dx, dy;
        if (!crop.sample(x.x(), x.y(), v, dx, dy)) continue;
        ph.ok[j] = 1;
        ph.X[j] = X;
        ph.ix[j] = dx;
        ph.iy[j] = dy;
        I[j] = v;
        a[j] = Eigen::Vector4d(1, n.x(), n.y(), n.z()) * T[j];
        A += w[j] * a[j] * a[j].transpose();
        b += w[j] * a[j] * v;
      }
      A.diagonal().array() += 1e-9;
      l = A.ldlt().solve(b);
      for (std::size_t j = 0; j < N; ++j)
        if (ph.ok[j]) ph.r[j] = I[j] - a[j].dot(l);
    };
    const auto huber = [](double r, double k) { return std::abs(r) <= k ? 1.0 : k / std::abs(r); };
    const auto rho = [](double r, double k) { return std::abs(r) <= k ? r * r : 2 * k * std::abs(r) - k * k; };

    // A state's residuals computed afresh (its points without Jacobians): the texture's, and the
    // landmarks' and the focal prior's cost (which do not depend on sigma_I).
    struct Evaluation {
      Photo ph;
      double rest = 0;
    };
    const auto evaluate = [&](const Eigen::Matrix3d& Rs, const Vec3& ts, const std::vector<double>& qs,
                              const std::vector<double>& w) {
      Evaluation e;
      std::vector<Vec3> p(N), l(L);
      sampled_.eval(qs, std::span<Vec3>(p));
      lm_.sampled().eval(qs, std::span<Vec3>(l));
      Eigen::Vector4d li;
      photometric(Rs, ts, p, e.ph, w, li);
      for (std::size_t i = 0; i < L; ++i) {
        if (lw[i] == 0) continue;
        const Vec3 X = Rs * l[i] + ts;
        if (!(X.z() < 0)) {
          e.rest = std::numeric_limits<double>::infinity();
          break;
        }
        const Vec2 d = project(cam, X) - landmarks.points[i].position.head<2>();
        e.rest += lw[i] * rho(d.norm() / sigma_l, k_l / sigma_l);
      }
      if (free_focal) e.rest += square(std::log(cam.focal / focal_prior) / o_.focal_prior_sd);
      return e;
    };
    const auto cost_of = [&](const Evaluation& e, double sig_i) {
      double c = e.rest;
      for (std::size_t j = 0; j < N; ++j)
        if (e.ph.ok[j]) c += o_.weight * rho(e.ph.r[j] / sig_i, o_.loss_scale);
      return c;
    };

    // Gauss-Newton with a deferred check: each step's cost is read at the next evaluation
    // (which its Jacobian needs anyway), and a step that raised it is halved from where it
    // started; the level's last step is checked by one evaluation without Jacobians. sigma_I
    // is set at the level's first evaluation, so that its costs compare.
    const auto apply = [&](const Eigen::Matrix3d& R0, const Vec3& t0, const std::vector<double>& q0, double f0,
                           const Eigen::VectorXd& d) {
      cam.focal = free_focal ? f0 * std::exp(d(fc)) : f0;
      const Vec3 w = d.head<3>();
      R = w.norm() > 0 ? Eigen::Matrix3d(Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() * R0) : R0;
      t = t0 + d.segment<3>(3);
      q = q0;
      for (std::size_t e = 0; e < ex.size(); ++e) {
        const auto& par = model.parameters()[ex[e]];
        q[ex[e]] = std::clamp(q0[ex[e]] + d(static_cast<Eigen::Index>(6 + e)), par.min, par.max);
      }
    };
    if (level == 0 && start != nullptr) {
      // The other start (tracking: the previous frame's refined solution) where its joint cost
      // at this level is lower, at this start's sigma_I.
      std::vector<double> qs = q;
      for (std::size_t k : ex) qs[k] = start->q[k];
      const Evaluation here = evaluate(R, t, q, w_photo);
      std::vector<double> abs_r;
      for (std::size_t j = 0; j < N; ++j)
        if (here.ph.ok[j]) abs_r.push_back(std::abs(here.ph.r[j]));
      if (abs_r.size() >= 20) {
        const double sig = std::max(1e-4, 1.4826 * median_of(abs_r));
        const double f_here = cam.focal;
        if (free_focal) cam.focal = start->camera.focal;
        if (cost_of(evaluate(start->pose.rotation, start->pose.translation, qs, w_photo), sig) < cost_of(here, sig)) {
          R = start->pose.rotation;
          t = start->pose.translation;
          q = std::move(qs);
        } else {
          cam.focal = f_here;
        }
      }
    }
    Eigen::Matrix3d R_prev = R;
    Vec3 t_prev = t;
    std::vector<double> q_prev = q;
    double f_prev = cam.focal;
    Eigen::VectorXd delta_prev;
    double cost_prev = std::numeric_limits<double>::infinity(), step = 1;
    bool pending = false;  // (R, t, q) is a step from the _prev state not yet checked
    for (int it = 0; it < o_.iterations; ++it) {
      sampled_.eval(q, std::span<Vec3>(pj), std::span<double>(jac_j));
      lm_.sampled().eval(q, std::span<Vec3>(pl), std::span<double>(jac_l));
      Photo ph;
      photometric(R, t, pj, ph, w_photo, light);
      std::size_t visible = 0;
      for (std::size_t j = 0; j < N; ++j) visible += ph.ok[j];
      if (visible < 20) break;
      if (it == 0) {
        std::vector<double> abs_r;
        for (std::size_t j = 0; j < N; ++j)
          if (ph.ok[j]) abs_r.push_back(std::abs(ph.r[j]));
        sigma_i = std::max(1e-4, 1.4826 * median_of(abs_r));
      }
      const double k_i = o_.loss_scale * sigma_i;

      // The weighted rows sqrt(s) J and residuals sqrt(s) r, then H = J^T J and g = J^T r.
      RowMatrix J(static_cast<Eigen::Index>(visible + 2 * L + 1), U);
      Eigen::VectorXd rv(J.rows());
      Eigen::Index row = 0;
      std::vector<std::int64_t> cluster(static_cast<std::size_t>(J.rows()));  // per row, for the covariance
      double c0 = 0;  // the cost here
      // d pixel / d X (2 x 3, the camera's projection) at X.
      const auto dxdX = [&](const Vec3& X) {
        const double iz = 1.0 / X.z();
        Eigen::Matrix<double, 2, 3> D;
        D << -cam.focal * iz, 0, cam.focal * X.x() * iz * iz, 0, cam.focal * iz, -cam.focal * X.y() * iz * iz;
        return D;
      };
      // The row d^T dX/d(rotation increment, translation, expression) for d = the derivative
      // of a residual by X: X = exp([w]x) R p + t gives dX/dw = -[R p]x, so d^T dX/dw = (R p x d)^T;
      // dX/dq_e = R dp/dq_e, so d^T dX/dq_e = (R^T d) . dp/dq_e.
      // df: the residual's derivative by log f (the pixel's offset from the principal point).
      const auto put_row = [&](const Vec3& d, const Vec3& Rp, const double* Jp, double s, double df) {
        if (free_focal) J(row, fc) = s * df;
        J.row(row).head<3>() = s * Rp.cross(d).transpose();
        J.row(row).segment<3>(3) = s * d.transpose();
        const Vec3 dm = s * (R.transpose() * d);
        for (std::size_t e = 0; e < ex.size(); ++e)
          J(row, static_cast<Eigen::Index>(6 + e)) = dm.dot(Eigen::Map<const Vec3>(Jp + 3 * ex[e]));
        ++row;
      };
      for (std::size_t j = 0; j < N; ++j) {
        if (!ph.ok[j]) continue;
        w_photo[j] = huber(ph.r[j], k_i);
        c0 += o_.weight * rho(ph.r[j] / sigma_i, o_.loss_scale);
        // r = I(x) - shading: dr/dX = grad I . dx/dX.
        const double s = std::sqrt(o_.weight * w_photo[j]) / sigma_i;
        const Vec3 d = (Eigen::RowVector2d(ph.ix[j], ph.iy[j]) * dxdX(ph.X[j])).transpose();
        rv(row) = s * ph.r[j];
        const Vec2 x = project(cam, ph.X[j]);
        // Neighbouring pixels' residuals are correlated (the blur, the codec): one cluster per
        // 8 x 8 pixels of the image.
        cluster[static_cast<std::size_t>(row)] =
            1 + static_cast<std::int64_t>(L) +
            static_cast<std::int64_t>(std::floor((x.y() - cy0) / 8)) * cells_x + static_cast<std::int64_t>(std::floor((x.x() - cx0) / 8));
        put_row(d, ph.X[j] - t, jac_j.data() + 3 * P * j, s, ph.ix[j] * (x.x() - cam.cx) + ph.iy[j] * (x.y() - cam.cy));
      }
      for (std::size_t i = 0; i < L; ++i) {
        if (lw[i] == 0) continue;
        const Vec3 X = R * pl[i] + t;
        if (!(X.z() < 0)) continue;
        const Vec2 x = project(cam, X);
        const Vec2 e = x - landmarks.points[i].position.head<2>();
        c0 += lw[i] * rho(e.norm() / sigma_l, k_l / sigma_l);
        const double s = std::sqrt(lw[i] * huber(e.norm(), k_l)) / sigma_l;
        const Eigen::Matrix<double, 2, 3> D = dxdX(X);
        rv(row) = s * e.x();
        cluster[static_cast<std::size_t>(row)] = 1 + static_cast<std::int64_t>(i);  // a landmark is its own
        put_row(D.row(0).transpose(), X - t, jac_l.data() + 3 * P * i, s, x.x() - cam.cx);
        rv(row) = s * e.y();
        cluster[static_cast<std::size_t>(row)] = 1 + static_cast<std::int64_t>(i);
        put_row(D.row(1).transpose(), X - t, jac_l.data() + 3 * P * i, s, x.y() - cam.cy);
      }
      if (free_focal) {  // the fit's prior on log f: a row of its own (and its own cluster)
        const double r = std::log(cam.focal / focal_prior) / o_.focal_prior_sd;
        c0 += r * r;
        J.row(row).setZero();
        J(row, fc) = 1 / o_.focal_prior_sd;
        rv(row) = r;
        cluster[static_cast<std::size_t>(row)] = 0;
        ++row;
      }
      if (pending && !(c0 < cost_prev)) {  // the last step raised the cost: half of it
        step *= 0.5;
        if (step < 0.124) {
          R = R_prev;
          t = t_prev;
          q = q_prev;
          cam.focal = f_prev;
          pending = false;
          break;
        }
        apply(R_prev, t_prev, q_prev, f_prev, step * delta_prev);
        continue;
      }
      used = visible;
      Eigen::MatrixXd H = J.topRows(row).transpose() * J.topRows(row);
      const Eigen::VectorXd g = J.topRows(row).transpose() * rv.head(row);
      H.diagonal() *= 1 + 1e-3;
      H.diagonal().array() += 1e-9;
      const Eigen::VectorXd delta = -H.ldlt().solve(g);
      if (!delta.allFinite()) {
        pending = false;
        break;
      }
      // The last linearisation is the covariance's (below): kept by swapping, not copying.
      last_J.swap(J);
      last_r.swap(rv);
      last_cluster.swap(cluster);
      last_rows = row;
      R_prev = R;
      t_prev = t;
      q_prev = q;
      f_prev = cam.focal;
      cost_prev = c0;
      delta_prev = delta;
      step = 1;
      apply(R_prev, t_prev, q_prev, f_prev, delta);
      pending = true;
      ++steps;
      // Converged at this level: a step under a hundredth of a degree, a tenth of a millimetre
      // and a thousandth of each expression parameter's range.
      bool small = delta.head<3>().norm() < 1.7e-4 && delta.segment<3>(3).norm() < 0.01 &&
                   (!free_focal || std::abs(delta(fc)) < 1e-4);
      for (std::size_t e = 0; e < ex.size() && small; ++e) {
        const auto& par = model.parameters()[ex[e]];
        small = std::abs(delta(static_cast<Eigen::Index>(6 + e))) < 1e-3 * (par.max - par.min);
      }
      if (small) break;
    }
    if (pending && !(cost_of(evaluate(R, t, q, w_photo), sigma_i) < cost_prev)) {
      R = R_prev;
      t = t_prev;
      q = q_prev;
      cam.focal = f_prev;
    }
  }

  // The covariance at the last linearisation: the sandwich H^-1 V H^-1 with H = J^T J and V
  // the sum over clusters of their gradients' outer products (the cluster-robust form).
  Eigen::MatrixXd covariance;
  if (last_rows > 0) {
    const auto Jl = last_J.topRows(last_rows);
    const Eigen::MatrixXd H = Jl.transpose() * Jl;
    // The clusters' gradients as the columns of G (ids: 0 the focal prior, 1 + i landmark i,
    // then the image's 8 x 8 cells), then V = G G^T.
    std::int64_t max_id = 0;
    for (Eigen::Index r = 0; r < last_rows; ++r) max_id = std::max(max_id, last_cluster[static_cast<std::size_t>(r)]);
    std::vector<Eigen::Index> column(static_cast<std::size_t>(max_id) + 1, -1);
    Eigen::Index n_clusters = 0;
    for (Eigen::Index r = 0; r < last_rows; ++r) {
      Eigen::Index& c = column[static_cast<std::size_t>(last_cluster[static_cast<std::size_t>(r)])];
      if (c < 0) c = n_clusters++;
    }
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(U, n_clusters);
    for (Eigen::Index r = 0; r < last_rows; ++r)
      G.col(column[static_cast<std::size_t>(last_cluster[static_cast<std::size_t>(r)])]).noalias() +=
          Jl.row(r).transpose() * last_r(r);
    covariance = sandwich(H, G * G.transpose());
  }

  // The refined solution, as the fit reports it.
  Eigen::Quaterniond qr(R);
  qr.normalize();
  out.pose.rotation = qr.toRotationMatrix();
  out.pose.translation = t;
  out.camera.focal = cam.focal;
  if (covariance.rows() == U && covariance.allFinite()) {
    const auto sd = [&](Eigen::Index i) { return std::sqrt(std::max(covariance(i, i), 0.0)); };
    constexpr double kDeg = 3.14159265358979323846 / 180;
    const Eigen::Matrix3d Cr = covariance.topLeftCorner<3, 3>();
    for (int a = 0; a < 3; ++a) out.rotation_std(a) = sd(a) / kDeg;
    out.angles_std = angles_std(out.pose.rotation, Cr);
    for (int a = 0; a < 3; ++a) out.translation_std(a) = sd(3 + a);
    for (std::size_t e = 0; e < ex.size(); ++e) out.q_std[ex[e]] = sd(static_cast<Eigen::Index>(6 + e));
    if (free_focal) out.focal_std = cam.focal * sd(fc);
  }
  out.angles = angles_from_rotation(out.pose.rotation);
  out.q = q;
  lm_.sampled().eval(q, std::span<Vec3>(pl));
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < L; ++i) {
    out.fitted[i] = project(cam, out.pose, pl[i]);
    if (landmarks.points[i].present) {
      out.residual[i] = (out.fitted[i] - landmarks.points[i].position.head<2>()).norm();
      sum += out.residual[i] * out.residual[i];
      ++n;
    }
  }
  out.rms = n ? std::sqrt(sum / static_cast<double>(n)) : 0;
  out.iod = (out.fitted[LandmarkModel::kRightEyeOuter] - out.fitted[LandmarkModel::kLeftEyeOuter]).norm();
  out.nme = out.iod > 0 ? out.rms / out.iod : 0;
  if (report) {
    report->points_used = used;
    report->sigma_intensity = sigma_i;
    for (int k = 0; k < 4; ++k) report->lighting[k] = light(k);
    report->steps = steps;
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_start).count();
  }
  return out;
}

}  // namespace adm::vision
