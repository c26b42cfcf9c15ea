// Vector fields V: (u,v) -> R^3 over the normalized parameter domain [GVV §3]: the inputs of
// deformation fields. A field is immutable once built and shared by pointer (FieldPtr);
// evaluation is const and thread-safe.
//
// Fields here: constant, analytic (a C++ callable), grid fields (geometry images, bilinear or
// bicubic, with a validity mask), fields from a UV-mapped triangle mesh, falloff fields for
// hand-designed deformations [GVV §3.4], sums and scalings.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "adm/core/types.h"

namespace adm {

class VectorField {
 public:
  VectorField() = default;
  VectorField(const VectorField&) = delete;
  VectorField& operator=(const VectorField&) = delete;
  virtual ~VectorField() = default;

  /// The value at uv. \throws InvalidInput for a non-finite uv, or where the field is not
  /// defined (see each field).
  [[nodiscard]] virtual Vec3 eval(const Vec2& uv) const = 0;
  /// eval() at every point; out.size() must equal uv.size().
  virtual void eval_batch(std::span<const Vec2> uv, std::span<Vec3> out) const;
  /// A short name of the field's kind ("constant", "grid", ...).
  [[nodiscard]] virtual std::string kind() const = 0;
};

using FieldPtr = std::shared_ptr<const VectorField>;

/// V(u,v) = value.
[[nodiscard]] FieldPtr constant_field(const Vec3& value);
/// V(u,v) = f(u,v). f must be thread-safe; its results must be finite (checked).
[[nodiscard]] FieldPtr analytic_field(std::function<Vec3(const Vec2&)> f, std::string name = "analytic");
/// V = s * field.
[[nodiscard]] FieldPtr scaled_field(FieldPtr field, double s);
/// V = sum of the fields (at least one).
[[nodiscard]] FieldPtr sum_field(std::vector<FieldPtr> fields);

}  // namespace adm
