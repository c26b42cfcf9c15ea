// A fit as JSON (`adm fit`'s fit.json, `POST /api/fit`'s answer; docs/vision.md):
//   {"format": "adm-fit", "version": 1, "units": "px" | "cm",
//    "parameters": {name: value}, "std": {name: sd | null}, "free": [names],
//    "pose": {"rotation": [[r00, r01, r02], [..], [..]], "translation": [x, y, z] (cm),
//             "yaw": deg, "pitch": deg, "roll": deg, "yaw_std": .., "pitch_std": .., "roll_std": ..,
//             "rotation_std": [deg x3], "translation_std": [cm x3], "scale": s, "scale_std": sd},
//    "camera": {"focal": px, "focal_std": px | null, "estimated": bool, "cx", "cy", "width",
//               "height", "vertical_fov_degrees"}            (units px only),
//    "depth": {"scale", "offset"}                               (when the depth was used),
//    "residuals": {"per_landmark": [px | null], "rms", "iod", "nme", "sigma", "loss_scale",
//                  "used"},
//    "fitted": [[x, y], ...]  (px; the model's landmark points in the image),
//    "solver": {"method" ("ceres" or "dense"), "iterations", "cost", "seconds", "termination", "converged"}}
// NaN (a held parameter's standard deviation) is written as null.
#pragma once

#include <string>

#include "adm/vision/fit.h"

namespace adm::vision {

/// The JSON text of a fit (one document, two-space indentation).
[[nodiscard]] std::string format_fit(const FitResult& result);

}  // namespace adm::vision
