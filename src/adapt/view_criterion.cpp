#include "adm/adapt/view_criterion.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <vector>

#include "adm/core/check.h"
#include "adm/field/sampled_model.h"
#include "stars.h"

namespace adm {

namespace {

/// The samples of a triangle: the 2^k lattice (corners included) then the sub-triangle
/// centroids, as barycentric weights; and the lattice's sub-triangles as index triples,
/// counter-clockwise like the triangle.
struct ViewRule {
  std::vector<std::array<double, 3>> weights;
  std::vector<std::array<std::uint32_t, 3>> cells;
  std::vector<std::array<std::uint32_t, 2>> neighbours;  // pairs of cells sharing an edge
  // The weights again as structure of arrays, padded to a multiple of kPad with copies of
  // point 0's (a repeated sample leaves the maximum unchanged): the error loop streams them.
  std::vector<double> w0, w1, w2;
  [[nodiscard]] std::size_t size() const noexcept { return weights.size(); }
  [[nodiscard]] std::size_t padded() const noexcept { return w0.size(); }
};

constexpr std::size_t kPad = 4;  // doubles per AVX2 vector

const ViewRule& view_rule(int k) {
  static const std::array<ViewRule, 5> rules = [] {
    std::array<ViewRule, 5> r;
    for (int level = 1; level <= 4; ++level) {
      const int n = 1 << level;
      ViewRule& q = r[std::size_t(level)];
      std::vector<std::uint32_t> index(std::size_t((n + 1) * (n + 1)), 0);
      auto id = [&](int i, int j) -> std::uint32_t& { return index[std::size_t(i * (n + 1) + j)]; };
      for (int i = 0; i <= n; ++i)
        for (int j = 0; i + j <= n; ++j) {
          id(i, j) = static_cast<std::uint32_t>(q.weights.size());
          const double a = double(i) / n, b = double(j) / n;
          q.weights.push_back({1 - a - b, a, b});
        }
      for (int i = 0; i < n; ++i)
        for (int j = 0; i + j < n; ++j) {
          q.cells.push_back({id(i, j), id(i + 1, j), id(i, j + 1)});
          if (i + j < n - 1) q.cells.push_back({id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
        }
      // Cells sharing an edge: the up cell (i, j) and the down cells (i, j), (i - 1, j),
      // (i, j - 1), found by their shared corner pairs.
      for (std::uint32_t a = 0; a < q.cells.size(); ++a)
        for (std::uint32_t b = a + 1; b < q.cells.size(); ++b) {
          int shared = 0;
          for (std::uint32_t x : q.cells[a])
            for (std::uint32_t y : q.cells[b]) shared += x == y;
          if (shared == 2) q.neighbours.push_back({a, b});
        }
      for (const auto& c : q.cells) {
        std::array<double, 3> w{};
        for (std::size_t x = 0; x < 3; ++x) w[x] = (q.weights[c[0]][x] + q.weights[c[1]][x] + q.weights[c[2]][x]) / 3;
        q.weights.push_back(w);
      }
      const std::size_t padded = (q.weights.size() + kPad - 1) / kPad * kPad;
      for (std::size_t i = 0; i < padded; ++i) {
        const auto& w = q.weights[i < q.weights.size() ? i : 0];
        q.w0.push_back(w[0]);
        q.w1.push_back(w[1]);
        q.w2.push_back(w[2]);
      }
    }
    return r;
  }();
  return rules[std::size_t(k)];
}

void check_options(const ViewOptions& o) {
  ADM_CHECK(std::isfinite(o.pixels) && o.pixels > 0, "view criterion: the pixel threshold ", o.pixels,
            " must be positive and finite");
  ADM_CHECK(o.silhouette_margin >= 0 && o.silhouette_margin < std::numbers::pi / 2,
            "view criterion: the silhouette margin ", o.silhouette_margin, " is outside [0, pi/2) radians");
  ADM_CHECK(o.hysteresis >= 0 && o.hysteresis < 1, "view criterion: the hysteresis ", o.hysteresis,
            " is outside [0, 1)");
  ADM_CHECK(o.quadrature_level >= 1 && o.quadrature_level <= 4, "view criterion: the quadrature level ",
            o.quadrature_level, " is outside [1, 4]");
}

Vec2 at(const std::array<double, 3>& w, const std::array<Vec2, 3>& uv) { return w[0] * uv[0] + w[1] * uv[1] + w[2] * uv[2]; }

// x86-64 with ifunc: the per-sample loops also in an AVX2 version, chosen when the library
// loads (as src/field/sampled_model.cpp's; AVX2 without FMA, so both versions do the same
// double operations). Clang refuses target_clones with noinline: it has them only without.
#if defined(__x86_64__) && defined(__clang__) && defined(__ELF__)
#define ADM_VIEW_CLONES __attribute__((target_clones("avx2", "default")))
#elif defined(__x86_64__) && defined(__GNUC__) && defined(__ELF__)
#define ADM_VIEW_CLONES __attribute__((target_clones("avx2", "default"), noinline))
#else
#define ADM_VIEW_CLONES
#endif

/// The camera's quantities every classification needs.
struct View {
  ViewCamera camera;
  std::array<FrustumPlane, 5> planes;
  Vec3 centre;
  double margin = 0;
  double sin_margin = 0;
  std::array<double, 9> r{};  // R, row-major
  explicit View(const ViewCamera& c, double m)
      : camera(c), planes(frustum_planes(c)), centre(c.centre()), margin(m), sin_margin(std::sin(m)) {
    for (Eigen::Index i = 0; i < 3; ++i)
      for (Eigen::Index j = 0; j < 3; ++j) r[std::size_t(3 * i + j)] = c.rotation(i, j);
  }
};

/// Triangle (a, b, c) seen from the centre: n . to and the lengths |n|, |to| (n the
/// counter-clockwise normal, to from the centroid to the centre).
struct Facing {
  double dot = 0, ln = 0, lt = 0;
  Facing(const Vec3& centre, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 n = (b - a).cross(c - a);
    const Vec3 to = centre - (a + b + c) / 3;
    ln = n.norm();
    lt = to.norm();
    dot = n.dot(to);
  }
  /// True if the triangle faces away by more than `margin` (radians; sin_margin = its sine).
  /// A degenerate one faces nowhere: not away.
  [[nodiscard]] bool away(double margin, double sin_margin) const {
    if (margin >= std::numbers::pi / 2) return false;
    if (!(ln > 0) || !(lt > 0)) return false;
    return dot < -sin_margin * ln * lt;
  }
};

double angle(const Vec3& a, const Vec3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

/// classify()'s buffers: camera-space samples (structure of arrays, padded like the rule's
/// weights), cell normals and facings.
struct Scratch {
  std::vector<double> x, y, z, e;
  std::vector<Vec3> normals;
  std::vector<Facing> facings;
};

/// The kept samples' precision: float, the precision of the SampledModel they come from (its
/// bound, about 1e-7 of the surface's size, is of the order of a float's rounding of a
/// coordinate), half double's memory traffic when set_view re-projects them all.
using Sample = float;

/// X = R S + t for the `padded` samples S (Samples' layout) into x[], y[], z[], in double.
ADM_VIEW_CLONES void to_camera(const double* r, const double* t, const Sample* __restrict S, std::size_t padded,
                               double* __restrict x, double* __restrict y, double* __restrict z) {
  const double r0 = r[0], r1 = r[1], r2 = r[2], r3 = r[3], r4 = r[4], r5 = r[5], r6 = r[6], r7 = r[7], r8 = r[8];
  const double t0 = t[0], t1 = t[1], t2 = t[2];
  const Sample* __restrict Sx = S;
  const Sample* __restrict Sy = S + padded;
  const Sample* __restrict Sz = S + 2 * padded;
  for (std::size_t i = 0; i < padded; ++i) {
    const double sx = Sx[i], sy = Sy[i], sz = Sz[i];
    x[i] = r0 * sx + r1 * sy + r2 * sz + t0;
    y[i] = r3 * sx + r4 * sy + r5 * sz + t1;
    z[i] = r6 * sx + r7 * sy + r8 * sz + t2;
  }
}

/// A triangle's world-space samples as structure of arrays: x[padded], y[padded], z[padded]
/// (the rule's points, then copies of point 0 up to the rule's padded size).
void to_samples(const Vec3* in, std::size_t n, std::size_t padded, Sample* out) {
  for (std::size_t i = 0; i < padded; ++i) {
    const Vec3& p = in[i < n ? i : 0];
    out[i] = static_cast<Sample>(p.x());
    out[padded + i] = static_cast<Sample>(p.y());
    out[2 * padded + i] = static_cast<Sample>(p.z());
  }
}

// kPad doubles, for the maximum's partial maxima (GCC's and Clang's vector extension:
// SSE2 pairs in the default version, one AVX2 register in the other).
typedef double Lanes __attribute__((vector_size(kPad * sizeof(double))));

/// The largest squared projected error / f^2 over the samples (x, y, z camera space) of
/// the flat triangle with camera-space corners Y (3 x, y, z triples): the flat point of
/// sample i is the weights' combination of the corners (the map is affine), and the two
/// pixels' difference is taken over one division, f (X_xy w_Y - Y_xy w_X) / (w_X w_Y), the
/// depths w clamped to the near plane as ViewCamera::pixel does. No early exits; the
/// errors go to e[] and their maximum is taken in kPad partial maxima by compare-select
/// (which skips NaN as std::max(e2, v) does; no reassociation, no -ffast-math needed).
ADM_VIEW_CLONES double max_error2(const double* __restrict w0, const double* __restrict w1,
                                  const double* __restrict w2, const double* Yc, const double* __restrict x,
                                  const double* __restrict y, const double* __restrict z, std::size_t padded,
                                  double near, double* __restrict e) {
  const double y0x = Yc[0], y0y = Yc[1], y0z = Yc[2], y1x = Yc[3], y1y = Yc[4], y1z = Yc[5], y2x = Yc[6],
               y2y = Yc[7], y2z = Yc[8];
  for (std::size_t k = 0; k < padded; ++k) {
    const double fx = w0[k] * y0x + w1[k] * y1x + w2[k] * y2x;
    const double fy = w0[k] * y0y + w1[k] * y1y + w2[k] * y2y;
    const double fz = w0[k] * y0z + w1[k] * y1z + w2[k] * y2z;
    const double wx = std::max(-z[k], near), wy = std::max(-fz, near);
    const double dx = x[k] * wy - fx * wx, dy = y[k] * wy - fy * wx;
    const double inv = 1 / (wx * wy);
    e[k] = (dx * dx + dy * dy) * (inv * inv);
  }
  Lanes m{};
  for (std::size_t k = 0; k < padded; k += kPad) {
    Lanes v;
    std::memcpy(&v, e + k, sizeof v);
    m = m < v ? v : m;
  }
  double e2 = 0;
  for (std::size_t j = 0; j < kPad; ++j) e2 = std::max(e2, m[j]);
  return e2;
}

/// Asks for the cache lines of a triangle's samples S (`padded` points) at once: they are
/// mostly in memory when set_view reaches them (768 bytes at k = 2), and one request per
/// line keeps the misses in flight together rather than one after another.
inline void prefetch(const Sample* S, std::size_t padded) {
  const char* b = reinterpret_cast<const char*>(S);
  const std::size_t bytes = 3 * padded * sizeof(Sample);
  for (std::size_t o = 0; o < bytes; o += 64) __builtin_prefetch(b + o);
  if (bytes > 0) __builtin_prefetch(b + bytes - 1);
}

/// The rule applied to the samples S (world space, to_samples' layout) of a triangle with corners p.
ViewError classify(const View& v, const ViewRule& q, const Sample* Sw, const std::array<Vec3, 3>& p,
                   Scratch& scratch) {
  ViewError out;
  const ViewCamera& c = v.camera;
  const std::size_t n = q.size(), padded = q.padded();
  scratch.x.resize(padded);
  scratch.y.resize(padded);
  scratch.z.resize(padded);
  scratch.e.resize(padded);
  double* x = scratch.x.data();
  double* y = scratch.y.data();
  double* z = scratch.z.data();
  to_camera(v.r.data(), c.translation.data(), Sw, padded, x, y, z);
  const auto S = [Sw, padded](std::uint32_t i) {
    return Vec3(double(Sw[i]), double(Sw[padded + i]), double(Sw[2 * padded + i]));
  };
  for (const FrustumPlane& pl : v.planes) {
    // Sample 0 inside (almost always, for a visible face) settles the plane at once.
    const double ax = pl.a.x(), ay = pl.a.y(), az = pl.a.z(), d = pl.d;
    bool all_out = true;
    for (std::size_t i = 0; i < n && all_out; ++i) all_out = ax * x[i] + ay * y[i] + az * z[i] + d < 0;
    if (all_out) {
      out.outside = true;
      return out;
    }
  }
  // The sampled surface's normal turns by up to ω between neighbouring cells, so inside a
  // cell it may be up to about ω from the cell's: each cell must face away by δ + ω. A cell
  // not away by δ is not away by δ + ω >= δ either, so ω is computed only when every cell is.
  bool away = Facing(v.centre, p[0], p[1], p[2]).away(v.margin, v.sin_margin);
  if (away) {
    std::vector<Facing>& facings = scratch.facings;
    facings.clear();
    for (std::size_t k = 0; k < q.cells.size() && away; ++k) {
      const auto& t = q.cells[k];
      facings.emplace_back(v.centre, S(t[0]), S(t[1]), S(t[2]));
      away = facings.back().away(v.margin, v.sin_margin);
    }
  }
  if (away) {
    std::vector<Vec3>& normals = scratch.normals;
    normals.resize(q.cells.size());
    for (std::size_t k = 0; k < q.cells.size(); ++k) {
      const auto& t = q.cells[k];
      const Vec3 s0 = S(t[0]);
      normals[k] = (S(t[1]) - s0).cross(S(t[2]) - s0);
    }
    double omega = 0;
    for (const auto& [a, b] : q.neighbours) omega = std::max(omega, angle(normals[a], normals[b]));
    const double margin = v.margin + omega, sin_margin = std::sin(margin);
    for (std::size_t k = 0; k < q.cells.size() && away; ++k) away = scratch.facings[k].away(margin, sin_margin);
  }
  if (away) {
    out.back_facing = true;
    return out;
  }
  std::array<double, 9> Y{};
  for (std::size_t k = 0; k < 3; ++k) {
    const Vec3 yk = c.to_camera(p[k]);
    for (std::size_t j = 0; j < 3; ++j) Y[3 * k + j] = yk[Eigen::Index(j)];
  }
  const double e2 = max_error2(q.w0.data(), q.w1.data(), q.w2.data(), Y.data(), x, y, z, padded, c.near,
                               scratch.e.data());
  out.pixels = c.focal * std::sqrt(e2);
  return out;
}

class ViewCriterion final : public Criterion {
 public:
  ViewCriterion(const ViewCamera& camera, const ViewOptions& o)
      : o_(o), rule_(&view_rule(o.quadrature_level)), view_(camera, o.silhouette_margin) {}
  std::string name() const override { return "view"; }
  RankScope rank_scope() const override { return RankScope::kFaces; }
  bool is_view_dependent() const override { return true; }
  void set_view(const ViewCamera& camera) override { view_ = View(camera, o_.silhouette_margin); }
  void invalidate() override {
    if (++epoch_ == 0) {  // wrapped: forget every key
      for (Key& k : faces_.keys) k.epoch = 0;
      for (Key& k : welds_.keys) k.epoch = 0;
      epoch_ = 1;
    }
  }

  double refine_rank(const DeformableSurface& s, const Hierarchy& h, Edge e) override {
    const Mesh& m = h.mesh();
    // Each face's samples are found (and their cache lines requested) before either is
    // classified, so the two triangles' misses overlap.
    std::array<const Sample*, 2> S{};
    std::array<std::array<Vertex, 3>, 2> vs{};
    std::array<std::uint32_t, 2> slots{};
    std::size_t n = 0;
    detail::for_each_block_face(m, e, [&](Face f) {
      vs[n] = m.vertices(f);
      slots[n] = f.idx();
      samples(s, h, faces_, slots[n], vs[n]);
      ++n;
    });
    for (std::size_t i = 0; i < n; ++i) {  // after every samples(): it may move the store
      S[i] = faces_.values.data() + std::size_t(slots[i]) * 3 * rule_->padded();
      prefetch(S[i], rule_->padded());
    }
    double r = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const auto& v = vs[i];
      const ViewError err = classify(view_, *rule_, S[i], {m.point(v[0]), m.point(v[1]), m.point(v[2])}, scratch_);
      if (!err.outside && !err.back_facing) r = std::max(r, err.pixels / o_.pixels);
    }
    return r;
  }

  double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) override {
    const Mesh& m = h.mesh();
    // The faces the weld restores (stars.h); every restored face's samples first, then the
    // classifications, as in refine_rank.
    const detail::CoarseFaces c = detail::coarse_faces(m, w);
    std::array<const Sample*, 2> S{};
    const auto& vs = c.faces;
    const std::size_t n = c.n_faces;
    for (std::size_t i = 0; i < n; ++i) samples(s, h, welds_, 2 * w.idx() + std::uint32_t(i), vs[i]);
    for (std::size_t i = 0; i < n; ++i) {  // after every samples(): it may move the store
      S[i] = welds_.values.data() + (std::size_t(2) * w.idx() + i) * 3 * rule_->padded();
      prefetch(S[i], rule_->padded());
    }
    double r = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < n; ++i) {
      const auto& v = vs[i];
      const ViewError err = classify(view_, *rule_, S[i], {m.point(v[0]), m.point(v[1]), m.point(v[2])}, scratch_);
      if (err.outside || err.back_facing) continue;
      r = std::min(r, err.pixels > 0 ? (1 - o_.hysteresis) * o_.pixels / err.pixels
                                     : std::numeric_limits<double>::infinity());
    }
    return r;
  }

 private:
  struct Key {
    std::array<Vec2, 3> uv;
    bool held = false;        // the samples of uv are in the store's SampledModel
    std::uint32_t epoch = 0;  // the q of `values` (0: none; epoch_ starts at 1)
  };
  /// Triangles kept per slot: keys, their samples (slot k's rule point i in SampledModel
  /// slot k n + i) and S there at the key's epoch (values[3 k m, 3 (k + 1) m), m the rule's
  /// padded size, in to_samples' layout, for classify to stream).
  struct Store {
    std::vector<Key> keys;
    std::unique_ptr<SampledModel> model;
    std::vector<Sample> values;
  };

  /// The samples of the triangle with corners v kept in `slot` of `store`: taken anew (the
  /// fields sampled at the rule's points into the store's SampledModel) unless the slot holds
  /// the same (u,v) corners; re-evaluated from those samples once per q.
  const Sample* samples(const DeformableSurface& s, const Hierarchy& h, Store& store, std::uint32_t slot,
                        const std::array<Vertex, 3>& v) {
    const std::size_t n = rule_->size(), stride = 3 * rule_->padded();
    if (!store.model) {
      store.model = std::make_unique<SampledModel>(s.model(), SampledModelOptions{1});
      model_ = &s.model();
    }
    ADM_ASSERT(model_ == &s.model());
    if (slot >= store.keys.size()) {
      store.keys.resize(std::max<std::size_t>(std::size_t(slot) + 1, 2 * store.keys.size()));
      store.values.resize(store.keys.size() * stride);
    }
    Key& key = store.keys[slot];
    const std::array<Vec2, 3> uv{h.uv(v[0]), h.uv(v[1]), h.uv(v[2])};
    Sample* out = store.values.data() + std::size_t(slot) * stride;
    const auto first = static_cast<SampledModel::Slot>(std::size_t(slot) * n);
    if (!key.held || key.uv != uv) {
      if (key.held)
        for (std::size_t i = 0; i < n; ++i) store.model->erase(first + static_cast<SampledModel::Slot>(i));
      key.held = false;
      key.epoch = 0;
      slots_.resize(n);
      uvs_.resize(n);
      for (std::size_t i = 0; i < n; ++i) {
        slots_[i] = first + static_cast<SampledModel::Slot>(i);
        uvs_[i] = at(rule_->weights[i], uv);
      }
      store.model->insert(slots_, uvs_);
      key.held = true;
      key.uv = uv;
    }
    if (key.epoch != epoch_) {
      eval_.resize(n);
      store.model->eval_range(s.parameters(), first, eval_);
      to_samples(eval_.data(), n, rule_->padded(), out);
      s.count_field_evaluations(n);
      key.epoch = epoch_;
    }
    return out;
  }

  ViewOptions o_;
  const ViewRule* rule_;
  View view_;
  std::uint32_t epoch_ = 1;
  const Model* model_ = nullptr;
  Store faces_, welds_;  // per face index; per vertex index, two each
  Scratch scratch_;
  std::vector<SampledModel::Slot> slots_;
  std::vector<Vec2> uvs_;
  std::vector<Vec3> eval_;
};

}  // namespace

std::unique_ptr<Criterion> view_criterion(const ViewCamera& camera, const ViewOptions& options) {
  check_view_camera(camera);
  check_options(options);
  return std::make_unique<ViewCriterion>(camera, options);
}

ViewError view_triangle_error(const DeformableSurface& s, const ViewCamera& camera, const std::array<Vec2, 3>& uv,
                              const std::array<Vec3, 3>& p, const ViewOptions& options) {
  check_view_camera(camera);
  check_options(options);
  const ViewRule& q = view_rule(options.quadrature_level);
  std::vector<Vec3> S(q.size());
  for (std::size_t i = 0; i < q.size(); ++i) S[i] = s.eval(at(q.weights[i], uv));
  std::vector<Sample> soa(3 * q.padded());  // rounded as the criterion keeps them
  to_samples(S.data(), S.size(), q.padded(), soa.data());
  Scratch scratch;
  return classify(View(camera, options.silhouette_margin), q, soa.data(), p, scratch);
}

}  // namespace adm
