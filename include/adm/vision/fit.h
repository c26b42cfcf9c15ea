// Fitting a deformable model to landmarks (docs/vision.md): the model's pose, camera,
// expression and identity from 2D landmarks in pixels (optionally with a detector's relative
// depth), or the pose as a similarity, expression and identity from 3D points in cm.
//
// The model point of landmark i is p_i = F(q; u_i, v_i) [GVV §3.2], with dp/dq from the
// model's analytic Jacobians, sampled once per landmark (SampledModel). The estimate minimises,
// by nonlinear least squares (Ceres Solver, trust region, bounds on the parameters),
//   sum_i w_i rho(|pi(R p_i + t) - x_i|^2 / sigma^2) + |c_identity / s_identity|^2
//     + (log f - log f_0)^2 / s_f^2 + [depth terms]
// with rho a robust loss (Huber or Cauchy), sigma the landmark noise estimated from the
// median absolute deviation (MAD) of the residuals of a first solve, w_i the per-landmark
// weights (the silhouette's landmarks, which slide along the occluding contour as the head
// turns, count less), the identity coefficients' Gaussian prior (they are in standard
// deviations of the PCA face), and the expression parameters bounded to their ranges.
// The start needs no guess: an affine camera from the stable landmarks (linear least squares,
// re-weighted), its nearest similarity, the focal length of the default field of view; then
// the full solve. The covariance of the estimate at the solution, the M-estimator's sandwich
// H^-1 V H^-1 (H the objective's curvature, V the spread of the landmarks' gradients; in the
// parameters' own units), gives a standard deviation per estimated parameter. For Ceres all
// landmarks form one residual block with the robust loss folded into it (its square-root
// form), so the model is evaluated once per step for all of them; the dense solver (FitSolver)
// applies the loss per landmark.
//
// Solves: a first one at the start's residual spread (loose tolerances), then to convergence
// at the spread of the solution's residuals, repeated until sigma and the residuals agree
// within 1.5x. A warm start or a given sigma: one solve.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <map>
#include <span>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "adm/face/face_data.h"
#include "adm/field/model.h"
#include "adm/field/sampled_model.h"
#include "adm/vision/camera.h"
#include "adm/vision/landmarks.h"

namespace adm::vision {

/// A model and its landmarks: their (u,v), sampled once, and their roles.
class LandmarkModel {
 public:
  /// The MediaPipe-468 landmarks on `model`: landmark i at the (u,v) of canonical vertex i.
  /// Identity parameters are those named "pca_*"; every other parameter is expression.
  /// \throws InvalidInput if the model is undefined at a landmark's (u,v) (named).
  LandmarkModel(std::shared_ptr<const Model> model, const face::FaceData& data);

  [[nodiscard]] const Model& model() const noexcept { return *model_; }
  [[nodiscard]] std::shared_ptr<const Model> model_ptr() const noexcept { return model_; }
  [[nodiscard]] std::size_t size() const noexcept { return uv_.size(); }
  [[nodiscard]] const std::vector<Vec2>& uv() const noexcept { return uv_; }
  [[nodiscard]] const SampledModel& sampled() const noexcept { return sampled_; }

  /// Parameter indices of the identity (pca_*) and the expression (the others).
  [[nodiscard]] const std::vector<std::size_t>& identity_parameters() const noexcept { return identity_; }
  [[nodiscard]] const std::vector<std::size_t>& expression_parameters() const noexcept { return expression_; }
  /// is_silhouette()[i]: landmark i is on the face oval (mesh_annotations "silhouette").
  [[nodiscard]] const std::vector<bool>& is_silhouette() const noexcept { return silhouette_; }
  /// The stable landmarks of the closed-form start (eyes, brows, nose, lips).
  [[nodiscard]] const std::vector<std::size_t>& stable() const noexcept { return stable_; }
  /// mirror_of()[i]: the landmark at the mirror image of i (x -> -x on the canonical face: a
  /// bijection, i itself on the midline).
  [[nodiscard]] const std::vector<std::size_t>& mirror_of() const noexcept { return mirror_; }
  /// The model parameter that is the mirror image of parameter k ("*_left" <-> "*_right").
  [[nodiscard]] const std::vector<std::size_t>& mirror_parameter() const noexcept { return mirror_param_; }
  /// The outer eye corners for the inter-ocular distance: 33 (the subject's right), 263.
  static constexpr std::size_t kRightEyeOuter = 33, kLeftEyeOuter = 263;

  /// The model points of every landmark at q (size() entries). \throws InvalidInput for a bad q.
  [[nodiscard]] std::vector<Vec3> points(std::span<const double> q) const;

 private:
  std::shared_ptr<const Model> model_;
  std::vector<Vec2> uv_;
  SampledModel sampled_;
  std::vector<std::size_t> identity_, expression_, stable_, mirror_, mirror_param_;
  std::vector<bool> silhouette_;
};

enum class RobustLoss { kNone, kHuber, kCauchy };

/// The nonlinear least-squares solver (docs/vision.md, "The solvers"). Both minimise the same
/// objective with the same tolerances; with the minimum inside the bounds their solutions
/// agree to a few hundredths of a standard deviation, at a bound the dense solver's cost is
/// no higher. kCeres: Ceres Solver's trust region (Levenberg-Marquardt, dense normal
/// Cholesky, bounds by projection). kDense: adm's own Levenberg-Marquardt on dense matrices
/// with the same residuals and Jacobians, without Ceres's per-step bookkeeping, and with the
/// loss applied per landmark (Newton's curvature near the solution: fewer steps); made for
/// small problems, such as warm starts in tracking. kAuto: kDense for a warm start, kCeres
/// otherwise.
enum class FitSolver { kAuto, kCeres, kDense };

struct FitOptions {
  // What is estimated. A group held fixed keeps its start (the defaults, `fixed`, or the warm
  // start's values).
  bool free_pose = true;
  bool free_camera = true;      ///< the focal length; ignored when `focal` is given
  bool free_expression = true;  ///< the muscles and jaw_open, within their ranges
  bool free_identity = true;    ///< the pca_* coefficients
  /// A known focal length (pixels): the camera is then calibrated and not estimated.
  std::optional<double> focal;
  /// A known pose: the start of the solve (no closed-form start), held if !free_pose. Holding
  /// the pose needs it or a warm start.
  std::optional<Pose> pose;
  /// Parameters given a value and held there (by name). \throws InvalidInput from fit() for an
  /// unknown name or a value outside the parameter's range.
  std::map<std::string, double> fixed;

  RobustLoss loss = RobustLoss::kHuber;
  /// The loss's scale in units of sigma (the estimated landmark noise): Huber's 1.345 gives 95 %
  /// efficiency on Gaussian noise; Cauchy's 2.385 the same.
  double loss_scale = 0;  ///< 0: 1.345 (Huber) or 2.385 (Cauchy)
  /// The landmark noise sigma (pixels). 0: estimated, 1.4826 MAD of the first solve's residual
  /// components, at least sigma_floor.
  double sigma = 0;
  double sigma_floor = 1e-3;

  double silhouette_weight = 0.25;  ///< w_i of the face oval's landmarks (others 1)
  std::vector<double> weights;      ///< empty, or one factor per landmark (>= 0), times w_i
  double identity_prior_sd = 1.0;   ///< s_identity: the coefficients' prior standard deviation
  /// s_f: the prior standard deviation of log f around the default field of view's f_0.
  double focal_prior_sd = 0.5;
  double vertical_fov_degrees = kDefaultVerticalFovDegrees;  ///< f_0's field of view
  /// Use the landmarks' relative depth (units px, when present) with its own scale and offset
  /// as unknowns, at this weight relative to x and y (0: ignore it).
  double depth_weight = 0.05;

  FitSolver solver = FitSolver::kAuto;
  int max_iterations = 100;
  bool covariance = true;  ///< compute the standard deviations
  /// A previous solution to start from (tracking): no closed-form start, one solve at its
  /// sigma. Must come from the same LandmarkModel's model.
  const struct FitResult* warm_start = nullptr;
};

/// Sets options' free_pose, free_camera, free_expression and free_identity from a
/// comma-separated list of groups ("pose,camera,expression,identity"): the groups named are
/// estimated, the others held. \throws InvalidInput naming an unknown or empty group.
void set_free_groups(FitOptions& options, std::string_view groups);

/// The outcome of fit(). Standard deviations are NaN for what was held fixed.
struct FitResult {
  LandmarkUnits units = LandmarkUnits::kPixels;
  std::vector<std::string> names;  ///< the model's parameter names
  std::vector<double> q;           ///< the model's parameters (model order)
  std::vector<double> q_std;
  std::vector<bool> q_free;

  Pose pose;                       ///< X = scale R p + t (scale 1 for pixel fits)
  YawPitchRoll angles;             ///< of pose.rotation, degrees
  YawPitchRoll angles_std;         ///< degrees
  Vec3 rotation_std = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());  ///< of the rotation vector in camera axes, degrees
  Vec3 translation_std = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());  ///< cm
  double scale = 1, scale_std = std::numeric_limits<double>::quiet_NaN();  ///< 3D fits
  Camera camera;                   ///< pixel fits
  double focal_std = std::numeric_limits<double>::quiet_NaN();
  bool focal_free = false;
  double depth_scale = 0, depth_offset = 0;  ///< when the depth was used

  /// Per landmark: the fitted model point (pixels; cm for 3D fits) and the distance to the
  /// landmark (NaN where it is missing).
  std::vector<Vec2> fitted;
  std::vector<Vec3> fitted_3d;
  std::vector<double> residual;
  std::size_t n_used = 0;          ///< landmarks present
  double rms = 0;                  ///< RMS of the residual distances over the landmarks used
  double iod = 0;                  ///< the fitted inter-ocular distance (33-263)
  double nme = 0;                  ///< rms / iod
  double sigma = 0;                ///< the landmark noise used (estimated or given)
  double loss_scale = 0;           ///< pixels (sigma times FitOptions::loss_scale)

  /// The objective at the solution, at `sigma`: half the sum over the landmarks of rho(w_i |e_i|^2
  /// / sigma^2) plus half the priors' squares (Ceres's cost; lower is better for either solver).
  double cost = 0;
  int iterations = 0;
  double seconds = 0;
  std::string solver;              ///< "ceres" or "dense"
  std::string termination;         ///< the solver's termination type and message
  bool converged = false;

  /// The value of the parameter named `name`. \throws InvalidInput naming an unknown one.
  [[nodiscard]] double parameter(const std::string& name) const;
};

/// Fits `model` to `landmarks` (scheme mediapipe-468). Pixel landmarks: pose, focal length,
/// expression and identity; cm landmarks: a similarity (scale, R, t), expression and identity.
/// \throws InvalidInput for another scheme or count, fewer than 6 landmarks present (or too
///   few for the free unknowns), bad options (named), a warm start from another model.
[[nodiscard]] FitResult fit(const LandmarkModel& model, const Landmarks& landmarks, const FitOptions& options = {});

namespace detail {
/// For tests of the derivatives the solver uses: every residual block of the problem that
/// fit() builds for (model, landmarks, options), at the solution `at`, evaluated with its
/// analytic Jacobian and by central differences (step h relative to each parameter's size,
/// in the blocks' ambient coordinates). Returns, over the pose, camera and depth blocks and
/// over the model block, the largest max |analytic - numeric| / max |analytic| of one
/// residual block's Jacobian block.
struct JacobianCheck {
  double pose_camera = 0;
  double model = 0;
  std::size_t blocks = 0;  ///< residual blocks checked
  /// The dense solver's (FitSolver::kDense): its residuals' Jacobian in the tangent space
  /// (the quaternion manifold's delta) against central differences along each tangent
  /// coordinate, over the pose and camera columns and over the model's; and its gradient of
  /// the robust objective, at a state moved off the solution, against central differences of
  /// the objective (max |analytic - numeric| / max |analytic|).
  double tangent_pose_camera = 0;
  double tangent_model = 0;
  double gradient = 0;
  /// The dense solver's curvature of the robust objective (the Newton form; docs/vision.md)
  /// at that state against the same sum formed landmark by landmark from its residuals' rows
  /// (max |difference| / max |entry|): rounding only.
  double curvature = 0;
};
[[nodiscard]] JacobianCheck check_fit_jacobians(const LandmarkModel& model, const Landmarks& landmarks,
                                                const FitOptions& options, const FitResult& at, double h = 1e-6,
                                                double h_model = 1e-3);
}  // namespace detail

}  // namespace adm::vision
