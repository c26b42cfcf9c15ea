#include "adm/field/vector_field.h"

#include <cmath>

#include "adm/core/check.h"

namespace adm {

namespace {

void check_uv(const Vec2& uv) {
  ADM_CHECK(std::isfinite(uv.x()) && std::isfinite(uv.y()), "field evaluated at a non-finite (u,v) = (", uv.x(),
            ", ", uv.y(), ")");
}

class AnalyticField final : public VectorField {
 public:
  AnalyticField(std::function<Vec3(const Vec2&)> f, std::string name) : f_(std::move(f)), name_(std::move(name)) {}
  Vec3 eval(const Vec2& uv) const override {
    check_uv(uv);
    const Vec3 v = f_(uv);
    ADM_CHECK(v.allFinite(), "analytic field '", name_, "' is not finite at (u,v) = (", uv.x(), ", ", uv.y(), ")");
    return v;
  }
  std::string kind() const override { return "analytic"; }

 private:
  std::function<Vec3(const Vec2&)> f_;
  std::string name_;
};

}  // namespace

Vec3 ConstantField::eval(const Vec2& uv) const {
  check_uv(uv);
  return v_;
}

Vec3 SumField::eval(const Vec2& uv) const {
  Vec3 v = Vec3::Zero();
  for (const auto& f : fs_) v += f->eval(uv);
  return v;
}

void VectorField::eval_batch(std::span<const Vec2> uv, std::span<Vec3> out) const {
  ADM_CHECK(uv.size() == out.size(), "eval_batch: ", uv.size(), " points but room for ", out.size(), " values");
  for (std::size_t i = 0; i < uv.size(); ++i) out[i] = eval(uv[i]);
}

bool VectorField::eval_batch_within(std::span<const Vec2> uv, std::span<Vec3> out, const UVBounds&) const {
  eval_batch(uv, out);
  return false;
}

UVBounds bounds_of(std::span<const Vec2> uv) {
  ADM_CHECK(!uv.empty(), "bounds_of: no points");
  // Two running boxes (the even and the odd points), so that the chains of min and max
  // overlap; p - p is 0 for a finite p and NaN otherwise, so their sum says whether every
  // point is finite, and the loop has no exit.
  Vec2 lo0 = uv.front(), hi0 = lo0, lo1 = lo0, hi1 = lo0, z0 = Vec2::Zero(), z1 = Vec2::Zero();
  std::size_t i = 0;
  for (; i + 1 < uv.size(); i += 2) {
    const Vec2& p = uv[i];
    const Vec2& q = uv[i + 1];
    lo0 = lo0.cwiseMin(p);
    hi0 = hi0.cwiseMax(p);
    z0 += p - p;
    lo1 = lo1.cwiseMin(q);
    hi1 = hi1.cwiseMax(q);
    z1 += q - q;
  }
  if (i < uv.size()) {
    lo0 = lo0.cwiseMin(uv[i]);
    hi0 = hi0.cwiseMax(uv[i]);
    z0 += uv[i] - uv[i];
  }
  const Vec2 z = z0 + z1;
  if (!(z.x() == 0 && z.y() == 0))
    for (std::size_t k = 0; k < uv.size(); ++k)
      ADM_CHECK(std::isfinite(uv[k].x()) && std::isfinite(uv[k].y()), "point ", k, " of a batch, (", uv[k].x(), ", ",
                uv[k].y(), "), is not finite");
  return {lo0.cwiseMin(lo1), hi0.cwiseMax(hi1)};
}

FieldPtr constant_field(const Vec3& value) {
  ADM_CHECK(value.allFinite(), "constant_field: the value is not finite");
  return std::make_shared<ConstantField>(value);
}

FieldPtr analytic_field(std::function<Vec3(const Vec2&)> f, std::string name) {
  ADM_CHECK(static_cast<bool>(f), "analytic_field: no function given");
  return std::make_shared<AnalyticField>(std::move(f), std::move(name));
}

FieldPtr scaled_field(FieldPtr field, double s) {
  ADM_CHECK(field != nullptr, "scaled_field: no field given");
  ADM_CHECK(std::isfinite(s), "scaled_field: the scale ", s, " is not finite");
  return std::make_shared<ScaledField>(std::move(field), s);
}

FieldPtr sum_field(std::vector<FieldPtr> fields) {
  ADM_CHECK(!fields.empty(), "sum_field: no fields given");
  for (std::size_t i = 0; i < fields.size(); ++i) ADM_CHECK(fields[i] != nullptr, "sum_field: field ", i, " is null");
  return std::make_shared<SumField>(std::move(fields));
}

}  // namespace adm
