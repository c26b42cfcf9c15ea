// Model-based tracking of a face through a sequence of landmark frames (docs/vision.md,
// "Tracking"): per frame, a fit warm-started from the previous frame's, refined against the
// frame's image by the person's texture when TrackerOptions::appearance is set (from the previous
// frame's refined solution where that explains the image better; from the frame's own landmark
// fit with the filter kNone, so that each frame is then estimated alone), then a temporal filter
// of every estimated parameter and of the pose.
//
//   - The filter (TrackerOptions::filter): per parameter, a two-model IMM filter (a still,
//     constant-position model and a moving, constant-velocity one) or a single Kalman filter,
//     whose measurement variance is the fit's own (its standard deviation squared), which is
//     the temporal prior: the filtered estimate is the Gaussian prediction from the previous
//     frames combined with this frame's fit by their information; or a 1-euro filter; or none
//     (each frame's own fit; through a loss, the last one held).
//   - A warm-started fit stops after TrackerOptions::warm_iterations; the next frame goes on
//     from it, so the work per frame stays bounded.
//   - Identity is pooled: over the first identity_frames tracked frames the identity
//     coefficients are estimated per frame and combined by their information (inverse
//     variance); from then on they are held at the pooled value, so the expressions of later
//     frames cannot leak into the identity. An estimated focal length (pixel fits with a free
//     camera) is pooled over the same frames and held with it: the focal length and the depth
//     trade off in one frame, not over many. On the frame it is first held the warm start's
//     depth is scaled by the pooled focal length over its own, so that it starts at the scale
//     the image shows.
//   - Loss of track is reported per frame: no landmarks (nullptr, or fewer than half present),
//     a fit that failed (not one that stopped at its iteration limit: that one is kept when its
//     residual is normal), or a residual RMS above lost_factor times the median of the
//     last 300 tracked frames (and above lost_floor_px). The filters predict through a loss;
//     after reset_seconds of loss they restart, and the next frame with landmarks is fitted
//     from the closed-form start (a new detection).
#pragma once

#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "adm/vision/appearance.h"
#include "adm/vision/filter.h"
#include "adm/vision/fit.h"

namespace adm::vision {

enum class TrackFilter { kImm, kKalman, kOneEuro, kNone };

/// "imm", "kalman", "one-euro" or "none". \throws InvalidInput naming `what` (how the caller
/// got the name, e.g. "--filter") for anything else.
[[nodiscard]] TrackFilter track_filter_from_name(const std::string& name, const std::string& what = "filter");

struct TrackerOptions {
  FitOptions fit;  ///< the per-frame fit's options (warm_start is the tracker's)
  TrackFilter filter = TrackFilter::kImm;
  /// The motion model's acceleration s.d. per group: expression parameters (their units per
  /// s^2: at 20, one s.d. of acceleration takes a muscle across its range 0..1 in about
  /// 0.3 s), angles (degrees per s^2), translation (cm per s^2). kKalman uses these; kImm uses
  /// them for its moving model. Identity is held, not filtered, once pooled.
  double expression_acceleration = 20;
  double angle_acceleration = 200;
  double translation_acceleration = 50;
  /// kImm's still model per group: a random walk of this s.d. per sqrt(s) (its units per
  /// sqrt(s)): at 0.002 a still muscle is expected to wander 0.002 of its range in a second,
  /// 0.02 degrees, 0.005 cm, well under what one frame's fit resolves, so at rest the filter
  /// averages over about a second of frames (docs/vision.md, "Filters"). The models switch at
  /// `switching` per second.
  double expression_drift = 0.002;
  double angle_drift = 0.02;
  double translation_drift = 0.005;
  double switching = 0.1;
  /// 1-euro: min cut-off (Hz), beta (per unit of speed), derivative cut-off (Hz).
  double min_cutoff = 1.5, beta = 0.05, derivative_cutoff = 1.0;
  int identity_frames = 30;  ///< tracked frames pooled for the identity (0: never held)
  /// A warm-started fit's iterations, at most (0: FitOptions::max_iterations, as a cold fit's):
  /// the per-frame work stays bounded where the solution moves slowly along a shallow valley
  /// (a real face's identity and focal length before they are held: 20-100 iterations a frame,
  /// against 5-8 on renders), and the next frame goes on from where this one stopped.
  int warm_iterations = 20;
  double lost_factor = 4;    ///< residual RMS over the running median that loses track
  double lost_floor_px = 3;  ///< ... and at least this many pixels (cm for 3D points)
  double reset_seconds = 0.5;
  /// The texture cue (adm/vision/appearance.h): when set (it must outlive the tracker and be of
  /// the same LandmarkModel), every tracked frame given its image has its fit refined against
  /// the image before it is filtered. The loss-of-track test reads the landmark fit's residual.
  const AppearanceModel* appearance = nullptr;
};

struct TrackedFrame {
  double time = 0;
  bool tracked = false;     ///< the fit was accepted
  std::string status;       ///< "tracked" (or "tracked (the fit stopped at its iteration limit)"), or why lost
  FitResult fit;            ///< this frame's raw fit (empty where there was none)
  bool has_fit = false;
  /// The filtered estimate (defined once the track has started; predicted through a loss):
  std::vector<double> q;    ///< model parameters, clamped to their ranges
  std::vector<double> q_std;  ///< their standard deviations (Kalman), else the fit's
  YawPitchRoll angles;
  YawPitchRoll angles_std;      ///< degrees (Kalman, IMM), else the fit's
  Pose pose;
  Vec3 translation_std = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  bool refined = false;        ///< the fit was refined against the image (TrackerOptions::appearance)
  AppearanceModel::Report appearance;  ///< what the refinement did
  bool identity_held = false;  ///< the identity (and an estimated focal length) pooled and held for this frame's fit
};

class Tracker {
 public:
  /// \throws InvalidInput for options out of range (named).
  Tracker(const LandmarkModel& model, TrackerOptions options = {});

  /// The frame at `time` (seconds, increasing): its landmarks, or nullptr where the detector
  /// found no face, and its image (the landmarks' size; nullptr: not refined, as without
  /// TrackerOptions::appearance). \throws InvalidInput for a time before the previous frame's or malformed
  /// landmarks (as fit()).
  TrackedFrame track(const Landmarks* landmarks, double time, const RgbaView* image = nullptr);

  /// The pooled identity (per identity parameter of the model, model order), once held.
  [[nodiscard]] const std::optional<std::vector<double>>& identity() const noexcept { return identity_; }
  /// The pooled focal length (pixels), once held; none when the fits do not estimate it.
  [[nodiscard]] const std::optional<double>& focal() const noexcept { return focal_; }

 private:
  struct Channel {  // one filtered scalar
    KalmanFilter kalman{0};
    ImmFilter imm{0, 0};
    OneEuroFilter euro{1, 0};
    double held = std::numeric_limits<double>::quiet_NaN();  // kNone: the last measurement
  };
  double filter(Channel& c, double z, double sd, double dt, double* sd_out) const;
  void set_channel(Channel& c, double acceleration, double drift) const;
  void reset_filters();

  const LandmarkModel& lm_;
  TrackerOptions o_;
  std::vector<Channel> q_ch_;
  Channel angle_ch_[3], t_ch_[3];
  std::optional<FitResult> last_;  // the last accepted fit (the warm start)
  bool last_refined_ = false;      // ... refined against its image
  std::optional<double> last_time_, lost_since_;
  std::vector<double> rms_;        // residual RMS of the last accepted frames (at most 300)
  std::vector<double> info_, info_sum_;  // identity pooling: sum of 1 / var and of q / var
  int pooled_ = 0;
  std::optional<std::vector<double>> identity_;
  double focal_info_ = 0, focal_sum_ = 0;  // focal pooling, as the identity's
  std::optional<double> focal_;
  bool started_ = false;
};

}  // namespace adm::vision
