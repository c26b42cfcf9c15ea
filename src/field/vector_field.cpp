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

void VectorField::eval_batch_within(std::span<const Vec2> uv, std::span<Vec3> out, const UVBounds&) const {
  eval_batch(uv, out);
}

UVBounds bounds_of(std::span<const Vec2> uv) {
  ADM_CHECK(!uv.empty(), "bounds_of: no points");
  UVBounds b{uv.front(), uv.front()};
  bool finite = true;  // tested after the loop, which then has no exit
  for (const Vec2& p : uv) {
    finite &= std::isfinite(p.x());
    finite &= std::isfinite(p.y());
    b.lo = b.lo.cwiseMin(p);
    b.hi = b.hi.cwiseMax(p);
  }
  if (!finite)
    for (std::size_t i = 0; i < uv.size(); ++i)
      ADM_CHECK(std::isfinite(uv[i].x()) && std::isfinite(uv[i].y()), "point ", i, " of a batch, (", uv[i].x(), ", ",
                uv[i].y(), "), is not finite");
  return b;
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
