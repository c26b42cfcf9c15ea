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
#include <utility>
#include <vector>

#include "adm/core/types.h"

namespace adm {

/// An axis-aligned box in (u,v) that holds a batch of points: every point p has
/// lo <= p <= hi in both coordinates.
struct UVBounds {
  Vec2 lo, hi;
};

/// The points' bounding box. \throws InvalidInput for an empty batch or a non-finite point
/// (named by its index).
[[nodiscard]] UVBounds bounds_of(std::span<const Vec2> uv);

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
  /// eval_batch() for points the caller vouches for: every one finite and inside `bounds`
  /// (bounds_of(uv), or any box that contains it). The same values as eval_batch(uv, out); a
  /// caller that evaluates several fields over one batch (Model::eval_batch, SampledModel)
  /// finds the box once instead of once per field. The default ignores the box; a field
  /// that culls by it (FalloffField) overrides it. Points outside `bounds` are a broken
  /// precondition (the values are then unspecified, but never undefined behaviour).
  /// \returns true only if every value written is exactly +0 (a field that culled the whole
  /// batch says so, so that the caller can skip adding it); false says nothing.
  virtual bool eval_batch_within(std::span<const Vec2> uv, std::span<Vec3> out, const UVBounds& bounds) const;
  /// A short name of the field's kind ("constant", "grid", ...).
  [[nodiscard]] virtual std::string kind() const = 0;
};

using FieldPtr = std::shared_ptr<const VectorField>;

// The constant, scaled and sum fields are visible, with read-only accessors, so that a model
// can be saved; build them with the factories below, which check their arguments.

/// V(u,v) = value.
class ConstantField final : public VectorField {
 public:
  explicit ConstantField(const Vec3& value) : v_(value) {}
  [[nodiscard]] Vec3 eval(const Vec2& uv) const override;
  [[nodiscard]] std::string kind() const override { return "constant"; }
  [[nodiscard]] const Vec3& value() const noexcept { return v_; }

 private:
  Vec3 v_;
};

/// V = s * field.
class ScaledField final : public VectorField {
 public:
  ScaledField(FieldPtr field, double s) : f_(std::move(field)), s_(s) {}
  [[nodiscard]] Vec3 eval(const Vec2& uv) const override { return s_ * f_->eval(uv); }
  [[nodiscard]] std::string kind() const override { return "scaled"; }
  [[nodiscard]] const FieldPtr& field() const noexcept { return f_; }
  [[nodiscard]] double scale() const noexcept { return s_; }

 private:
  FieldPtr f_;
  double s_;
};

/// V = the sum of the fields, added in order.
class SumField final : public VectorField {
 public:
  explicit SumField(std::vector<FieldPtr> fields) : fs_(std::move(fields)) {}
  [[nodiscard]] Vec3 eval(const Vec2& uv) const override;
  [[nodiscard]] std::string kind() const override { return "sum"; }
  [[nodiscard]] const std::vector<FieldPtr>& fields() const noexcept { return fs_; }

 private:
  std::vector<FieldPtr> fs_;
};

/// V(u,v) = value.
[[nodiscard]] FieldPtr constant_field(const Vec3& value);
/// V(u,v) = f(u,v). f must be thread-safe; its results must be finite (checked).
[[nodiscard]] FieldPtr analytic_field(std::function<Vec3(const Vec2&)> f, std::string name = "analytic");
/// V = s * field.
[[nodiscard]] FieldPtr scaled_field(FieldPtr field, double s);
/// V = sum of the fields (at least one).
[[nodiscard]] FieldPtr sum_field(std::vector<FieldPtr> fields);

}  // namespace adm
