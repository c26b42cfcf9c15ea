// adm-fit-study: the measured accuracy of adm::vision::fit (BENCHMARKS.md, "Fitting to
// landmarks"). Not a unit test: it prints Markdown tables (and, with --json, the raw figures).
//
// 1. Synthetic ground truth (adm::vision::synthesize / observe, the PCA face): N random truths
//    with the draws (yaw +-45, pitch +-25, roll +-15 degrees; IOD 60-200 px; identity
//    uniform within +-2 s.d.; muscles uniform over their ranges), each seen with noise sigma in
//    {0, 0.5, 1, 2} px and at sigma = 1 with 20 % outliers displaced 10-50 px. The same truths
//    for every case type (only the observation differs), so the types compare pairwise. Each fit
//    starts from the default start (no guess), every group free.
// 2. Calibration of the reported standard deviations: for a few fixed truths, the mean reported
//    s.d. over D noise draws (sigma = 1) against the spread of the estimates over those draws,
//    per parameter; on truths drawn as above and on interior truths (muscles in [0.2, 0.8],
//    identity within +-1 s.d.), where the bounds do not clip the spread.
// 3. --e2e: the shipped textured people (astronaut, hopper) rendered by adm::render with a
//    pinhole camera at known parameters and pose, run through the real landmark detector
//    (adm::vision::Detector), fitted with the PCA face; and the two shipped portraits, detected
//    and fitted (residual RMS in % of the IOD).
//
// Definitions (docs/vision.md "Metrics"):
//   residual RMS  the fit's RMS distance to the observed landmarks (FitResult::rms), px; with
//                 outliers, also over the inliers only
//   NME           RMS distance of the fitted landmarks to the true, noise-free ones, over the
//                 true inter-ocular distance (landmarks 33, 263)
//   rotation      geodesic angle of R_fit R_true^T, degrees
//   muscle        |q_fit - q_true| over the expression parameters (six muscles and jaw_open, all
//                 in [0, 1]): the largest and the mean
//   identity      |c_fit - c_true| over pca_0, pca_1, in standard deviations: the largest
//   converged     Ceres reports convergence, rotation error < 5 degrees and NME < 5 %
//   exact         (sigma = 0) every model parameter within 1e-4, the rotation within 1e-4 rad
//                 and the focal length within 1e-4 relative
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "adm/adapt/criteria.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_model.h"
#include "adm/render/image.h"
#include "adm/render/render.h"
#include "adm/video/face_render.h"
#include "adm/vision/detector.h"
#include "adm/vision/fit.h"
#include "adm/vision/synthetic.h"

namespace {

using namespace adm;
using namespace adm::vision;
using nlohmann::json;

constexpr double kDeg = std::numbers::pi / 180;

struct Args {
  int cases = 1000;
  std::uint64_t seed = 1;
  int calibration_truths = 4;
  int calibration_draws = 100;
  bool synthetic = true;
  bool e2e = false;
  std::string json_file;
  std::string save_renders;
};

// The options of every fit in the study (--solver).
FitOptions g_options;

[[noreturn]] void usage(int code) {
  std::cout << "adm-fit-study: the measured accuracy of adm::vision::fit (BENCHMARKS.md)\n"
               "  --cases N               random truths per case type (default 1000)\n"
               "  --seed S                (default 1)\n"
               "  --calibration-truths K  fixed truths per calibration set (default 4)\n"
               "  --calibration-draws D   noise draws per truth (default 100)\n"
               "  --e2e                   also: rendered faces and the portraits through the real detector\n"
               "  --e2e-only              only the end-to-end study\n"
               "  --save-renders DIR      write the end-to-end renders (with the landmarks drawn) there\n"
               "  --json FILE             also write every figure as JSON\n"
               "  --solver S              auto (default), ceres or dense: FitOptions::solver\n"
               "  --silhouette-weight W   FitOptions::silhouette_weight (default 0.25)\n"
               "  --loss L                huber (default), cauchy or none: FitOptions::loss\n";
  std::exit(code);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(2);
      return argv[++i];
    };
    if (s == "--cases") a.cases = std::stoi(value());
    else if (s == "--seed") a.seed = std::stoull(value());
    else if (s == "--calibration-truths") a.calibration_truths = std::stoi(value());
    else if (s == "--calibration-draws") a.calibration_draws = std::stoi(value());
    else if (s == "--e2e") a.e2e = true;
    else if (s == "--e2e-only") a.e2e = true, a.synthetic = false;
    else if (s == "--save-renders") a.save_renders = value();
    else if (s == "--json") a.json_file = value();
    else if (s == "--solver") {
      const std::string v = value();
      if (v == "auto") g_options.solver = FitSolver::kAuto;
      else if (v == "ceres") g_options.solver = FitSolver::kCeres;
      else if (v == "dense") g_options.solver = FitSolver::kDense;
      else usage(2);
    }
    else if (s == "--silhouette-weight") g_options.silhouette_weight = std::stod(value());
    else if (s == "--loss") {
      const std::string v = value();
      if (v == "huber") g_options.loss = RobustLoss::kHuber;
      else if (v == "cauchy") g_options.loss = RobustLoss::kCauchy;
      else if (v == "none") g_options.loss = RobustLoss::kNone;
      else usage(2);
    }
    else if (s == "-h" || s == "--help") usage(0);
    else {
      std::cerr << "adm-fit-study: unknown option '" << s << "'\n";
      usage(2);
    }
  }
  if (a.cases < 1 || a.calibration_truths < 0 || a.calibration_draws < 2) usage(2);
  return a;
}

// ---- statistics -------------------------------------------------------------------------------

double quantile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double x = p * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(std::floor(x));
  const double f = x - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}
double median(const std::vector<double>& v) { return quantile(v, 0.5); }
double p95(const std::vector<double>& v) { return quantile(v, 0.95); }

std::string fmt(double x, int digits = 3) {
  if (std::isnan(x)) return "—";
  char b[64];
  const double a = std::abs(x);
  if (a != 0 && (a < 1e-3 || a >= 1e5)) std::snprintf(b, sizeof b, "%.*e", std::max(digits - 1, 1), x);
  else std::snprintf(b, sizeof b, "%.*g", digits, x);
  return b;
}
std::string pct(double x, int digits = 3) { return fmt(100 * x, digits) + " %"; }

// ---- the models -----------------------------------------------------------------------------------

struct World {
  face::FaceData data;
  face::FaceModels models;
  std::unique_ptr<LandmarkModel> pca;
};

World& world() {
  static World w = [] {
    World out;
    out.data = face::load_face_data(std::filesystem::path(ADM_DATA_DIR) / "face");
    out.models = face::build_face_models(out.data);
    out.pca = std::make_unique<LandmarkModel>(out.models.variant("pca").model, out.data);
    return out;
  }();
  return w;
}

// ---- errors of one fit against its truth --------------------------------------------------------

struct Errors {
  double rms = 0, inlier_rms = 0, nme = 0, rotation = 0, muscle_max = 0, muscle_mean = 0, identity = 0;
  double focal = 0;            // relative
  double max_parameter = 0;    // over every model parameter
  bool converged = false, exact = false;
  int iterations = 0;
  double seconds = 0;
};

Errors errors(const LandmarkModel& lm, const SyntheticCase& c, const FitResult& r) {
  Errors e;
  e.rms = r.rms;
  e.rotation = rotation_angle_degrees(r.pose.rotation, c.pose.rotation);
  double ss = 0, ss_in = 0;
  std::size_t n_in = 0;
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    ss += (r.fitted[i] - project(c.camera, c.points[i])).squaredNorm();
    if (c.outlier.empty() || !c.outlier[i]) {
      ss_in += r.residual[i] * r.residual[i];
      ++n_in;
    }
  }
  e.inlier_rms = std::sqrt(ss_in / static_cast<double>(std::max<std::size_t>(n_in, 1)));
  const double iod = (project(c.camera, c.points[LandmarkModel::kRightEyeOuter]) -
                      project(c.camera, c.points[LandmarkModel::kLeftEyeOuter]))
                         .norm();
  e.nme = std::sqrt(ss / static_cast<double>(c.points.size())) / iod;
  for (std::size_t k : lm.expression_parameters()) {
    const double d = std::abs(r.q[k] - c.q[k]);
    e.muscle_max = std::max(e.muscle_max, d);
    e.muscle_mean += d / static_cast<double>(lm.expression_parameters().size());
  }
  for (std::size_t k : lm.identity_parameters()) e.identity = std::max(e.identity, std::abs(r.q[k] - c.q[k]));
  for (std::size_t k = 0; k < c.q.size(); ++k) e.max_parameter = std::max(e.max_parameter, std::abs(r.q[k] - c.q[k]));
  e.focal = std::abs(r.camera.focal / c.camera.focal - 1);
  e.converged = r.converged && e.rotation < 5 && e.nme < 0.05;
  e.exact = e.max_parameter < 1e-4 && e.rotation * kDeg < 1e-4 && e.focal < 1e-4;
  e.iterations = r.iterations;
  e.seconds = r.seconds;
  return e;
}

// ---- 1. synthetic ground truth ----------------------------------------------------------------------

struct CaseType {
  std::string name;
  double noise = 0, outliers = 0;
};

struct TypeSummary {
  CaseType type;
  std::vector<Errors> e;
};

std::vector<double> column(const TypeSummary& s, double Errors::*m) {
  std::vector<double> v;
  for (const Errors& e : s.e) v.push_back(e.*m);
  return v;
}

json summary_json(const TypeSummary& s) {
  json j;
  j["case"] = s.type.name;
  j["noise_px"] = s.type.noise;
  j["outlier_fraction"] = s.type.outliers;
  j["cases"] = s.e.size();
  const std::vector<std::pair<const char*, double Errors::*>> cols = {
      {"rms_px", &Errors::rms},           {"inlier_rms_px", &Errors::inlier_rms}, {"nme", &Errors::nme},
      {"rotation_deg", &Errors::rotation}, {"muscle_max", &Errors::muscle_max},   {"muscle_mean", &Errors::muscle_mean},
      {"identity_sd", &Errors::identity},  {"focal_rel", &Errors::focal},         {"max_parameter", &Errors::max_parameter},
      {"seconds", &Errors::seconds}};
  for (const auto& [name, m] : cols) {
    const std::vector<double> v = column(s, m);
    j[name] = {{"median", median(v)}, {"p95", p95(v)}, {"max", quantile(v, 1.0)}};
  }
  std::size_t conv = 0, exact = 0;
  double iterations = 0;
  for (const Errors& e : s.e) {
    conv += e.converged ? 1 : 0;
    exact += e.exact ? 1 : 0;
    iterations += e.iterations;
  }
  j["converged"] = conv;
  j["exact"] = exact;
  j["mean_iterations"] = iterations / static_cast<double>(std::max<std::size_t>(s.e.size(), 1));
  return j;
}

SyntheticOptions draws() {
  SyntheticOptions so;  // the defaults are the draws: yaw 45, pitch 25, roll 15, IOD 60-200, identity 2
  so.max_yaw = 45, so.max_pitch = 25, so.max_roll = 15;
  so.min_iod = 60, so.max_iod = 200;
  so.identity_sd = 2;
  so.random_expression = true;
  so.expression_min = 0, so.expression_max = 1;
  return so;
}

std::vector<TypeSummary> synthetic_study(const Args& a) {
  const LandmarkModel& lm = *world().pca;
  const std::vector<CaseType> types = {{"σ = 0", 0, 0},   {"σ = 0.5 px", 0.5, 0}, {"σ = 1 px", 1, 0},
                                       {"σ = 2 px", 2, 0}, {"σ = 1 px, 20 % outliers (10–50 px)", 1, 0.2}};
  std::vector<TypeSummary> out;
  for (const CaseType& t : types) out.push_back({t, {}});
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < a.cases; ++i) {
    std::mt19937_64 truth_rng(a.seed * 1'000'003 + static_cast<std::uint64_t>(i));
    const SyntheticCase truth = synthesize(lm, draws(), truth_rng);
    for (std::size_t t = 0; t < types.size(); ++t) {
      SyntheticOptions so = draws();
      so.noise = types[t].noise;
      so.outlier_fraction = types[t].outliers;
      std::mt19937_64 obs_rng((a.seed * 1'000'003 + static_cast<std::uint64_t>(i)) * 16 + t + 1);
      SyntheticCase c = truth;
      c.landmarks = observe(truth, so, obs_rng);
      c.outlier.assign(c.points.size(), false);
      for (std::size_t k = 0; k < c.points.size(); ++k)
        c.outlier[k] = so.outlier_fraction > 0 &&
                       (c.landmarks.points[k].position.head<2>() - project(c.camera, c.points[k])).norm() >= so.outlier_min;
      const FitResult r = fit(lm, c.landmarks, g_options);
      out[t].e.push_back(errors(lm, c, r));
    }
    if ((i + 1) % 100 == 0)
      std::cerr << "adm-fit-study: " << (i + 1) << " / " << a.cases << " truths ("
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s)\n";
  }
  return out;
}

void print_synthetic(const std::vector<TypeSummary>& s) {
  std::cout << "\n### Synthetic ground truth: " << s.front().e.size()
            << " random truths per row (median / p95)\n\n"
               "| case | residual RMS (px) | NME | rotation (°) | muscle max | muscle mean | identity (s.d.), median | "
               "focal, median | converged | exact (σ = 0) | iterations, mean | time per fit, median |\n"
               "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const TypeSummary& t : s) {
    const auto mp = [&](double Errors::*m, bool as_pct = false) {
      const std::vector<double> v = column(t, m);
      return as_pct ? pct(median(v)) + " / " + pct(p95(v)) : fmt(median(v)) + " / " + fmt(p95(v));
    };
    const json j = summary_json(t);
    std::string rms = mp(&Errors::rms);
    if (t.type.outliers > 0) rms += " (inliers " + mp(&Errors::inlier_rms) + ")";
    const std::size_t n = t.e.size();
    std::cout << "| " << t.type.name << " | " << rms << " | " << mp(&Errors::nme, true) << " | " << mp(&Errors::rotation)
              << " | " << mp(&Errors::muscle_max) << " | " << mp(&Errors::muscle_mean) << " | "
              << fmt(median(column(t, &Errors::identity))) << " | " << pct(median(column(t, &Errors::focal))) << " | "
              << j["converged"].get<std::size_t>() << " / " << n << " | "
              << (t.type.noise == 0 && t.type.outliers == 0
                      ? std::to_string(j["exact"].get<std::size_t>()) + " / " + std::to_string(n)
                      : std::string("—"))
              << " | " << fmt(j["mean_iterations"].get<double>()) << " | "
              << fmt(1e3 * median(column(t, &Errors::seconds))) << " ms |\n";
  }
  // Worst cases, for the record.
  for (const TypeSummary& t : s) {
    std::size_t worst = 0;
    for (std::size_t i = 0; i < t.e.size(); ++i)
      if (t.e[i].rotation > t.e[worst].rotation) worst = i;
    const Errors& w = t.e[worst];
    std::size_t not_conv = 0;
    for (const Errors& e : t.e) not_conv += e.converged ? 0 : 1;
    std::cout << "\n- " << t.type.name << ": worst rotation error " << fmt(w.rotation) << "° (truth " << worst
              << ": NME " << pct(w.nme) << ", muscle max " << fmt(w.muscle_max) << "); not converged: " << not_conv;
  }
  std::cout << "\n";
  // Outliers against the clean case at the same sigma, pairwise on the same truths.
  const TypeSummary* clean = nullptr;
  const TypeSummary* dirty = nullptr;
  for (const TypeSummary& t : s) {
    if (t.type.noise == 1 && t.type.outliers == 0) clean = &t;
    if (t.type.noise == 1 && t.type.outliers > 0) dirty = &t;
  }
  if (clean && dirty) {
    std::cout << "\nOutliers against the clean σ = 1 px case (ratio of medians; ratio of p95):";
    for (const auto& [name, m] : std::vector<std::pair<const char*, double Errors::*>>{
             {"NME", &Errors::nme}, {"rotation", &Errors::rotation}, {"muscle max", &Errors::muscle_max},
             {"muscle mean", &Errors::muscle_mean}, {"identity", &Errors::identity}}) {
      const auto a = column(*clean, m), b = column(*dirty, m);
      std::cout << " " << name << " " << fmt(median(b) / median(a)) << "×; " << fmt(p95(b) / p95(a)) << "×;";
    }
    std::cout << "\n";
  }
}

// ---- 2. calibration ----------------------------------------------------------------------------

struct Calibration {
  std::string set;
  std::vector<std::string> names;               // parameters
  std::vector<std::vector<double>> ratio;       // [truth][parameter]: mean reported s.d. / spread
  std::vector<std::vector<double>> reported;    // mean reported s.d.
  std::vector<std::vector<double>> spread;      // empirical s.d.
  std::vector<std::vector<bool>> at_bound;      // the truth within 0.05 of a bound
};

// Every estimated quantity with a reported s.d.: the model's parameters, yaw, pitch, roll
// (degrees), the focal length (px), the translation (cm).
std::vector<double> estimates(const FitResult& r) {
  std::vector<double> v = r.q;
  v.insert(v.end(), {r.angles.yaw, r.angles.pitch, r.angles.roll, r.camera.focal, r.pose.translation.x(),
                     r.pose.translation.y(), r.pose.translation.z()});
  return v;
}
std::vector<double> deviations(const FitResult& r) {
  std::vector<double> v = r.q_std;
  v.insert(v.end(), {r.angles_std.yaw, r.angles_std.pitch, r.angles_std.roll, r.focal_std, r.translation_std.x(),
                     r.translation_std.y(), r.translation_std.z()});
  return v;
}

Calibration calibrate(const Args& a, const std::string& set, bool interior) {
  const LandmarkModel& lm = *world().pca;
  const Model& m = lm.model();
  Calibration c;
  c.set = set;
  for (const auto& p : m.parameters()) c.names.push_back(p.name);
  for (const char* n : {"yaw", "pitch", "roll", "focal", "t_x", "t_y", "t_z"}) c.names.push_back(n);
  const std::size_t P = c.names.size();
  SyntheticOptions so = draws();
  if (interior) {
    so.expression_min = 0.2, so.expression_max = 0.8;
    so.identity_sd = 1;
  }
  so.noise = 1;
  std::mt19937_64 rng(a.seed * 7919 + (interior ? 1 : 2));
  for (int t = 0; t < a.calibration_truths; ++t) {
    const SyntheticCase truth = synthesize(lm, so, rng);
    std::vector<double> mean(P, 0), m2(P, 0), rep(P, 0);
    for (int d = 0; d < a.calibration_draws; ++d) {
      const FitResult r = fit(lm, observe(truth, so, rng), g_options);
      const std::vector<double> e = estimates(r), s = deviations(r);
      for (std::size_t k = 0; k < P; ++k) {
        mean[k] += e[k];
        m2[k] += e[k] * e[k];
        rep[k] += s[k];
      }
    }
    const double D = a.calibration_draws;
    std::vector<double> ratio(P), reported(P), spread(P);
    std::vector<bool> bound(P, false);
    for (std::size_t k = 0; k < P; ++k) {
      const double mu = mean[k] / D;
      spread[k] = std::sqrt(std::max(0.0, m2[k] / D - mu * mu) * D / (D - 1));
      reported[k] = rep[k] / D;
      ratio[k] = reported[k] / spread[k];
      if (k < m.parameters().size()) {
        const auto& p = m.parameters()[k];
        bound[k] = truth.q[k] - p.min < 0.05 * (p.max - p.min) || p.max - truth.q[k] < 0.05 * (p.max - p.min);
      }
    }
    c.ratio.push_back(ratio);
    c.reported.push_back(reported);
    c.spread.push_back(spread);
    c.at_bound.push_back(bound);
    std::cerr << "adm-fit-study: calibration (" << set << ") truth " << (t + 1) << " / " << a.calibration_truths << "\n";
  }
  return c;
}

void print_calibration(const Calibration& c, int draws) {
  if (c.ratio.empty()) return;
  std::cout << "\n### Calibration, " << c.set << ": mean reported s.d. / spread over " << draws
            << " noise draws (σ = 1 px), per truth (b: the truth within 5 % of its range from a bound)\n\n| parameter |";
  for (std::size_t t = 0; t < c.ratio.size(); ++t) std::cout << " truth " << (t + 1) << " |";
  std::cout << "\n|---|";
  for (std::size_t t = 0; t < c.ratio.size(); ++t) std::cout << "---|";
  std::cout << "\n";
  std::size_t within = 0, total = 0, within_interior = 0, total_interior = 0;
  double lo = 1e300, hi = 0;
  for (std::size_t k = 0; k < c.names.size(); ++k) {
    std::cout << "| " << c.names[k] << " |";
    for (std::size_t t = 0; t < c.ratio.size(); ++t) {
      const double r = c.ratio[t][k];
      const bool ok = r >= 1 / 1.5 && r <= 1.5;
      std::cout << " " << fmt(r) << (c.at_bound[t][k] ? " b" : "") << (ok ? "" : " ✗") << " |";
      ++total;
      within += ok ? 1 : 0;
      if (!c.at_bound[t][k]) {
        ++total_interior;
        within_interior += ok ? 1 : 0;
        lo = std::min(lo, r);
        hi = std::max(hi, r);
      }
    }
    std::cout << "\n";
  }
  std::cout << "\nWithin a factor 1.5: " << within << " of " << total << " (parameter, truth) pairs; away from the bounds "
            << within_interior << " of " << total_interior << " (ratios " << fmt(lo) << " – " << fmt(hi) << ").\n";
}

json calibration_json(const Calibration& c) {
  json j;
  j["set"] = c.set;
  j["parameters"] = c.names;
  j["ratio"] = c.ratio;
  j["reported_sd"] = c.reported;
  j["spread"] = c.spread;
  std::vector<std::vector<int>> b;
  for (const auto& v : c.at_bound) b.emplace_back(v.begin(), v.end());
  j["at_bound"] = b;
  return j;
}

// ---- 3. end to end: rendered faces and the portraits through the real detector ----------------

struct E2ECase {
  std::string name;
  YawPitchRoll angles;
  std::vector<std::pair<std::string, double>> muscles;
};

const std::vector<E2ECase>& e2e_cases() {
  static const std::vector<E2ECase> c = {
      {"neutral, frontal", {0, 0, 0}, {}},
      {"smile, yaw 20°", {20, 0, 0}, {{"smile_left", 0.8}, {"smile_right", 0.8}}},
      {"jaw open 0.6, pitch 10°", {0, 10, 0}, {{"jaw_open", 0.6}}},
      {"brows raised, yaw −25°, roll 8°", {-25, 0, 8}, {{"brow_raise_left", 0.8}, {"brow_raise_right", 0.8}}},
      {"asymmetric, yaw 30°, pitch −10°",
       {30, -10, 0},
       {{"smile_left", 0.7}, {"brow_raise_right", 0.6}, {"stretch_right", 0.5}, {"jaw_open", 0.3}}},
      {"stretch + jaw, yaw −40°", {-40, 5, -5}, {{"stretch_left", 0.6}, {"stretch_right", 0.6}, {"jaw_open", 0.2}}},
  };
  return c;
}

void draw_dot(render::Image& im, const Vec2& p, std::array<std::uint8_t, 3> rgb) {
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int x = static_cast<int>(std::floor(p.x())) + dx, y = static_cast<int>(std::floor(p.y())) + dy;
      if (x < 0 || y < 0 || x >= im.width || y >= im.height) continue;
      auto* q = im.rgba.data() + 4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) + static_cast<std::size_t>(x));
      q[0] = rgb[0], q[1] = rgb[1], q[2] = rgb[2], q[3] = 255;
    }
}

double rms_between(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  double ss = 0;
  for (std::size_t i = 0; i < a.size(); ++i) ss += (a[i] - b[i]).squaredNorm();
  return std::sqrt(ss / static_cast<double>(a.size()));
}

std::vector<Vec2> detected_pixels(const Landmarks& l) {
  std::vector<Vec2> v;
  for (const Landmark& p : l.points) v.push_back(p.position.head<2>());
  return v;
}

json e2e_study(const Args& a) {
  World& w = world();
  const LandmarkModel& lm = *w.pca;
  const Model& pca_model = lm.model();
  Detector detector;
  std::cerr << "adm-fit-study: detector loaded in " << detector.load_seconds() << " s\n";
  const int W = 640, H = 640;
  const Camera camera = Camera::from_fov(W, H);
  const double iod_px = 160;
  json out = json::array();
  std::vector<std::string> muscle_names;
  for (std::size_t k : lm.expression_parameters()) muscle_names.push_back(pca_model.parameters()[k].name);

  std::cout << "\n### End to end: rendered faces (" << W << " × " << H << ", pinhole, vertical field of view "
            << fmt(camera.vertical_fov_degrees()) << "°, IOD " << iod_px
            << " px) → detector → fit (PCA face, every group free)\n\n"
               "| person | case | muscles: true → fitted | identity (s.d.): true → fitted | rotation error (°) (diagnostics: the "
               "focal length known; the detector's depth unused) | NME fit | NME detector | residual RMS (px) | focal (fit / true) |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const std::string person : {"astronaut", "hopper"}) {
    const face::FaceVariant& v = w.models.variant(person);
    const render::Image texture = render::read_png(v.texture);
    std::size_t person_index = 0;
    for (std::size_t i = 0; i < w.models.variants.size(); ++i)
      if (w.models.variants[i].name == person) person_index = i;
    const std::vector<double>& identity = w.models.coefficients.at(person_index);
    const Model& model = *v.model;
    video::FaceRenderOptions fro;
    fro.width = W;
    fro.height = H;
    fro.supersample = 3;
    fro.shown = false;
    const video::FaceRenderer renderer(v.model, w.data, &texture, fro);
    for (const E2ECase& ec : e2e_cases()) {
      std::vector<double> q = model.defaults();
      for (const auto& [n, x] : ec.muscles) q[model.parameter(n)] = x;
      // The truth in the PCA face's parameters: the same muscles, the person's coefficients.
      std::vector<double> q_true = pca_model.defaults();
      for (std::size_t k = 0; k < pca_model.parameters().size(); ++k) {
        const std::string& n = pca_model.parameters()[k].name;
        if (n == "pca_0") q_true[k] = identity[0];
        else if (n == "pca_1") q_true[k] = identity[1];
        else q_true[k] = q[model.parameter(n)];
      }
      // The pose: the face's landmark centre on the optical axis at the distance of the IOD.
      std::vector<Vec3> p(lm.size());
      Vec3 centre = Vec3::Zero();
      for (std::size_t i = 0; i < lm.size(); ++i) {
        p[i] = model.eval(q, lm.uv()[i]);
        centre += p[i] / static_cast<double>(lm.size());
      }
      const double iod_cm = (p[LandmarkModel::kRightEyeOuter] - p[LandmarkModel::kLeftEyeOuter]).norm();
      Pose pose;
      pose.rotation = rotation_from_angles(ec.angles);
      pose.translation = Vec3(0, 0, -camera.focal * iod_cm / iod_px) - pose.rotation * centre;
      std::vector<Vec2> truth(lm.size());
      for (std::size_t i = 0; i < lm.size(); ++i) truth[i] = project(camera, pose, p[i]);
      // Render the face (the base refined uniformly to depth 4, as it is: its eyes and mouth open).
      render::Image image = renderer.render(q, camera, pose);
      json j;
      j["person"] = person;
      j["case"] = ec.name;
      j["angles_true"] = {ec.angles.yaw, ec.angles.pitch, ec.angles.roll};
      try {
        const Detection det = detector.detect({image.width, image.height, image.rgba}, person + " " + ec.name);
        const FitResult r = fit(lm, det.landmarks, g_options);
        std::vector<Vec2> fitted = r.fitted;
        const double iod_true = (truth[LandmarkModel::kRightEyeOuter] - truth[LandmarkModel::kLeftEyeOuter]).norm();
        const double nme_fit = rms_between(fitted, truth) / iod_true;
        const double nme_det = rms_between(detected_pixels(det.landmarks), truth) / iod_true;
        const double rot = rotation_angle_degrees(r.pose.rotation, pose.rotation);
        // Diagnostics: the same detections fitted with the focal length known, and without the
        // detector's relative depth.
        FitOptions known = g_options;
        known.focal = camera.focal;
        const FitResult rk = fit(lm, det.landmarks, known);
        FitOptions no_depth = g_options;
        no_depth.depth_weight = 0;
        const FitResult rd = fit(lm, det.landmarks, no_depth);
        const double rot_known = rotation_angle_degrees(rk.pose.rotation, pose.rotation);
        const double rot_no_depth = rotation_angle_degrees(rd.pose.rotation, pose.rotation);
        double muscle_known = 0;
        for (std::size_t k : lm.expression_parameters()) muscle_known = std::max(muscle_known, std::abs(rk.q[k] - q_true[k]));
        std::ostringstream mus, idn;
        double muscle_max = 0;
        for (std::size_t k : lm.expression_parameters()) {
          const double t = q_true[k], f = r.q[k];
          muscle_max = std::max(muscle_max, std::abs(f - t));
          if (t != 0 || std::abs(f) >= 0.05) mus << pca_model.parameters()[k].name << " " << fmt(t, 2) << " → " << fmt(f, 2) << "; ";
        }
        std::string ms = mus.str();
        if (ms.empty()) ms = "all 0 → all < 0.05";
        else ms.resize(ms.size() - 2);
        mus.str("");
        for (std::size_t k : lm.identity_parameters())
          idn << pca_model.parameters()[k].name << " " << fmt(q_true[k], 2) << " → " << fmt(r.q[k], 2) << "; ";
        std::string is = idn.str();
        is.resize(is.size() - 2);
        std::cout << "| " << person << " | " << ec.name << " | " << ms << " (max error " << fmt(muscle_max, 2) << ") | " << is
                  << " | " << fmt(rot, 2) << " (f known " << fmt(rot_known, 2) << "; no depth " << fmt(rot_no_depth, 2)
                  << ") | " << pct(nme_fit, 2) << " | " << pct(nme_det, 2) << " | " << fmt(r.rms, 3)
                  << " | " << fmt(r.camera.focal / camera.focal, 3) << " |\n";
        j["q_true"] = q_true;
        j["q_fit"] = r.q;
        j["q_std"] = r.q_std;
        j["names"] = r.names;
        j["angles_fit"] = {r.angles.yaw, r.angles.pitch, r.angles.roll};
        j["rotation_error_deg"] = rot;
        j["rotation_error_deg_focal_known"] = rot_known;
        j["rotation_error_deg_no_depth"] = rot_no_depth;
        j["muscle_max_error_focal_known"] = muscle_known;
        j["angles_fit_focal_known"] = {rk.angles.yaw, rk.angles.pitch, rk.angles.roll};
        j["muscle_max_error"] = muscle_max;
        j["nme_fit"] = nme_fit;
        j["nme_detector"] = nme_det;
        j["rms_px"] = r.rms;
        j["focal_ratio"] = r.camera.focal / camera.focal;
        j["detector_seconds"] = det.seconds_detect + det.seconds_mesh;
        j["fit_seconds"] = r.seconds;
        j["fit_iterations"] = r.iterations;
        j["fit_seconds_no_depth"] = rd.seconds;
        j["fit_iterations_no_depth"] = rd.iterations;
        j["faces"] = det.faces;
        j["score"] = det.landmarks.score.value_or(std::nan(""));
        if (!a.save_renders.empty()) {
          for (const Vec2& x : truth) draw_dot(image, x, {0, 90, 255});
          for (const Vec2& x : detected_pixels(det.landmarks)) draw_dot(image, x, {255, 40, 40});
          for (const Vec2& x : fitted) draw_dot(image, x, {40, 220, 40});
        }
      } catch (const std::exception& e) {
        std::cout << "| " << person << " | " << ec.name << " | failed: " << e.what() << " | | | | | | |\n";
        j["error"] = e.what();
      }
      if (!a.save_renders.empty()) {
        std::filesystem::create_directories(a.save_renders);
        std::string file = person + "-" + ec.name;
        for (char& ch : file)
          if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '-';
        render::write_png(std::filesystem::path(a.save_renders) / (file + ".png"), image);
      }
      out.push_back(j);
    }
  }

  // The shipped portraits: detect, fit, residual RMS over the fitted IOD.
  std::cout << "\n### The shipped portraits: detector → fit (PCA face, every group free)\n\n"
               "| photo | size | residual RMS (px) | fitted IOD (px) | RMS / IOD | yaw, pitch, roll (°) | identity (s.d.): "
               "fitted (the person's PCA coefficients) | muscles ≥ 0.05 | detect (s) | fit (ms, solver iterations) |\n|---|---|---|---|---|---|---|---|---|---|\n";
  json portraits = json::array();
  for (const auto& [person, file] : std::vector<std::pair<std::string, std::string>>{
           {"astronaut", "astronaut.png"}, {"hopper", "grace_hopper.jpg"}}) {
    const std::filesystem::path path = std::filesystem::path(ADM_DATA_DIR) / "face" / "photos" / file;
    const render::Image image = render::read_image(path);
    std::size_t person_index = 0;
    for (std::size_t i = 0; i < w.models.variants.size(); ++i)
      if (w.models.variants[i].name == person) person_index = i;
    const std::vector<double>& identity = w.models.coefficients.at(person_index);
    json j;
    j["photo"] = file;
    try {
      const Detection det = detector.detect({image.width, image.height, image.rgba}, file);
      const FitResult r = fit(lm, det.landmarks, g_options);
      std::ostringstream idn, mus;
      for (std::size_t n = 0; n < lm.identity_parameters().size(); ++n) {
        const std::size_t k = lm.identity_parameters()[n];
        idn << pca_model.parameters()[k].name << " " << fmt(r.q[k], 2) << " (" << fmt(identity[n], 2) << "); ";
      }
      for (std::size_t k : lm.expression_parameters())
        if (r.q[k] >= 0.05) mus << pca_model.parameters()[k].name << " " << fmt(r.q[k], 2) << "; ";
      std::string is = idn.str(), ms = mus.str();
      is.resize(is.size() - 2);
      if (ms.empty()) ms = "none";
      else ms.resize(ms.size() - 2);
      std::cout << "| " << file << " | " << image.width << " × " << image.height << " | " << fmt(r.rms) << " | "
                << fmt(r.iod) << " | " << pct(r.nme) << " | " << fmt(r.angles.yaw, 2) << ", " << fmt(r.angles.pitch, 2)
                << ", " << fmt(r.angles.roll, 2) << " | " << is << " | " << ms << " | "
                << fmt(det.seconds_detect + det.seconds_mesh, 2) << " | " << fmt(1e3 * r.seconds, 3) << " (" << r.iterations
                << ") |\n";
      j["rms_px"] = r.rms;
      j["iod_px"] = r.iod;
      j["rms_over_iod"] = r.nme;
      j["q_fit"] = r.q;
      j["names"] = r.names;
      j["angles_fit"] = {r.angles.yaw, r.angles.pitch, r.angles.roll};
      j["sigma_px"] = r.sigma;
      j["fit_seconds"] = r.seconds;
      j["fit_iterations"] = r.iterations;
      j["termination"] = r.termination;
      j["focal"] = r.camera.focal;
      if (!a.save_renders.empty()) {
        render::Image marked = image;
        for (const Vec2& x : detected_pixels(det.landmarks)) draw_dot(marked, x, {255, 40, 40});
        for (const Vec2& x : r.fitted) draw_dot(marked, x, {40, 220, 40});
        std::filesystem::create_directories(a.save_renders);
        render::write_png(std::filesystem::path(a.save_renders) / ("portrait-" + person + ".png"), marked);
      }
    } catch (const std::exception& e) {
      std::cout << "| " << file << " | failed: " << e.what() << " | | | | | | | |\n";
      j["error"] = e.what();
    }
    portraits.push_back(j);
  }
  return json{{"rendered", out}, {"portraits", portraits}};
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  try {
    json report;
    report["cases"] = a.cases;
    report["seed"] = a.seed;
    (void)world();
    if (a.synthetic) {
      const std::vector<TypeSummary> s = synthetic_study(a);
      print_synthetic(s);
      json types = json::array();
      for (const TypeSummary& t : s) types.push_back(summary_json(t));
      report["synthetic"] = types;
      if (a.calibration_truths > 0) {
        const Calibration drawn = calibrate(a, "truths drawn as above", false);
        const Calibration interior = calibrate(a, "interior truths (muscles in [0.2, 0.8], identity within ±1 s.d.)", true);
        print_calibration(drawn, a.calibration_draws);
        print_calibration(interior, a.calibration_draws);
        report["calibration"] = {calibration_json(drawn), calibration_json(interior)};
        report["calibration_draws"] = a.calibration_draws;
      }
    }
    if (a.e2e) report["e2e"] = e2e_study(a);
    if (!a.json_file.empty()) {
      std::ofstream out(a.json_file);
      out << report.dump(1) << "\n";
      if (!out) throw std::runtime_error("cannot write " + a.json_file);
    }
  } catch (const std::exception& e) {
    std::cerr << "adm-fit-study: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
