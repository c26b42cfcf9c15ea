// Grid fields (geometry images): H x W samples of a vector field over the unit square.
//
// Sample (i, j) — row i, column j — sits at (u, v) = (j / (W - 1), i / (H - 1)): the samples
// include the square's edges, so a grid reproduces its samples exactly at those (u,v).
// Outside [0,1]^2 the field is clamped to the nearest point of the square.
//   kBilinear: the bilinear interpolant of the 4 surrounding samples (error O(h^2));
//   kBicubic:  Catmull-Rom cubic convolution over 4 x 4 samples (error O(h^3)); beyond the
//              border the missing samples are extrapolated quadratically from the last three
//              (linearly on a grid 2 samples wide), which keeps the order up to the edges.
// An optional validity mask marks samples that carry no data (e.g. outside a face's UV
// coverage): evaluating where the interpolation stencil touches an invalid sample throws.
#pragma once

#include <vector>

#include "adm/field/vector_field.h"

namespace adm {

enum class Interpolation { kBilinear, kBicubic };

class GridField final : public VectorField {
 public:
  /// \pre height, width >= 2; samples.size() == height * width (row-major); mask empty or of
  /// the same size (nonzero = valid). \throws InvalidInput otherwise, or for a non-finite
  /// valid sample (named by row and column).
  GridField(int height, int width, std::vector<Vec3> samples, Interpolation interpolation = Interpolation::kBicubic,
            std::vector<std::uint8_t> mask = {});

  [[nodiscard]] Vec3 eval(const Vec2& uv) const override;
  /// eval() at every point, bit-identical to it (the same operations in the same order, no
  /// fused multiply-adds). A bicubic stencil inside the grid is summed with AVX2 on a CPU that
  /// has it (chosen at the first call), a scalar loop otherwise; points near the border or
  /// the mask go through eval(). \throws as eval() at the first point where it throws.
  void eval_batch(std::span<const Vec2> uv, std::span<Vec3> out) const override;
  [[nodiscard]] std::string kind() const override { return "grid"; }

  /// True where eval() is defined (the stencil has only valid samples).
  [[nodiscard]] bool is_valid(const Vec2& uv) const;
  [[nodiscard]] int height() const noexcept { return h_; }
  [[nodiscard]] int width() const noexcept { return w_; }
  [[nodiscard]] Interpolation interpolation() const noexcept { return interp_; }
  [[nodiscard]] const Vec3& sample(int i, int j) const { return s_[static_cast<std::size_t>(i) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(j)]; }
  [[nodiscard]] bool sample_valid(int i, int j) const;
  [[nodiscard]] const std::vector<Vec3>& samples() const noexcept { return s_; }
  [[nodiscard]] const std::vector<std::uint8_t>& mask() const noexcept { return mask_; }

  /// Samples `field` at the grid's (u,v); where it throws InvalidInput the sample is masked.
  [[nodiscard]] static std::shared_ptr<const GridField> bake(const VectorField& field, int height, int width,
                                                             Interpolation interpolation = Interpolation::kBicubic);

 private:
  // Sample with extrapolation one step beyond the border (for the bicubic stencil).
  [[nodiscard]] Vec3 at_extended(int i, int j) const;

  int h_, w_;
  std::vector<Vec3> s_;
  Interpolation interp_;
  std::vector<std::uint8_t> mask_;
  // With a mask: per cell (i, j) (row-major, h x w), 1 when its whole 4 x 4 bicubic stencil
  // is valid samples, so that eval_batch() tests one byte instead of sixteen.
  std::vector<std::uint8_t> stencil_valid_;
};

}  // namespace adm
