#include "adm/vision/fit_io.h"

#include <nlohmann/json.hpp>

#include <cmath>

namespace adm::vision {

namespace {
using Json = nlohmann::ordered_json;

Json number(double x) { return std::isfinite(x) ? Json(x) : Json(nullptr); }
Json vec3(const Vec3& v) { return Json::array({number(v.x()), number(v.y()), number(v.z())}); }
}  // namespace

std::string format_fit(const FitResult& r) {
  const bool px = r.units == LandmarkUnits::kPixels;
  Json j;
  j["format"] = "adm-fit";
  j["version"] = 1;
  j["units"] = px ? "px" : "cm";
  Json params = Json::object(), sd = Json::object(), free = Json::array();
  for (std::size_t k = 0; k < r.names.size(); ++k) {
    params[r.names[k]] = r.q[k];
    sd[r.names[k]] = number(r.q_std[k]);
    if (r.q_free[k]) free.push_back(r.names[k]);
  }
  j["parameters"] = params;
  j["std"] = sd;
  j["free"] = free;
  Json pose;
  Json R = Json::array();
  for (int a = 0; a < 3; ++a) R.push_back(vec3(r.pose.rotation.row(a).transpose()));
  pose["rotation"] = R;
  pose["translation"] = vec3(r.pose.translation);
  pose["yaw"] = r.angles.yaw;
  pose["pitch"] = r.angles.pitch;
  pose["roll"] = r.angles.roll;
  pose["yaw_std"] = number(r.angles_std.yaw);
  pose["pitch_std"] = number(r.angles_std.pitch);
  pose["roll_std"] = number(r.angles_std.roll);
  pose["rotation_std"] = vec3(r.rotation_std);
  pose["translation_std"] = vec3(r.translation_std);
  pose["scale"] = r.scale;
  pose["scale_std"] = number(r.scale_std);
  j["pose"] = pose;
  if (px) {
    Json cam;
    cam["focal"] = r.camera.focal;
    cam["focal_std"] = number(r.focal_std);
    cam["estimated"] = r.focal_free;
    cam["cx"] = r.camera.cx;
    cam["cy"] = r.camera.cy;
    cam["width"] = r.camera.width;
    cam["height"] = r.camera.height;
    cam["vertical_fov_degrees"] = r.camera.vertical_fov_degrees();
    j["camera"] = cam;
    if (r.depth_scale != 0 || r.depth_offset != 0) j["depth"] = {{"scale", r.depth_scale}, {"offset", r.depth_offset}};
  }
  Json per = Json::array();
  for (double e : r.residual) per.push_back(number(e));
  j["residuals"] = {{"per_landmark", per},     {"rms", number(r.rms)},     {"iod", number(r.iod)},
                    {"nme", number(r.nme)},    {"sigma", number(r.sigma)}, {"loss_scale", number(r.loss_scale)},
                    {"used", r.n_used}};
  Json fitted = Json::array();
  for (const Vec2& x : r.fitted) fitted.push_back(Json::array({number(x.x()), number(x.y())}));
  j["fitted"] = fitted;
  j["solver"] = {{"method", r.solver},
                 {"iterations", r.iterations},
                 {"cost", number(r.cost)},
                 {"seconds", r.seconds},
                 {"termination", r.termination},
                 {"converged", r.converged}};
  return j.dump(2) + "\n";
}

}  // namespace adm::vision
