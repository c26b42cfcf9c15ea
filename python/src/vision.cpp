// Landmarks, the detector and fitting (adm/vision/*.h) for adm.vision.
#include <cmath>
#include <limits>
#include <mutex>
#include <random>

#include "adm/core/check.h"
#include "adm/render/image.h"
#include "adm/vision/detector.h"
#include "adm/vision/fit.h"
#include "adm/vision/fit_io.h"
#include "adm/vision/landmarks.h"
#include "adm/vision/synthetic.h"
#include "adm/vision/tracker.h"
#include "bindings.h"
#include "convert.h"

namespace adm::python {

namespace {

using vision::FitResult;
using vision::LandmarkModel;
using vision::Landmarks;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct PyDetector {
  std::unique_ptr<vision::Detector> detector;
  std::mutex mutex;  // a Detector serves one call at a time
};

// A rotation as a new (3, 3) array.
py::array rotation_array(const Eigen::Matrix3d& rotation) {
  std::vector<double> R(9);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R[static_cast<std::size_t>(3 * i + j)] = rotation(i, j);
  return owned(std::move(R), {3, 3});
}

py::dict pose_dict(const FitResult& r) {
  py::dict d;
  d["rotation"] = rotation_array(r.pose.rotation);
  d["translation"] = points_array({r.pose.translation}, true);
  d["yaw"] = r.angles.yaw;
  d["pitch"] = r.angles.pitch;
  d["roll"] = r.angles.roll;
  d["yaw_std"] = r.angles_std.yaw;
  d["pitch_std"] = r.angles_std.pitch;
  d["roll_std"] = r.angles_std.roll;
  d["rotation_std"] = points_array({r.rotation_std}, true);
  d["translation_std"] = points_array({r.translation_std}, true);
  d["scale"] = r.scale;
  d["scale_std"] = r.scale_std;
  return d;
}

vision::FitOptions fit_options(const std::string& free, std::optional<double> focal, const std::string& loss,
                               const std::string& solver, const std::map<std::string, double>& fixed, double sigma,
                               int max_iterations, bool covariance, py::handle weights) {
  vision::FitOptions f;
  try {
    vision::set_free_groups(f, free);
  } catch (const InvalidInput& e) {
    throw InvalidInput(detail::concat("free: ", e.what()));
  }
  if (focal) {
    ADM_CHECK(std::isfinite(*focal) && *focal > 0, "focal ", *focal, " must be a positive number of pixels");
    f.focal = focal;
  }
  if (loss == "huber") f.loss = vision::RobustLoss::kHuber;
  else if (loss == "cauchy") f.loss = vision::RobustLoss::kCauchy;
  else if (loss == "none") f.loss = vision::RobustLoss::kNone;
  else throw InvalidInput(detail::concat("loss '", loss, "': expected huber, cauchy or none"));
  if (solver == "auto") f.solver = vision::FitSolver::kAuto;
  else if (solver == "ceres") f.solver = vision::FitSolver::kCeres;
  else if (solver == "dense") f.solver = vision::FitSolver::kDense;
  else throw InvalidInput(detail::concat("solver '", solver, "': expected auto, ceres or dense"));
  f.fixed = fixed;
  f.sigma = sigma;
  f.max_iterations = max_iterations;
  f.covariance = covariance;
  if (!weights.is_none()) {
    const DoubleArray w = as_doubles(weights, "weights", 1, -1);
    f.weights.assign(w.data(), w.data() + w.shape(0));
  }
  return f;
}

// A Tracker with the LandmarkModel it refers to kept alive.
struct PyTracker {
  std::shared_ptr<LandmarkModel> model;
  std::unique_ptr<vision::Tracker> tracker;
  std::mutex mutex;  // one frame at a time
};

}  // namespace

void bind_vision(py::module_& m) {
  py::class_<Landmarks, std::shared_ptr<Landmarks>>(m, "Landmarks", R"doc(
2D (pixels) or 3D (cm) landmarks in the MediaPipe 468-point scheme: landmark i is vertex i of the
canonical face mesh (adm/vision/landmarks.h; the file format adm-landmarks v1, docs/landmarks.md).
Pixels: origin at the image's top-left corner, y down, z the detector's relative depth.)doc")
      .def_static(
          "read",
          [](const std::filesystem::path& path) {
            py::gil_scoped_release release;
            return std::make_shared<Landmarks>(vision::read_landmarks(path));
          },
          py::arg("path"), "Reads an adm-landmarks file. OSError if it cannot be read; ValueError naming the JSON path of a defect.")
      .def_static(
          "parse",
          [](const std::string& text, const std::string& source) {
            return std::make_shared<Landmarks>(vision::parse_landmarks(text, source));
          },
          py::arg("text"), py::arg("source") = "landmarks", "Parses adm-landmarks JSON text.")
      .def_static(
          "from_array",
          [](py::handle points, int width, int height, const std::string& units, const std::string& image_file) {
            const DoubleArray p = as_doubles(points, "points", 2, -1);
            ADM_CHECK(p.shape(1) == 2 || p.shape(1) == 3, "points: expected an (N, 2) or (N, 3) array, got (N, ",
                      p.shape(1), ")");
            Landmarks l;
            if (units == "px") l.units = vision::LandmarkUnits::kPixels;
            else if (units == "cm") l.units = vision::LandmarkUnits::kCentimetres;
            else throw InvalidInput(detail::concat("units '", units, "': expected px or cm"));
            l.image_width = width;
            l.image_height = height;
            l.image_file = image_file;
            const auto n = static_cast<std::size_t>(p.shape(0));
            const auto d = static_cast<std::size_t>(p.shape(1));
            l.points.resize(n);
            for (std::size_t i = 0; i < n; ++i) {
              const double* x = p.data() + d * i;
              vision::Landmark& k = l.points[i];
              k.present = std::isfinite(x[0]) && std::isfinite(x[1]);
              k.has_z = d == 3 && std::isfinite(x[2]);
              if (k.present) k.position = Vec3(x[0], x[1], k.has_z ? x[2] : 0);
            }
            // What the file reader checks (count, scheme, image size, finite values).
            return std::make_shared<Landmarks>(vision::parse_landmarks(vision::format_landmarks(l), "points"));
          },
          py::arg("points"), py::kw_only(), py::arg("width") = 0, py::arg("height") = 0, py::arg("units") = "px",
          py::arg("image_file") = "", R"doc(
Landmarks from an (N, 2) or (N, 3) array (N = 468; a row with a NaN x or y is a missing landmark,
a NaN z no depth) and, for pixels, the image's width and height. ValueError as the file reader.)doc")
      .def(
          "write",
          [](const Landmarks& l, const std::filesystem::path& path) {
            py::gil_scoped_release release;
            vision::write_landmarks(path, l);
          },
          py::arg("path"), "Writes the adm-landmarks file atomically (numbers read back exactly).")
      .def("to_json", [](const Landmarks& l) { return vision::format_landmarks(l); }, "The adm-landmarks JSON text.")
      .def_property_readonly(
          "points",
          [](const Landmarks& l) {
            std::vector<double> p(3 * l.points.size(), kNaN);
            for (std::size_t i = 0; i < l.points.size(); ++i) {
              if (!l.points[i].present) continue;
              p[3 * i] = l.points[i].position.x();
              p[3 * i + 1] = l.points[i].position.y();
              if (l.points[i].has_z || l.units == vision::LandmarkUnits::kCentimetres) p[3 * i + 2] = l.points[i].position.z();
            }
            return owned(std::move(p), {static_cast<py::ssize_t>(l.points.size()), 3});
          },
          "An (N, 3) float64 array (a copy): x, y, z; NaN rows for missing landmarks, NaN z without depth.")
      .def_property_readonly(
          "present",
          [](const Landmarks& l) {
            std::vector<std::uint8_t> p(l.points.size());
            for (std::size_t i = 0; i < p.size(); ++i) p[i] = l.points[i].present;
            return owned(std::move(p), {static_cast<py::ssize_t>(p.size())}).attr("astype")("bool");
          },
          "(N,) bool: which landmarks are present (a copy).")
      .def_property_readonly("units", [](const Landmarks& l) { return l.units == vision::LandmarkUnits::kPixels ? "px" : "cm"; })
      .def_readonly("scheme", &Landmarks::scheme)
      .def_readonly("image_width", &Landmarks::image_width)
      .def_readonly("image_height", &Landmarks::image_height)
      .def_readwrite("image_file", &Landmarks::image_file)
      .def_readonly("detector", &Landmarks::detector)
      .def_readonly("faces", &Landmarks::faces)
      .def_readonly("score", &Landmarks::score)
      .def_readonly("box", &Landmarks::box)
      .def_property_readonly("n_present", &Landmarks::n_present)
      .def("__len__", [](const Landmarks& l) { return l.points.size(); })
      .def("__repr__", [](const Landmarks& l) {
        return detail::concat("<adm.vision.Landmarks: ", l.n_present(), " of ", l.points.size(), " present, ",
                              l.units == vision::LandmarkUnits::kPixels ? "px" : "cm", ">");
      });

  py::class_<PyDetector>(m, "Detector", R"doc(
The landmark detector: MediaPipe's face-mesh network (468 landmarks) and BlazeFace, run offline
by one Node.js child process that loads the models once (adm/vision/detector.h, docs/vision.md).
The same detector as `adm detect` and `adm fit IMAGE`. One call at a time (a lock serialises
threads); the GIL is released while it works.)doc")
      .def(py::init([](std::optional<std::filesystem::path> directory, std::optional<std::string> node, int refinements,
                       double timeout) {
             vision::DetectorOptions o;
             if (directory) o.directory = *directory;
             if (node) o.node = *node;
             o.refinements = refinements;
             o.timeout_seconds = timeout;
             auto d = std::make_unique<PyDetector>();
             py::gil_scoped_release release;
             d->detector = std::make_unique<vision::Detector>(o);
             return d;
           }),
           py::arg("directory") = py::none(), py::arg("node") = py::none(), py::arg("refinements") = 3,
           py::arg("timeout") = 60.0, R"doc(
Starts Node.js and loads the models. directory: the detector's files (default $ADM_DETECTOR_DIR,
else the build tree's share/adm/detector); node: the Node.js executable (default $ADM_NODE, else
`node` on the PATH). OSError when Node.js or the files are missing or the process fails.)doc")
      .def(
          "detect",
          [](PyDetector& self, const std::filesystem::path& path) {
            py::gil_scoped_release release;
            std::lock_guard lock(self.mutex);
            const render::Image image = render::read_image(path);
            vision::Detection d = self.detector->detect({image.width, image.height, image.rgba}, path.filename().string());
            d.landmarks.image_file = std::filesystem::absolute(path).string();
            return std::make_shared<Landmarks>(std::move(d.landmarks));
          },
          py::arg("path"), R"doc(
The 468 landmarks (pixels, with relative depth) of the largest face in a PNG or JPEG photo.
ValueError if the image is invalid or has no face; OSError if it cannot be read or the process
failed (it restarts on the next call).)doc")
      .def_property_readonly("load_seconds", [](const PyDetector& self) { return self.detector->load_seconds(); });

  py::class_<LandmarkModel, std::shared_ptr<LandmarkModel>>(m, "LandmarkModel", R"doc(
A model and its MediaPipe-468 landmarks: landmark i at the (u,v) of canonical vertex i, sampled
once. Identity parameters are those named "pca_*"; every other parameter is expression.)doc")
      .def(py::init([](const std::shared_ptr<Model>& model, py::object face_models) {
             ADM_CHECK(model != nullptr, "model: expected an adm.Model");
             const face::FaceData& data = face_data_of(face_models);
             auto copy = std::make_shared<const Model>(*model);
             py::gil_scoped_release release;
             return std::make_shared<LandmarkModel>(copy, data);
           }),
           py::arg("model"), py::arg("face_models"))
      .def_property_readonly("size", &LandmarkModel::size)
      .def("points", [](const LandmarkModel& lm, py::handle q) { return points_array(lm.points(parameters_from(lm.model(), q))); },
           py::arg("q") = py::none(), "The model points of every landmark at q, a new (468, 3) array.")
      .def_property_readonly("parameter_names", [](const LandmarkModel& lm) {
        std::vector<std::string> names;
        for (const auto& p : lm.model().parameters()) names.push_back(p.name);
        return names;
      });

  py::class_<FitResult, std::shared_ptr<FitResult>>(m, "FitResult", R"doc(
The outcome of a fit (adm/vision/fit.h, FitResult). Standard deviations are NaN for what was held
fixed. Array attributes (q, q_std, residuals, fitted, fitted_3d) are read-only views into the
result (no copy) that keep it alive; dicts and pose arrays are new objects.)doc")
      .def_property_readonly("parameters", [](const FitResult& r) {
        py::dict d;
        for (std::size_t k = 0; k < r.names.size(); ++k) d[py::str(r.names[k])] = r.q[k];
        return d;
      }, "{name: value} of every model parameter.")
      .def_property_readonly("std", [](const FitResult& r) {
        py::dict d;
        for (std::size_t k = 0; k < r.names.size(); ++k) d[py::str(r.names[k])] = r.q_std[k];
        return d;
      }, "{name: standard deviation} (NaN for a held parameter).")
      .def_property_readonly("expression", [](const FitResult& r) {
        py::dict d;
        for (std::size_t k = 0; k < r.names.size(); ++k)
          if (r.names[k].rfind("pca_", 0) != 0) d[py::str(r.names[k])] = r.q[k];
        return d;
      }, "{name: value} of the expression parameters (all but pca_*).")
      .def_property_readonly("free", [](const FitResult& r) {
        std::vector<std::string> names;
        for (std::size_t k = 0; k < r.names.size(); ++k)
          if (r.q_free[k]) names.push_back(r.names[k]);
        return names;
      }, "The names of the estimated parameters.")
      .def_readonly("names", &FitResult::names)
      .def_property_readonly("pose", &pose_dict, R"doc(
The pose, a dict: rotation (3, 3) and translation (3,) (camera coordinates X = scale R p + t, cm),
yaw, pitch, roll (degrees) and their *_std, rotation_std and translation_std (3,), scale and
scale_std (3D fits; 1 for pixels).)doc")
      .def_property_readonly("camera", [](const FitResult& r) {
        py::dict d;
        d["focal"] = r.camera.focal;
        d["focal_std"] = r.focal_free ? r.focal_std : kNaN;
        d["estimated"] = r.focal_free;
        d["cx"] = r.camera.cx;
        d["cy"] = r.camera.cy;
        d["width"] = r.camera.width;
        d["height"] = r.camera.height;
        return d;
      }, "The pinhole camera (pixel fits): focal, focal_std, estimated, cx, cy, width, height.")
      .def_property_readonly("q", [](py::object self) {
        const auto& r = self.cast<const FitResult&>();
        return view<double>(r.q.data(), {static_cast<py::ssize_t>(r.q.size())}, {sizeof(double)}, self);
      }, "The parameters in model order, (K,), a read-only view.")
      .def_property_readonly("q_std", [](py::object self) {
        const auto& r = self.cast<const FitResult&>();
        return view<double>(r.q_std.data(), {static_cast<py::ssize_t>(r.q_std.size())}, {sizeof(double)}, self);
      }, "Their standard deviations, (K,), a read-only view.")
      .def_property_readonly("residuals", [](py::object self) {
        const auto& r = self.cast<const FitResult&>();
        return view<double>(r.residual.data(), {static_cast<py::ssize_t>(r.residual.size())}, {sizeof(double)}, self);
      }, "Per landmark, the distance from the fitted point to the landmark (px; cm for 3D fits; NaN where missing): (N,), a read-only view.")
      .def_property_readonly("fitted", [](py::object self) {
        const auto& r = self.cast<const FitResult&>();
        return view<double>(r.fitted.empty() ? nullptr : r.fitted.front().data(), {static_cast<py::ssize_t>(r.fitted.size()), 2},
                            {static_cast<py::ssize_t>(sizeof(Vec2)), static_cast<py::ssize_t>(sizeof(double))}, self);
      }, "The fitted model points in the image, (N, 2) pixels, a read-only view.")
      .def_property_readonly("fitted_3d", [](py::object self) {
        const auto& r = self.cast<const FitResult&>();
        return view<double>(r.fitted_3d.empty() ? nullptr : r.fitted_3d.front().data(),
                            {static_cast<py::ssize_t>(r.fitted_3d.size()), 3},
                            {static_cast<py::ssize_t>(sizeof(Vec3)), static_cast<py::ssize_t>(sizeof(double))}, self);
      }, "The fitted model points in camera coordinates, (N, 3) cm, a read-only view.")
      .def_property_readonly("units", [](const FitResult& r) { return r.units == vision::LandmarkUnits::kPixels ? "px" : "cm"; })
      .def_readonly("n_used", &FitResult::n_used, "Landmarks present.")
      .def_readonly("rms", &FitResult::rms, "RMS of the residual distances.")
      .def_readonly("iod", &FitResult::iod, "The fitted inter-ocular distance (landmarks 33-263).")
      .def_readonly("nme", &FitResult::nme, "rms / iod.")
      .def_readonly("sigma", &FitResult::sigma, "The landmark noise used.")
      .def_readonly("cost", &FitResult::cost)
      .def_readonly("iterations", &FitResult::iterations)
      .def_readonly("seconds", &FitResult::seconds)
      .def_readonly("solver", &FitResult::solver)
      .def_readonly("termination", &FitResult::termination)
      .def_readonly("converged", &FitResult::converged)
      .def("to_json", [](const FitResult& r) { return vision::format_fit(r); }, "The adm-fit JSON text (what `adm fit` writes as fit.json).")
      .def("__repr__", [](const FitResult& r) {
        return detail::concat("<adm.vision.FitResult: ", r.n_used, " landmarks, RMS ", r.rms, " ", 
                              r.units == vision::LandmarkUnits::kPixels ? "px" : "cm", ", NME ", r.nme, ", ", r.solver,
                              r.converged ? ", converged" : ", not converged", ">");
      });

  m.def(
      "fit",
      [](const std::shared_ptr<LandmarkModel>& lm, const std::shared_ptr<Landmarks>& landmarks, const std::string& free,
         std::optional<double> focal, const std::string& loss, const std::string& solver,
         std::map<std::string, double> fixed, double sigma, int max_iterations, bool covariance, py::handle weights) {
        ADM_CHECK(lm && landmarks, "fit: expected a LandmarkModel and Landmarks");
        const vision::FitOptions o = fit_options(free, focal, loss, solver, fixed, sigma, max_iterations, covariance, weights);
        py::gil_scoped_release release;
        return std::make_shared<FitResult>(vision::fit(*lm, *landmarks, o));
      },
      py::arg("model"), py::arg("landmarks"), py::kw_only(), py::arg("free") = "pose,camera,expression,identity",
      py::arg("focal") = py::none(), py::arg("loss") = "huber", py::arg("solver") = "auto",
      py::arg("fixed") = std::map<std::string, double>{}, py::arg("sigma") = 0.0, py::arg("max_iterations") = 100,
      py::arg("covariance") = true, py::arg("weights") = py::none(),
      "vision::fit on a LandmarkModel and Landmarks (see adm.vision.fit). Releases the GIL.");

  py::class_<PyTracker>(m, "Tracker", R"doc(
Tracks a face through a sequence of landmark frames (adm/vision/tracker.h, docs/vision.md
"Tracking"): per frame a fit warm-started from the previous one, then a temporal filter of every
parameter and of the pose; the identity (and an estimated focal length) pooled over the first
identity_frames tracked frames, then held. track() returns a dict per frame.)doc")
      .def(py::init([](const std::shared_ptr<LandmarkModel>& lm, const std::string& filter, const std::string& free,
                       std::optional<double> focal, int identity_frames, double expression_acceleration,
                       double angle_acceleration, double translation_acceleration, double expression_drift,
                       double angle_drift, double translation_drift, int warm_iterations, double lost_factor,
                       double reset_seconds) {
             ADM_CHECK(lm != nullptr, "Tracker: expected a LandmarkModel");
             vision::TrackerOptions o;
             o.fit = fit_options(free, focal, "huber", "dense", {}, 0.0, 100, true, py::none());
             o.filter = vision::track_filter_from_name(filter);
             o.identity_frames = identity_frames;
             o.expression_acceleration = expression_acceleration;
             o.angle_acceleration = angle_acceleration;
             o.translation_acceleration = translation_acceleration;
             o.expression_drift = expression_drift;
             o.angle_drift = angle_drift;
             o.translation_drift = translation_drift;
             o.warm_iterations = warm_iterations;
             o.lost_factor = lost_factor;
             o.reset_seconds = reset_seconds;
             auto t = std::make_unique<PyTracker>();
             t->model = lm;
             t->tracker = std::make_unique<vision::Tracker>(*lm, o);
             return t;
           }),
           py::arg("model"), py::kw_only(), py::arg("filter") = "imm", py::arg("free") = "pose,camera,expression,identity",
           py::arg("focal") = py::none(), py::arg("identity_frames") = 30, py::arg("expression_acceleration") = 20.0,
           py::arg("angle_acceleration") = 200.0, py::arg("translation_acceleration") = 50.0,
           py::arg("expression_drift") = vision::TrackerOptions{}.expression_drift,
           py::arg("angle_drift") = vision::TrackerOptions{}.angle_drift,
           py::arg("translation_drift") = vision::TrackerOptions{}.translation_drift,
           py::arg("warm_iterations") = vision::TrackerOptions{}.warm_iterations,
           py::arg("lost_factor") = 4.0, py::arg("reset_seconds") = 0.5)
      .def(
          "track",
          [](PyTracker& t, const std::shared_ptr<Landmarks>& landmarks, double time) {
            vision::TrackedFrame f;
            {
              py::gil_scoped_release release;
              const std::lock_guard<std::mutex> lock(t.mutex);
              f = t.tracker->track(landmarks.get(), time);
            }
            const Model& model = t.model->model();
            py::dict d;
            d["time"] = f.time;
            d["tracked"] = f.tracked;
            d["status"] = f.status;
            d["identity_held"] = f.identity_held;
            if (f.q.empty()) {
              d["parameters"] = py::none();
              d["std"] = py::none();
              d["pose"] = py::none();
            } else {
              d["parameters"] = parameters_dict(model, f.q);
              d["std"] = parameters_dict(model, f.q_std);
              py::dict pose;
              pose["rotation"] = rotation_array(f.pose.rotation);
              pose["translation"] = points_array({f.pose.translation}, true);
              pose["translation_std"] = points_array({f.translation_std}, true);
              pose["yaw"] = f.angles.yaw;
              pose["pitch"] = f.angles.pitch;
              pose["roll"] = f.angles.roll;
              pose["yaw_std"] = f.angles_std.yaw;
              pose["pitch_std"] = f.angles_std.pitch;
              pose["roll_std"] = f.angles_std.roll;
              d["pose"] = pose;
            }
            d["fit"] = f.has_fit ? py::cast(std::make_shared<FitResult>(std::move(f.fit))) : py::none();
            return d;
          },
          py::arg("landmarks"), py::arg("time"), R"doc(
The frame at `time` (seconds, increasing): its Landmarks, or None where no face was found. Returns
{time, tracked, status, identity_held, parameters, std ({name: value}, None before the track
starts), pose (rotation (3, 3), translation (3,), translation_std, yaw, pitch, roll and their
_std), fit (the frame's FitResult, or None)}. Releases the GIL.)doc")
      .def_property_readonly("identity", [](const PyTracker& t) -> py::object {
        const auto& id = t.tracker->identity();
        if (!id) return py::none();
        py::dict d;
        const auto& ps = t.model->model().parameters();
        for (std::size_t j = 0; j < id->size(); ++j) d[py::str(ps[t.model->identity_parameters()[j]].name)] = (*id)[j];
        return d;
      }, "The pooled identity {name: value} once held, else None.")
      .def_property_readonly("focal", [](const PyTracker& t) -> py::object {
        const auto& f = t.tracker->focal();
        return f ? py::cast(*f) : py::none();
      }, "The pooled focal length (px) once held, else None.");

  m.def(
      "synthesize",
      [](const std::shared_ptr<LandmarkModel>& lm, std::uint64_t seed, int width, int height, double noise,
         double max_yaw, double max_pitch, double max_roll, double min_iod, double max_iod, double identity_sd,
         bool random_expression, double outlier_fraction, bool depth) {
        ADM_CHECK(lm != nullptr, "synthesize: expected a LandmarkModel");
        vision::SyntheticOptions o;
        o.width = width;
        o.height = height;
        o.noise = noise;
        o.max_yaw = max_yaw;
        o.max_pitch = max_pitch;
        o.max_roll = max_roll;
        o.min_iod = min_iod;
        o.max_iod = max_iod;
        o.identity_sd = identity_sd;
        o.random_expression = random_expression;
        o.outlier_fraction = outlier_fraction;
        o.depth = depth;
        std::mt19937_64 rng(seed);
        vision::SyntheticCase c;
        {
          py::gil_scoped_release release;
          c = vision::synthesize(*lm, o, rng);
        }
        py::dict truth;
        truth["parameters"] = parameters_dict(lm->model(), c.q);
        truth["q"] = owned(std::vector<double>(c.q), {static_cast<py::ssize_t>(c.q.size())});
        const vision::YawPitchRoll a = vision::angles_from_rotation(c.pose.rotation);
        truth["yaw"] = a.yaw;
        truth["pitch"] = a.pitch;
        truth["roll"] = a.roll;
        truth["translation"] = points_array({c.pose.translation}, true);
        truth["focal"] = c.camera.focal;
        return py::make_tuple(std::make_shared<Landmarks>(std::move(c.landmarks)), truth);
      },
      py::arg("model"), py::arg("seed") = 0, py::kw_only(), py::arg("width") = 640, py::arg("height") = 480,
      py::arg("noise") = 0.0, py::arg("max_yaw") = 45.0, py::arg("max_pitch") = 25.0, py::arg("max_roll") = 15.0,
      py::arg("min_iod") = 60.0, py::arg("max_iod") = 200.0, py::arg("identity_sd") = 2.0,
      py::arg("random_expression") = true, py::arg("outlier_fraction") = 0.0, py::arg("depth") = false, R"doc(
Synthetic ground truth (adm/vision/synthetic.h): a random pose, identity and expression drawn with
the seed, the model's landmark points projected by a camera of the default field of view, plus
Gaussian noise (pixels) and outliers. Returns (Landmarks, truth: dict of parameters, q, yaw,
pitch, roll, translation, focal).)doc");
}

}  // namespace adm::python
