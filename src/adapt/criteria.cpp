#include "adm/adapt/criteria.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>

#include <omp.h>

#include "adm/core/check.h"
#include "adm/field/falloff_field.h"
#include "stars.h"

namespace adm {

namespace {

/// For unit vectors, |a - b|^2 = 4 sin^2(angle / 2): monotone in the angle on [0, pi] and free
/// of the cancellation of 1 - a.b at small angles. The normals criterion compares it with
/// chord2(θ) instead of computing angles.
double chord2(const Vec3& a, const Vec3& b) { return (a - b).squaredNorm(); }
double chord2(double angle) {
  const double s = std::sin(angle / 2);
  return 4 * s * s;
}

Vec3 unit_normal(const Vec3& p0, const Vec3& p1, const Vec3& p2) {
  const Vec3 n = (p1 - p0).cross(p2 - p0);
  const double l = n.norm();
  return l > 0 ? Vec3(n / l) : Vec3::Zero();
}

using detail::coarse_faces;
using detail::CoarseFaces;
using detail::for_each_block_face;

bool has(const std::array<Vertex, 3>& t, Vertex v) { return t[0] == v || t[1] == v || t[2] == v; }

/// Which restored face holds the outer halfedge x.
std::size_t coarse_face_of(const CoarseFaces& c, const Mesh& m, Halfedge x) {
  return has(c.faces[0], m.from_vertex(x)) && has(c.faces[0], m.to_vertex(x)) ? 0 : 1;
}

// ---- uniform ------------------------------------------------------------------------------

class Uniform final : public Criterion {
 public:
  explicit Uniform(Level depth) : depth_(depth) {}
  std::string name() const override { return "uniform"; }
  double refine_rank(const DeformableSurface&, const Hierarchy& h, Edge e) override {
    Level l = 0;
    for (unsigned i = 0; i < 2; ++i)
      if (const Halfedge he = halfedge(e, i); !h.mesh().is_boundary(he)) l = std::max(l, h.level(h.mesh().face(he)));
    return double(depth_ - l);
  }
  double simplify_rank(const DeformableSurface&, const Hierarchy& h, Vertex w) override {
    return double(h.level(w) - depth_);
  }
  RankScope rank_scope() const override { return RankScope::kFaces; }

 private:
  Level depth_;
};

// ---- normals ------------------------------------------------------------------------------

class Normals final : public Criterion {
 public:
  explicit Normals(const NormalsOptions& o) : o_(o) {
    ADM_CHECK(o.ridge_angle > 0 && o.ridge_angle <= std::numbers::pi, "normals criterion: the ridge angle ",
              o.ridge_angle, " is outside (0, pi] radians");
    ADM_CHECK(o.boundary_angle > 0 && o.boundary_angle <= std::numbers::pi, "normals criterion: the boundary angle ",
              o.boundary_angle, " is outside (0, pi] radians");
    ADM_CHECK(o.hysteresis >= 0 && o.hysteresis < 1, "normals criterion: the hysteresis ", o.hysteresis,
              " is outside [0, 1)");
  }
  std::string name() const override { return "normals"; }
  RankScope rank_scope() const override { return RankScope::kAdjacentFaces; }

  void invalidate() override { ++epoch_; }

  double refine_rank(const DeformableSurface& s, const Hierarchy& h, Edge e) override {
    refresh(s, h.mesh());
    // The largest chord ratio over the edges of the faces with e as subdivision edge: >= 1
    // exactly when an angle reaches its threshold.
    // The largest chords first, divided once: division by a positive constant is monotone,
    // so max(a / θ, b / θ) == max(a, b) / θ exactly.
    const Mesh& m = h.mesh();
    double ridge = 0, boundary = 0;
    for_each_block_face(m, e, [&](Face f) {
      const Vec3 nf = normal(s, m, f);
      for (Halfedge x : m.halfedges(f)) {
        const Halfedge t = twin(x);
        if (m.is_boundary(t))
          boundary = std::max(boundary, chord2(vertex_normal(s, m, m.from_vertex(x)), vertex_normal(s, m, m.to_vertex(x))));
        else ridge = std::max(ridge, chord2(nf, normal(s, m, m.face(t))));
      }
    });
    return std::max(ridge / ridge_, boundary / boundary_);
  }

  double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) override {
    const Mesh& m = h.mesh();
    refresh(s, m);
    const CoarseFaces c = coarse_faces(m, w);
    std::array<Vec3, 2> n;
    for (std::size_t i = 0; i < c.n_faces; ++i)
      n[i] = unit_normal(m.point(c.faces[i][0]), m.point(c.faces[i][1]), m.point(c.faces[i][2]));
    double r = 0;  // the worst chord ratio the weld would leave, against the margins
    if (c.n_faces == 2) r = chord2(n[0], n[1]) / weld_ridge_;
    else r = chord2(vertex_normal(s, m, c.p0), vertex_normal(s, m, c.p1)) / weld_boundary_;  // a boundary edge
    for (std::size_t i = 0; i < c.n_outer; ++i) {
      const Halfedge x = c.outer[i];
      if (m.is_boundary(twin(x)))
        r = std::max(r, chord2(vertex_normal(s, m, m.from_vertex(x)), vertex_normal(s, m, m.to_vertex(x))) / weld_boundary_);
      else r = std::max(r, chord2(n[coarse_face_of(c, m, x)], normal(s, m, m.face(twin(x)))) / weld_ridge_);
    }
    return 1 / std::max(r, 1e-300);
  }

 private:
  /// f's unit normal, cached per face slot: valid while the slot holds the same vertices,
  /// none of them created since (DeformableSurface::birth, which tells a reused vertex index)
  /// and q has not changed (invalidate()). The same value face_normal() computes.
  const Vec3& normal(const DeformableSurface& s, const Mesh& m, Face f) {
    const auto v = m.vertices(f);
    if (f.idx() >= normals_.size()) normals_.resize(std::size_t(f.idx()) + 64);
    CachedNormal& c = normals_[f.idx()];
    if (c.epoch != epoch_ || c.v != v || s.birth(v[0]) > c.stamp || s.birth(v[1]) > c.stamp ||
        s.birth(v[2]) > c.stamp) {
      c.n = unit_normal(m.point(v[0]), m.point(v[1]), m.point(v[2]));
      c.v = v;
      c.epoch = epoch_;
      c.stamp = s.stamp();
    }
    return c.n;
  }
  /// The first rank after a new q: every live face's normal in one pass over the faces, in
  /// order (as normal() would compute them one by one, but streaming through the mesh rather
  /// than jumping around it; measured faster than both the lazy fill and an OpenMP pass here).
  void refresh(const DeformableSurface& s, const Mesh& m) {
    if (refreshed_ == epoch_) return;
    refreshed_ = epoch_;
    const std::size_t n = m.faces_size();
    if (normals_.size() < n) normals_.resize(n + 64);
    for (std::size_t i = 0; i < n; ++i) {
      const Face f(static_cast<std::uint32_t>(i));
      if (!m.is_live(f)) continue;
      const auto v = m.vertices(f);
      CachedNormal& c = normals_[i];
      c.n = unit_normal(m.point(v[0]), m.point(v[1]), m.point(v[2]));
      c.v = v;
      c.epoch = epoch_;
      c.stamp = s.stamp();
    }
  }

  Vec3 vertex_normal(const DeformableSurface& s, const Mesh& m, Vertex v) {
    Vec3 n = Vec3::Zero();
    for (Face f : m.faces(v)) n += normal(s, m, f);
    const double l = n.norm();
    return l > 0 ? Vec3(n / l) : n;
  }

  struct CachedNormal {
    std::array<Vertex, 3> v;
    std::uint32_t epoch = 0;  // 0: never computed (epoch_ starts at 1)
    std::uint64_t stamp = 0;
    Vec3 n;
  };
  std::vector<CachedNormal> normals_;
  std::uint32_t epoch_ = 1;
  std::uint32_t refreshed_ = 0;  // the epoch of the last refresh()

  NormalsOptions o_;
  double ridge_ = chord2(o_.ridge_angle), boundary_ = chord2(o_.boundary_angle);
  double weld_ridge_ = chord2((1 - o_.hysteresis) * o_.ridge_angle);
  double weld_boundary_ = chord2((1 - o_.hysteresis) * o_.boundary_angle);
};

// ---- contour error -------------------------------------------------------------------------

/// Barycentric (a, b) of the rule's samples, λ = (1 - a - b, a, b): the 4^k sub-triangle
/// centroids first, then the lattice points other than the corners.
struct Rule {
  std::vector<Vec2> centroids, lattice;
  std::vector<std::array<double, 3>> weights;  // (c, a, b) of every sample, centroids first
  std::array<std::vector<double>, 3> lambda;   // the same by coordinate: lambda[j][i] = weights[i][j]
  [[nodiscard]] std::size_t size() const noexcept { return weights.size(); }
};

/// Samples of the largest rule (level 5: 1024 centroids and 558 lattice points).
constexpr std::size_t kMaxRuleSize = 1024 + 558;

const Rule& rule(int k) {
  static const std::array<Rule, 6> rules = [] {
    std::array<Rule, 6> r;
    for (int level = 1; level <= 5; ++level) {
      const int n = 1 << level;
      Rule& q = r[std::size_t(level)];
      for (int i = 0; i < n; ++i)
        for (int j = 0; i + j < n; ++j) {
          q.centroids.emplace_back((i + 1.0 / 3) / n, (j + 1.0 / 3) / n);
          if (i + j < n - 1) q.centroids.emplace_back((i + 2.0 / 3) / n, (j + 2.0 / 3) / n);
        }
      for (int i = 0; i <= n; ++i)
        for (int j = 0; i + j <= n; ++j)
          if (!((i == 0 && j == 0) || (i == n && j == 0) || (i == 0 && j == n))) q.lattice.emplace_back(double(i) / n, double(j) / n);
      for (const auto* set : {&q.centroids, &q.lattice})
        for (const Vec2& ab : *set) q.weights.push_back({1 - ab.x() - ab.y(), ab.x(), ab.y()});
      for (std::size_t j = 0; j < 3; ++j)
        for (const auto& w : q.weights) q.lambda[j].push_back(w[j]);
      ADM_ASSERT(q.size() <= kMaxRuleSize);
    }
    return r;
  }();
  return rules[std::size_t(k)];
}

/// A sample's (u,v): the same expression in triangle_error and the cached path, so both see
/// the same samples.
Vec2 at(const std::array<double, 3>& w, const std::array<Vec2, 3>& uv) { return w[0] * uv[0] + w[1] * uv[1] + w[2] * uv[2]; }

// x86-64 with ifunc: errors() also compiled for AVX2, chosen when the library loads; both do
// the same double operations (no contraction: -ffp-contract=off), so give the same bits.
// GCC only: Clang 16 does not emit the inline functions (Eigen's, TriangleError's
// constructor) that only a target_clones function calls, when it does not inline them (the
// fuzz build's link fails).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__ELF__)
#define ADM_CRITERIA_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define ADM_CRITERIA_CLONES
#endif

/// ē and ê from S at the rule's first n samples (s[i] for sample i; the cached path and
/// triangle_error share it): each sample's distance to the plane's point at its barycentric
/// λ, then their mean over the centroids (in four running sums, added pairwise at the end) and
/// their maximum over the n samples. \pre centroids <= n <= size: n = size gives ê; the
/// centroids alone give ē, the same bits, and the maximum over them only.
ADM_CRITERIA_CLONES TriangleError errors(const Rule& q, std::size_t n, const Vec3* s, const std::array<Vec3, 3>& p) {
  const std::size_t nc = q.centroids.size();
  const double* __restrict v = s->data();  // x, y, z of consecutive samples (Vec3 is a packed triple)
  const double* __restrict l0 = q.lambda[0].data();
  const double* __restrict l1 = q.lambda[1].data();
  const double* __restrict l2 = q.lambda[2].data();
  alignas(32) double e[kMaxRuleSize];
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = v[3 * i] - (l0[i] * p[0].x() + l1[i] * p[1].x() + l2[i] * p[2].x());
    const double dy = v[3 * i + 1] - (l0[i] * p[0].y() + l1[i] * p[1].y() + l2[i] * p[2].y());
    const double dz = v[3 * i + 2] - (l0[i] * p[0].z() + l1[i] * p[1].z() + l2[i] * p[2].z());
    e[i] = std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  std::array<double, 4> sum{}, max{};
  std::size_t i = 0;
  for (; i + 4 <= nc; i += 4)
    for (std::size_t k = 0; k < 4; ++k) {
      sum[k] += e[i + k];
      max[k] = std::max(max[k], e[i + k]);
    }
  for (; i < nc; ++i) {
    sum[0] += e[i];
    max[0] = std::max(max[0], e[i]);
  }
  for (; i < n; ++i) max[i % 4] = std::max(max[i % 4], e[i]);
  TriangleError t;
  t.average = ((sum[0] + sum[1]) + (sum[2] + sum[3])) / double(nc);
  t.maximum = std::max(std::max(max[0], max[1]), std::max(max[2], max[3]));
  return t;
}

/// A closed box in (u,v); empty when lo > hi.
struct UVBox {
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::infinity());
  Vec2 hi = Vec2::Constant(-std::numeric_limits<double>::infinity());
  void extend(const UVBox& b) {
    lo = lo.cwiseMin(b.lo);
    hi = hi.cwiseMax(b.hi);
  }
  static UVBox everywhere() { return {-UVBox{}.lo, -UVBox{}.hi}; }
};

/// A box outside which the field is exactly zero (everywhere when it cannot tell).
UVBox support(const VectorField& f) {
  if (const auto* g = dynamic_cast<const FalloffField*>(&f)) return {g->support_lo(), g->support_hi()};
  if (const auto* g = dynamic_cast<const ScaledField*>(&f)) return support(*g->field());
  if (const auto* g = dynamic_cast<const SumField*>(&f)) {
    UVBox b;
    for (const FieldPtr& x : g->fields()) b.extend(support(*x));
    return b;
  }
  if (const auto* g = dynamic_cast<const ConstantField*>(&f); g && (g->value().array() == 0).all()) return {};
  return UVBox::everywhere();
}

/// Per parameter k, a box outside which changing q_k leaves F(q; u,v) bit for bit as it was:
/// there every field k scales is exactly 0, so an AddVector / LinearCombination term adds q_k 0
/// (a zero) and a WeightedRotation turns by q_k 0 = 0 (cos 0 = 1, sin 0 = 0: the identity),
/// and every later node sees the same input. A rigid transform's parameters move everything.
std::vector<UVBox> parameter_supports(const Model& model) {
  std::vector<UVBox> out(model.parameters().size());
  for (const Model::Node& n : model.nodes()) switch (n.kind) {
      case Model::Kind::kConstant: break;
      case Model::Kind::kAddVector:
      case Model::Kind::kLinear:
        for (std::size_t m = 0; m < n.ks.size(); ++m) out[n.ks[m]].extend(support(*n.fields[m]));
        break;
      case Model::Kind::kRigid:
        for (std::size_t k : n.ks) out[k] = UVBox::everywhere();
        break;
      case Model::Kind::kWeightedRotation: out[n.ks[0]].extend(support(*n.fields[0])); break;
    }
  return out;
}

/// A triangle by its corners (the mesh's vertices and their (u,v)), which with q determine it.
struct Corners {
  std::array<Vertex, 3> v;
  std::array<Vec2, 3> uv;
  friend bool operator==(const Corners&, const Corners&) = default;
};

class Contour final : public Criterion {
 public:
  explicit Contour(const ContourOptions& o) : o_(o) {
    ADM_CHECK(std::isfinite(o.avg_error) && o.avg_error >= 0, "contour criterion: the average error threshold ",
              o.avg_error, " is negative or not finite");
    ADM_CHECK(std::isfinite(o.max_error) && o.max_error >= 0, "contour criterion: the maximum error threshold ",
              o.max_error, " is negative or not finite");
    ADM_CHECK(o.avg_error > 0 || o.max_error > 0, "contour criterion: give an average or a maximum error threshold");
    ADM_CHECK(o.hysteresis >= 0 && o.hysteresis < 1, "contour criterion: the hysteresis ", o.hysteresis,
              " is outside [0, 1)");
    ADM_CHECK(o.quadrature_level >= 1 && o.quadrature_level <= 5, "contour criterion: the quadrature level ",
              o.quadrature_level, " is outside [1, 5]");
    ADM_CHECK(o.threads >= 0, "contour criterion: ", o.threads, " threads (0 = all cores, 1 = serial)");
    rule_ = &rule(o.quadrature_level);
    n_ = o.max_error > 0 ? rule_->size() : rule_->centroids.size();
    // Triangles per range of the refresh: a whole number of SampledModel blocks.
    const std::size_t n = n_;
    chunk_ = SampledModel::kLanes / std::gcd(n, SampledModel::kLanes);
    while (chunk_ * n < 2048) chunk_ *= 2;
  }
  std::string name() const override { return "contour"; }
  RankScope rank_scope() const override { return RankScope::kFaces; }
  void invalidate() override { stale_ = true; }

  /// A split's children (or a weld's restored faces), sampled in one batch before their ranks
  /// look them up: 64 points at k = 2 without τ_max, instead of 16 per rank.
  void will_rank(const DeformableSurface& s, const Hierarchy& h, std::span<const Face> faces) override {
    refresh_if_stale(s, h);
    const Mesh& m = h.mesh();
    std::size_t top = 0;
    for (Face f : faces) top = std::max(top, std::size_t(f.idx()) + 1);
    if (top > face_tri_.size()) face_tri_.resize(top, kNone);  // before taking pointers into it
    Wanted want;
    for (Face f : faces) {
      const auto v = m.vertices(f);
      want.add(face_tri_[f.idx()], {v, {h.uv(v[0]), h.uv(v[1]), h.uv(v[2])}});
      if (want.n == Wanted::kCapacity) {
        ensure(s, m, want);
        want = {};
      }
    }
    if (want.n != 0) ensure(s, m, want);
  }

  double refine_rank(const DeformableSurface& s, const Hierarchy& h, Edge e) override {
    refresh_if_stale(s, h);
    const Mesh& m = h.mesh();
    // The block's faces: those not cached yet (a split's new faces) sampled in one batch.
    std::array<Face, 2> faces;
    std::size_t nf = 0;
    for_each_block_face(m, e, [&](Face f) { faces[nf++] = f; });
    for (std::size_t i = 0; i < nf; ++i)
      if (faces[i].idx() >= face_tri_.size()) face_tri_.resize(std::size_t(faces[i].idx()) + 1, kNone);
    Wanted want;
    for (std::size_t i = 0; i < nf; ++i) {
      const auto v = m.vertices(faces[i]);
      want.add(face_tri_[faces[i].idx()], {v, {h.uv(v[0]), h.uv(v[1]), h.uv(v[2])}});
    }
    ensure(s, m, want);
    double r = 0;
    for (std::size_t i = 0; i < nf; ++i) r = std::max(r, ratio(s, tris_[face_tri_[faces[i].idx()]].error, 1.0));
    return r;
  }

  double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) override {
    refresh_if_stale(s, h);
    const Mesh& m = h.mesh();
    const CoarseFaces c = coarse_faces(m, w);
    if (w.idx() >= weld_tri_.size()) weld_tri_.resize(std::size_t(w.idx()) + 1, {kNone, kNone});
    Wanted want;
    for (std::size_t i = 0; i < c.n_faces; ++i) {
      const auto& t = c.faces[i];
      want.add(weld_tri_[w.idx()][i], {t, {h.uv(t[0]), h.uv(t[1]), h.uv(t[2])}});
    }
    ensure(s, m, want);
    double r = 0;
    for (std::size_t i = 0; i < c.n_faces; ++i) r = std::max(r, ratio(s, tris_[weld_tri_[w.idx()][i]].error, 1 - o_.hysteresis));
    return 1 / std::max(r, 1e-30);
  }

 private:
  static constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  struct Triangle {
    Corners corners;
    TriangleError error;
    bool live = false;
    bool orphan = false;  // a corner is past the mesh's vertices (renumbered): to drop
  };
  static constexpr unsigned kSweepEvery = 16;

  /// max(ē / (f τ_avg), ê / (f τ_max)) over the thresholds in use.
  double ratio(const DeformableSurface& s, const TriangleError& err, double f) const {
    double r = 0;
    if (o_.avg_error > 0) r = std::max(r, err.average / (f * o_.avg_error * s.diagonal()));
    if (o_.max_error > 0) r = std::max(r, err.maximum / (f * o_.max_error * s.diagonal()));
    return r;
  }

  /// The triangles a rank (two at most) or will_rank() needs, each kept in its index entry `id`.
  struct Wanted {
    static constexpr std::size_t kCapacity = 4;  // a split's children
    std::array<std::uint32_t*, kCapacity> id{};
    std::array<Corners, kCapacity> corners{};
    std::size_t n = 0;
    void add(std::uint32_t& i, const Corners& k) {
      id[n] = &i;
      corners[n++] = k;
    }
  };

  /// Makes every wanted entry hold its triangle: kept while it holds the same corners
  /// (positions only change with q, i.e. at a refresh), else sampled anew — the new ones
  /// together, in one insertion of all their rule points (64 at k = 2 without τ_max for a
  /// split's four children, from will_rank()), on the calling thread.
  void ensure(const DeformableSurface& s, const Mesh& m, Wanted& want) {
    std::array<std::size_t, Wanted::kCapacity> fresh{};
    std::size_t nf = 0;
    for (std::size_t i = 0; i < want.n; ++i) {
      std::uint32_t& id = *want.id[i];
      if (id != kNone) {
        if (tris_[id].corners == want.corners[i]) continue;
        release(id);
        id = kNone;
      }
      fresh[nf++] = i;
    }
    if (nf == 0) return;
    if (!samples_) {
      samples_ = std::make_unique<SampledModel>(s.model(), SampledModelOptions{o_.threads});
      model_ = &s.model();
      supports_ = parameter_supports(s.model());
      last_q_.assign(q(s).begin(), q(s).end());
    }
    ADM_ASSERT(model_ == &s.model());
    const std::size_t n = n_;
    std::array<std::uint32_t, Wanted::kCapacity> ids{};
    for (std::size_t j = 0; j < nf; ++j) {
      if (free_.empty()) {
        ids[j] = static_cast<std::uint32_t>(tris_.size());
        tris_.emplace_back();
      } else {
        ids[j] = free_.back();
        free_.pop_back();
      }
    }
    slots_.resize(nf * n);
    uvs_.resize(nf * n);
    for (std::size_t j = 0; j < nf; ++j)
      for (std::size_t i = 0; i < n; ++i) {
        slots_[j * n + i] = static_cast<SampledModel::Slot>(std::size_t{ids[j]} * n + i);
        uvs_[j * n + i] = at(rule_->weights[i], want.corners[fresh[j]].uv);
      }
    try {
      samples_->insert(slots_, uvs_);
    } catch (...) {
      for (std::size_t j = 0; j < nf; ++j) free_.push_back(ids[j]);
      throw;
    }
    s.count_field_evaluations(nf * n);
    values_.resize(n);
    for (std::size_t j = 0; j < nf; ++j) {
      const Corners& k = want.corners[fresh[j]];
      samples_->eval_range(q(s), std::size_t{ids[j]} * n, values_);
      Triangle& t = tris_[ids[j]];
      t.corners = k;
      t.error = errors(*rule_, n, values_.data(), {m.point(k.v[0]), m.point(k.v[1]), m.point(k.v[2])});
      t.live = true;
      *want.id[fresh[j]] = ids[j];
    }
  }

  std::span<const double> q(const DeformableSurface& s) const { return s.parameters(); }

  void release(std::uint32_t id) {
    const std::size_t n = n_;
    for (std::size_t i = 0; i < n; ++i) samples_->erase(static_cast<SampledModel::Slot>(std::size_t{id} * n + i));
    tris_[id].live = false;
    tris_[id].orphan = false;
    free_.push_back(id);
  }

  /// After a new q (invalidate()), before the first rank: drops the triangles that are gone,
  /// then re-evaluates the kept ones from their samples — one pass over them, in parallel over
  /// ranges of whole blocks, each triangle's errors computed from its own samples (the same
  /// result for any thread count). With skip_unchanged, only the triangles whose (u,v)
  /// bounding box meets the support of a parameter that changed: outside every such support
  /// each changed term is exactly zero, so S at its samples and at its corners is what it was
  /// and so are its errors (bit for bit; see parameter_supports()).
  void refresh_if_stale(const DeformableSurface& s, const Hierarchy& h) {
    if (!stale_) return;
    stale_ = false;
    if (!samples_) return;
    // Triangles that are gone are dropped every kSweepEvery refreshes (in between they are
    // re-evaluated needlessly but harmlessly: a lookup always checks the corners first).
    if (++refreshes_ % kSweepEvery == 0) sweep(h);
    const Mesh& m = h.mesh();
    const std::size_t n = n_, n_tris = tris_.size();
    const std::size_t n_chunks = (n_tris + chunk_ - 1) / chunk_;
    const std::size_t nv = m.vertices_size();
    const std::span<const double> qs = q(s);
    // The supports of the parameters that moved since the errors were computed.
    changed_.clear();
    for (std::size_t k = 0; k < qs.size(); ++k)
      if (!o_.skip_unchanged || k >= last_q_.size() || qs[k] != last_q_[k]) changed_.push_back(supports_[k]);
    last_q_.assign(qs.begin(), qs.end());
    need_.assign(n_tris, 0);
    std::size_t needed = 0;
    for (std::size_t t = 0; t < n_tris; ++t) {
      if (!tris_[t].live) continue;
      const auto& uv = tris_[t].corners.uv;
      const Vec2 lo = uv[0].cwiseMin(uv[1]).cwiseMin(uv[2]), hi = uv[0].cwiseMax(uv[1]).cwiseMax(uv[2]);
      for (const UVBox& b : changed_)
        if (!(hi.x() < b.lo.x() || lo.x() > b.hi.x() || hi.y() < b.lo.y() || lo.y() > b.hi.y())) {
          need_[t] = 1;
          ++needed;
          break;
        }
    }
    s.count_field_evaluations(needed * n);
    // Returns whether a triangle's corners are past the mesh's vertices (renumbered): such
    // orphans are dropped below.
    auto run = [&](std::size_t c, std::vector<Vec3>& buffer) {
      bool orphans = false;
      const std::size_t t0 = c * chunk_, t1 = std::min(n_tris, t0 + chunk_);
      for (std::size_t t = t0; t < t1; ++t) {
        Triangle& tri = tris_[t];
        const Corners& k = tri.corners;
        if (tri.live && (k.v[0].idx() >= nv || k.v[1].idx() >= nv || k.v[2].idx() >= nv)) {
          tri.orphan = true;
          orphans = true;
          need_[t] = 0;
        }
      }
      // Each run of triangles to re-evaluate in one pass over its blocks; free triangles do not
      // break a run (eval_range skips their slots), so a chunk without skips is one pass.
      const auto in_run = [&](std::size_t t) { return need_[t] != 0 || !tris_[t].live; };
      for (std::size_t a = t0; a < t1;) {
        if (!need_[a]) {
          ++a;
          continue;
        }
        std::size_t b = a + 1;
        while (b < t1 && in_run(b)) ++b;
        buffer.resize((b - a) * n);
        samples_->eval_range(qs, a * n, buffer);
        for (std::size_t t = a; t < b; ++t) {
          if (!need_[t]) continue;
          const Corners& k = tris_[t].corners;
          tris_[t].error = errors(*rule_, n, buffer.data() + (t - a) * n, {m.point(k.v[0]), m.point(k.v[1]), m.point(k.v[2])});
        }
        a = b;
      }
      return orphans;
    };
    bool orphans = false;
    const int threads = o_.threads > 0 ? o_.threads : omp_get_max_threads();
    if (threads > 1 && n_chunks > 1 && needed > chunk_) {
#pragma omp parallel num_threads(threads) reduction(|| : orphans)
      {
        std::vector<Vec3> buffer;
        // Dynamic: the triangles to re-evaluate cluster where the changed supports are.
#pragma omp for schedule(dynamic)
        for (std::size_t c = 0; c < n_chunks; ++c) orphans = run(c, buffer) || orphans;
      }
    } else {
      for (std::size_t c = 0; c < n_chunks; ++c) orphans = run(c, values_) || orphans;
    }
    if (orphans) sweep(h);
  }

  /// Drops the triangles whose face or weld candidate is gone.
  void sweep(const Hierarchy& h) {
    const Mesh& m = h.mesh();
    auto same = [&](std::uint32_t id) {
      const Corners& k = tris_[id].corners;
      for (std::size_t i = 0; i < 3; ++i)
        if (k.v[i].idx() >= m.vertices_size() || !m.is_live(k.v[i]) || h.uv(k.v[i]) != k.uv[i]) return false;
      return true;
    };
    for (std::size_t f = 0; f < face_tri_.size(); ++f) {
      std::uint32_t& id = face_tri_[f];
      if (id == kNone) continue;
      const Face face(static_cast<std::uint32_t>(f));
      if (tris_[id].orphan || !m.is_live(face) || m.vertices(face) != tris_[id].corners.v || !same(id)) {
        release(id);
        id = kNone;
      }
    }
    for (std::size_t w = 0; w < weld_tri_.size(); ++w) {
      const Vertex v(static_cast<std::uint32_t>(w));
      const bool weldable = m.is_live(v) && h.is_weldable(v);
      for (std::uint32_t& id : weld_tri_[w])
        if (id != kNone && (tris_[id].orphan || !(weldable && same(id)))) {
          release(id);
          id = kNone;
        }
    }
    for (std::uint32_t id = 0; id < tris_.size(); ++id)  // orphans not owned by a live index
      if (tris_[id].live && tris_[id].orphan) release(id);
  }

  ContourOptions o_;
  const Rule* rule_ = nullptr;
  // Samples per kept triangle: the rule's centroids, and its lattice points only when τ_max is
  // tested (ê is read nowhere else).
  std::size_t n_ = 0;
  std::size_t chunk_ = 1;  // triangles per range of the refresh
  const Model* model_ = nullptr;
  std::unique_ptr<SampledModel> samples_;  // slot id * n_ + i: sample i of triangle id
  std::vector<Triangle> tris_;
  std::vector<std::uint32_t> free_;
  std::vector<std::uint32_t> face_tri_;                 // per face index
  std::vector<std::array<std::uint32_t, 2>> weld_tri_;  // per vertex index: its coarse faces
  bool stale_ = false;
  unsigned refreshes_ = 0;
  std::vector<SampledModel::Slot> slots_;
  std::vector<Vec2> uvs_;
  std::vector<Vec3> values_;
  std::vector<UVBox> supports_;   // per parameter (parameter_supports)
  std::vector<double> last_q_;    // the q of the kept errors
  std::vector<UVBox> changed_;    // the supports of the parameters that changed
  std::vector<std::uint8_t> need_;  // per triangle: re-evaluate at this refresh
};

// ---- combination ---------------------------------------------------------------------------

class Combined final : public Criterion {
 public:
  explicit Combined(std::vector<std::unique_ptr<Criterion>> c) : c_(std::move(c)) {
    ADM_CHECK(!c_.empty(), "combined criterion: no criteria to combine");
    for (std::size_t i = 0; i < c_.size(); ++i) ADM_CHECK(c_[i] != nullptr, "combined criterion: criterion ", i, " is null");
  }
  std::string name() const override {
    std::string n = c_.front()->name();
    for (std::size_t i = 1; i < c_.size(); ++i) {
      const std::string part = c_[i]->name();
      n.push_back('+');
      n.append(part);
    }
    return n;
  }
  double refine_rank(const DeformableSurface& s, const Hierarchy& h, Edge e) override {
    double r = -std::numeric_limits<double>::infinity();
    for (const auto& c : c_) r = std::max(r, c->refine_rank(s, h, e));
    return r;
  }
  double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) override {
    double r = std::numeric_limits<double>::infinity();
    for (const auto& c : c_) r = std::min(r, c->simplify_rank(s, h, w));
    return r;
  }
  RankScope rank_scope() const override {
    RankScope r = RankScope::kEdge;
    for (const auto& c : c_) r = std::max(r, c->rank_scope());  // the enumerators widen in order
    return r;
  }
  void invalidate() override {
    for (const auto& c : c_) c->invalidate();
  }
  void will_rank(const DeformableSurface& s, const Hierarchy& h, std::span<const Face> faces) override {
    for (const auto& c : c_) c->will_rank(s, h, faces);
  }
  bool is_view_dependent() const override {
    return std::any_of(c_.begin(), c_.end(), [](const auto& c) { return c->is_view_dependent(); });
  }
  void set_view(const ViewCamera& camera) override {
    for (const auto& c : c_) c->set_view(camera);
  }

 private:
  std::vector<std::unique_ptr<Criterion>> c_;
};

}  // namespace

std::unique_ptr<Criterion> combined_criterion(std::vector<std::unique_ptr<Criterion>> criteria) {
  return std::make_unique<Combined>(std::move(criteria));
}

TriangleError triangle_error(const DeformableSurface& s, const std::array<Vec2, 3>& uv, const std::array<Vec3, 3>& p,
                             int quadrature_level) {
  ADM_CHECK(quadrature_level >= 1 && quadrature_level <= 5, "triangle_error: the quadrature level ", quadrature_level,
            " is outside [1, 5]");
  const Rule& q = rule(quadrature_level);
  std::vector<Vec3> values(q.size());
  for (std::size_t i = 0; i < q.size(); ++i) values[i] = s.eval(at(q.weights[i], uv));
  return errors(q, q.size(), values.data(), p);
}

std::unique_ptr<Criterion> uniform_criterion(Level depth) {
  ADM_CHECK(depth >= 0 && depth <= kMaxLevel, "uniform criterion: the depth ", depth, " is outside [0, ", kMaxLevel, "]");
  return std::make_unique<Uniform>(depth);
}
std::unique_ptr<Criterion> normals_criterion(const NormalsOptions& options) { return std::make_unique<Normals>(options); }
std::unique_ptr<Criterion> contour_criterion(const ContourOptions& options) { return std::make_unique<Contour>(options); }

}  // namespace adm
