#include "adm/vision/fit.h"

#include <ceres/ceres.h>
#include <ceres/manifold.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <set>

#include "adm/core/check.h"

namespace adm::vision {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMadToSigma = 1.482602218505602;  // 1 / Phi^-1(3/4): MAD -> sigma for Gaussian noise
constexpr std::size_t kMinLandmarks = 6;

// ---- LandmarkModel's roles ---------------------------------------------------------------

SampledModel sample_landmarks(const Model& model, const std::vector<Vec2>& uv) {
  SampledModelOptions o;
  o.threads = 1;  // 468 points: threads cost more than they save, and a fit runs on one core
  try {
    return SampledModel(model, uv, o);
  } catch (const InvalidInput& e) {
    throw InvalidInput(adm::detail::concat("landmark model: the model cannot be evaluated at a landmark's (u,v): ", e.what()));
  }
}

// Mirror partners on the canonical face: the nearest vertex to (-x, y, z). The canonical mesh
// is mirror-symmetric, so this must be an involution (a bijection paired with itself).
std::vector<std::size_t> mirror_pairs(const std::vector<Vec3>& p) {
  std::vector<std::size_t> m(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3 r(-p[i].x(), p[i].y(), p[i].z());
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < p.size(); ++j) {
      const double d = (p[j] - r).squaredNorm();
      if (d < best) {
        best = d;
        m[i] = j;
      }
    }
  }
  for (std::size_t i = 0; i < p.size(); ++i)
    ADM_CHECK(m[m[i]] == i, "landmark model: the canonical face is not mirror-symmetric at vertex ", i,
              " (its mirror partner ", m[i], " pairs with ", m[m[i]], ")");
  return m;
}

std::vector<std::size_t> mirror_parameters(const Model& model) {
  const auto& ps = model.parameters();
  std::vector<std::size_t> out(ps.size());
  for (std::size_t k = 0; k < ps.size(); ++k) {
    out[k] = k;
    std::string name = ps[k].name;
    for (const auto& [a, b] : {std::pair<std::string, std::string>{"_left", "_right"}, {"_right", "_left"}}) {
      const auto at = name.rfind(a);
      if (at == std::string::npos) continue;
      std::string other = name.substr(0, at) + b + name.substr(at + a.size());
      for (std::size_t j = 0; j < ps.size(); ++j)
        if (ps[j].name == other) out[k] = j;
      break;
    }
  }
  return out;
}

}  // namespace

LandmarkModel::LandmarkModel(std::shared_ptr<const Model> model, const face::FaceData& data)
    : model_(model != nullptr ? std::move(model) : throw InvalidInput("landmark model: no model")),
      uv_(data.uv),
      sampled_(sample_landmarks(*model_, uv_)) {
  ADM_CHECK(uv_.size() == kMediaPipeLandmarks, "landmark model: the face data has ", uv_.size(), " vertices; the ",
            kMediaPipeScheme, " scheme has ", kMediaPipeLandmarks);
  const auto& ps = model_->parameters();
  for (std::size_t k = 0; k < ps.size(); ++k)
    (ps[k].name.rfind("pca_", 0) == 0 ? identity_ : expression_).push_back(k);
  silhouette_.assign(uv_.size(), false);
  for (std::uint32_t v : data.region("silhouette")) silhouette_[v] = true;
  std::set<std::size_t> stable;
  for (const char* side : {"right", "left"})
    for (const char* part : {"EyeUpper0", "EyeUpper1", "EyeUpper2", "EyeLower0", "EyeLower1", "EyeLower2"})
      for (std::uint32_t v : data.region(std::string(side) + part)) stable.insert(v);
  for (const char* r : {"midwayBetweenEyes", "noseTip", "noseBottom", "noseRightCorner", "noseLeftCorner"})
    for (std::uint32_t v : data.region(r)) stable.insert(v);
  stable_.assign(stable.begin(), stable.end());
  mirror_ = mirror_pairs(data.identity("canonical").positions);
  mirror_param_ = mirror_parameters(*model_);
}

std::vector<Vec3> LandmarkModel::points(std::span<const double> q) const {
  std::vector<Vec3> out(sampled_.slot_count());
  sampled_.eval(q, std::span<Vec3>(out));
  return out;
}

void set_free_groups(FitOptions& options, std::string_view groups) {
  options.free_pose = options.free_camera = options.free_expression = options.free_identity = false;
  for (std::size_t start = 0; start <= groups.size();) {
    const std::size_t end = std::min(groups.find(',', start), groups.size());
    const std::string_view g = groups.substr(start, end - start);
    start = end + 1;
    if (g == "pose")
      options.free_pose = true;
    else if (g == "camera")
      options.free_camera = true;
    else if (g == "expression")
      options.free_expression = true;
    else if (g == "identity")
      options.free_identity = true;
    else
      adm::detail::throw_invalid_input(adm::detail::concat(
          "unknown group '", g, "' (known: pose, camera, expression, identity; comma-separated)"));
  }
}

double FitResult::parameter(const std::string& name) const {
  for (std::size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return q[k];
  adm::detail::throw_invalid_input(adm::detail::concat("fit result: no parameter named \"", name, "\""));
}

namespace {

// ---- the least-squares problem -----------------------------------------------------------

// The model points and their Jacobians at the q Ceres evaluates, computed once per q for all
// the landmarks' residual blocks (which Ceres evaluates one after another at the same q).
class PointCache {
 public:
  // The storage is left uninitialised: update() writes every entry before it is read.
  explicit PointCache(const LandmarkModel& lm)
      : lm_(lm), P_(lm.model().parameters().size()), pts_(lm.size()),
        jac_(std::make_unique_for_overwrite<double[]>(3 * P_ * lm.size())), jac_size_(3 * P_ * lm.size()) {}

  std::size_t n_parameters() const { return P_; }
  void update(const double* q, bool need_jacobian) {
    const bool pts_ok = have_pts_ && same(q, q_pts_);
    const bool jac_ok = have_jac_ && same(q, q_jac_);
    if (need_jacobian ? (pts_ok && jac_ok) : pts_ok) return;
    const std::span<const double> qs(q, P_);
    if (need_jacobian) {
      lm_.sampled().eval(qs, std::span<Vec3>(pts_), std::span<double>(jac_.get(), jac_size_));
      q_jac_.assign(q, q + P_);
      have_jac_ = true;
    } else {
      lm_.sampled().eval(qs, std::span<Vec3>(pts_));
    }
    q_pts_.assign(q, q + P_);
    have_pts_ = true;
  }
  const Vec3& point(std::size_t i) const { return pts_[i]; }
  /// 3 x P, column-major.
  const double* jacobian(std::size_t i) const { return jac_.get() + 3 * P_ * i; }

 private:
  bool same(const double* q, const std::vector<double>& r) const {
    return P_ == 0 || std::memcmp(q, r.data(), P_ * sizeof(double)) == 0;
  }
  const LandmarkModel& lm_;
  std::size_t P_;
  std::vector<Vec3> pts_;
  std::unique_ptr<double[]> jac_;
  std::size_t jac_size_;
  std::vector<double> q_pts_, q_jac_;
  bool have_pts_ = false, have_jac_ = false;
};

// d(R(Q) p)/dQ for a unit quaternion in Eigen's storage order (x, y, z, w), from
// R p = p + 2 w (v x p) + 2 v x (v x p); along the unit sphere (the manifold's tangent) it is
// the derivative of the rotation.
Eigen::Matrix<double, 3, 4> drotate_dquaternion(const double* Q, const Vec3& p) {
  const Vec3 v(Q[0], Q[1], Q[2]);
  const double w = Q[3];
  Eigen::Matrix3d px;
  px << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;
  Eigen::Matrix<double, 3, 4> D;
  D.leftCols<3>() = -2 * w * px + 2 * (v.dot(p) * Eigen::Matrix3d::Identity() + v * p.transpose() - 2 * p * v.transpose());
  D.col(3) = 2 * v.cross(p);
  return D;
}

struct BlockLayout {
  bool has_q = false, has_depth = false;
  int q = -1, depth = -1;  // indices of the blocks after rotation (0), translation (1), focal or scale (2)
};

// The robust loss in square-root form. For a landmark's residual vector e (normalised by sigma,
// weighted) with s = |e|^2, the residual handed to the solver is g(s) e with
// g(s) = sqrt(rho(s) / s), so that half its squared norm is half rho(s), Ceres's robust cost;
// its Jacobian is g J + 2 g'(s) e (e^T J). Huber: rho = s up to a^2, then 2 a sqrt(s) - a^2;
// Cauchy: rho = a^2 log(1 + s / a^2). Folding the loss into the residual lets all landmarks
// be one residual block (one batched model evaluation per step instead of one per landmark).
struct Robust {
  RobustLoss kind = RobustLoss::kNone;
  double a = 1;
  // rho(s), rho'(s), and the curvature of rho(|e|^2) along e, rho' + 2 s rho'', clamped at 0
  // (Huber's is 0 on its linear part; Cauchy's is negative beyond s = a^2).
  void rho(double s, double& r, double& r1, double& radial) const {
    r = s;
    r1 = radial = 1;
    if (kind == RobustLoss::kHuber) {
      if (s <= a * a) return;
      const double rs = std::sqrt(s);
      r = 2 * a * rs - a * a;
      r1 = a / rs;
      radial = 0;
    } else if (kind == RobustLoss::kCauchy) {
      const double b = a * a;
      r = b * std::log1p(s / b);
      r1 = 1 / (1 + s / b);
      radial = std::max(0.0, r1 * (b - s) / (b + s));
    }
  }
  // g and dg/ds at s.
  void weight(double s, double& g, double& dg) const {
    g = 1;
    dg = 0;
    if (kind == RobustLoss::kHuber) {
      if (s <= a * a) return;
      const double rs = std::sqrt(s);
      g = std::sqrt(2 * a / rs - a * a / s);
      dg = (-a / (s * rs) + a * a / (s * s)) / (2 * g);
    } else if (kind == RobustLoss::kCauchy) {
      const double b = a * a;
      if (s < 1e-8 * b) {  // series: rho / s = 1 - s / (2 b) + ...
        g = 1 - s / (4 * b);
        dg = -1 / (4 * b);
        return;
      }
      const double rho = b * std::log1p(s / b), drho = 1 / (1 + s / b);
      g = std::sqrt(rho / s);
      dg = (drho * s - rho) / (s * s) / (2 * g);
    }
  }
};

// The free unknowns' tangent space, as Ceres's manifolds define it: the rotation's 3 (the
// quaternion manifold's delta, a rotation by 2 |delta| about delta in camera axes), the
// translation's 3, log f (or log s), the free model parameters, the depth's scale and offset.
// An offset of -1: held.
struct Tangent {
  int rotation = -1, translation = -1, scale = -1, q = -1, depth = -1, n = 0;
  std::vector<std::size_t> free_q;  // model parameter of tangent coordinate q + j
};

// Every landmark's residual, 2 rows (pixels) or 3 (pixels + relative depth, or cm) each,
// normalised by sigma, weighted by sqrt(w) and robustified.
class LandmarksCost final : public ceres::CostFunction {
 public:
  struct Row {
    std::size_t i;  // landmark
    Vec3 obs;
    double k;       // sqrt(w) / sigma
    bool depth;     // this landmark has a depth row
  };

  LandmarksCost(PointCache* cache, std::vector<Row> rows, bool pixels, const Camera& cam, const BlockLayout& layout,
                double depth_ratio, Robust robust)
      : cache_(cache), rows_(std::move(rows)), pixels_(pixels), cx_(cam.cx), cy_(cam.cy), layout_(layout),
        depth_ratio_(depth_ratio), robust_(robust) {
    int m = 0;
    for (const Row& r : rows_) m += pixels_ ? (r.depth ? 3 : 2) : 3;
    set_num_residuals(m);
    auto* sizes = mutable_parameter_block_sizes();
    *sizes = {4, 3, 1};
    if (layout.has_q) sizes->push_back(static_cast<std::int32_t>(cache->n_parameters()));
    if (layout.has_depth) sizes->push_back(2);
  }

  const std::vector<Row>& rows() const { return rows_; }
  int height(const Row& r) const { return pixels_ ? (r.depth ? 3 : 2) : 3; }

  bool Evaluate(double const* const* x, double* r, double** J) const override {
    const std::size_t P = cache_->n_parameters();
    const bool want_q = J != nullptr && layout_.has_q && J[layout_.q] != nullptr;
    const bool has_depth = layout_.has_depth;
    return landmarks(x, want_q, [&](const Row& L, std::size_t row, int m, const double* res_in, const Landmark& d) {
      double* res = r + row;
      std::copy(res_in, res_in + m, res);
      double sq = 0;
      for (int a = 0; a < m; ++a) sq += res[a] * res[a];
      double g = 1, dg = 0;
      robust_.weight(sq, g, dg);
      // Corrected rows: g B + 2 dg e (e^T B), applied to each block's m x cols rows B.
      const auto correct = [&](double* B, std::size_t cols) {
        if (dg != 0) {
          for (std::size_t c = 0; c < cols; ++c) {
            double eB = 0;
            for (int a = 0; a < m; ++a) eB += res[a] * B[static_cast<std::size_t>(a) * cols + c];
            for (int a = 0; a < m; ++a) {
              double& b = B[static_cast<std::size_t>(a) * cols + c];
              b = g * b + 2 * dg * res[a] * eB;
            }
          }
        } else if (g != 1) {
          for (std::size_t c = 0; c < static_cast<std::size_t>(m) * cols; ++c) B[c] *= g;
        }
      };
      if (J != nullptr) {
        if (J[0]) {
          const Eigen::Matrix<double, 3, 4> D = d.dX * drotate_dquaternion(x[0], *d.p);
          double* B = J[0] + 4 * row;
          for (int a = 0; a < m; ++a)
            for (int c = 0; c < 4; ++c) B[4 * a + c] = D(a, c);
          correct(B, 4);
        }
        if (J[1]) {
          double* B = J[1] + 3 * row;
          for (int a = 0; a < m; ++a)
            for (int c = 0; c < 3; ++c) B[3 * a + c] = d.dt(a, c);
          correct(B, 3);
        }
        if (J[2]) {
          double* B = J[2] + row;
          for (int a = 0; a < m; ++a) B[a] = d.dlog[a];
          correct(B, 1);
        }
        if (want_q) {
          const double* Jp = cache_->jacobian(L.i);  // 3 x P, column-major
          double* B = J[layout_.q] + row * P;
          for (int a = 0; a < m; ++a) {
            double* Ba = B + static_cast<std::size_t>(a) * P;
            const double a0 = d.dp(a, 0), a1 = d.dp(a, 1), a2 = d.dp(a, 2);
            for (std::size_t k = 0; k < P; ++k) Ba[k] = a0 * Jp[3 * k] + a1 * Jp[3 * k + 1] + a2 * Jp[3 * k + 2];
          }
          correct(B, P);
        }
        if (has_depth && J[layout_.depth]) {
          double* Jd = J[layout_.depth] + 2 * row;
          std::fill(Jd, Jd + 2 * m, 0.0);
          if (L.depth)
            for (int c = 0; c < 2; ++c) Jd[4 + c] = d.ddepth[c];
          correct(Jd, 2);
        }
      }
      if (g != 1)
        for (int a = 0; a < m; ++a) res[a] *= g;
    });
  }

  /// The residuals without the loss, r (num_residuals()), and, with A, their Jacobian in the
  /// tangent space T (Ceres's manifolds' deltas; row-major, num_residuals() x T.n, written
  /// whole): for the dense solver, which applies the loss per landmark.
  bool evaluate_tangent(double const* const* x, double* r, double* A, const Tangent& T) const {
    const auto n = static_cast<std::size_t>(T.n);
    std::vector<double> J(A != nullptr ? 3 * n : 0);
    return tangent_rows(x, T, A != nullptr ? J.data() : nullptr,
                        [&](std::size_t row, int m, const double* res, const double* rows) {
                          std::copy(res, res + m, r + row);
                          if (A != nullptr && rows != nullptr)
                            std::copy(rows, rows + static_cast<std::size_t>(m) * n, A + row * n);
                        });
  }

  /// Calls visit(first row, rows m, residual (m, without the loss), J) for each landmark at x,
  /// with J its rows' Jacobian in the tangent space T (m x T.n, row-major), written into the
  /// caller's scratch J (3 T.n; the visitor may overwrite it), or nullptr where J is. False
  /// where a landmark is behind the camera.
  template <class Visit>
  [[gnu::always_inline]] bool tangent_rows(double const* const* x, const Tangent& T, double* J, Visit&& visit) const {
    const auto n = static_cast<std::size_t>(T.n);
    const bool jacobian = J != nullptr;
    // The model's columns in tangent order: all of them, in order, when every one is free.
    bool all_q = T.q >= 0 && T.free_q.size() == cache_->n_parameters();
    for (std::size_t c = 0; all_q && c < T.free_q.size(); ++c) all_q = T.free_q[c] == c;
    return landmarks(x, jacobian && T.q >= 0,
                     [&](const Row& L, std::size_t row, int m, const double* res, const Landmark& d)
                         __attribute__((always_inline)) {
      if (!jacobian) {
        visit(row, m, res, static_cast<const double*>(nullptr));
        return;
      }
      // The tangent's blocks are contiguous, so every entry of the rows is written.
      const Vec3& Rp = d.Rp;
      const double* Jp = T.q >= 0 ? cache_->jacobian(L.i) : nullptr;  // 3 x P, column-major
      for (int a = 0; a < m; ++a) {
        double* Ja = J + static_cast<std::size_t>(a) * n;
        if (T.rotation >= 0) {
          // The rotation's tangent delta turns R p by 2 delta x R p: the row dX_a (-2 [R p]x),
          // which is -2 dX_a x R p.
          const double x0 = d.dX(a, 0), x1 = d.dX(a, 1), x2 = d.dX(a, 2);
          Ja[T.rotation + 0] = -2 * (x1 * Rp.z() - x2 * Rp.y());
          Ja[T.rotation + 1] = -2 * (x2 * Rp.x() - x0 * Rp.z());
          Ja[T.rotation + 2] = -2 * (x0 * Rp.y() - x1 * Rp.x());
        }
        if (T.translation >= 0)
          for (int c = 0; c < 3; ++c) Ja[T.translation + c] = d.dt(a, c);
        if (T.scale >= 0) Ja[T.scale] = d.dlog[a];
        if (Jp != nullptr) {
          const double a0 = d.dp(a, 0), a1 = d.dp(a, 1), a2 = d.dp(a, 2);
          double* Jq = Ja + T.q;
          if (all_q) {
            for (std::size_t k = 0; k < T.free_q.size(); ++k)
              Jq[k] = a0 * Jp[3 * k] + a1 * Jp[3 * k + 1] + a2 * Jp[3 * k + 2];
          } else {
            for (std::size_t c = 0; c < T.free_q.size(); ++c) {
              const std::size_t k = T.free_q[c];
              Jq[c] = a0 * Jp[3 * k] + a1 * Jp[3 * k + 1] + a2 * Jp[3 * k + 2];
            }
          }
        }
        if (T.depth >= 0)
          for (int c = 0; c < 2; ++c) Ja[T.depth + c] = a == 2 ? d.ddepth[c] : 0.0;
      }
      visit(row, m, res, J);
    });
  }

 private:
  // One landmark's derivatives: of its residual rows with respect to the camera-frame point X
  // (dX), to the translation (dt), to log f or log s (dlog), to the model point p (dp = dX R
  // times the scale), to the depth's scale and offset (its third row's, ddepth).
  struct Landmark {
    const Vec3* p;
    Vec3 Rp;
    Eigen::Matrix3d dX, dt, dp;
    double dlog[3];
    double ddepth[2];
  };

  // Calls write(row, first row, rows, residual, derivatives) for each landmark at x; false
  // where a landmark is behind the camera.
  template <class Write>
  [[gnu::always_inline]] bool landmarks(double const* const* x, bool want_q, Write&& write) const {
    cache_->update(layout_.has_q ? x[layout_.q] : nullptr, want_q);  // a model without parameters: its points once
    const Eigen::Map<const Eigen::Quaterniond> Q(x[0]);
    const Eigen::Matrix3d R = Q.toRotationMatrix();
    const Eigen::Map<const Vec3> t(x[1]);
    const double e2 = std::exp(x[2][0]);  // f (pixels) or the scale s (cm)
    const bool has_depth = layout_.has_depth;
    const double da = has_depth ? x[layout_.depth][0] : 0, db = has_depth ? x[layout_.depth][1] : 0;
    std::size_t row = 0;
    Landmark d;
    double res[3];
    for (const Row& L : rows_) {
      const Vec3& p = cache_->point(L.i);
      d.p = &p;
      d.Rp = R * p;
      const int m = height(L);
      d.dX.setZero();
      d.dlog[0] = d.dlog[1] = d.dlog[2] = 0;
      d.ddepth[0] = d.ddepth[1] = 0;
      if (pixels_) {
        const Vec3 X = d.Rp + t;
        if (!(X.z() < -1e-9)) return false;  // behind the camera: Ceres rejects the step
        const double iz = 1.0 / -X.z();
        const double u = cx_ + e2 * X.x() * iz, v = cy_ - e2 * X.y() * iz;
        res[0] = L.k * (u - L.obs.x());
        res[1] = L.k * (v - L.obs.y());
        d.dX.row(0) << L.k * e2 * iz, 0, L.k * e2 * X.x() * iz * iz;
        d.dX.row(1) << 0, -L.k * e2 * iz, -L.k * e2 * X.y() * iz * iz;
        d.dlog[0] = L.k * (u - cx_);
        d.dlog[1] = L.k * (v - cy_);
        if (L.depth) {
          const double kd = L.k * depth_ratio_;
          res[2] = kd * (da * -X.z() + db - L.obs.z());
          d.dX.row(2) << 0, 0, -kd * da;
          d.ddepth[0] = kd * -X.z();
          d.ddepth[1] = kd;
        }
        d.dt = d.dX;
        d.dp = d.dX * R;
      } else {
        const Vec3 X = e2 * d.Rp + t;
        for (int a = 0; a < 3; ++a) res[a] = L.k * (X(a) - L.obs(a));
        d.dX = L.k * e2 * Eigen::Matrix3d::Identity();  // d/d(Rp) times e2; t's own is k I
        d.dt = L.k * Eigen::Matrix3d::Identity();
        for (int a = 0; a < 3; ++a) d.dlog[a] = L.k * e2 * d.Rp(a);
        d.dp = d.dX * R;
      }
      write(L, row, m, res, d);
      row += static_cast<std::size_t>(m);
    }
    return true;
  }

  PointCache* cache_;
  std::vector<Row> rows_;
  bool pixels_;
  double cx_, cy_;
  BlockLayout layout_;
  double depth_ratio_;
  Robust robust_;
};

// The identity coefficients' Gaussian prior: q_k / s for each k in `ks`.
class IdentityPrior final : public ceres::CostFunction {
 public:
  IdentityPrior(std::vector<std::size_t> ks, std::size_t P, double sd) : ks_(std::move(ks)), P_(P), inv_(1.0 / sd) {
    set_num_residuals(static_cast<int>(ks_.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<std::int32_t>(P));
  }
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    for (std::size_t j = 0; j < ks_.size(); ++j) r[j] = inv_ * x[0][ks_[j]];
    if (J && J[0]) {
      std::fill(J[0], J[0] + ks_.size() * P_, 0.0);
      for (std::size_t j = 0; j < ks_.size(); ++j) J[0][j * P_ + ks_[j]] = inv_;
    }
    return true;
  }

 private:
  std::vector<std::size_t> ks_;
  std::size_t P_;
  double inv_;
};

// A scalar Gaussian prior: (x - mean) / sd.
class ScalarPrior final : public ceres::SizedCostFunction<1, 1> {
 public:
  ScalarPrior(double mean, double sd) : mean_(mean), inv_(1.0 / sd) {}
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    r[0] = inv_ * (x[0][0] - mean_);
    if (J && J[0]) J[0][0] = inv_;
    return true;
  }

 private:
  double mean_, inv_;
};

// ---- the state of a fit --------------------------------------------------------------------

struct State {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // storage x, y, z, w
  Vec3 translation = Vec3(0, 0, -50);
  double log_focal = 0;  // pixels; log scale for cm fits
  std::vector<double> q;
  double depth[2] = {0, 0};
};

// How linearize() forms the curvature of a landmark's rho(|e|^2) / 2, with e = e(x) and its
// Jacobian J (the residuals' own second derivatives left out, as in Gauss-Newton):
//   kMajorizer: rho' J^T J, the curvature of the quadratic that bounds the loss from above
//     (rho is concave in s), as Ceres forms it for a loss function (Triggs et al.'s correction,
//     which is the scaling by sqrt(rho') where rho'' <= 0, as for Huber and Cauchy). It is
//     safe far from the solution, but along e it overstates the curvature (Huber's is 0 on its
//     linear part), so the steps fall short by about the share of landmarks there and converge
//     linearly (about 5x per step at sigma = 1 px).
//   kNewton: J^T W J, W = rho' (I - u u^T) + max(rho' + 2 s rho'', 0) u u^T, u = e / |e|: exact
//     across e and clamped at 0 along it. Quadratic convergence once the landmarks keep their
//     side of the loss's bend, i.e. near the solution.
// The gradient is the exact rho' J^T e in every case.
enum class Curvature { kMajorizer, kNewton };

// The Gram kernel: gram += B^T B on and below the diagonal (rounded up to whole vectors of 4
// on the right), for rows <= kGramRows rows of B, each of n entries padded with zeros to ld,
// gram ld x ld, both row-major. The rows of a few landmarks at a time, so each entry of gram is
// loaded and stored once per block, not once per row.
constexpr std::size_t kGramRows = 8;

template <std::size_t R>
[[gnu::always_inline]] inline void gram_rows(double* __restrict gram, const double* __restrict B, std::size_t n,
                                             std::size_t ld) {
  for (std::size_t i = 0; i < n; ++i) {
    double b[R];
    for (std::size_t r = 0; r < R; ++r) b[r] = B[r * ld + i];
    double* __restrict row = gram + i * ld;
    const std::size_t end = std::min(ld, (i + 4) / 4 * 4);
    for (std::size_t j = 0; j < end; ++j) {
      double v = row[j];
      for (std::size_t r = 0; r < R; ++r) v += b[r] * B[r * ld + j];
      row[j] = v;
    }
  }
}

[[gnu::always_inline]] inline void add_gram(double* gram, const double* B, std::size_t rows, std::size_t n,
                                            std::size_t ld) {
  switch (rows) {
    case 8: gram_rows<8>(gram, B, n, ld); break;
    case 7: gram_rows<7>(gram, B, n, ld); break;
    case 6: gram_rows<6>(gram, B, n, ld); break;
    case 5: gram_rows<5>(gram, B, n, ld); break;
    case 4: gram_rows<4>(gram, B, n, ld); break;
    case 3: gram_rows<3>(gram, B, n, ld); break;
    case 2: gram_rows<2>(gram, B, n, ld); break;
    case 1: gram_rows<1>(gram, B, n, ld); break;
    default: break;
  }
}

// One landmark's M rows J (M x n, row-major) with the loss's weights (see Curvature): its part of
// the gradient, grad += rho' J^T e (eJ = e^T J), and its curvature's rows B = alpha J +
// beta e (e^T J) (M x n, stride ld).
template <int M>
[[gnu::always_inline]] inline void weigh_rows(const double* __restrict e, const double* __restrict J, std::size_t n,
                                              double rho1, double alpha, double beta, double* __restrict eJ,
                                              double* __restrict grad, double* __restrict B, std::size_t ld) {
  for (std::size_t c = 0; c < n; ++c) {
    double v = 0;
    for (int a = 0; a < M; ++a) v += e[a] * J[static_cast<std::size_t>(a) * n + c];
    eJ[c] = v;
    grad[c] += rho1 * v;
  }
  for (int a = 0; a < M; ++a) {
    const double* __restrict Ja = J + static_cast<std::size_t>(a) * n;
    double* __restrict Ba = B + static_cast<std::size_t>(a) * ld;
    const double b = beta * e[a];
    for (std::size_t c = 0; c < n; ++c) Ba[c] = alpha * Ja[c] + b * eJ[c];
  }
}

// The x86-64 build's linearization and covariance also in an AVX2 + FMA version, chosen when
// the library loads (the two agree to rounding: the FMA version contracts a * b + c). GCC only:
// Clang 16 leaves the inline functions such a clone calls undefined at link time.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__ELF__)
#define ADM_FIT_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define ADM_FIT_CLONES
#endif

// The dense solver's work space: the landmarks' residual without the loss (the loss is applied
// per landmark), the blocks' Jacobians, the rows in the tangent space.
struct Linearization {
  std::unique_ptr<LandmarksCost> cost;
  BlockLayout layout;
  Tangent tangent;
  Robust robust;
  std::vector<double> J;      // one landmark's rows in the tangent space (3 x tangent)
  std::size_t ld = 0;         // the tangent's size rounded up to whole vectors of 4
  std::vector<double> block;  // kGramRows x ld: loss-weighted rows waiting for add_gram()
  std::vector<double> gram;   // ld x ld: the curvature's lower triangle (and some of the upper)
  Eigen::VectorXd g;
  Eigen::RowVectorXd eJ;
  bool scores = false;    // fill G (in a Newton linearization)
  std::vector<double> G;  // landmarks x ld, row-major: rho' J^T e (the padding 0)
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

double mad_sigma(const std::vector<double>& e) {
  const double m = median(e);
  std::vector<double> d(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) d[i] = std::abs(e[i] - m);
  return kMadToSigma * median(std::move(d));
}

class Fitter {
 public:
  Fitter(const LandmarkModel& lm, const Landmarks& obs, const FitOptions& o)
      : lm_(lm), obs_(obs), o_(o), P_(lm.model().parameters().size()), pixels_(obs.units == LandmarkUnits::kPixels) {}

  FitResult run();
  detail::JacobianCheck check(const FitResult& at, double h, double h_model);

 private:
  void validate();
  void start_parameters();
  // The start's model points are those at s_.q (the start parameters).
  void closed_form_start(const std::vector<Vec3>& pts);
  void start_depth(const std::vector<Vec3>& pts);
  // Residual components (pixels or cm) at the state, of the weight-1 landmarks present.
  std::vector<double> residual_components() const;
  // One solve at sigma, by the solver FitOptions::solver chooses.
  void solve(double sigma, bool loose = false);
  void solve_ceres(double sigma, bool loose);
  void solve_dense(double sigma, bool loose);
  BlockLayout layout() const;
  Robust robust() const;
  std::unique_ptr<LandmarksCost> landmarks_cost(double sigma, const BlockLayout& layout, Robust robust) const;
  void build(ceres::Problem& problem, double sigma);
  Tangent tangent() const;
  Linearization linearization(double sigma) const;
  // x moved by delta in the tangent space (no projection onto the bounds).
  void plus(const Tangent& T, const State& x, const Eigen::VectorXd& delta, State& out) const;
  // The objective at `x` (half the sum of rho over the landmarks plus the priors' squares); with
  // H and g, also its curvature and gradient in the tangent space. False where a landmark is
  // behind the camera.
  ADM_FIT_CLONES bool linearize(Linearization& lin, const State& x, Curvature curvature, double& value,
                                Eigen::MatrixXd* H, Eigen::VectorXd* g) const;
  ADM_FIT_CLONES void covariance(FitResult& out, double sigma);
  Vec2 project_point(const Vec3& p) const;

  const LandmarkModel& lm_;
  const Landmarks& obs_;
  const FitOptions& o_;
  std::size_t P_;
  bool pixels_;
  Camera camera_;
  double log_focal0_ = 0;
  bool focal_free_ = false, use_depth_ = false;
  std::vector<double> w_;           // per landmark weight (0: not used)
  std::vector<bool> held_;          // per model parameter
  State s_;
  std::unique_ptr<PointCache> cache_;
  bool dense_ = false;  // the solver of this fit
  // The dense solve's Newton curvature H and scores G at its solution (covariance()'s).
  struct Final {
    double sigma;
    Eigen::MatrixXd H;
    std::vector<double> G;  // as Linearization::G
  };
  std::optional<Final> final_;
  int iterations_ = 0;
  double cost_ = kNaN;
  std::string termination_;
  bool converged_ = false;
};

void Fitter::validate() {
  ADM_CHECK(obs_.scheme == kMediaPipeScheme, "fit: the landmarks' scheme \"", obs_.scheme, "\" is not \"",
            kMediaPipeScheme, "\"");
  ADM_CHECK(obs_.points.size() == lm_.size(), "fit: ", obs_.points.size(), " landmarks; the model has ", lm_.size());
  if (pixels_)
    ADM_CHECK(obs_.image_width > 0 && obs_.image_height > 0, "fit: pixel landmarks need the image's size (",
              obs_.image_width, " x ", obs_.image_height, ")");
  for (std::size_t i = 0; i < obs_.points.size(); ++i)
    if (obs_.points[i].present)
      ADM_CHECK(obs_.points[i].position.allFinite(), "fit: landmark ", i, " is not finite");
  ADM_CHECK(o_.weights.empty() || o_.weights.size() == lm_.size(), "fit: FitOptions::weights has ", o_.weights.size(),
            " entries; it must be empty or have one per landmark (", lm_.size(), ")");
  for (std::size_t i = 0; i < o_.weights.size(); ++i)
    ADM_CHECK(std::isfinite(o_.weights[i]) && o_.weights[i] >= 0, "fit: FitOptions::weights[", i, "] is ",
              o_.weights[i], "; weights must be finite and >= 0");
  const auto positive = [](double x) { return std::isfinite(x) && x > 0; };
  ADM_CHECK(std::isfinite(o_.silhouette_weight) && o_.silhouette_weight >= 0, "fit: FitOptions::silhouette_weight is ",
            o_.silhouette_weight, "; it must be finite and >= 0");
  ADM_CHECK(positive(o_.identity_prior_sd), "fit: FitOptions::identity_prior_sd is ", o_.identity_prior_sd,
            "; it must be positive");
  ADM_CHECK(positive(o_.focal_prior_sd), "fit: FitOptions::focal_prior_sd is ", o_.focal_prior_sd,
            "; it must be positive");
  ADM_CHECK(std::isfinite(o_.loss_scale) && o_.loss_scale >= 0, "fit: FitOptions::loss_scale is ", o_.loss_scale,
            "; it must be finite and >= 0");
  ADM_CHECK(std::isfinite(o_.sigma) && o_.sigma >= 0, "fit: FitOptions::sigma is ", o_.sigma, "; it must be >= 0");
  ADM_CHECK(positive(o_.sigma_floor), "fit: FitOptions::sigma_floor is ", o_.sigma_floor, "; it must be positive");
  ADM_CHECK(std::isfinite(o_.depth_weight) && o_.depth_weight >= 0, "fit: FitOptions::depth_weight is ",
            o_.depth_weight, "; it must be finite and >= 0");
  ADM_CHECK(o_.max_iterations >= 1 && o_.max_iterations <= 10000, "fit: FitOptions::max_iterations is ",
            o_.max_iterations, "; it must be in 1 .. 10000");
  if (o_.focal) ADM_CHECK(positive(*o_.focal), "fit: the focal length ", *o_.focal, " px must be positive");
  if (o_.pose)
    ADM_CHECK(o_.pose->rotation.allFinite() && o_.pose->translation.allFinite() &&
                  (o_.pose->rotation * o_.pose->rotation.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-6 &&
                  o_.pose->rotation.determinant() > 0,
              "fit: FitOptions::pose's rotation must be a rotation matrix and its translation finite");
  if (o_.warm_start) {
    const FitResult& w = *o_.warm_start;
    std::vector<std::string> names;
    for (const auto& p : lm_.model().parameters()) names.push_back(p.name);
    ADM_CHECK(w.names == names && w.q.size() == P_, "fit: the warm start comes from another model");
    ADM_CHECK(w.units == obs_.units, "fit: the warm start is a fit of other units (pixels vs cm)");
  }
  ADM_CHECK(o_.free_pose || o_.pose || o_.warm_start,
            "fit: holding the pose fixed needs a pose (FitOptions::pose) or a warm start");
}

void Fitter::start_parameters() {
  const auto& ps = lm_.model().parameters();
  s_.q = lm_.model().defaults();
  if (o_.warm_start) s_.q = o_.warm_start->q;
  held_.assign(P_, false);
  for (std::size_t k : lm_.identity_parameters()) held_[k] = !o_.free_identity;
  for (std::size_t k : lm_.expression_parameters()) held_[k] = !o_.free_expression;
  for (const auto& [name, value] : o_.fixed) {
    const std::size_t k = lm_.model().parameter(name);  // throws naming an unknown one
    ADM_CHECK(std::isfinite(value) && value >= ps[k].min && value <= ps[k].max, "fit: the fixed value ", value,
              " of \"", name, "\" is outside its range [", ps[k].min, ", ", ps[k].max, "]");
    s_.q[k] = value;
    held_[k] = true;
  }
  // A start strictly inside the bounds for the free parameters (Ceres needs a feasible start;
  // a muscle at exactly 0 is feasible, so only clamp).
  for (std::size_t k = 0; k < P_; ++k) s_.q[k] = std::clamp(s_.q[k], ps[k].min, ps[k].max);

  w_.assign(lm_.size(), 0.0);
  for (std::size_t i = 0; i < lm_.size(); ++i) {
    if (!obs_.points[i].present) continue;
    double w = lm_.is_silhouette()[i] ? o_.silhouette_weight : 1.0;
    if (!o_.weights.empty()) w *= o_.weights[i];
    w_[i] = w;
  }
  std::size_t used = 0;
  for (double w : w_) used += w > 0 ? 1u : 0u;
  ADM_CHECK(used >= kMinLandmarks, "fit: ", used, " landmarks are present with a positive weight; a fit needs at least ",
            kMinLandmarks);

  if (pixels_) {
    camera_ = Camera::from_fov(obs_.image_width, obs_.image_height, o_.vertical_fov_degrees);
    log_focal0_ = std::log(camera_.focal);
    if (o_.focal) camera_.focal = *o_.focal;
    focal_free_ = !o_.focal && o_.free_camera;
    s_.log_focal = std::log(camera_.focal);
    if (o_.warm_start && focal_free_) s_.log_focal = std::log(o_.warm_start->camera.focal);
    std::size_t with_z = 0;
    for (std::size_t i = 0; i < lm_.size(); ++i) with_z += (w_[i] > 0 && obs_.points[i].has_z) ? 1u : 0u;
    use_depth_ = o_.depth_weight > 0 && with_z >= kMinLandmarks;
  } else {
    s_.log_focal = 0;  // log scale
  }
  // Unknowns against equations.
  std::size_t unknowns = (o_.free_pose ? 6u : 0u) + (pixels_ ? (focal_free_ ? 1u : 0u) : 1u) + (use_depth_ ? 2u : 0u);
  for (bool h : held_) unknowns += h ? 0 : 1;
  const std::size_t equations = used * (pixels_ ? 2 : 3) + (o_.free_identity ? lm_.identity_parameters().size() : 0);
  ADM_CHECK(equations > unknowns, "fit: ", used, " landmarks give ", equations, " equations for ", unknowns,
            " unknowns; give more landmarks or hold more parameters fixed");
}

Vec2 Fitter::project_point(const Vec3& p) const {
  Camera c = camera_;
  c.focal = std::exp(s_.log_focal);
  return project(c, Vec3(s_.rotation * p + s_.translation));
}

// The start without a guess. Pixels: an affine camera x = A p + b from the stable landmarks by
// linear least squares, re-weighted (Huber) against outliers; its rows' nearest scaled
// orthonormal pair gives R and the scale s = f / depth. Centimetres: Umeyama's similarity.
void Fitter::closed_form_start(const std::vector<Vec3>& pts) {
  std::vector<std::size_t> set;
  for (std::size_t i : lm_.stable())
    if (w_[i] > 0) set.push_back(i);
  if (set.size() < kMinLandmarks) {
    set.clear();
    for (std::size_t i = 0; i < lm_.size(); ++i)
      if (w_[i] > 0) set.push_back(i);
  }
  const auto n = set.size();
  std::vector<double> rw(n, 1.0);
  if (pixels_) {
    Eigen::Matrix<double, 2, 4> A = Eigen::Matrix<double, 2, 4>::Zero();
    for (int iter = 0; iter < 5; ++iter) {
      Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
      Eigen::Matrix<double, 4, 2> rhs = Eigen::Matrix<double, 4, 2>::Zero();
      for (std::size_t j = 0; j < n; ++j) {
        const Eigen::Vector4d a(pts[set[j]].x(), pts[set[j]].y(), pts[set[j]].z(), 1.0);
        N += rw[j] * a * a.transpose();
        rhs += rw[j] * a * obs_.points[set[j]].position.head<2>().transpose();
      }
      const Eigen::LDLT<Eigen::Matrix4d> ldlt(N);
      ADM_CHECK(ldlt.info() == Eigen::Success && ldlt.isPositive(),
                "fit: the landmarks are degenerate (the start's affine camera is undetermined)");
      A = ldlt.solve(rhs).transpose();
      std::vector<double> e(n);
      for (std::size_t j = 0; j < n; ++j) {
        const Eigen::Vector4d a(pts[set[j]].x(), pts[set[j]].y(), pts[set[j]].z(), 1.0);
        e[j] = (A * a - obs_.points[set[j]].position.head<2>()).norm();
      }
      const double scale = std::max(1.345 * kMadToSigma * median(e), 1e-6);
      for (std::size_t j = 0; j < n; ++j) rw[j] = e[j] <= scale ? 1.0 : scale / e[j];
    }
    Eigen::Matrix<double, 2, 3> M;
    M.row(0) = A.block<1, 3>(0, 0);
    M.row(1) = -A.block<1, 3>(1, 0);  // image y grows downward
    const Eigen::JacobiSVD<Eigen::Matrix<double, 2, 3>> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const double scale = 0.5 * (svd.singularValues()(0) + svd.singularValues()(1));
    ADM_CHECK(std::isfinite(scale) && scale > 0, "fit: the landmarks are degenerate (zero scale at the start)");
    const Eigen::Matrix<double, 2, 3> rows = svd.matrixU() * svd.matrixV().leftCols<2>().transpose();
    Eigen::Matrix3d R;
    R.row(0) = rows.row(0);
    R.row(1) = rows.row(1);
    R.row(2) = rows.row(0).cross(rows.row(1));
    const double f = std::exp(s_.log_focal);
    const double d = f / scale;
    Vec3 mean = Vec3::Zero();
    double wsum = 0;
    for (std::size_t j = 0; j < n; ++j) {
      mean += rw[j] * pts[set[j]];
      wsum += rw[j];
    }
    mean /= wsum;
    const Vec2 xm = A.leftCols<3>() * mean + A.col(3);
    const Vec3 C((xm.x() - camera_.cx) * d / f, -(xm.y() - camera_.cy) * d / f, -d);
    s_.rotation = Eigen::Quaterniond(R);
    s_.translation = C - R * mean;
  } else {
    Vec3 mp = Vec3::Zero(), mx = Vec3::Zero();
    for (std::size_t j = 0; j < n; ++j) {
      mp += pts[set[j]];
      mx += obs_.points[set[j]].position;
    }
    mp /= static_cast<double>(n);
    mx /= static_cast<double>(n);
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    double vp = 0;
    for (std::size_t j = 0; j < n; ++j) {
      S += (obs_.points[set[j]].position - mx) * (pts[set[j]] - mp).transpose();
      vp += (pts[set[j]] - mp).squaredNorm();
    }
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Vector3d d(1, 1, (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1);
    const Eigen::Matrix3d R = svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
    const double scale = svd.singularValues().dot(d) / vp;
    ADM_CHECK(std::isfinite(scale) && scale > 0, "fit: the 3D landmarks are degenerate (zero scale at the start)");
    s_.rotation = Eigen::Quaterniond(R);
    s_.log_focal = std::log(scale);
    s_.translation = mx - scale * R * mp;
  }
  s_.rotation.normalize();
}

// The depth's scale and offset by least squares against the start's camera depths.
void Fitter::start_depth(const std::vector<Vec3>& pts) {
  Eigen::Matrix2d N = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < lm_.size(); ++i) {
    if (w_[i] <= 0 || !obs_.points[i].has_z) continue;
    const double depth = -(s_.rotation * pts[i] + s_.translation).z();
    const Eigen::Vector2d a(depth, 1);
    N += a * a.transpose();
    rhs += a * obs_.points[i].position.z();
  }
  const Eigen::Vector2d ab = N.ldlt().solve(rhs);
  if (ab.allFinite()) {
    s_.depth[0] = ab(0);
    s_.depth[1] = ab(1);
  }
}

std::vector<double> Fitter::residual_components() const {
  const std::vector<Vec3> pts = lm_.points(s_.q);
  std::vector<double> e;
  e.reserve(3 * lm_.size());
  const double scale = std::exp(s_.log_focal);
  const auto add = [&](bool silhouette) {
    for (std::size_t i = 0; i < lm_.size(); ++i) {
      if (w_[i] <= 0 || lm_.is_silhouette()[i] != silhouette) continue;
      const Vec3& x = obs_.points[i].position;
      if (pixels_) {
        const Vec2 d = project_point(pts[i]) - x.head<2>();
        e.insert(e.end(), {d.x(), d.y()});
      } else {
        const Vec3 d = scale * (s_.rotation * pts[i]) + s_.translation - x;
        e.insert(e.end(), {d.x(), d.y(), d.z()});
      }
    }
  };
  add(false);
  if (e.size() < 2 * kMinLandmarks) add(true);  // (almost) only silhouette landmarks: use them
  return e;
}

BlockLayout Fitter::layout() const {
  BlockLayout layout;
  layout.has_q = P_ > 0;
  int next = 3;
  if (layout.has_q) layout.q = next++;
  layout.has_depth = pixels_ && use_depth_;
  if (layout.has_depth) layout.depth = next++;
  return layout;
}

Robust Fitter::robust() const {
  Robust robust;
  robust.kind = o_.loss;
  robust.a = o_.loss_scale > 0 ? o_.loss_scale : (o_.loss == RobustLoss::kCauchy ? 2.385 : 1.345);
  return robust;
}

std::unique_ptr<LandmarksCost> Fitter::landmarks_cost(double sigma, const BlockLayout& layout, Robust robust) const {
  std::vector<LandmarksCost::Row> rows;
  for (std::size_t i = 0; i < lm_.size(); ++i) {
    if (w_[i] <= 0) continue;
    rows.push_back({i, obs_.points[i].position, std::sqrt(w_[i]) / sigma, layout.has_depth && obs_.points[i].has_z});
  }
  return std::make_unique<LandmarksCost>(cache_.get(), std::move(rows), pixels_, camera_, layout,
                                         std::sqrt(o_.depth_weight), robust);
}

void Fitter::build(ceres::Problem& problem, double sigma) {
  const BlockLayout layout = this->layout();
  const bool any_free = std::find(held_.begin(), held_.end(), false) != held_.end();
  const bool all_free = std::find(held_.begin(), held_.end(), true) == held_.end();

  problem.AddParameterBlock(s_.rotation.coeffs().data(), 4, new ceres::EigenQuaternionManifold);
  problem.AddParameterBlock(s_.translation.data(), 3);
  problem.AddParameterBlock(&s_.log_focal, 1);
  if (!o_.free_pose) {
    problem.SetParameterBlockConstant(s_.rotation.coeffs().data());
    problem.SetParameterBlockConstant(s_.translation.data());
  }
  if (pixels_ && !focal_free_) problem.SetParameterBlockConstant(&s_.log_focal);
  if (layout.has_q) {
    double* q = s_.q.data();
    if (any_free && !all_free) {
      std::vector<int> constant;
      for (std::size_t k = 0; k < P_; ++k)
        if (held_[k]) constant.push_back(static_cast<int>(k));
      problem.AddParameterBlock(q, static_cast<int>(P_), new ceres::SubsetManifold(static_cast<int>(P_), constant));
    } else {
      problem.AddParameterBlock(q, static_cast<int>(P_));
    }
    if (!any_free) problem.SetParameterBlockConstant(q);
    const auto& ps = lm_.model().parameters();
    for (std::size_t k = 0; k < P_; ++k) {
      problem.SetParameterLowerBound(q, static_cast<int>(k), ps[k].min);
      problem.SetParameterUpperBound(q, static_cast<int>(k), ps[k].max);
    }
  }
  if (layout.has_depth) problem.AddParameterBlock(s_.depth, 2);

  std::vector<double*> blocks = {s_.rotation.coeffs().data(), s_.translation.data(), &s_.log_focal};
  if (layout.has_q) blocks.push_back(s_.q.data());
  if (layout.has_depth) blocks.push_back(s_.depth);
  problem.AddResidualBlock(landmarks_cost(sigma, layout, robust()).release(), nullptr, blocks);
  if (layout.has_q && o_.free_identity) {
    std::vector<std::size_t> ks;
    for (std::size_t k : lm_.identity_parameters())
      if (!held_[k]) ks.push_back(k);
    if (!ks.empty()) problem.AddResidualBlock(new IdentityPrior(ks, P_, o_.identity_prior_sd), nullptr, s_.q.data());
  }
  if (pixels_ && focal_free_)
    problem.AddResidualBlock(new ScalarPrior(log_focal0_, o_.focal_prior_sd), nullptr, &s_.log_focal);
}

void Fitter::solve(double sigma, bool loose) {
  if (dense_)
    solve_dense(sigma, loose);
  else
    solve_ceres(sigma, loose);
}

void Fitter::solve_ceres(double sigma, bool loose) {
  ceres::Problem problem;
  build(problem, sigma);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.num_threads = 1;
  so.max_num_iterations = o_.max_iterations;
  // A relative cost change of 1e-6 is, at the normalised cost of about m / 2 for m residuals,
  // a Delta chi^2 of about 1e-6 m (1e-3 for 468 landmarks): the parameters are then a few
  // hundredths of their standard deviations from the minimum. Tighter, the float32 samples' rounding decides the cost and
  // steps are rejected one after another (on a warm start: 14 iterations, half of them
  // rejected, against 5). A first solve only has to find the noise level: 1e-4 there.
  so.function_tolerance = loose ? 1e-4 : 1e-6;
  so.gradient_tolerance = 1e-10;
  so.parameter_tolerance = loose ? 1e-5 : 1e-7;
  // With bounds, Ceres follows an infeasible trust-region step with a projected line search that
  // evaluates the Jacobian at every trial; the projection of the step alone (the bounds clamp
  // each step) converges as well here at a third of the evaluations.
  so.max_num_line_search_step_size_iterations = 0;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  iterations_ += static_cast<int>(summary.num_successful_steps + summary.num_unsuccessful_steps);
  termination_ = ceres::TerminationTypeToString(summary.termination_type) + std::string(": ") + summary.message;
  converged_ = summary.termination_type == ceres::CONVERGENCE;
  cost_ = summary.final_cost;
  s_.rotation.normalize();
}

Tangent Fitter::tangent() const {
  Tangent t;
  const auto take = [&](int& at, int size) {
    at = t.n;
    t.n += size;
  };
  if (o_.free_pose) {
    take(t.rotation, 3);
    take(t.translation, 3);
  }
  if (!pixels_ || focal_free_) take(t.scale, 1);
  for (std::size_t k = 0; k < P_; ++k)
    if (!held_[k]) t.free_q.push_back(k);
  if (!t.free_q.empty()) take(t.q, static_cast<int>(t.free_q.size()));
  if (use_depth_) take(t.depth, 2);
  return t;
}

std::array<const double*, 5> parameter_blocks(const State& x, const BlockLayout& L) {
  std::array<const double*, 5> b = {x.rotation.coeffs().data(), x.translation.data(), &x.log_focal, nullptr, nullptr};
  if (L.has_q) b[static_cast<std::size_t>(L.q)] = x.q.data();
  if (L.has_depth) b[static_cast<std::size_t>(L.depth)] = x.depth;
  return b;
}

ADM_FIT_CLONES bool Fitter::linearize(Linearization& lin, const State& x, Curvature curvature, double& value,
                                      Eigen::MatrixXd* H, Eigen::VectorXd* g) const {
  const Tangent& T = lin.tangent;
  const auto blocks = parameter_blocks(x, lin.layout);
  const bool jacobian = H != nullptr;
  const auto n = static_cast<std::size_t>(T.n);
  const std::size_t ld = lin.ld;
  if (jacobian) {
    lin.g.setZero(T.n);
    std::fill(lin.gram.begin(), lin.gram.end(), 0.0);
  }
  // The scores' rows are written whole (the padding stays 0) in a Newton linearization.
  if (lin.scores && lin.G.size() != lin.cost->rows().size() * ld) lin.G.assign(lin.cost->rows().size() * ld, 0.0);
  value = 0;
  std::size_t landmark = 0, held = 0;  // held: rows in lin.block
  double* const eJ = lin.eJ.data();
  double* const grad = lin.g.data();
  const bool ok = lin.cost->tangent_rows(
      blocks.data(), T, jacobian ? lin.J.data() : nullptr,
      [&](std::size_t, int m, const double* e, const double* J) __attribute__((always_inline)) {
        double sq = 0;
        for (int a = 0; a < m; ++a) sq += e[a] * e[a];
        double rho = 0, rho1 = 0, radial = 0;
        lin.robust.rho(sq, rho, rho1, radial);
        value += 0.5 * rho;
        if (J != nullptr) {
          // The loss on this landmark's rows J (m x n) and its part of the gradient, rho' J^T e;
          // then the rows B = alpha J + beta e (e^T J), whose B^T B is the curvature, go into
          // the block that the Gram kernel adds to the curvature a few landmarks at a time.
          const double alpha = std::sqrt(rho1);
          const double beta =
              curvature == Curvature::kNewton && radial != rho1 && sq > 0 ? -(alpha - std::sqrt(radial)) / sq : 0.0;
          if (held + static_cast<std::size_t>(m) > kGramRows) {
            add_gram(lin.gram.data(), lin.block.data(), held, n, ld);
            held = 0;
          }
          double* B = lin.block.data() + held * ld;
          if (m == 2)
            weigh_rows<2>(e, J, n, rho1, alpha, beta, eJ, grad, B, ld);
          else
            weigh_rows<3>(e, J, n, rho1, alpha, beta, eJ, grad, B, ld);
          held += static_cast<std::size_t>(m);
          if (lin.scores && curvature == Curvature::kNewton)
            for (std::size_t c = 0; c < n; ++c) lin.G[landmark * ld + c] = rho1 * eJ[c];
        }
        ++landmark;
      });
  if (!ok) return false;
  if (jacobian) {
    if (held > 0) add_gram(lin.gram.data(), lin.block.data(), held, n, ld);
    H->resize(T.n, T.n);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j <= i; ++j) {
        const double v = lin.gram[i * ld + j];
        (*H)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = v;
        (*H)(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = v;
      }
    *g = lin.g;
  }
  // The priors.
  if (T.q >= 0 && o_.free_identity) {
    const double inv = 1.0 / o_.identity_prior_sd;
    for (std::size_t c = 0; c < T.free_q.size(); ++c) {
      const std::size_t k = T.free_q[c];
      if (lm_.model().parameters()[k].name.rfind("pca_", 0) != 0) continue;
      const double r = inv * x.q[k];
      value += 0.5 * r * r;
      if (jacobian) {
        const auto i = static_cast<Eigen::Index>(static_cast<std::size_t>(T.q) + c);
        (*H)(i, i) += inv * inv;
        (*g)(i) += inv * r;
      }
    }
  }
  if (pixels_ && focal_free_) {
    const double inv = 1.0 / o_.focal_prior_sd, r = inv * (x.log_focal - log_focal0_);
    value += 0.5 * r * r;
    if (jacobian) {
      (*H)(T.scale, T.scale) += inv * inv;
      (*g)(T.scale) += inv * r;
    }
  }
  return std::isfinite(value);
}

// Levenberg-Marquardt on dense matrices, for a small problem started near its solution (a
// warm start in tracking: 936 residuals and 16 unknowns), where Ceres's general machinery
// (building and preprocessing the problem, the per-block bookkeeping of every evaluation)
// costs several times the arithmetic. The same objective as the Ceres solve (the same
// residuals, loss, priors and bounds); the loss applied per landmark as Ceres applies a loss
// function (so the curvature in each landmark's tangential direction is exact, where the square-
// root form's overstates it by up to 2x and the steps fall short); Marquardt's diagonal
// damping, as Ceres's LM, with Nielsen's update; the bounds by projection, with the parameters
// at a bound whose gradient points out of the box held for the step. Ceres's tolerances.
Linearization Fitter::linearization(double sigma) const {
  Linearization lin;
  lin.layout = layout();
  lin.tangent = tangent();
  lin.robust = robust();
  lin.cost = landmarks_cost(sigma, lin.layout, Robust{});  // the loss is applied per landmark
  const auto n = static_cast<std::size_t>(lin.tangent.n);
  lin.ld = (n + 3) / 4 * 4;
  lin.J.resize(3 * n);
  lin.block.assign(kGramRows * lin.ld, 0.0);  // the padding columns stay 0
  lin.gram.resize(lin.ld * lin.ld);
  lin.eJ.resize(lin.tangent.n);
  return lin;
}

void Fitter::plus(const Tangent& T, const State& x, const Eigen::VectorXd& delta, State& out) const {
  out = x;
  if (T.rotation >= 0) {
    ceres::EigenQuaternionManifold().Plus(x.rotation.coeffs().data(), delta.data() + T.rotation,
                                          out.rotation.coeffs().data());
    for (int c = 0; c < 3; ++c) out.translation(c) = x.translation(c) + delta(T.translation + c);
  }
  if (T.scale >= 0) out.log_focal = x.log_focal + delta(T.scale);
  for (std::size_t c = 0; c < T.free_q.size(); ++c)
    out.q[T.free_q[c]] = x.q[T.free_q[c]] + delta(static_cast<Eigen::Index>(static_cast<std::size_t>(T.q) + c));
  if (T.depth >= 0)
    for (int c = 0; c < 2; ++c) out.depth[c] = x.depth[c] + delta(T.depth + c);
}

void Fitter::solve_dense(double sigma, bool loose) {
  Linearization lin = linearization(sigma);
  const Tangent& T = lin.tangent;
  const int n = T.n;

  const double ftol = loose ? 1e-4 : 1e-6, ptol = loose ? 1e-5 : 1e-7, gtol = 1e-10;
  const auto& ps = lm_.model().parameters();
  State x = s_, trial = s_;
  double cost = 0, trial_cost = 0;
  Eigen::MatrixXd H, trial_H, M;
  Eigen::VectorXd g, trial_g, delta(n);
  converged_ = false;
  final_.reset();
  Curvature curvature = Curvature::kMajorizer, x_curvature = curvature;
  lin.scores = o_.covariance;  // keep the scores of the solution's linearization for covariance()
  std::vector<double> x_scores;
  if (!linearize(lin, x, curvature, cost, &H, &g)) {
    termination_ = "FAILURE: dense LM: the start puts a landmark behind the camera";
    return;
  }
  if (n == 0) {
    converged_ = true;
    cost_ = cost;
    termination_ = "CONVERGENCE: dense LM: nothing to estimate";
    return;
  }
  std::swap(x_scores, lin.G);
  double lambda = 1e-4, nu = 2;  // Ceres's LM: an initial trust region radius of 1e4
  termination_ = "NO_CONVERGENCE: dense LM: the maximum number of iterations";
  std::vector<bool> active(static_cast<std::size_t>(n));
  for (int it = 0; it < o_.max_iterations; ++it) {
    // The parameters at a bound whose descent direction leaves the box stay there this step.
    double gmax = 0;
    for (int i = 0; i < n; ++i) {
      bool hold = false;
      if (T.q >= 0 && i >= T.q && i < T.q + static_cast<int>(T.free_q.size())) {
        const std::size_t k = T.free_q[static_cast<std::size_t>(i - T.q)];
        hold = (x.q[k] <= ps[k].min && g(i) > 0) || (x.q[k] >= ps[k].max && g(i) < 0);
      }
      active[static_cast<std::size_t>(i)] = !hold;
      if (!hold) gmax = std::max(gmax, std::abs(g(i)));
    }
    if (gmax <= gtol) {
      converged_ = true;
      termination_ = "CONVERGENCE: dense LM: gradient tolerance";
      break;
    }
    M = H;
    for (int i = 0; i < n; ++i) {
      if (!active[static_cast<std::size_t>(i)]) {
        M.row(i).setZero();
        M.col(i).setZero();
        M(i, i) = 1;
        continue;
      }
      M(i, i) += lambda * std::clamp(H(i, i), 1e-6, 1e32);
    }
    Eigen::VectorXd rhs = -g;
    for (int i = 0; i < n; ++i)
      if (!active[static_cast<std::size_t>(i)]) rhs(i) = 0;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(M);
    delta = ldlt.solve(rhs);
    ++iterations_;
    double predicted = 0;
    bool ok = ldlt.info() == Eigen::Success && delta.allFinite();
    if (ok) {
      // The model's own prediction of the decrease; then the trial state, the model parameters
      // projected onto their ranges (delta becomes the step taken).
      const double to_go = -(g.dot(delta) + 0.5 * delta.dot(H * delta));
      plus(T, x, delta, trial);
      bool projected = false;
      for (std::size_t c = 0; c < T.free_q.size(); ++c) {
        const std::size_t k = T.free_q[c];
        const auto i = static_cast<Eigen::Index>(static_cast<std::size_t>(T.q) + c);
        const double v = std::clamp(trial.q[k], ps[k].min, ps[k].max);
        projected = projected || v != trial.q[k];
        trial.q[k] = v;
        delta(i) = trial.q[k] - x.q[k];
      }
      predicted = -(g.dot(delta) + 0.5 * delta.dot(H * delta));
      // Near the solution (the undamped model predicts less than 5 % of the cost to go),
      // Newton's curvature from here on; where it predicts less than the function tolerance
      // for a step inside the bounds, done.
      const bool undamped = lambda <= 1e-3;
      if (undamped && to_go < 5e-2 * cost) curvature = Curvature::kNewton;
      if (undamped && !projected && to_go >= 0 && to_go <= ftol * cost) {
        converged_ = true;
        termination_ = "CONVERGENCE: dense LM: function tolerance (predicted)";
        break;
      }
      ok = linearize(lin, trial, curvature, trial_cost, &trial_H, &trial_g);
    }
    if (ok && trial_cost < cost) {
      const double ratio = predicted > 0 ? (cost - trial_cost) / predicted : 0;
      const double change = cost - trial_cost;
      // |x| over the ambient coordinates, as Ceres measures the parameter tolerance.
      double xnorm2 = x.rotation.coeffs().squaredNorm() + x.translation.squaredNorm() + x.log_focal * x.log_focal +
                      x.depth[0] * x.depth[0] + x.depth[1] * x.depth[1];
      for (double v : x.q) xnorm2 += v * v;
      const double small_step = ptol * (std::sqrt(xnorm2) + ptol);
      const double previous = cost;
      std::swap(x, trial);
      std::swap(H, trial_H);
      std::swap(g, trial_g);
      std::swap(x_scores, lin.G);
      x_curvature = curvature;
      cost = trial_cost;
      lambda *= std::max(1.0 / 3.0, 1 - std::pow(2 * ratio - 1, 3));
      nu = 2;
      if (change <= ftol * previous) {
        converged_ = true;
        termination_ = "CONVERGENCE: dense LM: function tolerance";
        break;
      }
      if (delta.norm() <= small_step) {
        converged_ = true;
        termination_ = "CONVERGENCE: dense LM: parameter tolerance";
        break;
      }
    } else {
      trial = x;
      lambda *= nu;
      nu *= 2;
      if (lambda > 1e32) {
        termination_ = "FAILURE: dense LM: no step decreases the cost";
        break;
      }
    }
  }
  cost_ = cost;
  if (o_.covariance && x_curvature == Curvature::kNewton && n > 0)
    final_ = Final{sigma, std::move(H), std::move(x_scores)};
  s_ = std::move(x);
  s_.rotation.normalize();
}

// The covariance of the estimate, the sandwich H^-1 V H^-1 (Huber's robust form): H the
// objective's Newton curvature at the solution (see Curvature), V = sum_i g_i g_i^T the spread
// of the landmarks' scores g_i = rho'_i J_i^T e_i, both in the tangent space of the free
// parameters. H is inverted through its eigen-decomposition, so a direction the data does not
// determine (eigenvalue below 1e-12 of the largest) gets no variance instead of an infinite one.
// Residuals are already divided by sigma, so this is in the parameters' own units.
ADM_FIT_CLONES void Fitter::covariance(FitResult& out, double sigma) {
  const Tangent T = tangent();
  const int n = T.n;
  if (n == 0) return;
  const auto un = static_cast<std::size_t>(n), ld = (un + 3) / 4 * 4;
  // The dense solve's last linearization when it is Newton's at the solution and this sigma.
  Eigen::MatrixXd H;
  std::vector<double> scores;
  if (final_ && final_->sigma == sigma) {
    H = std::move(final_->H);
    scores = std::move(final_->G);
  } else {
    Linearization lin = linearization(sigma);
    Eigen::VectorXd g;
    double value = 0;
    lin.scores = true;
    if (!linearize(lin, s_, Curvature::kNewton, value, &H, &g)) return;
    scores = std::move(lin.G);
  }
  // V = G^T G, the scores' spread, by the Gram kernel.
  std::vector<double> gram(ld * ld, 0.0);
  const std::size_t rows = scores.size() / ld;
  for (std::size_t i = 0; i < rows; i += kGramRows)
    add_gram(gram.data(), scores.data() + i * ld, std::min(kGramRows, rows - i), un, ld);
  Eigen::MatrixXd V(n, n);
  for (std::size_t i = 0; i < un; ++i)
    for (std::size_t j = 0; j <= i; ++j)
      V(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          V(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = gram[i * ld + j];
  final_.reset();
  // H^-1 by Cholesky where H is safely positive definite (an estimated reciprocal condition
  // number above 1e-9, so every eigenvalue is far above the cut below), else through the
  // eigen-decomposition (several times the cost), with the cut.
  Eigen::MatrixXd Hinv;
  const Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() == Eigen::Success && llt.rcond() > 1e-9) {
    Hinv = llt.solve(Eigen::MatrixXd::Identity(n, n));
  } else {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
    if (eig.info() != Eigen::Success) return;
    const Eigen::VectorXd& ev = eig.eigenvalues();
    const double cut = 1e-12 * std::max(ev.maxCoeff(), 0.0);
    Eigen::VectorXd inv(n);
    for (int i = 0; i < n; ++i) inv(i) = ev(i) > cut ? 1.0 / ev(i) : 0.0;
    Hinv = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
  }
  const Eigen::MatrixXd C = Hinv * V * Hinv;
  const auto var = [&](int i) { return std::max(C(i, i), 0.0); };
  if (T.rotation >= 0) {
    // The quaternion manifold's tangent delta rotates by 2 |delta| about delta (camera axes).
    const Eigen::Matrix3d Cr = 4.0 * C.block(T.rotation, T.rotation, 3, 3);
    for (int a = 0; a < 3; ++a) out.rotation_std(a) = std::sqrt(std::max(Cr(a, a), 0.0)) / kDeg;
    out.angles_std = angles_std(s_.rotation.toRotationMatrix(), Cr);
    for (int a = 0; a < 3; ++a) out.translation_std(a) = std::sqrt(var(T.translation + a));
  }
  if (T.scale >= 0) (pixels_ ? out.focal_std : out.scale_std) = std::exp(s_.log_focal) * std::sqrt(var(T.scale));
  for (std::size_t j = 0; j < T.free_q.size(); ++j)
    out.q_std[T.free_q[j]] = std::sqrt(var(T.q + static_cast<int>(j)));
}

FitResult Fitter::run() {
  const auto t0 = std::chrono::steady_clock::now();
  validate();
  start_parameters();
  cache_ = std::make_unique<PointCache>(lm_);
  dense_ = o_.solver == FitSolver::kDense || (o_.solver == FitSolver::kAuto && o_.warm_start != nullptr);

  double sigma = o_.sigma;
  if (o_.warm_start) {
    const FitResult& w = *o_.warm_start;
    s_.rotation = Eigen::Quaterniond(w.pose.rotation).normalized();
    s_.translation = w.pose.translation;
    if (!pixels_) s_.log_focal = std::log(w.scale);
    if (sigma == 0) sigma = std::max(w.sigma, o_.sigma_floor);
    if (w.depth_scale != 0 || w.depth_offset != 0) {
      s_.depth[0] = w.depth_scale;
      s_.depth[1] = w.depth_offset;
    }
  }
  const bool closed_form = !o_.pose && !o_.warm_start;
  const bool depth_start = use_depth_ && !(o_.warm_start && (s_.depth[0] != 0 || s_.depth[1] != 0));
  std::vector<Vec3> start_pts;
  if (closed_form || depth_start) start_pts = lm_.points(s_.q);
  if (o_.pose) {
    s_.rotation = Eigen::Quaterniond(o_.pose->rotation).normalized();
    s_.translation = o_.pose->translation;
  } else if (closed_form) {
    closed_form_start(start_pts);
  }
  if (depth_start) start_depth(start_pts);

  if (sigma > 0) {
    solve(std::max(sigma, o_.sigma_floor));
    sigma = std::max(sigma, o_.sigma_floor);
  } else {
    // Solve at the start's residual spread, then again at the spread of the solution's
    // residuals until the two agree (within 1.5x): sigma weighs the data against the priors,
    // so a sigma far above the solution's residuals would leave the priors' pull in it.
    sigma = std::max(mad_sigma(residual_components()), o_.sigma_floor);
    bool loose = true;
    for (int stage = 0; stage < 6; ++stage) {
      solve(sigma, loose);
      const double next = std::max(mad_sigma(residual_components()), o_.sigma_floor);
      const bool agree = next <= 1.5 * sigma && next >= sigma / 1.5;
      if (agree && !loose) break;
      if (!agree) sigma = next;
      loose = false;  // after the first solve, solve to convergence
    }
  }

  FitResult out;
  out.units = obs_.units;
  for (const auto& p : lm_.model().parameters()) out.names.push_back(p.name);
  out.q = s_.q;
  out.q_std.assign(P_, kNaN);
  out.q_free.resize(P_);
  for (std::size_t k = 0; k < P_; ++k) out.q_free[k] = !held_[k];
  out.pose.rotation = s_.rotation.toRotationMatrix();
  out.pose.translation = s_.translation;
  out.angles = angles_from_rotation(out.pose.rotation);
  if (pixels_) {
    out.camera = camera_;
    if (focal_free_) out.camera.focal = std::exp(s_.log_focal);
    out.focal_free = focal_free_;
    if (use_depth_) {
      out.depth_scale = s_.depth[0];
      out.depth_offset = s_.depth[1];
    }
  } else {
    out.scale = std::exp(s_.log_focal);
  }
  out.sigma = sigma;
  out.loss_scale = o_.loss == RobustLoss::kNone
                       ? 0
                       : sigma * (o_.loss_scale > 0 ? o_.loss_scale : (o_.loss == RobustLoss::kCauchy ? 2.385 : 1.345));

  // The model's points at the solution: the cache's when the solve evaluated them last there.
  cache_->update(s_.q.data(), false);
  const auto pts = [&](std::size_t i) -> const Vec3& { return cache_->point(i); };
  out.fitted.resize(lm_.size());
  out.fitted_3d.resize(lm_.size());
  out.residual.assign(lm_.size(), kNaN);
  double ss = 0;
  for (std::size_t i = 0; i < lm_.size(); ++i) {
    const Vec3 X = out.scale * (out.pose.rotation * pts(i)) + out.pose.translation;
    out.fitted_3d[i] = X;
    out.fitted[i] = pixels_ ? project(out.camera, X) : X.head<2>();
    if (!obs_.points[i].present) continue;
    const double e = pixels_ ? (out.fitted[i] - obs_.points[i].position.head<2>()).norm()
                             : (X - obs_.points[i].position).norm();
    out.residual[i] = e;
    ss += e * e;
    ++out.n_used;
  }
  out.rms = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(out.n_used, 1)));
  const std::size_t a = LandmarkModel::kRightEyeOuter, b = LandmarkModel::kLeftEyeOuter;
  out.iod = pixels_ ? (out.fitted[a] - out.fitted[b]).norm() : (out.fitted_3d[a] - out.fitted_3d[b]).norm();
  out.nme = out.iod > 0 ? out.rms / out.iod : kNaN;
  out.iterations = iterations_;
  out.solver = dense_ ? "dense" : "ceres";
  out.cost = cost_;
  out.termination = termination_;
  out.converged = converged_;
  if (o_.covariance) covariance(out, sigma);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

detail::JacobianCheck Fitter::check(const FitResult& at, double h, double h_model) {
  FitOptions o = o_;
  o.warm_start = &at;
  o.pose.reset();
  Fitter f(lm_, obs_, o);
  f.validate();
  f.start_parameters();
  f.cache_ = std::make_unique<PointCache>(lm_);
  f.s_.rotation = Eigen::Quaterniond(at.pose.rotation).normalized();
  f.s_.translation = at.pose.translation;
  f.s_.log_focal = pixels_ ? std::log(at.camera.focal) : std::log(at.scale);
  f.s_.q = at.q;
  f.s_.depth[0] = at.depth_scale;
  f.s_.depth[1] = at.depth_offset;
  if (f.use_depth_ && at.depth_scale == 0 && at.depth_offset == 0) f.start_depth(lm_.points(f.s_.q));
  ceres::Problem problem;
  f.build(problem, std::max(at.sigma, o_.sigma_floor));
  std::vector<ceres::ResidualBlockId> ids;
  problem.GetResidualBlocks(&ids);
  detail::JacobianCheck out;
  for (ceres::ResidualBlockId id : ids) {
    const ceres::CostFunction* cost = problem.GetCostFunctionForResidualBlock(id);
    std::vector<double*> blocks;
    problem.GetParameterBlocksForResidualBlock(id, &blocks);
    const auto& sizes = cost->parameter_block_sizes();
    const int m = cost->num_residuals();
    std::vector<std::vector<double>> x(blocks.size());
    for (std::size_t b = 0; b < blocks.size(); ++b) x[b].assign(blocks[b], blocks[b] + sizes[b]);
    std::vector<const double*> xp(blocks.size());
    const auto refresh = [&] {
      for (std::size_t b = 0; b < blocks.size(); ++b) xp[b] = x[b].data();
    };
    refresh();
    std::vector<std::vector<double>> J(blocks.size());
    std::vector<double*> Jp(blocks.size());
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      J[b].assign(static_cast<std::size_t>(m * sizes[b]), 0.0);
      Jp[b] = J[b].data();
    }
    std::vector<double> r(static_cast<std::size_t>(m)), rp(r.size()), rm(r.size());
    ADM_CHECK(cost->Evaluate(xp.data(), r.data(), Jp.data()), "check_fit_jacobians: a residual failed to evaluate");
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const bool model_block = blocks[b] == f.s_.q.data();
      double diff = 0, size = 0;
      for (int c = 0; c < sizes[b]; ++c) {
        const double x0 = x[b][static_cast<std::size_t>(c)];
        const double step = (model_block ? h_model : h) * std::max(1.0, std::abs(x0));
        x[b][static_cast<std::size_t>(c)] = x0 + step;
        refresh();
        ADM_CHECK(cost->Evaluate(xp.data(), rp.data(), nullptr), "check_fit_jacobians: a residual failed to evaluate");
        x[b][static_cast<std::size_t>(c)] = x0 - step;
        refresh();
        ADM_CHECK(cost->Evaluate(xp.data(), rm.data(), nullptr), "check_fit_jacobians: a residual failed to evaluate");
        x[b][static_cast<std::size_t>(c)] = x0;
        refresh();
        for (int i = 0; i < m; ++i) {
          const double numeric = (rp[static_cast<std::size_t>(i)] - rm[static_cast<std::size_t>(i)]) / (2 * step);
          const double analytic = J[b][static_cast<std::size_t>(i * sizes[b] + c)];
          diff = std::max(diff, std::abs(analytic - numeric));
          size = std::max(size, std::abs(analytic));
        }
      }
      double& worst = model_block ? out.model : out.pose_camera;
      worst = std::max(worst, diff / std::max(size, 1e-300));
    }
    ++out.blocks;
  }

  // The dense solver's rows in the tangent space, and its gradient away from the solution
  // (there it is 0), against central differences along the tangent's coordinates.
  const double sigma = std::max(at.sigma, o_.sigma_floor);
  Linearization lin = f.linearization(sigma);
  const Tangent& T = lin.tangent;
  const std::size_t rows = static_cast<std::size_t>(lin.cost->num_residuals()), n = static_cast<std::size_t>(T.n);
  const auto is_model = [&](std::size_t c) {
    return T.q >= 0 && c >= static_cast<std::size_t>(T.q) && c < static_cast<std::size_t>(T.q) + T.free_q.size();
  };
  const auto step_of = [&](const State& x, std::size_t c) {
    if (!is_model(c)) return h * (T.translation >= 0 && c >= 3 && c < 6 ? std::max(1.0, x.translation.norm()) : 1.0);
    return h_model * std::max(1.0, std::abs(x.q[T.free_q[c - static_cast<std::size_t>(T.q)]]));
  };
  std::vector<double> A(rows * n), r0(rows), rp(rows), rm(rows);
  const auto evaluate = [&](const State& x, double* r, double* J) {
    ADM_CHECK(lin.cost->evaluate_tangent(parameter_blocks(x, lin.layout).data(), r, J, T),
              "check_fit_jacobians: a residual failed to evaluate");
  };
  evaluate(f.s_, r0.data(), A.data());
  State moved;
  Eigen::VectorXd d = Eigen::VectorXd::Zero(T.n);
  double diff[2] = {0, 0}, size[2] = {0, 0};
  for (std::size_t c = 0; c < n; ++c) {
    const double step = step_of(f.s_, c);
    d.setZero();
    d(static_cast<Eigen::Index>(c)) = step;
    f.plus(T, f.s_, d, moved);
    evaluate(moved, rp.data(), nullptr);
    f.plus(T, f.s_, -d, moved);
    evaluate(moved, rm.data(), nullptr);
    const int g = is_model(c) ? 1 : 0;
    for (std::size_t i = 0; i < rows; ++i) {
      const double numeric = (rp[i] - rm[i]) / (2 * step), analytic = A[i * n + c];
      diff[g] = std::max(diff[g], std::abs(analytic - numeric));
      size[g] = std::max(size[g], std::abs(analytic));
    }
  }
  out.tangent_pose_camera = diff[0] / std::max(size[0], 1e-300);
  out.tangent_model = diff[1] / std::max(size[1], 1e-300);
  State away;
  f.plus(T, f.s_, Eigen::VectorXd::Constant(T.n, 1e-2), away);
  Eigen::MatrixXd H;
  Eigen::VectorXd grad;
  double value = 0, vp = 0, vm = 0;
  ADM_CHECK(f.linearize(lin, away, Curvature::kNewton, value, &H, &grad), "check_fit_jacobians: failed to evaluate");
  double gdiff = 0, gsize = 0;
  for (std::size_t c = 0; c < n; ++c) {
    const double step = step_of(away, c);
    d.setZero();
    d(static_cast<Eigen::Index>(c)) = step;
    f.plus(T, away, d, moved);
    ADM_CHECK(f.linearize(lin, moved, Curvature::kNewton, vp, nullptr, nullptr), "check_fit_jacobians: failed");
    f.plus(T, away, -d, moved);
    ADM_CHECK(f.linearize(lin, moved, Curvature::kNewton, vm, nullptr, nullptr), "check_fit_jacobians: failed");
    gdiff = std::max(gdiff, std::abs(grad(static_cast<Eigen::Index>(c)) - (vp - vm) / (2 * step)));
    gsize = std::max(gsize, std::abs(grad(static_cast<Eigen::Index>(c))));
  }
  out.gradient = gdiff / std::max(gsize, 1e-300);
  // The curvature at `away` (linearize()'s H, Newton's, by the Gram kernel) against J^T W J
  // summed landmark by landmark from the tangent rows, W = rho' (I - u u^T) + max(rho' +
  // 2 s rho'', 0) u u^T with u = e / |e|, plus the priors' 1 / sd^2 on the diagonal.
  {
    std::vector<double> r(rows), J(rows * n);
    ADM_CHECK(lin.cost->evaluate_tangent(parameter_blocks(away, lin.layout).data(), r.data(), J.data(), T),
              "check_fit_jacobians: a residual failed to evaluate");
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Eigen::MatrixXd want = Eigen::MatrixXd::Zero(T.n, T.n);
    std::size_t row = 0;
    for (const LandmarksCost::Row& L : lin.cost->rows()) {
      const int m = lin.cost->height(L);
      const Eigen::Map<const Eigen::VectorXd> e(r.data() + row, m);
      const Eigen::Map<const RowMajor> Ji(J.data() + row * n, m, T.n);
      double rho = 0, rho1 = 0, radial = 0;
      lin.robust.rho(e.squaredNorm(), rho, rho1, radial);
      Eigen::MatrixXd W = rho1 * Eigen::MatrixXd::Identity(m, m);
      if (e.squaredNorm() > 0) W += (radial - rho1) * e.normalized() * e.normalized().transpose();
      want += Ji.transpose() * W * Ji;
      row += static_cast<std::size_t>(m);
    }
    if (T.q >= 0 && o_.free_identity)
      for (std::size_t c = 0; c < T.free_q.size(); ++c)
        if (lm_.model().parameters()[T.free_q[c]].name.rfind("pca_", 0) == 0)
          want(T.q + static_cast<int>(c), T.q + static_cast<int>(c)) += 1 / (o_.identity_prior_sd * o_.identity_prior_sd);
    if (f.pixels_ && f.focal_free_) want(T.scale, T.scale) += 1 / (o_.focal_prior_sd * o_.focal_prior_sd);
    Eigen::MatrixXd got;
    ADM_CHECK(f.linearize(lin, away, Curvature::kNewton, value, &got, &grad), "check_fit_jacobians: failed to evaluate");
    out.curvature = (got - want).cwiseAbs().maxCoeff() / std::max(want.cwiseAbs().maxCoeff(), 1e-300);
  }
  return out;
}

}  // namespace

namespace detail {
JacobianCheck check_fit_jacobians(const LandmarkModel& model, const Landmarks& landmarks, const FitOptions& options,
                                  const FitResult& at, double h, double h_model) {
  Fitter f(model, landmarks, options);
  return f.check(at, h, h_model);
}
}  // namespace detail

FitResult fit(const LandmarkModel& model, const Landmarks& landmarks, const FitOptions& options) {
  Fitter f(model, landmarks, options);
  return f.run();
}

}  // namespace adm::vision
