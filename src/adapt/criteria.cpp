#include "adm/adapt/criteria.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "adm/core/check.h"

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

Vec3 face_normal(const Mesh& m, Face f) {
  const auto v = m.vertices(f);
  return unit_normal(m.point(v[0]), m.point(v[1]), m.point(v[2]));
}

Vec3 vertex_normal(const Mesh& m, Vertex v) {
  Vec3 n = Vec3::Zero();
  for (Face f : m.faces(v)) n += face_normal(m, f);
  const double l = n.norm();
  return l > 0 ? Vec3(n / l) : n;
}

/// The faces that have e as their subdivision edge (one or two).
template <class F>
void for_each_block_face(const Mesh& m, Edge e, F&& f) {
  for (unsigned i = 0; i < 2; ++i) {
    const Halfedge h = halfedge(e, i);
    if (!m.is_boundary(h) && m.halfedge(m.face(h)) == h) f(m.face(h));
  }
}

/// The faces that welding w would restore, as vertex triples in the mesh's orientation: each
/// fine face (p0, w, a) of w's star becomes (p0, p1, a) — w lies on p0-p1, so the cyclic order
/// is kept. One per fine face that contains parent p0 (w's halfedge points to a parent, I3).
struct CoarseFaces {
  std::array<std::array<Vertex, 3>, 2> faces;
  std::array<Halfedge, 4> outer;  // the star's outer halfedges (inside the star's faces)
  std::size_t n_faces = 0, n_outer = 0;
  Vertex p0, p1;  // the parents: the restored edge
};

CoarseFaces coarse_faces(const Mesh& m, Vertex w) {
  // w is weldable: valence 4 (boundary: 3), and its ring starts at a parent, the other parent
  // two steps on (I3; the boundary halfedge of a boundary vertex leads to a parent, I2).
  std::array<Vertex, 4> ring;
  std::size_t k = 0;
  for (Vertex r : m.vertices(w)) {
    ADM_ASSERT(k < 4);
    ring[k++] = r;
  }
  const Vertex p0 = ring[0], p1 = ring[2];
  CoarseFaces c;
  for (Face f : m.faces(w)) {
    auto vs = m.vertices(f);
    for (Halfedge h : m.halfedges(f))
      if (m.from_vertex(h) != w && m.to_vertex(h) != w) c.outer[c.n_outer++] = h;
    if (std::find(vs.begin(), vs.end(), p0) == vs.end()) continue;
    std::replace(vs.begin(), vs.end(), w, p1);
    c.faces[c.n_faces++] = vs;
  }
  c.p0 = p0;
  c.p1 = p1;
  return c;
}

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

  double refine_rank(const DeformableSurface&, const Hierarchy& h, Edge e) override {
    // The largest chord ratio over the edges of the faces with e as subdivision edge: >= 1
    // exactly when an angle reaches its threshold.
    const Mesh& m = h.mesh();
    double r = 0;
    for_each_block_face(m, e, [&](Face f) {
      const Vec3 nf = face_normal(m, f);
      for (Halfedge x : m.halfedges(f)) {
        const Halfedge t = twin(x);
        if (m.is_boundary(t)) r = std::max(r, chord2(vertex_normal(m, m.from_vertex(x)), vertex_normal(m, m.to_vertex(x))) / boundary_);
        else r = std::max(r, chord2(nf, face_normal(m, m.face(t))) / ridge_);
      }
    });
    return r;
  }

  double simplify_rank(const DeformableSurface&, const Hierarchy& h, Vertex w) override {
    const Mesh& m = h.mesh();
    const CoarseFaces c = coarse_faces(m, w);
    std::array<Vec3, 2> n;
    for (std::size_t i = 0; i < c.n_faces; ++i)
      n[i] = unit_normal(m.point(c.faces[i][0]), m.point(c.faces[i][1]), m.point(c.faces[i][2]));
    double r = 0;  // the worst chord ratio the weld would leave, against the margins
    if (c.n_faces == 2) r = chord2(n[0], n[1]) / weld_ridge_;
    else r = chord2(vertex_normal(m, c.p0), vertex_normal(m, c.p1)) / weld_boundary_;  // a boundary edge
    for (std::size_t i = 0; i < c.n_outer; ++i) {
      const Halfedge x = c.outer[i];
      if (m.is_boundary(twin(x))) r = std::max(r, chord2(vertex_normal(m, m.from_vertex(x)), vertex_normal(m, m.to_vertex(x))) / weld_boundary_);
      else r = std::max(r, chord2(n[coarse_face_of(c, m, x)], face_normal(m, m.face(twin(x)))) / weld_ridge_);
    }
    return 1 / std::max(r, 1e-300);
  }

 private:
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
};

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
    }
    return r;
  }();
  return rules[std::size_t(k)];
}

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
  }
  std::string name() const override { return "contour"; }
  RankScope rank_scope() const override { return RankScope::kFaces; }
  void invalidate() override { cache_.clear(); }

  double refine_rank(const DeformableSurface& s, const Hierarchy& h, Edge e) override {
    double r = 0;
    for_each_block_face(h.mesh(), e, [&](Face f) { r = std::max(r, ratio(s, face_error(s, h, f), 1.0)); });
    return r;
  }

  double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) override {
    const Mesh& m = h.mesh();
    const CoarseFaces c = coarse_faces(m, w);
    double r = 0;
    for (std::size_t i = 0; i < c.n_faces; ++i) {
      const auto& t = c.faces[i];
      const TriangleError err = triangle_error(s, {h.uv(t[0]), h.uv(t[1]), h.uv(t[2])},
                                               {m.point(t[0]), m.point(t[1]), m.point(t[2])}, o_.quadrature_level);
      r = std::max(r, ratio(s, err, 1 - o_.hysteresis));
    }
    return 1 / std::max(r, 1e-30);
  }

 private:
  /// max(ē / (f τ_avg), ê / (f τ_max)) over the thresholds in use.
  double ratio(const DeformableSurface& s, const TriangleError& err, double f) const {
    double r = 0;
    if (o_.avg_error > 0) r = std::max(r, err.average / (f * o_.avg_error * s.diagonal()));
    if (o_.max_error > 0) r = std::max(r, err.maximum / (f * o_.max_error * s.diagonal()));
    return r;
  }

  /// The cached errors of f, recomputed when the face slot holds a different triangle: the
  /// key is the corners' (u,v), which with q (fixed until invalidate()) determine the triangle.
  TriangleError face_error(const DeformableSurface& s, const Hierarchy& h, Face f) {
    const Mesh& m = h.mesh();
    const auto v = m.vertices(f);
    const std::array<Vec2, 3> uv{h.uv(v[0]), h.uv(v[1]), h.uv(v[2])};
    if (f.idx() >= cache_.size()) cache_.resize(std::size_t(f.idx()) + 1);
    Cached& c = cache_[f.idx()];
    if (!c.valid || c.uv != uv) {
      c.error = triangle_error(s, uv, {m.point(v[0]), m.point(v[1]), m.point(v[2])}, o_.quadrature_level);
      c.uv = uv;
      c.valid = true;
    }
    return c.error;
  }

  struct Cached {
    std::array<Vec2, 3> uv;
    TriangleError error;
    bool valid = false;
  };
  ContourOptions o_;
  std::vector<Cached> cache_;
};

}  // namespace

TriangleError triangle_error(const DeformableSurface& s, const std::array<Vec2, 3>& uv, const std::array<Vec3, 3>& p,
                             int quadrature_level) {
  ADM_CHECK(quadrature_level >= 1 && quadrature_level <= 5, "triangle_error: the quadrature level ", quadrature_level,
            " is outside [1, 5]");
  const Rule& q = rule(quadrature_level);
  auto error = [&](const Vec2& ab) {
    const double a = ab.x(), b = ab.y(), c = 1 - a - b;
    const Vec2 x = c * uv[0] + a * uv[1] + b * uv[2];
    return (s.eval(x) - (c * p[0] + a * p[1] + b * p[2])).norm();
  };
  TriangleError t;
  double sum = 0;
  for (const Vec2& ab : q.centroids) {
    const double e = error(ab);
    sum += e;
    t.maximum = std::max(t.maximum, e);
  }
  t.average = sum / double(q.centroids.size());
  for (const Vec2& ab : q.lattice) t.maximum = std::max(t.maximum, error(ab));
  return t;
}

std::unique_ptr<Criterion> uniform_criterion(Level depth) {
  ADM_CHECK(depth >= 0 && depth <= kMaxLevel, "uniform criterion: the depth ", depth, " is outside [0, ", kMaxLevel, "]");
  return std::make_unique<Uniform>(depth);
}
std::unique_ptr<Criterion> normals_criterion(const NormalsOptions& options) { return std::make_unique<Normals>(options); }
std::unique_ptr<Criterion> contour_criterion(const ContourOptions& options) { return std::make_unique<Contour>(options); }

}  // namespace adm
