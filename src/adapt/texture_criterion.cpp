#include "adm/adapt/texture_criterion.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "adm/core/check.h"
#include "stars.h"

namespace adm {

namespace {

void check_size(int width, int height, const char* what) {
  ADM_CHECK(width >= 1 && width <= TexturePyramid::kMaxSide && height >= 1 && height <= TexturePyramid::kMaxSide,
            what, ": the size ", width, " x ", height, " is outside 1..", TexturePyramid::kMaxSide, " texels a side");
}

void check_corners(const std::array<Vec2, 3>& uv, const char* what) {
  for (std::size_t i = 0; i < 3; ++i)
    ADM_CHECK(std::isfinite(uv[i].x()) && std::isfinite(uv[i].y()), what, ": corner ", i, " (", uv[i].x(), ", ",
              uv[i].y(), ") is not finite");
}

double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Twice the signed area of (a, b, c).
double area2(const Vec2& a, const Vec2& b, const Vec2& c) { return cross(b - a, c - a); }

/// The triangle's corners in a fixed orientation (positive area2) and its edges' ownership of
/// points on them: of an edge and its reverse exactly one owns them (the top-left rule), so the
/// triangles of a partition count a point on a shared edge or vertex once.
struct Inside {
  std::array<Vec2, 3> p;
  std::array<bool, 3> owns{};
  explicit Inside(std::array<Vec2, 3> q) : p(q) {
    if (area2(p[0], p[1], p[2]) < 0) std::swap(p[1], p[2]);
    for (std::size_t i = 0; i < 3; ++i) {
      const Vec2 d = p[(i + 1) % 3] - p[i];
      owns[i] = d.y() < 0 || (d.y() == 0 && d.x() > 0);
    }
  }
  [[nodiscard]] bool contains(const Vec2& x) const {
    for (std::size_t i = 0; i < 3; ++i) {
      const double w = side(p[i], p[(i + 1) % 3], x);
      if (w < 0 || (w == 0 && !owns[i])) return false;
    }
    return true;
  }
  /// Which side of a -> b x is on (> 0: left), computed from the lexicographically smaller
  /// end, so that side(b, a, x) is exactly -side(a, b, x): a point near an edge two triangles
  /// share is on one side for both, whatever the rounding.
  static double side(const Vec2& a, const Vec2& b, const Vec2& x) {
    if (b.x() < a.x() || (b.x() == a.x() && b.y() < a.y())) return -cross(a - b, x - b);
    return cross(b - a, x - a);
  }
};

/// An index range clamped to [lo, hi] from a double that may be huge.
int clamp_index(double x, int lo, int hi) {
  if (!(x > lo)) return lo;
  if (!(x < hi)) return hi;
  return static_cast<int>(x);
}

// ---- pyramid -------------------------------------------------------------------------------

void check_inside(std::span<const std::uint8_t> inside, std::size_t n, int width, int height) {
  ADM_CHECK(inside.empty() || inside.size() == n, "texture pyramid: the inside mask holds ", inside.size(),
            " bytes, a ", width, " x ", height, " image needs ", n, " (or none)");
}

}  // namespace

TexturePyramid TexturePyramid::from_rgba(std::span<const std::uint8_t> rgba, int width, int height,
                                         std::span<const std::uint8_t> inside) {
  check_size(width, height, "texture pyramid");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  ADM_CHECK(rgba.size() == 4 * n, "texture pyramid: the RGBA buffer holds ", rgba.size(), " bytes, a ", width, " x ",
            height, " image needs ", 4 * n);
  check_inside(inside, n, width, height);
  std::vector<float> intensity(n);
  std::vector<std::uint8_t> in(n, 1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* px = rgba.data() + 4 * i;
    intensity[i] = static_cast<float>((0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2]) / 255.0);
    in[i] = px[3] != 0 && (inside.empty() || inside[i] != 0);
  }
  return TexturePyramid(width, height, intensity, in);
}

TexturePyramid TexturePyramid::from_gray(std::span<const float> gray, int width, int height,
                                         std::span<const std::uint8_t> inside) {
  check_size(width, height, "texture pyramid");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  ADM_CHECK(gray.size() == n, "texture pyramid: the grey buffer holds ", gray.size(), " values, a ", width, " x ",
            height, " image needs ", n);
  check_inside(inside, n, width, height);
  for (std::size_t i = 0; i < n; ++i)
    ADM_CHECK(std::isfinite(gray[i]), "texture pyramid: texel (", i % static_cast<std::size_t>(width), ", ",
              i / static_cast<std::size_t>(width), ") is ", gray[i], ", not a finite intensity");
  return TexturePyramid(width, height, std::vector<float>(gray.begin(), gray.end()), inside);
}

TexturePyramid::TexturePyramid(int width, int height, const std::vector<float>& intensity,
                               std::span<const std::uint8_t> inside)
    : width_(width), height_(height) {
  const auto W = static_cast<std::size_t>(width), H = static_cast<std::size_t>(height);
  Level base;
  base.width = width;
  base.height = height;
  base.energy.resize(W * H);
  auto in = [&](std::size_t x, std::size_t y) { return inside.empty() || inside[y * W + x] != 0; };
  auto I = [&](std::size_t x, std::size_t y) { return double{intensity[y * W + x]}; };
  for (std::size_t y = 0; y < H; ++y)
    for (std::size_t x = 0; x < W; ++x) {
      if (!in(x, y)) continue;  // no energy
      // Clamped to the edge: a neighbour past the border, or outside, is the texel itself.
      const std::size_t xp = x + 1 < W && in(x + 1, y) ? x + 1 : x, xm = x > 0 && in(x - 1, y) ? x - 1 : x;
      const std::size_t yp = y + 1 < H && in(x, y + 1) ? y + 1 : y, ym = y > 0 && in(x, y - 1) ? y - 1 : y;
      const double gx = (I(xp, y) - I(xm, y)) / 2, gy = (I(x, yp) - I(x, ym)) / 2;
      base.energy[y * W + x] = static_cast<float>(gx * gx + gy * gy);
    }
  levels_.push_back(std::move(base));
  while (levels_.back().width > 1 || levels_.back().height > 1) {
    const Level& below = levels_.back();
    const auto bw = static_cast<std::size_t>(below.width), bh = static_cast<std::size_t>(below.height);
    Level up;
    up.width = (below.width + 1) / 2;
    up.height = (below.height + 1) / 2;
    const auto uw = static_cast<std::size_t>(up.width), uh = static_cast<std::size_t>(up.height);
    up.energy.resize(uw * uh);
    for (std::size_t y = 0; y < uh; ++y)
      for (std::size_t x = 0; x < uw; ++x) {
        double sum = 0;  // the block's texels that exist (an odd size's last column or row: one)
        for (std::size_t dy = 0; dy < 2; ++dy)
          for (std::size_t dx = 0; dx < 2; ++dx) {
            const std::size_t sx = 2 * x + dx, sy = 2 * y + dy;
            if (sx < bw && sy < bh) sum += double{below.energy[sy * bw + sx]};
          }
        up.energy[y * uw + x] = static_cast<float>(sum);
      }
    levels_.push_back(std::move(up));
  }
}

double TexturePyramid::texel(int l, int x, int y) const {
  ADM_CHECK(l >= 0 && l < levels(), "texture pyramid: level ", l, " is outside 0..", levels() - 1);
  const Level& L = levels_[static_cast<std::size_t>(l)];
  ADM_CHECK(x >= 0 && x < L.width && y >= 0 && y < L.height, "texture pyramid: texel (", x, ", ", y,
            ") is outside level ", l, " (", L.width, " x ", L.height, ")");
  return L.energy[static_cast<std::size_t>(y) * static_cast<std::size_t>(L.width) + static_cast<std::size_t>(x)];
}

std::size_t TexturePyramid::memory_bytes() const noexcept {
  std::size_t n = 0;
  for (const Level& L : levels_) n += L.energy.size() * sizeof(float);
  return n;
}

double TexturePyramid::density(const Vec2& uv) const noexcept {
  const Vec2 p = texel_point(uv);
  if (!(p.x() >= 0 && p.x() <= width_ && p.y() >= 0 && p.y() <= height_)) return 0;
  const Level& L = levels_.front();
  const double fx = p.x() - 0.5, fy = p.y() - 0.5;
  const double x0 = std::floor(fx), y0 = std::floor(fy);
  const double tx = fx - x0, ty = fy - y0;
  auto at = [&](double x, double y) {
    const auto xi = static_cast<std::size_t>(std::clamp(x, 0.0, double(width_ - 1)));
    const auto yi = static_cast<std::size_t>(std::clamp(y, 0.0, double(height_ - 1)));
    return double{L.energy[yi * static_cast<std::size_t>(width_) + xi]};
  };
  return (1 - ty) * ((1 - tx) * at(x0, y0) + tx * at(x0 + 1, y0)) + ty * ((1 - tx) * at(x0, y0 + 1) + tx * at(x0 + 1, y0 + 1));
}

double TexturePyramid::sum_at(int l, const std::array<Vec2, 3>& p) const {
  if (area2(p[0], p[1], p[2]) == 0) return 0;
  const Level& L = levels_[static_cast<std::size_t>(l)];
  const double s = std::ldexp(1.0, l);
  const Vec2 lo = p[0].cwiseMin(p[1]).cwiseMin(p[2]), hi = p[0].cwiseMax(p[1]).cwiseMax(p[2]);
  // Centres of level-l texels: the middle of the clipped block, (i s + min((i+1) s, W)) / 2;
  // (i + ½) s except the last, whose centre may be nearer: one more column (row) covers it.
  // So at most b / s + 2 columns (rows) are tested.
  const int i0 = clamp_index(std::ceil(lo.x() / s - 0.5), 0, L.width - 1);
  const int i1 = clamp_index(std::floor(hi.x() / s - 0.5) + 1, -1, L.width - 1);
  const int j0 = clamp_index(std::ceil(lo.y() / s - 0.5), 0, L.height - 1);
  const int j1 = clamp_index(std::floor(hi.y() / s - 0.5) + 1, -1, L.height - 1);
  const Inside inside(p);
  auto centre = [s](int i, int n0) { return (i * s + std::min((i + 1) * s, double(n0))) / 2; };
  double sum = 0;
  for (int j = j0; j <= j1; ++j) {
    const double cy = centre(j, height_);
    const float* row = L.energy.data() + static_cast<std::size_t>(j) * static_cast<std::size_t>(L.width);
    for (int i = i0; i <= i1; ++i)
      if (inside.contains({centre(i, width_), cy})) sum += double{row[i]};
  }
  return sum;
}

int TexturePyramid::level_for(const std::array<Vec2, 3>& p, std::size_t max_texels) const {
  const Vec2 lo = p[0].cwiseMin(p[1]).cwiseMin(p[2]), hi = p[0].cwiseMax(p[1]).cwiseMax(p[2]);
  // Only the part of the box over the image holds texels.
  const double bw = std::clamp(hi.x(), 0.0, double(width_)) - std::clamp(lo.x(), 0.0, double(width_));
  const double bh = std::clamp(hi.y(), 0.0, double(height_)) - std::clamp(lo.y(), 0.0, double(height_));
  for (int l = 0; l + 1 < levels(); ++l) {
    const double s = std::ldexp(1.0, l);
    if ((bw / s + 2) * (bh / s + 2) <= double(max_texels)) return l;
  }
  return levels() - 1;
}

double TexturePyramid::small(const std::array<Vec2, 3>& uv, double area) const {
  // The 16 centroids of the 4 x 4 congruent sub-triangles (barycentric a, b on the corners 1, 2).
  constexpr int n = 4;
  double sum = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; i + j < n; ++j) {
      for (int up = 0; up < 2; ++up) {
        if (up == 1 && i + j >= n - 1) continue;
        const double a = (i + (up ? 2.0 : 1.0) / 3) / n, b = (j + (up ? 2.0 : 1.0) / 3) / n;
        sum += density((1 - a - b) * uv[0] + a * uv[1] + b * uv[2]);
      }
    }
  return area * sum / (n * n);
}

namespace {
std::array<Vec2, 3> to_texels(const TexturePyramid& t, const std::array<Vec2, 3>& uv) {
  return {t.texel_point(uv[0]), t.texel_point(uv[1]), t.texel_point(uv[2])};
}
}  // namespace

int TexturePyramid::query_level(const std::array<Vec2, 3>& uv, std::size_t max_texels) const {
  check_corners(uv, "texture query");
  ADM_CHECK(max_texels >= 9, "texture query: max_texels ", max_texels, " is below 9");
  const auto p = to_texels(*this, uv);
  if (std::abs(area2(p[0], p[1], p[2])) / 2 < 4) return -1;
  return level_for(p, max_texels);
}

double TexturePyramid::energy(const std::array<Vec2, 3>& uv, std::size_t max_texels) const {
  check_corners(uv, "texture query");
  ADM_CHECK(max_texels >= 9, "texture query: max_texels ", max_texels, " is below 9");
  const auto p = to_texels(*this, uv);
  const double area = std::abs(area2(p[0], p[1], p[2])) / 2;
  if (area == 0) return 0;
  if (area < 4) return small(uv, area);
  return sum_at(level_for(p, max_texels), p);
}

double TexturePyramid::level_energy(const std::array<Vec2, 3>& uv, int level) const {
  check_corners(uv, "texture query");
  ADM_CHECK(level >= 0 && level < levels(), "texture query: level ", level, " is outside 0..", levels() - 1);
  return sum_at(level, to_texels(*this, uv));
}

std::vector<std::uint8_t> texture_domain_mask(const Mesh& uv_mesh, int width, int height) {
  check_size(width, height, "texture domain mask");
  const auto uv = uv_mesh.find_attribute<Vertex, Vec2>("v:uv");
  ADM_CHECK(uv.has_value(), "texture domain mask: the mesh has no \"v:uv\"");
  const auto W = static_cast<std::size_t>(width), H = static_cast<std::size_t>(height);
  std::vector<std::uint8_t> mask(W * H, 0);
  for (Face f : uv_mesh.faces()) {
    const auto v = uv_mesh.vertices(f);
    std::array<Vec2, 3> p;
    for (std::size_t i = 0; i < 3; ++i) p[i] = {(*uv)[v[i]].x() * width, (1 - (*uv)[v[i]].y()) * height};
    const double a = area2(p[0], p[1], p[2]);
    if (!std::isfinite(a) || a == 0) continue;
    if (a < 0) std::swap(p[1], p[2]);
    const Vec2 lo = p[0].cwiseMin(p[1]).cwiseMin(p[2]), hi = p[0].cwiseMax(p[1]).cwiseMax(p[2]);
    const int x0 = clamp_index(std::ceil(lo.x() - 0.5), 0, width - 1), x1 = clamp_index(std::floor(hi.x() - 0.5), -1, width - 1);
    const int y0 = clamp_index(std::ceil(lo.y() - 0.5), 0, height - 1), y1 = clamp_index(std::floor(hi.y() - 0.5), -1, height - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Vec2 c(x + 0.5, y + 0.5);
        if (area2(p[0], p[1], c) >= 0 && area2(p[1], p[2], c) >= 0 && area2(p[2], p[0], c) >= 0)
          mask[static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x)] = 1;
      }
  }
  return mask;
}

// ---- criterion -----------------------------------------------------------------------------

namespace {

class TextureCriterion final : public Criterion {
 public:
  TextureCriterion(std::shared_ptr<const TexturePyramid> t, const TextureOptions& o) : t_(std::move(t)), o_(o) {}
  std::string name() const override { return "texture"; }
  RankScope rank_scope() const override { return RankScope::kFaces; }
  // The ranks read the (u,v) of the corners only: a new q changes none of them.

  double refine_rank(const DeformableSurface&, const Hierarchy& h, Edge e) override {
    const Mesh& m = h.mesh();
    double r = 0;
    detail::for_each_block_face(m, e, [&](Face f) {
      if (f.idx() >= faces_.size()) faces_.resize(std::size_t(f.idx()) + 64);
      r = std::max(r, root_energy(h, faces_[f.idx()], m.vertices(f)) / o_.threshold);
    });
    return r;
  }

  double simplify_rank(const DeformableSurface&, const Hierarchy& h, Vertex w) override {
    const Mesh& m = h.mesh();
    // The faces the weld restores (stars.h), each in its own cache slot.
    const detail::CoarseFaces c = detail::coarse_faces(m, w);
    if (2 * std::size_t(w.idx()) + 2 > welds_.size()) welds_.resize(2 * std::size_t(w.idx()) + 128);
    double r = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < c.n_faces; ++i) {
      const double root = root_energy(h, welds_[2 * std::size_t(w.idx()) + i], c.faces[i]);
      if (root > 0) r = std::min(r, (1 - o_.hysteresis) * o_.threshold / root);
    }
    return r;
  }

 private:
  struct Cached {
    std::array<Vec2, 3> uv;
    double root = 0;  // √E
    bool valid = false;
  };
  double root_energy(const Hierarchy& h, Cached& c, const std::array<Vertex, 3>& v) {
    const std::array<Vec2, 3> uv{h.uv(v[0]), h.uv(v[1]), h.uv(v[2])};
    if (!c.valid || c.uv != uv) {
      c.uv = uv;
      c.root = std::sqrt(t_->energy(uv, o_.max_texels));
      c.valid = true;
    }
    return c.root;
  }

  std::shared_ptr<const TexturePyramid> t_;
  TextureOptions o_;
  std::vector<Cached> faces_;  // per face index
  std::vector<Cached> welds_;  // per vertex index, two each
};

}  // namespace

std::unique_ptr<Criterion> texture_criterion(std::shared_ptr<const TexturePyramid> pyramid, const TextureOptions& o) {
  ADM_CHECK(pyramid != nullptr, "texture criterion: no texture pyramid");
  ADM_CHECK(std::isfinite(o.threshold) && o.threshold > 0, "texture criterion: the threshold ", o.threshold,
            " must be a positive, finite intensity");
  ADM_CHECK(o.hysteresis >= 0 && o.hysteresis < 1, "texture criterion: the hysteresis ", o.hysteresis,
            " is outside [0, 1)");
  ADM_CHECK(o.max_texels >= 9, "texture criterion: max_texels ", o.max_texels, " is below 9");
  return std::make_unique<TextureCriterion>(std::move(pyramid), o);
}

}  // namespace adm
