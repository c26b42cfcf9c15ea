#include <gtest/gtest.h>

#include <cmath>

#include "adm/core/error.h"
#include "adm/field/falloff_field.h"
#include "adm/field/model.h"

namespace adm {
namespace {

FieldPtr smooth(double a) {
  return analytic_field([a](const Vec2& p) { return Vec3(std::sin(a * p.x()), std::cos(p.y() + a), p.x() * p.y() * a); });
}

// A model with every node kind: a rest surface, two AddVector fields, a PCA-like linear
// combination, a weighted rotation (a jaw) and a rigid head pose.
Model every_kind() {
  Model m;
  const auto p = [&](const char* name, double lo, double hi, double def = 0) {
    return m.add_parameter({name, def, lo, hi, ""});
  };
  const std::size_t brow = p("brow", -1, 1), smile = p("smile", -1, 1), id0 = p("id0", -3, 3), id1 = p("id1", -3, 3),
                    jaw = p("jaw", 0, 0.5), rx = p("rx", -1, 1), ry = p("ry", -1, 1), rz = p("rz", -1, 1),
                    tx = p("tx", -5, 5), ty = p("ty", -5, 5), tz = p("tz", -5, 5);
  auto n = m.add_constant(analytic_field([](const Vec2& q) { return Vec3(q.x(), q.y(), 0.2 * q.x() * q.x()); }));
  n = m.add_vector(n, brow, smooth(1.0));
  n = m.add_vector(n, smile, smooth(2.0));
  n = m.add_linear_combination(n, {id0, id1}, {smooth(0.5), smooth(-0.7)});
  auto weight = std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {{0.5, 0.2}}}, 0.5,
                                               Vec3(1, 0, 0));
  n = m.add_weighted_rotation(n, jaw, weight, Vec3(0.5, 0.7, -0.3), Vec3(1, 0.2, 0));
  m.add_rigid_transform(n, {rx, ry, rz}, {tx, ty, tz});
  return m;
}

TEST(Model, JacobiansMatchCentralFiniteDifferences) {
  const Model m = every_kind();
  const std::vector<double> q{0.3, -0.2, 1.1, -0.4, 0.25, 0.1, -0.3, 0.2, 1, 2, 3};
  for (const Vec2& uv : {Vec2(0.3, 0.4), Vec2(0.55, 0.25), Vec2(0.9, 0.8)}) {
    Jacobian J;
    const Vec3 p = m.eval(q, uv, J);
    EXPECT_EQ(p, m.eval(q, uv));
    ASSERT_EQ(J.cols(), 11);
    for (std::size_t k = 0; k < q.size(); ++k) {
      const double h = 1e-6;
      std::vector<double> a = q, b = q;
      a[k] += h;
      b[k] -= h;
      const Vec3 fd = (m.eval(a, uv) - m.eval(b, uv)) / (2 * h);
      EXPECT_LT((fd - J.col(static_cast<Eigen::Index>(k))).norm(), 1e-7 * (1 + fd.norm()))
          << m.parameters()[k].name << " at " << uv.transpose();
    }
  }
}

TEST(Model, AddVectorIsTheInputPlusTheScaledField) {
  Model m;
  const auto k = m.add_parameter({"q", 0, -2, 2, "strength"});
  const auto rest = constant_field(Vec3(1, 2, 3));
  const auto v = smooth(1.5);
  m.add_vector(m.add_constant(rest), k, v);
  const Vec2 uv(0.2, 0.7);
  const std::vector<double> q{1.25};
  EXPECT_EQ(m.eval(q, uv), Vec3(1, 2, 3) + 1.25 * v->eval(uv));
  // Zero parameters give the rest surface.
  EXPECT_EQ(m.eval(m.defaults(), uv), Vec3(1, 2, 3));
}

TEST(Model, BatchAndSinglePointsAgree) {
  const Model m = every_kind();
  const std::vector<double> q{0.3, -0.2, 1.1, -0.4, 0.25, 0.1, -0.3, 0.2, 1, 2, 3};
  std::vector<Vec2> uv;
  for (int i = 0; i < 50; ++i) uv.emplace_back((i % 7) / 6.0, (i / 7) / 7.0);
  std::vector<Vec3> out(uv.size());
  m.eval_batch(q, uv, out);
  for (std::size_t i = 0; i < uv.size(); ++i) EXPECT_EQ(out[i], m.eval(q, uv[i]));
}

TEST(Model, ParametersAreChecked) {
  Model m;
  m.add_parameter({"a", 0, -1, 1, ""});
  EXPECT_THROW(m.add_parameter({"a", 0, -1, 1, ""}), InvalidInput);     // duplicate
  EXPECT_THROW(m.add_parameter({"b", 2, -1, 1, ""}), InvalidInput);     // default outside the range
  EXPECT_THROW(m.add_parameter({"c", 0, 1, -1, ""}), InvalidInput);     // min > max
  EXPECT_THROW(m.add_parameter({"", 0, -1, 1, ""}), InvalidInput);      // no name
  EXPECT_THROW(m.add_parameter({"d", NAN, -1, 1, ""}), InvalidInput);
  EXPECT_THROW((void)m.parameter("nope"), InvalidInput);
  m.add_vector(m.add_constant(constant_field(Vec3::Zero())), 0, constant_field(Vec3::Ones()));
  EXPECT_THROW((void)m.eval(std::vector<double>{1.5}, Vec2(0.5, 0.5)), InvalidInput);  // outside [-1, 1]
  EXPECT_THROW((void)m.eval(std::vector<double>{}, Vec2(0.5, 0.5)), InvalidInput);     // wrong size
  EXPECT_THROW(m.add_vector(7, 0, constant_field(Vec3::Ones())), InvalidInput);         // no node 7 yet
  EXPECT_THROW(m.add_vector(0, 3, constant_field(Vec3::Ones())), InvalidInput);         // no parameter 3
  try {
    (void)m.eval(std::vector<double>{-2}, Vec2(0.5, 0.5));
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("parameter 'a' = -2"), std::string::npos) << e.what();
  }
}

TEST(Model, NodeAndFieldNamesAreUniqueAndFollowCopies) {
  Model m;
  const FieldPtr a = constant_field(Vec3::Zero()), b = constant_field(Vec3::Ones());
  const auto n0 = m.add_constant(a);
  const auto n1 = m.add_vector(n0, m.add_parameter({"k", 0, -1, 1, ""}), b);
  EXPECT_EQ(m.node_name(n1), "");  // unnamed until named
  EXPECT_EQ(m.field_name(*a), "");
  m.set_node_name(n0, "rest");
  m.set_field_name(a, "zero");
  EXPECT_THROW(m.set_node_name(n1, "rest"), InvalidInput);  // another node's name
  EXPECT_THROW(m.set_field_name(b, "zero"), InvalidInput);  // another field's name
  EXPECT_THROW(m.set_node_name(5, "x"), InvalidInput);
  EXPECT_THROW((void)m.node_name(5), InvalidInput);
  EXPECT_THROW(m.set_field_name(nullptr, "x"), InvalidInput);
  m.set_node_name(n0, "rest");  // its own name again
  m.set_field_name(a, "");      // unnamed again: the name is free
  m.set_field_name(b, "zero");
  const Model copy = m;
  EXPECT_EQ(copy.node_name(n0), "rest");
  EXPECT_EQ(copy.field_name(*b), "zero");
  EXPECT_EQ(copy.field_name(*a), "");
  m.set_base("face.base.obj");
  EXPECT_EQ(Model(m).base(), "face.base.obj");
}

}  // namespace
}  // namespace adm
