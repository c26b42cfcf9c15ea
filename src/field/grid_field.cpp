#include "adm/field/grid_field.h"

#include <array>
#include <algorithm>
#include <exception>
#include <cmath>
#include <limits>

#include "adm/core/check.h"
#include "avx2.h"

namespace adm {

namespace {

// Catmull-Rom weights for the samples at offsets -1, 0, 1, 2 and parameter t in [0, 1].
std::array<double, 4> catmull_rom(double t) {
  const double t2 = t * t, t3 = t2 * t;
  return {0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t), 0.5 * (t3 - t2)};
}

// The cell and the parameter inside it for coordinate x in [0,1] over n samples.
void cell(double x, int n, int& i, double& t) {
  const double s = std::clamp(x, 0.0, 1.0) * (n - 1);
  i = std::min(static_cast<int>(std::floor(s)), n - 2);
  t = s - i;
}

// The 4 x 4 stencil from its first sample (row i - 1, column j - 1), rows w apart:
// v = sum_a wi[a] (sum_b wj[b] r_a[b]), each sum from zero in the order of a and b.
Vec3 stencil(const Vec3* first, std::size_t w, const std::array<double, 4>& wi, const std::array<double, 4>& wj) {
  Vec3 v = Vec3::Zero();
  for (std::size_t a = 0; a < 4; ++a) {
    const Vec3* r = first + a * w;
    Vec3 row = Vec3::Zero();
    for (std::size_t b = 0; b < 4; ++b) row += wj[b] * r[b];
    v += wi[a] * row;
  }
  return v;
}

/// stencil() as GridField::eval_batch's loop takes it.
struct StencilScalar {
  void operator()(const Vec3* first, std::size_t w, const std::array<double, 4>& wi, const std::array<double, 4>& wj,
                  Vec3& out) const {
    out = stencil(first, w, wi, wj);
  }
};

/// GridField::eval_batch's loop for a bicubic grid: the interior points by `stencil_of` (the same
/// sums as eval()'s), the others (the border, the mask, a non-finite uv) by eval(). Always
/// inlined, so that a caller compiled for AVX2 compiles it for AVX2 too.
template <class Stencil>
[[gnu::always_inline]] inline void bicubic_batch(const GridField& g, const Vec3* samples, int h, int w,
                                                 const std::uint8_t* valid, std::span<const Vec2> uv,
                                                 std::span<Vec3> out, Stencil stencil_of) {
  const auto ws = static_cast<std::size_t>(w);
  for (std::size_t k = 0; k < uv.size(); ++k) {
    const Vec2& p = uv[k];
    if (std::isfinite(p.x()) && std::isfinite(p.y())) {
      int i = 0, j = 0;
      double s = 0, t = 0;
      cell(p.y(), h, i, t);
      cell(p.x(), w, j, s);
      if (i >= 1 && i + 2 < h && j >= 1 && j + 2 < w) {
        const std::size_t first = static_cast<std::size_t>(i - 1) * ws + static_cast<std::size_t>(j - 1);
        if (valid == nullptr || valid[first + ws + 1] != 0) {
          stencil_of(samples + first, ws, catmull_rom(t), catmull_rom(s), out[k]);
          continue;
        }
      }
    }
    out[k] = g.eval(p);
  }
}

#if defined(ADM_FIELD_AVX2)
static_assert(sizeof(Vec3) == 3 * sizeof(double) && sizeof(Vec2) == 2 * sizeof(double));
// The same sums with (x, y, z) in the first three lanes of a vector: per lane the same
// multiplications and additions in the same order as stencil() (no FMA: none is enabled here
// and adm_field is built with -ffp-contract=off), so the results are bit-identical. The
// fourth lane holds whatever follows a sample's z and is never stored. The weights are
// wi[a * step] and wj[b * step] (step 1: catmull_rom()'s arrays; step 4: catmull_rom4()'s).
__attribute__((target("avx2"))) inline void stencil_avx2(const Vec3* first, std::size_t w, const double* wi,
                                                         const double* wj, std::size_t step, Vec3& out) {
  const __m256i xyz = _mm256_setr_epi64x(-1, -1, -1, 0);
  __m256d v = _mm256_setzero_pd();
  for (std::size_t a = 0; a < 4; ++a) {
    const double* r = first[a * w].data();
    __m256d row = _mm256_setzero_pd();
    // Samples 0..2 of the row: a plain load of four doubles, whose fourth is the next sample's x
    // (in the stencil, so finite; its lane is never stored). Sample 3: masked, its fourth
    // double may be a sample outside the stencil (masked, any value) or past the grid's end.
    for (std::size_t b = 0; b < 3; ++b)
      row = _mm256_add_pd(row, _mm256_mul_pd(_mm256_set1_pd(wj[b * step]), _mm256_loadu_pd(r + 3 * b)));
    row = _mm256_add_pd(row, _mm256_mul_pd(_mm256_set1_pd(wj[3 * step]), _mm256_maskload_pd(r + 9, xyz)));
    v = _mm256_add_pd(v, _mm256_mul_pd(_mm256_set1_pd(wi[a * step]), row));
  }
  _mm256_maskstore_pd(out.data(), xyz, v);
}

/// stencil_avx2 as bicubic_batch() takes it (for the points past the last group of four).
struct StencilAvx2 {
  __attribute__((target("avx2"))) void operator()(const Vec3* first, std::size_t w, const std::array<double, 4>& wi,
                                                  const std::array<double, 4>& wj, Vec3& out) const {
    stencil_avx2(first, w, wi.data(), wj.data(), 1, out);
  }
};

// cell() for four coordinates, one per lane, all finite: per lane the operations of cell() in
// its order, so i and t are bit for bit cell()'s. std::clamp(x, 0.0, 1.0) is
// x < 0 ? 0 : (1 < x ? 1 : x), and _mm256_max_pd(a, b) is a > b ? a : b, _mm256_min_pd(a, b)
// a < b ? a : b: so min(1, max(0, x)) is the clamp, -0 kept as -0 as std::clamp keeps it. The
// floor of s in [0, n - 1] is an integer that converts to int exactly; the min with n - 2 is
// taken on the ints and t = s - double(i) as in cell() (the conversion to int turns a floor
// of -0 into 0, so t = -0 - 0 = -0 there as here).
__attribute__((target("avx2"))) inline __m128i cell4(__m256d x, int n, __m256d& t) {
  const __m256d c = _mm256_min_pd(_mm256_set1_pd(1.0), _mm256_max_pd(_mm256_setzero_pd(), x));
  const __m256d s = _mm256_mul_pd(c, _mm256_set1_pd(static_cast<double>(n - 1)));
  const __m256d f = _mm256_round_pd(s, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  const __m128i i = _mm_min_epi32(_mm256_cvttpd_epi32(f), _mm_set1_epi32(n - 2));
  t = _mm256_sub_pd(s, _mm256_cvtepi32_pd(i));
  return i;
}

// catmull_rom() for four parameters, one per lane: w[4 * b + lane] is weight b. Per lane the
// operations of catmull_rom() in C++'s order (left to right, unary minus a sign flip, the
// integer constants converted to double), so the weights are bit for bit catmull_rom()'s.
__attribute__((target("avx2"))) inline void catmull_rom4(__m256d t, double* w) {
  const __m256d neg = _mm256_set1_pd(-0.0), half = _mm256_set1_pd(0.5), two = _mm256_set1_pd(2);
  const __m256d t2 = _mm256_mul_pd(t, t), t3 = _mm256_mul_pd(t2, t);
  // Weight 0: 0.5 * (-t3 + 2 * t2 - t), that is 0.5 * (((-t3) + (2 * t2)) - t).
  const __m256d w0 = _mm256_sub_pd(_mm256_add_pd(_mm256_xor_pd(t3, neg), _mm256_mul_pd(two, t2)), t);
  // Weight 1: 0.5 * (((3 * t3) - (5 * t2)) + 2).
  const __m256d w1 = _mm256_add_pd(_mm256_sub_pd(_mm256_mul_pd(_mm256_set1_pd(3), t3), _mm256_mul_pd(_mm256_set1_pd(5), t2)), two);
  // Weight 2: 0.5 * ((((-3) * t3) + (4 * t2)) + t).
  const __m256d w2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_set1_pd(-3), t3), _mm256_mul_pd(_mm256_set1_pd(4), t2)), t);
  // Weight 3: 0.5 * (t3 - t2).
  const __m256d w3 = _mm256_sub_pd(t3, t2);
  _mm256_store_pd(w, _mm256_mul_pd(half, w0));
  _mm256_store_pd(w + 4, _mm256_mul_pd(half, w1));
  _mm256_store_pd(w + 8, _mm256_mul_pd(half, w2));
  _mm256_store_pd(w + 12, _mm256_mul_pd(half, w3));
}

/// GridField::eval_batch's bicubic loop compiled for AVX2: bicubic_batch()'s decisions and
/// sums, with the cells and the weights of four points at a time in the lanes of cell4() and
/// catmull_rom4() (bit for bit cell()'s and catmull_rom()'s), then for each of the four in
/// order stencil_avx2 or eval(), as bicubic_batch() chooses; the last size % 4 points by
/// bicubic_batch() itself. A point with a non-finite coordinate has both its lanes set to 0
/// before any arithmetic (no invalid operation, no out-of-range conversion) and goes to
/// eval(), which throws for it.
__attribute__((target("avx2"))) void bicubic_batch_avx2(const GridField& g, const Vec3* samples, int h, int w,
                                                         const std::uint8_t* valid, std::span<const Vec2> uv,
                                                         std::span<Vec3> out) {
  const auto ws = static_cast<std::size_t>(w);
  const std::size_t n4 = uv.size() - uv.size() % 4;
  const __m256d inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
  const __m256d abs = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff));
  const __m128i lo = _mm_setzero_si128(), hi_i = _mm_set1_epi32(h - 2), hi_j = _mm_set1_epi32(w - 2);
  alignas(32) double wi[16], wj[16];
  alignas(16) int ci[4], cj[4];
  for (std::size_t k = 0; k < n4; k += 4) {
    // (x0 y0 x1 y1), (x2 y2 x3 y3) -> (x0 x1 x2 x3), (y0 y1 y2 y3).
    const __m256d p01 = _mm256_loadu_pd(uv[k].data()), p23 = _mm256_loadu_pd(uv[k + 2].data());
    __m256d x = _mm256_permute4x64_pd(_mm256_unpacklo_pd(p01, p23), 0xd8);
    __m256d y = _mm256_permute4x64_pd(_mm256_unpackhi_pd(p01, p23), 0xd8);
    // |x| < inf is false for an infinity and (quietly) for a quiet NaN; a signaling NaN raises
    // FE_INVALID here as it does in std::isfinite, in bicubic_batch() and eval().
    const __m256d finite = _mm256_and_pd(_mm256_cmp_pd(_mm256_and_pd(x, abs), inf, _CMP_LT_OQ),
                                         _mm256_cmp_pd(_mm256_and_pd(y, abs), inf, _CMP_LT_OQ));
    x = _mm256_and_pd(x, finite);
    y = _mm256_and_pd(y, finite);
    __m256d t, s;
    const __m128i i = cell4(y, h, t), j = cell4(x, w, s);
    // 1 <= i and i + 2 < h, that is i < h - 2 (i <= h - 2, no overflow); the same for j.
    const __m128i inside = _mm_and_si128(_mm_and_si128(_mm_cmpgt_epi32(i, lo), _mm_cmpgt_epi32(hi_i, i)),
                                         _mm_and_si128(_mm_cmpgt_epi32(j, lo), _mm_cmpgt_epi32(hi_j, j)));
    const int ok = _mm256_movemask_pd(finite) & _mm_movemask_ps(_mm_castsi128_ps(inside));
    catmull_rom4(t, wi);
    catmull_rom4(s, wj);
    _mm_store_si128(reinterpret_cast<__m128i*>(ci), i);
    _mm_store_si128(reinterpret_cast<__m128i*>(cj), j);
    for (std::size_t l = 0; l < 4; ++l) {
      if ((ok >> l) & 1) {
        const std::size_t first = static_cast<std::size_t>(ci[l] - 1) * ws + static_cast<std::size_t>(cj[l] - 1);
        if (valid == nullptr || valid[first + ws + 1] != 0) {
          stencil_avx2(samples + first, ws, wi + l, wj + l, 4, out[k + l]);
          continue;
        }
      }
      out[k + l] = g.eval(uv[k + l]);
    }
  }
  bicubic_batch(g, samples, h, w, valid, uv.subspan(n4), out.subspan(n4), StencilAvx2{});
}
#endif

}  // namespace

GridField::GridField(int height, int width, std::vector<Vec3> samples, Interpolation interpolation,
                     std::vector<std::uint8_t> mask)
    : h_(height), w_(width), s_(std::move(samples)), interp_(interpolation), mask_(std::move(mask)) {
  ADM_CHECK(h_ >= 2 && w_ >= 2, "grid field: ", h_, " x ", w_, " samples; at least 2 x 2 are needed");
  const std::size_t n = static_cast<std::size_t>(h_) * static_cast<std::size_t>(w_);
  ADM_CHECK(s_.size() == n, "grid field: ", s_.size(), " samples for a ", h_, " x ", w_, " grid");
  ADM_CHECK(mask_.empty() || mask_.size() == n, "grid field: a mask of ", mask_.size(), " entries for ", n, " samples");
  for (int i = 0; i < h_; ++i)
    for (int j = 0; j < w_; ++j)
      ADM_CHECK(!sample_valid(i, j) || sample(i, j).allFinite(), "grid field: sample (row ", i, ", column ", j,
                ") is not finite");
  if (!mask_.empty() && interp_ == Interpolation::kBicubic) {
    stencil_valid_.assign(n, 0);
    for (int i = 1; i + 2 < h_; ++i)
      for (int j = 1; j + 2 < w_; ++j) {
        bool all = true;
        for (int a = i - 1; a <= i + 2; ++a)
          for (int b = j - 1; b <= j + 2; ++b) all = all && sample_valid(a, b);
        stencil_valid_[static_cast<std::size_t>(i) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(j)] = all ? 1 : 0;
      }
  }
}

bool GridField::sample_valid(int i, int j) const {
  return mask_.empty() || mask_[static_cast<std::size_t>(i) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(j)] != 0;
}

Vec3 GridField::at_extended(int i, int j) const {
  // Extrapolate one step beyond an edge: quadratically from the last three samples (which
  // keeps the bicubic's third order), linearly when there are only two.
  const auto extend = [](int k, int n, int& k0, int& k1, int& k2, int& mode) {
    if (k < 0) { k0 = 0; k1 = 1; k2 = 2; mode = n >= 3 ? 2 : 1; }
    else if (k >= n) { k0 = n - 1; k1 = n - 2; k2 = n - 3; mode = n >= 3 ? 2 : 1; }
    else { k0 = k; mode = 0; }
  };
  int i0 = 0, i1 = 0, i2 = 0, mi = 0, j0 = 0, j1 = 0, j2 = 0, mj = 0;
  extend(i, h_, i0, i1, i2, mi);
  extend(j, w_, j0, j1, j2, mj);
  const auto along_j = [&](int r) -> Vec3 {
    if (mj == 0) return sample(r, j0);
    if (mj == 1) return 2 * sample(r, j0) - sample(r, j1);
    return 3 * sample(r, j0) - 3 * sample(r, j1) + sample(r, j2);
  };
  if (mi == 0) return along_j(i0);
  if (mi == 1) return 2 * along_j(i0) - along_j(i1);
  return 3 * along_j(i0) - 3 * along_j(i1) + along_j(i2);
}

bool GridField::is_valid(const Vec2& uv) const {
  if (!std::isfinite(uv.x()) || !std::isfinite(uv.y())) return false;
  if (mask_.empty()) return true;
  int i, j;
  double s, t;
  cell(uv.y(), h_, i, t);
  cell(uv.x(), w_, j, s);
  // The samples eval() reads: the 2 x 2 cell, or the 4 x 4 stencil whose rows / columns past
  // an edge are extrapolated from the three nearest the edge.
  const auto range = [this](int k, int n, int& lo, int& hi) {
    if (interp_ == Interpolation::kBilinear) { lo = k; hi = k + 1; return; }
    lo = k - 1;
    hi = k + 2;
    if (lo < 0) { lo = 0; hi = std::max(hi, std::min(2, n - 1)); }
    if (hi > n - 1) { hi = n - 1; lo = std::min(lo, std::max(0, n - 3)); }
  };
  int i0, i1, j0, j1;
  range(i, h_, i0, i1);
  range(j, w_, j0, j1);
  for (int a = i0; a <= i1; ++a)
    for (int b = j0; b <= j1; ++b)
      if (!sample_valid(a, b)) return false;
  return true;
}

Vec3 GridField::eval(const Vec2& uv) const {
  ADM_CHECK(std::isfinite(uv.x()) && std::isfinite(uv.y()), "grid field evaluated at a non-finite (u,v)");
  int i, j;
  double s, t;
  cell(uv.y(), h_, i, t);
  cell(uv.x(), w_, j, s);
  if (interp_ == Interpolation::kBicubic && i >= 1 && i + 2 < h_ && j >= 1 && j + 2 < w_) {
    // Inside: the whole 4 x 4 stencil is samples (no extrapolation); the same sums, in the
    // same order, as the general path below.
    const auto w = static_cast<std::size_t>(w_);
    const std::size_t first = static_cast<std::size_t>(i - 1) * w + static_cast<std::size_t>(j - 1);
    if (!mask_.empty()) {
      bool all = true;
      for (std::size_t a = 0; a < 4; ++a)
        for (std::size_t b = 0; b < 4; ++b) all &= mask_[first + a * w + b] != 0;
      ADM_CHECK(all, "grid field: no data at (u,v) = (", uv.x(), ", ", uv.y(), ") (masked)");
    }
    return stencil(s_.data() + first, w, catmull_rom(t), catmull_rom(s));
  }
  if (!mask_.empty()) ADM_CHECK(is_valid(uv), "grid field: no data at (u,v) = (", uv.x(), ", ", uv.y(), ") (masked)");
  if (interp_ == Interpolation::kBilinear) {
    return (1 - t) * ((1 - s) * sample(i, j) + s * sample(i, j + 1)) + t * ((1 - s) * sample(i + 1, j) + s * sample(i + 1, j + 1));
  }
  const auto wi = catmull_rom(t), wj = catmull_rom(s);
  Vec3 v = Vec3::Zero();
  for (int a = 0; a < 4; ++a) {
    Vec3 row = Vec3::Zero();
    for (int b = 0; b < 4; ++b) row += wj[static_cast<std::size_t>(b)] * at_extended(i - 1 + a, j - 1 + b);
    v += wi[static_cast<std::size_t>(a)] * row;
  }
  return v;
}

void GridField::eval_batch(std::span<const Vec2> uv, std::span<Vec3> out) const {
  ADM_CHECK(uv.size() == out.size(), "eval_batch: ", uv.size(), " points but room for ", out.size(), " values");
  if (interp_ != Interpolation::kBicubic) {
    for (std::size_t k = 0; k < uv.size(); ++k) out[k] = eval(uv[k]);
    return;
  }
  const std::uint8_t* valid = mask_.empty() ? nullptr : stencil_valid_.data();
#if defined(ADM_FIELD_AVX2)
  if (detail::has_avx2()) {
    bicubic_batch_avx2(*this, s_.data(), h_, w_, valid, uv, out);
    return;
  }
#endif
  bicubic_batch(*this, s_.data(), h_, w_, valid, uv, out, StencilScalar{});
}

std::shared_ptr<const GridField> GridField::bake(const VectorField& field, int height, int width,
                                                 Interpolation interpolation) {
  ADM_CHECK(height >= 2 && width >= 2 && height <= 16384 && width <= 16384, "bake: a ", height, " x ", width,
            " grid is outside 2 .. 16384 per side");
  std::vector<Vec3> samples(static_cast<std::size_t>(height) * static_cast<std::size_t>(width), Vec3::Zero());
  std::vector<std::uint8_t> mask(samples.size(), 1);
  std::exception_ptr error;
  // Rows in parallel: eval() is const and fields are safe to evaluate concurrently.
#pragma omp parallel for schedule(dynamic, 4)
  for (int i = 0; i < height; ++i)
    for (int j = 0; j < width; ++j) {
      const std::size_t k = static_cast<std::size_t>(i) * static_cast<std::size_t>(width) + static_cast<std::size_t>(j);
      try {
        samples[k] = field.eval(Vec2(double(j) / (width - 1), double(i) / (height - 1)));
      } catch (const InvalidInput&) {
        mask[k] = 0;
      } catch (...) {  // anything else leaves the parallel loop on the calling thread
#pragma omp critical(adm_bake_error)
        if (!error) error = std::current_exception();
      }
    }
  if (error) std::rethrow_exception(error);
  if (std::find(mask.begin(), mask.end(), 0) == mask.end()) mask.clear();
  return std::make_shared<GridField>(height, width, std::move(samples), interpolation, std::move(mask));
}

}  // namespace adm
