#include "adm/vision/tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "adm/core/check.h"

namespace adm::vision {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kRmsWindow = 300;  // 10 s at 30 fps

double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

TrackFilter track_filter_from_name(const std::string& name, const std::string& what) {
  if (name == "imm") return TrackFilter::kImm;
  if (name == "kalman") return TrackFilter::kKalman;
  if (name == "one-euro") return TrackFilter::kOneEuro;
  if (name == "none") return TrackFilter::kNone;
  throw InvalidInput(adm::detail::concat(what, " '", name, "': expected imm, kalman, one-euro or none"));
}

Tracker::Tracker(const LandmarkModel& model, TrackerOptions options) : lm_(model), o_(std::move(options)) {
  const auto positive = [](double v) { return std::isfinite(v) && v >= 0; };
  ADM_CHECK(positive(o_.expression_acceleration) && positive(o_.angle_acceleration) &&
                positive(o_.translation_acceleration),
            "tracker: the accelerations must be finite and >= 0");
  ADM_CHECK(positive(o_.expression_drift) && positive(o_.angle_drift) && positive(o_.translation_drift),
            "tracker: the still model's drifts must be finite and >= 0");
  ADM_CHECK(o_.identity_frames >= 0, "tracker: identity_frames ", o_.identity_frames, " is negative");
  ADM_CHECK(o_.warm_iterations >= 0, "tracker: warm_iterations ", o_.warm_iterations, " is negative");
  ADM_CHECK(std::isfinite(o_.lost_factor) && o_.lost_factor >= 1, "tracker: lost_factor ", o_.lost_factor,
            " is not finite and >= 1");
  ADM_CHECK(positive(o_.lost_floor_px) && positive(o_.reset_seconds), "tracker: lost_floor_px and reset_seconds",
            " must be finite and >= 0");
  ADM_CHECK((o_.filter != TrackFilter::kKalman && o_.filter != TrackFilter::kImm) || o_.fit.covariance,
            "tracker: the Kalman and IMM filters need the fit's covariance (FitOptions::covariance)");
  ADM_CHECK(std::isfinite(o_.switching) && o_.switching > 0, "tracker: switching ", o_.switching,
            " is not finite and > 0");
  ADM_CHECK(o_.fit.warm_start == nullptr, "tracker: FitOptions::warm_start is the tracker's own");
  const std::size_t P = lm_.model().parameters().size();
  std::vector<bool> identity(P, false);
  for (std::size_t k : lm_.identity_parameters()) identity[k] = true;
  q_ch_.resize(P);
  for (std::size_t k = 0; k < P; ++k) {
    // Identity does not move: its filter (before it is held) is the running weighted mean.
    set_channel(q_ch_[k], identity[k] ? 0.0 : o_.expression_acceleration, identity[k] ? 0.0 : o_.expression_drift);
  }
  for (Channel& c : angle_ch_) set_channel(c, o_.angle_acceleration, o_.angle_drift);
  for (Channel& c : t_ch_) set_channel(c, o_.translation_acceleration, o_.translation_drift);
  info_.assign(P, 0);
  info_sum_.assign(P, 0);
}

void Tracker::set_channel(Channel& c, double acceleration, double drift) const {
  c.kalman = KalmanFilter(acceleration);
  c.imm = ImmFilter(drift, acceleration, o_.switching);
  c.euro = OneEuroFilter(o_.min_cutoff, o_.beta, o_.derivative_cutoff);
}

void Tracker::reset_filters() {
  const auto reset = [](Channel& c) {
    c.kalman.reset();
    c.imm.reset();
    c.euro.reset();
    c.held = kNaN;
  };
  for (Channel& c : q_ch_) reset(c);
  for (Channel& c : angle_ch_) reset(c);
  for (Channel& c : t_ch_) reset(c);
  started_ = false;
}

// One channel: z (NaN where this frame has no accepted fit) with the fit's s.d. sd.
double Tracker::filter(Channel& c, double z, double sd, double dt, double* sd_out) const {
  switch (o_.filter) {
    case TrackFilter::kImm: {
      const bool measured = std::isfinite(z) && std::isfinite(sd) && sd > 0;
      const double v = c.imm.update(measured ? z : kNaN, measured ? sd * sd : 0, dt);
      *sd_out = c.imm.initialised() ? std::sqrt(c.imm.p00()) : kNaN;
      return v;
    }
    case TrackFilter::kKalman: {
      const bool measured = std::isfinite(z) && std::isfinite(sd) && sd > 0;
      const double v = c.kalman.update(measured ? z : kNaN, measured ? sd * sd : 0, dt);
      *sd_out = c.kalman.initialised() ? std::sqrt(c.kalman.p00()) : kNaN;
      return v;
    }
    case TrackFilter::kOneEuro: {
      const double v = c.euro.update(z, dt > 0 ? dt : 1.0);
      *sd_out = sd;
      return v;
    }
    case TrackFilter::kNone:
      // The frame's own fit; through a loss, the last one held (as the 1-euro filter holds).
      if (std::isfinite(z)) c.held = z;
      *sd_out = sd;
      return c.held;
  }
  *sd_out = sd;
  return z;
}

TrackedFrame Tracker::track(const Landmarks* landmarks, double time, const RgbaView* image) {
  ADM_CHECK(std::isfinite(time), "tracker: the frame's time ", time, " is not finite");
  ADM_CHECK(!last_time_ || time > *last_time_, "tracker: the frame's time ", time, " s is not after the previous ",
            last_time_.value_or(0), " s");
  const double dt = last_time_ ? time - *last_time_ : 0;
  TrackedFrame out;
  out.time = time;
  const Model& model = lm_.model();
  const std::size_t P = model.parameters().size();

  double landmark_rms = 0;  // the accepted landmark fit's residual RMS, before any refinement
  std::size_t present = 0;
  if (landmarks)
    for (const Landmark& l : landmarks->points) present += l.present ? 1 : 0;
  if (landmarks == nullptr || 2 * present < lm_.size()) {
    out.status = "lost: no face";
  } else {
    FitOptions f = o_.fit;
    f.warm_start = last_ ? &*last_ : nullptr;
    if (last_ && o_.warm_iterations > 0) f.max_iterations = std::min(f.max_iterations, o_.warm_iterations);
    FitResult rescaled;  // the warm start at the focal length just held (below)
    if (identity_) {
      out.identity_held = true;
      for (std::size_t j = 0; j < lm_.identity_parameters().size(); ++j) {
        const std::size_t k = lm_.identity_parameters()[j];
        const auto& p = model.parameters()[k];
        f.fixed[p.name] = std::clamp((*identity_)[j], p.min, p.max);
      }
      if (focal_ && !f.focal) {
        f.focal = *focal_;
        // The frame the pooled focal length is first held: the warm start's depth scaled by the
        // ratio of the focal lengths, so that it draws the face at the same size (X / Z at the
        // pooled f over the last frame's). Focal length and depth trade off within one frame.
        if (last_ && last_->camera.focal > 0 && last_->camera.focal != *focal_) {
          rescaled = *last_;
          rescaled.pose.translation.z() *= *focal_ / last_->camera.focal;
          rescaled.camera.focal = *focal_;
          f.warm_start = &rescaled;
        }
      }
    }
    out.fit = fit(lm_, *landmarks, f);
    out.has_fit = true;
    const double bound =
        rms_.empty() ? std::numeric_limits<double>::infinity() : std::max(o_.lost_factor * median(rms_), o_.lost_floor_px);
    // A fit that ran out of iterations is still the best estimate found from its start: kept
    // when its residual is normal (the next frame goes on from it), unlike one that failed.
    const bool at_limit = !out.fit.converged && out.fit.termination.rfind("NO_CONVERGENCE", 0) == 0;
    if (!out.fit.converged && !at_limit) {
      out.status = "lost: the fit failed (" + out.fit.termination + ")";
    } else if (!(out.fit.rms <= bound)) {
      out.status = "lost: residual RMS " + std::to_string(out.fit.rms) + " above " + std::to_string(bound);
    } else {
      out.tracked = true;
      out.status = at_limit ? "tracked (the fit stopped at its iteration limit)" : "tracked";
      landmark_rms = out.fit.rms;
      if (o_.appearance && image) {
        // From the previous frame's refined solution where it explains this image better: the
        // landmark fit is pulled back to the detector's biases every frame. Without a filter
        // each frame is estimated alone: from its own landmark fit.
        const bool from_last = last_ && last_refined_ && o_.filter != TrackFilter::kNone;
        out.fit = o_.appearance->refine(out.fit, *landmarks, *image, from_last ? &*last_ : nullptr, &out.appearance);
        out.refined = true;
      }
    }
  }

  if (out.tracked) {
    last_ = out.fit;
    last_refined_ = out.refined;
    lost_since_.reset();
    // The running median over the last kRmsWindow accepted frames: bounded in memory and time.
    if (rms_.size() == kRmsWindow) rms_.erase(rms_.begin());
    rms_.push_back(landmark_rms);  // the landmark fit's, which the loss test reads
    if (!identity_ && o_.identity_frames > 0) {
      for (std::size_t k : lm_.identity_parameters()) {
        const double sd = out.fit.q_std[k];
        if (!(std::isfinite(sd) && sd > 0)) continue;
        info_[k] += 1 / (sd * sd);
        info_sum_[k] += out.fit.q[k] / (sd * sd);
      }
      if (const double sd = out.fit.focal_std; out.fit.focal_free && std::isfinite(sd) && sd > 0) {
        focal_info_ += 1 / (sd * sd);
        focal_sum_ += out.fit.camera.focal / (sd * sd);
      }
      if (++pooled_ >= o_.identity_frames) {
        std::vector<double> id;
        for (std::size_t k : lm_.identity_parameters()) id.push_back(info_[k] > 0 ? info_sum_[k] / info_[k] : out.fit.q[k]);
        identity_ = std::move(id);
        if (focal_info_ > 0) focal_ = focal_sum_ / focal_info_;
      }
    }
    started_ = true;
  } else {
    if (!lost_since_) lost_since_ = time;
    if (time - *lost_since_ >= o_.reset_seconds) {
      reset_filters();
      last_.reset();  // the next face is a new detection: a fit from the closed-form start
    }
  }
  last_time_ = time;
  if (!started_) return out;

  // The filtered estimate: measured where this frame was tracked, predicted otherwise.
  const FitResult* m = out.tracked ? &out.fit : nullptr;
  out.q.resize(P);
  out.q_std.resize(P);
  std::vector<std::size_t> id_index(P, P);
  for (std::size_t j = 0; j < lm_.identity_parameters().size(); ++j) id_index[lm_.identity_parameters()[j]] = j;
  for (std::size_t k = 0; k < P; ++k) {
    const auto& p = model.parameters()[k];
    if (identity_ && id_index[k] < P) {
      out.q[k] = std::clamp((*identity_)[id_index[k]], p.min, p.max);
      out.q_std[k] = info_[k] > 0 ? 1 / std::sqrt(info_[k]) : kNaN;
      continue;
    }
    const bool free = m && m->q_free[k];
    double sd = kNaN;
    const double v = filter(q_ch_[k], free ? m->q[k] : kNaN, free ? m->q_std[k] : kNaN, dt, &sd);
    // A held parameter keeps the fit's value (or, lost, the last filtered one).
    out.q[k] = std::clamp(m && !m->q_free[k] ? m->q[k] : v, p.min, p.max);
    out.q_std[k] = m && !m->q_free[k] ? kNaN : sd;
  }
  const double za[3] = {m ? m->angles.yaw : kNaN, m ? m->angles.pitch : kNaN, m ? m->angles.roll : kNaN};
  const double sa[3] = {m ? m->angles_std.yaw : kNaN, m ? m->angles_std.pitch : kNaN, m ? m->angles_std.roll : kNaN};
  double a[3], as[3];
  for (int i = 0; i < 3; ++i) a[i] = filter(angle_ch_[i], za[i], sa[i], dt, &as[i]);
  out.angles = {a[0], a[1], a[2]};
  out.angles_std = {as[0], as[1], as[2]};
  out.pose.rotation = rotation_from_angles(out.angles);
  for (int i = 0; i < 3; ++i)
    out.pose.translation(i) = filter(t_ch_[i], m ? m->pose.translation(i) : kNaN, m ? m->translation_std(i) : kNaN,
                                     dt, &out.translation_std(i));
  return out;
}

}  // namespace adm::vision
