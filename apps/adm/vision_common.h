// What adm fit and adm track share: the face models they fit by name, and the drawing of a fit
// over its image (overlay.png, overlay.mp4).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "adm/core/types.h"
#include "adm/face/face_data.h"
#include "adm/field/model.h"
#include "adm/mesh/mesh.h"
#include "adm/render/image.h"
#include "adm/vision/camera.h"
#include "adm/vision/fit.h"
#include "adm/vision/landmarks.h"

namespace adm::cli {

/// A model to fit and its texture (empty when it has none).
struct LoadedModel {
  std::shared_ptr<const Model> model;
  std::filesystem::path texture;
};

/// canonical, astronaut, hopper, pca (the shipped face models) or a model file (.json).
/// \throws InvalidInput naming `option` (how the command line gave it) for anything else or a
///   file that cannot be read.
LoadedModel load_fit_model(const std::string& name, const face::FaceData& data, const std::string& option = "--model");

/// Alpha-blends colour c into pixel (x, y) (nothing outside the image).
void blend(render::Image& im, int x, int y, const std::array<std::uint8_t, 3>& c, double alpha);
/// An anti-aliased line of `width` pixels from a to b (nothing for non-finite ends).
void line(render::Image& im, Vec2 a, Vec2 b, const std::array<std::uint8_t, 3>& c, double width, double alpha = 1);
/// A filled anti-aliased disc.
void dot(render::Image& im, const Vec2& p, const std::array<std::uint8_t, 3>& c, double radius);

/// The front-facing triangles' edges of `posed` (camera coordinates) seen by `camera`, in green
/// blended at `alpha`.
void draw_wireframe(render::Image& im, const vision::Camera& camera, const Mesh& posed, double alpha = 0.55);

/// The fit drawn over its image: the posed mesh's wireframe (green), each present landmark
/// (blue) with a line to its fitted point (red).
render::Image overlay(render::Image photo, const vision::Landmarks& landmarks, const vision::FitResult& r,
                      const Mesh& posed);

}  // namespace adm::cli
