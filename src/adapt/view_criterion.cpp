#include "adm/adapt/view_criterion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "adm/core/check.h"
#include "adm/field/sampled_model.h"

namespace adm {

namespace {

/// The samples of a triangle: the 2^k lattice (corners included) then the sub-triangle
/// centroids, as barycentric weights; and the lattice's sub-triangles as index triples,
/// counter-clockwise like the triangle.
struct ViewRule {
  std::vector<std::array<double, 3>> weights;
  std::vector<std::array<std::uint32_t, 3>> cells;
  std::vector<std::array<std::uint32_t, 2>> neighbours;  // pairs of cells sharing an edge
  [[nodiscard]] std::size_t size() const noexcept { return weights.size(); }
};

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

/// The camera's quantities every classification needs.
struct View {
  ViewCamera camera;
  std::array<FrustumPlane, 5> planes;
  Vec3 centre;
  double margin = 0;
  explicit View(const ViewCamera& c, double m) : camera(c), planes(frustum_planes(c)), centre(c.centre()), margin(m) {}
};

/// True if triangle (a, b, c) faces away from the centre by more than `margin` (radians).
/// A degenerate one faces nowhere: not away.
bool faces_away(const View& v, const Vec3& a, const Vec3& b, const Vec3& c, double margin) {
  if (margin >= std::numbers::pi / 2) return false;
  const Vec3 n = (b - a).cross(c - a);
  const Vec3 to = v.centre - (a + b + c) / 3;
  const double ln = n.norm(), lt = to.norm();
  if (!(ln > 0) || !(lt > 0)) return false;
  return n.dot(to) < -std::sin(margin) * ln * lt;
}

double angle(const Vec3& a, const Vec3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

/// classify()'s buffers: camera-space samples and cell normals.
struct Scratch {
  std::vector<Vec3> X, normals;
};

/// The rule applied to the samples S (world space) of a triangle with corners p.
ViewError classify(const View& v, const ViewRule& q, const Vec3* S, const std::array<Vec3, 3>& p,
                   Scratch& scratch) {
  ViewError out;
  std::vector<Vec3>& X = scratch.X;
  std::vector<Vec3>& normals = scratch.normals;
  const ViewCamera& c = v.camera;
  const std::size_t n = q.size();
  X.resize(n);
  for (std::size_t i = 0; i < n; ++i) X[i] = c.to_camera(S[i]);
  for (const FrustumPlane& pl : v.planes) {
    bool all_out = true;
    for (std::size_t i = 0; i < n && all_out; ++i) all_out = pl.eval(X[i]) < 0;
    if (all_out) {
      out.outside = true;
      return out;
    }
  }
  // The sampled surface's normal turns by up to ω between neighbouring cells, so inside a
  // cell it may be up to about ω from the cell's: each cell must face away by δ + ω.
  bool away = faces_away(v, p[0], p[1], p[2], v.margin);
  if (away) {
    normals.resize(q.cells.size());
    for (std::size_t k = 0; k < q.cells.size(); ++k) {
      const auto& t = q.cells[k];
      normals[k] = (S[t[1]] - S[t[0]]).cross(S[t[2]] - S[t[0]]);
    }
    double omega = 0;
    for (const auto& [a, b] : q.neighbours) omega = std::max(omega, angle(normals[a], normals[b]));
    for (std::size_t k = 0; k < q.cells.size() && away; ++k) {
      const auto& t = q.cells[k];
      away = faces_away(v, S[t[0]], S[t[1]], S[t[2]], v.margin + omega);
    }
  }
  if (away) {
    out.back_facing = true;
    return out;
  }
  // The flat triangle's point of sample i in camera space is the weights' combination of its
  // corners' (the map is affine): 9 multiply-adds, no rotation per sample. The two pixels'
  // difference is taken over one division: f (X_xy w_Y - Y_xy w_X) / (w_X w_Y), the depths
  // w clamped to the near plane as ViewCamera::pixel does.
  const std::array<Vec3, 3> Y{c.to_camera(p[0]), c.to_camera(p[1]), c.to_camera(p[2])};
  double e2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& w = q.weights[i];
    const Vec3 y = w[0] * Y[0] + w[1] * Y[1] + w[2] * Y[2];
    const double wx = std::max(-X[i].z(), c.near), wy = std::max(-y.z(), c.near);
    const double dx = X[i].x() * wy - y.x() * wx, dy = X[i].y() * wy - y.y() * wx;
    const double inv = 1 / (wx * wy);
    e2 = std::max(e2, (dx * dx + dy * dy) * (inv * inv));
  }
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
    double r = 0;
    for (unsigned i = 0; i < 2; ++i) {
      const Halfedge he = halfedge(e, i);
      if (m.is_boundary(he) || m.halfedge(m.face(he)) != he) continue;
      const auto v = m.vertices(m.face(he));
      const ViewError err = classify(view_, *rule_, samples(s, h, faces_, m.face(he).idx(), v),
                                     {m.point(v[0]), m.point(v[1]), m.point(v[2])}, scratch_);
      if (!err.outside && !err.back_facing) r = std::max(r, err.pixels / o_.pixels);
    }
    return r;
  }

  double simplify_rank(const DeformableSurface& s, const Hierarchy& h, Vertex w) override {
    const Mesh& m = h.mesh();
    // The faces the weld restores: each fine face (p0, w, a) with parent p0 becomes
    // (p0, p1, a) — w lies on p0-p1, so the cyclic order is kept (see criteria.cpp).
    std::array<Vertex, 4> ring{};
    std::size_t k = 0;
    for (Vertex x : m.vertices(w)) {
      ADM_ASSERT(k < 4);
      if (k < 4) ring[k] = x;
      ++k;
    }
    const Vertex p0 = ring[0], p1 = ring[2];
    double r = std::numeric_limits<double>::infinity();
    std::uint32_t slot = 2 * w.idx();
    for (Face f : m.faces(w)) {
      auto v = m.vertices(f);
      if (std::find(v.begin(), v.end(), p0) == v.end()) continue;
      std::replace(v.begin(), v.end(), w, p1);
      const ViewError err = classify(view_, *rule_, samples(s, h, welds_, slot++, v),
                                     {m.point(v[0]), m.point(v[1]), m.point(v[2])}, scratch_);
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
  /// slot k n + i) and S there at the key's epoch (values[k n + i]).
  struct Store {
    std::vector<Key> keys;
    std::unique_ptr<SampledModel> model;
    std::vector<Vec3> values;
  };

  /// The samples of the triangle with corners v kept in `slot` of `store`: taken anew (the
  /// fields sampled at the rule's points into the store's SampledModel) unless the slot holds
  /// the same (u,v) corners; re-evaluated from those samples once per q.
  const Vec3* samples(const DeformableSurface& s, const Hierarchy& h, Store& store, std::uint32_t slot,
                      const std::array<Vertex, 3>& v) {
    const std::size_t n = rule_->size();
    if (!store.model) {
      store.model = std::make_unique<SampledModel>(s.model(), SampledModelOptions{1});
      model_ = &s.model();
    }
    ADM_ASSERT(model_ == &s.model());
    if (slot >= store.keys.size()) {
      store.keys.resize(std::max<std::size_t>(std::size_t(slot) + 1, 2 * store.keys.size()));
      store.values.resize(store.keys.size() * n);
    }
    Key& key = store.keys[slot];
    const std::array<Vec2, 3> uv{h.uv(v[0]), h.uv(v[1]), h.uv(v[2])};
    Vec3* out = store.values.data() + std::size_t(slot) * n;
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
      store.model->eval_range(s.parameters(), first, {out, n});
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
  Scratch scratch;
  return classify(View(camera, options.silhouette_margin), q, S.data(), p, scratch);
}

}  // namespace adm
