// The face's appearance as a second cue (docs/vision.md, "The texture cue"): the model's
// texture, which (u,v) maps onto the surface, compared with the image where the fitted model
// puts it. A landmark fit is refined by Gauss-Newton on the joint objective
//
//   sum_i w_i rho(|pi(R p_i + t) - x_i|^2 / sigma^2)                          (the landmarks)
//     + lambda sum_j rho((I(pi(R p_j + t)) - T_j (l_0 + l . R n_j))^2 / sigma_I^2)  (the texture)
//
// over the pose, the free expression parameters and, where the fit estimated it, log f (with the
// fit's prior on it; the identity as the fit left it), with p_j = F(q; u_j, v_j) at points of the
// texture chosen for their gradient, T_j the texture's luminance there (blurred to the image's blur in texels), n_j the rest shape's normal,
// I the image's luminance (Gaussian-blurred, coarse to fine), l = (l_0, l) the lighting (an
// ambient and a directional term, first-order spherical harmonics without the clamp: the
// renderer's Lambertian light wherever it faces the surface), solved in closed form at every
// step; sigma_I the texture residuals' spread (1.4826 MAD). The Jacobian is the image gradient
// chained with the camera's and the model's analytic dp/dq [GVV §3.2]; the shading's own
// dependence on the pose is left out of it (it is smooth and small next to the gradient's).
//
// Why: a landmark detector's points carry only what its network learnt to place. MediaPipe's
// face mesh barely moves its brow points when the brows rise and under-reads a smile by half,
// and its landmarks on a rendered face put the head 2 degrees off in pitch and yaw; the texture,
// drawn where the model is, does not have those biases. The landmarks keep the solve in the
// basin and decide what the texture cannot see.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "adm/face/face_data.h"
#include "adm/field/sampled_model.h"
#include "adm/vision/detector.h"
#include "adm/vision/fit.h"

namespace adm::vision {

struct AppearanceOptions {
  std::size_t points = 1500;         ///< texture points sampled (the most textured, spread over the face)
  double weight = 10.0;              ///< lambda: the texture term against the landmarks', each in its noise units
  std::vector<double> blur_px = {2.0, 1.0};  ///< the image's Gaussian blur per level (pixels), coarse to fine
  /// Gauss-Newton steps per level, at most (fewer once a step is under 0.01 degrees, 0.1 mm and
  /// 1e-3 of each parameter's range). Tracking, which starts at the previous frame's solution,
  /// uses 2 (adm track).
  int iterations = 10;
  double min_facing = 0.3;           ///< cos of the angle between a point's normal and its view ray, at least
  double loss_scale = 1.345;         ///< Huber's threshold in units of sigma_I
  /// The landmark term's w_i of the face oval (others 1), as FitOptions::silhouette_weight; the
  /// landmark term's sigma and loss scale are the fit's.
  double silhouette_weight = 0.25;
  /// Where the fit estimated the focal length, its prior (as FitOptions': log f around the
  /// default field of view's f_0, this s.d.), which keeps the focal length and the depth, nearly
  /// one degree of freedom for a small or distant face, from drifting together.
  double focal_prior_sd = 0.5;
  double vertical_fov_degrees = kDefaultVerticalFovDegrees;
};

/// A face model's texture, sampled at points of (u,v), and the refinement of fits against images.
class AppearanceModel {
 public:
  /// A fit whose outer eye corners are fewer pixels apart is returned unrefined.
  static constexpr double kMinIodPx = 8;

  /// `texture`: the model's texture (RGBA; texel row (1 - v) height holds v, column u width).
  /// \throws InvalidInput for an empty texture, options out of range (named), a model undefined
  ///   at a chosen point, or a texture with fewer than 100 usable points.
  AppearanceModel(const LandmarkModel& landmarks, const face::FaceData& data, const RgbaView& texture,
                  AppearanceOptions options = {});
  ~AppearanceModel();
  AppearanceModel(const AppearanceModel&) = delete;
  AppearanceModel& operator=(const AppearanceModel&) = delete;

  /// What refine() did.
  struct Report {
    std::size_t points_used = 0;  ///< texture points visible in the last step
    double sigma_intensity = 0;   ///< sigma_I in the last step (luminance, 0 .. 1)
    double lighting[4] = {0, 0, 0, 0};
    int steps = 0;
    double seconds = 0;
  };

  /// `fit` (a pixel fit of `landmarks` by this model, in an image of the same size as `image`)
  /// refined against `image`: its pose, free expression parameters and (where the fit estimated
  /// it) focal length move, with their standard deviations (the sandwich covariance of the joint
  /// objective at the last step's linearisation, the texture residuals clustered by 8 x 8 pixels
  /// of the image, whose blur and codec correlate them; docs/vision.md); the identity and its
  /// standard deviations, the principal point and sigma stay the fit's; fitted, residual, rms,
  /// nme and iod are those of the refined solution.
  /// `start` (tracking: the previous frame's refined fit): its pose, expression and focal length
  /// are the start instead where their joint cost is lower. Returned as it is: a fit whose eyes
  /// are under kMinIodPx apart, a face wholly outside the image, or one with fewer than 20
  /// texture points in view. Cost: about 1.5 ms for a face 90 px between the eyes (BENCHMARKS.md),
  /// and the texture sampled once more whenever the face's scale changes by 10 %.
  /// Thread-safe with other const calls. \throws InvalidInput for a 3D fit, a fit of another
  /// model, or an image of another size than the landmarks'.
  [[nodiscard]] FitResult refine(const FitResult& fit, const Landmarks& landmarks, const RgbaView& image,
                                 const FitResult* start = nullptr, Report* report = nullptr) const;

  [[nodiscard]] const std::vector<Vec2>& uv() const noexcept { return uv_; }
  [[nodiscard]] const AppearanceOptions& options() const noexcept { return o_; }

 private:
  struct Template;
  std::shared_ptr<const Template> template_for(double texels_per_pixel) const;

  const LandmarkModel& lm_;
  AppearanceOptions o_;
  std::vector<Vec2> uv_;       // the points
  std::vector<Vec3> normal_;   // rest-shape normals (model frame)
  std::vector<float> texture_; // the texture's luminance, 0 .. 1
  int tw_ = 0, th_ = 0;
  double texture_iod_ = 0;     // the outer eye corners' distance in texels
  SampledModel sampled_;
  mutable std::mutex templates_mutex_;
  mutable std::vector<std::shared_ptr<const Template>> templates_;  // by scale (refine() is thread-safe)
};

}  // namespace adm::vision
