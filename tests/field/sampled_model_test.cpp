#include "adm/field/sampled_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <limits>
#include <numeric>
#include <random>

#include "adm/core/error.h"
#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"

namespace adm {
namespace {

FieldPtr smooth(double a) {
  return analytic_field([a](const Vec2& p) { return Vec3(std::sin(a * p.x()), std::cos(p.y() + a), p.x() * p.y() * a); });
}

// A model and, for the error bound, the fields of its output's chain: the rest surface and
// each linear term (parameter, field).
struct Case {
  Model model;
  FieldPtr rest;
  std::vector<std::pair<std::size_t, FieldPtr>> terms;
};

// Every node kind: rest, two AddVectors, a linear combination, a weighted rotation (a jaw),
// an AddVector after it (a later linear run) and a rigid head pose.
Case every_kind() {
  Case c;
  Model& m = c.model;
  const auto p = [&](const char* name, double lo, double hi) { return m.add_parameter({name, 0, lo, hi, ""}); };
  const std::size_t brow = p("brow", -1, 1), smile = p("smile", -1, 1), id0 = p("id0", -3, 3), id1 = p("id1", -3, 3),
                    jaw = p("jaw", 0, 0.5), late = p("late", -1, 1), rx = p("rx", -1, 1), ry = p("ry", -1, 1),
                    rz = p("rz", -1, 1), tx = p("tx", -5, 5), ty = p("ty", -5, 5), tz = p("tz", -5, 5);
  c.rest = analytic_field([](const Vec2& q) { return Vec3(q.x(), q.y(), 0.2 * q.x() * q.x()); });
  c.terms = {{brow, smooth(1.0)}, {smile, smooth(2.0)}, {id0, smooth(0.5)}, {id1, smooth(-0.7)}, {late, smooth(1.3)}};
  auto n = m.add_constant(c.rest);
  n = m.add_vector(n, brow, c.terms[0].second);
  n = m.add_vector(n, smile, c.terms[1].second);
  n = m.add_linear_combination(n, {id0, id1}, {c.terms[2].second, c.terms[3].second});
  auto weight = std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {{0.5, 0.2}}}, 0.5,
                                               Vec3(1, 0, 0));
  n = m.add_weighted_rotation(n, jaw, weight, Vec3(0.5, 0.7, -0.3), Vec3(1, 0.2, 0));
  n = m.add_vector(n, late, c.terms[4].second);
  m.add_rigid_transform(n, {rx, ry, rz}, {tx, ty, tz});
  return c;
}

// A PCA-like model: a rest surface plus one linear combination of 12 terms (the benchmark's shape).
Case linear_only() {
  Case c;
  c.rest = smooth(0.3);
  std::vector<std::size_t> ks;
  std::vector<FieldPtr> fields;
  for (int i = 0; i < 12; ++i) {
    ks.push_back(c.model.add_parameter({"pca_" + std::to_string(i), 0, -3, 3, ""}));
    fields.push_back(smooth(0.25 * i - 1.1));
    c.terms.emplace_back(ks.back(), fields.back());
  }
  c.model.add_linear_combination(c.model.add_constant(c.rest), ks, fields);
  return c;
}

// Terms of small support (falloff fields: exactly zero outside their discs), a weighted
// rotation that turns by up to 2.5 radians (beyond the polynomial sine's quarter turn, and by
// exactly 0 outside its weight's disc) and a rigid pose.
Case sparse() {
  Case c;
  Model& m = c.model;
  c.rest = analytic_field([](const Vec2& q) { return Vec3(q.x() - 0.5, q.y() - 0.5, 0.3 * q.x() * q.y()); });
  auto n = m.add_constant(c.rest);
  for (int i = 0; i < 7; ++i) {
    const std::size_t k = m.add_parameter({"bump_" + std::to_string(i), 0, -2, 2, ""});
    const Vec2 centre(0.1 + 0.13 * i, 0.85 - 0.11 * i);
    auto f = std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {centre}}, 0.04 + 0.03 * (i % 3),
                                            Vec3(0.2, -0.1 * i, 0.5));
    c.terms.emplace_back(k, f);
    n = m.add_vector(n, k, f);
  }
  const std::size_t jaw = m.add_parameter({"jaw", 0, -2.5, 2.5, ""});
  auto weight = std::make_shared<FalloffField>(FalloffRegion{FalloffRegion::Kind::kPoints, {{0.5, 0.3}}}, 0.35,
                                               Vec3(1, 0, 0));
  n = m.add_weighted_rotation(n, jaw, weight, Vec3(0.1, 0.2, -0.4), Vec3(0.3, 1, 0.1));
  std::vector<std::size_t> pose;
  for (const char* name : {"rx", "ry", "rz", "tx", "ty", "tz"}) pose.push_back(m.add_parameter({name, 0, -1, 1, ""}));
  m.add_rigid_transform(n, {pose[0], pose[1], pose[2]}, {pose[3], pose[4], pose[5]});
  return c;
}

std::vector<Vec2> random_uv(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Vec2> uv(n);
  for (Vec2& p : uv) p = Vec2(u(rng), u(rng));
  return uv;
}

std::vector<double> random_q(const Model& m, std::mt19937& rng) {
  std::vector<double> q;
  for (const Parameter& p : m.parameters()) q.push_back(std::uniform_real_distribution<double>(p.min, p.max)(rng));
  return q;
}

constexpr double kU = 0x1p-24;  // float's unit roundoff
// Double rounding in the non-linear nodes, for values of magnitude <= 100: far below this.
constexpr double kDoubleSlack = 1e-12;

// The header's bound: gamma_{n+3} (|V_0| + sum_i |q_{k_i}| |V_i|).
double position_bound(const Case& c, std::span<const double> q, const Vec2& uv) {
  const double m = static_cast<double>(c.terms.size() + 3);
  double sum = c.rest->eval(uv).norm();
  for (const auto& [k, field] : c.terms) sum += std::abs(q[k]) * field->eval(uv).norm();
  return m * kU / (1 - m * kU) * sum + kDoubleSlack;
}

std::vector<Case> cases() {
  std::vector<Case> v;
  v.push_back(every_kind());
  v.push_back(linear_only());
  v.push_back(sparse());
  return v;
}

TEST(SampledModel, EqualsModelEvalWithinTheFloatBound) {
  std::mt19937 rng(7);
  for (const Case& c : cases()) {
    const std::vector<Vec2> uv = random_uv(2000, 1);
    const SampledModel sm(c.model, uv);
    ASSERT_EQ(sm.n_points(), uv.size());
    ASSERT_EQ(sm.n_terms(), c.terms.size());
    std::vector<Vec3> out(uv.size());
    std::vector<Vec3f> outf(uv.size());
    for (int trial = 0; trial < 5; ++trial) {
      const std::vector<double> q = random_q(c.model, rng);
      sm.eval(q, out);
      sm.eval(q, outf);
      for (std::size_t i = 0; i < uv.size(); ++i) {
        const Vec3 ref = c.model.eval(q, uv[i]);
        const double bound = position_bound(c, q, uv[i]);
        ASSERT_LE((out[i] - ref).norm(), bound) << "point " << i;
        ASSERT_LE((outf[i].cast<double>() - ref).norm(), bound + kU * out[i].norm()) << "point " << i;
        // The float output is the double output rounded.
        ASSERT_EQ(outf[i], out[i].cast<float>()) << "point " << i;
      }
    }
  }
}

TEST(SampledModel, SinglePointsAreTheBatchsAndJacobiansMatchTheModel) {
  std::mt19937 rng(11);
  for (const Case& c : cases()) {
    const std::vector<Vec2> uv = random_uv(300, 2);
    const SampledModel sm(c.model, uv);
    const std::vector<double> q = random_q(c.model, rng);
    std::vector<Vec3> out(uv.size());
    sm.eval(q, out);
    for (std::size_t i = 0; i < uv.size(); ++i) {
      double max_term = 0;
      for (const auto& t : c.terms) max_term = std::max(max_term, t.second->eval(uv[i]).norm());
      const auto s = static_cast<SampledModel::Slot>(i);
      Jacobian J, Jref;
      EXPECT_EQ(sm.eval(q, s), out[i]);
      EXPECT_EQ(sm.eval(q, s, J), out[i]);
      (void)c.model.eval(q, uv[i], Jref);
      ASSERT_EQ(J.cols(), Jref.cols());
      // Linear columns: V rounded to float; rotation columns: the position's error (the
      // weights are in [0, 1], so max(1, |w|) = 1).
      const double tol = position_bound(c, q, uv[i]) + kU * max_term;
      for (Eigen::Index k = 0; k < J.cols(); ++k) EXPECT_LE((J.col(k) - Jref.col(k)).norm(), tol) << "column " << k;
    }
  }
}

TEST(SampledModel, RangesAreTheBatchsWithHolesAndAnyAlignment) {
  std::mt19937 rng(13);
  for (const Case& c : cases()) {
    const std::vector<Vec2> uv = random_uv(203, 3);
    SampledModel sm(c.model, uv);
    for (SampledModel::Slot s : {5u, 16u, 17u, 100u, 202u}) sm.erase(s);
    const std::vector<double> q = random_q(c.model, rng);
    std::vector<Vec3> all(sm.slot_count());
    sm.eval(q, all);
    for (const auto& [first, n] : std::vector<std::pair<std::size_t, std::size_t>>{{0, 203}, {3, 28}, {16, 16}, {31, 2}, {190, 13}, {7, 0}}) {
      const Vec3 unwritten(-7, -7, -7);
      std::vector<Vec3> out(n, unwritten);
      sm.eval_range(q, first, out);
      for (std::size_t i = 0; i < n; ++i) {
        const auto s = static_cast<SampledModel::Slot>(first + i);
        if (sm.is_live(s)) EXPECT_EQ(out[i], all[s]) << "slot " << s;
        else EXPECT_EQ(out[i], unwritten) << "slot " << s;
      }
    }
    std::vector<Vec3> past(5);
    EXPECT_THROW(sm.eval_range(q, 200, past), InvalidInput);
  }
}

TEST(SampledModel, SerialAndParallelAreBitIdentical) {
  std::mt19937 rng(3);
  for (const Case& c : cases()) {
    const std::vector<Vec2> uv = random_uv(5000, 4);
    SampledModel serial(c.model, uv, {.threads = 1});
    for (int threads : {2, 3}) {
      const SampledModel parallel(c.model, uv, {.threads = threads});
      const std::vector<double> q = random_q(c.model, rng);
      std::vector<Vec3> a(uv.size()), b(uv.size());
      serial.eval(q, a);
      parallel.eval(q, b);
      for (std::size_t i = 0; i < uv.size(); ++i) ASSERT_EQ(a[i], b[i]) << "point " << i << ", " << threads << " threads";
      // The same object switched between thread counts.
      serial.set_threads(threads);
      serial.eval(q, b);
      serial.set_threads(1);
      for (std::size_t i = 0; i < uv.size(); ++i) ASSERT_EQ(a[i], b[i]) << "point " << i;
    }
  }
}

TEST(SampledModel, LargeSetsGiveTheSamePoints) {
  // Over 32 MiB of samples (13 columns, 156 bytes per slot) the output bypasses the caches;
  // the points are the same as one by one. Some blocks are partly free.
  const Case c = linear_only();
  const std::vector<Vec2> uv = random_uv((std::size_t{1} << 18) + 5, 16);
  SampledModel sm(c.model, uv, {.threads = 2});
  for (SampledModel::Slot s = 7; s < uv.size(); s += 1001) sm.erase(s);
  ASSERT_GT(sm.slot_count() * sm.bytes_per_slot(), std::size_t{32} << 20);
  std::mt19937 rng(17);
  const std::vector<double> q = random_q(c.model, rng);
  std::vector<Vec3> out(uv.size());
  std::vector<Vec3f> outf(uv.size());
  for (int threads : {1, 2}) {
    sm.set_threads(threads);
    sm.eval(q, out);
    sm.eval(q, outf);
    for (SampledModel::Slot s = 0; s < uv.size(); ++s) {
      if (!sm.is_live(s)) continue;
      const Vec3 p = sm.eval(q, s);
      ASSERT_EQ(out[s], p) << "slot " << s;
      ASSERT_EQ(outf[s], p.cast<float>()) << "slot " << s;
    }
  }
}

TEST(SampledModel, IncrementalEqualsBuiltFromScratch) {
  // Slots mirror mesh vertices or a criterion's rule points: they start at 0..999, then are
  // born (new or reused slots) and freed in random order, born one at a time or in batches
  // clustered in a small (u,v) disc (where most falloff terms are exactly zero: a reused slot
  // must not keep the samples of its previous point).
  for (const Case& c : cases()) {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> unit(0, 1);
    std::vector<Vec2> uv_of = random_uv(1000, 6);
    SampledModel sm(c.model, uv_of);
    std::vector<std::uint8_t> live(1000, 1);
    std::vector<SampledModel::Slot> free_slots;
    std::size_t n_live = 1000;
    for (int step = 0; step < 4000; ++step) {
      if (n_live == 0 || unit(rng) < 0.5) {
        const std::size_t batch = unit(rng) < 0.5 ? 1 : std::uniform_int_distribution<std::size_t>(2, 40)(rng);
        const Vec2 centre(unit(rng), unit(rng));
        std::vector<SampledModel::Slot> slots;
        std::vector<Vec2> uv;
        for (std::size_t j = 0; j < batch; ++j) {
          SampledModel::Slot s = 0;
          if (!free_slots.empty() && unit(rng) < 0.8) {  // reuse
            const std::size_t i = std::uniform_int_distribution<std::size_t>(0, free_slots.size() - 1)(rng);
            s = free_slots[i];
            free_slots.erase(free_slots.begin() + static_cast<std::ptrdiff_t>(i));
          } else {  // grow, possibly past a hole
            s = static_cast<SampledModel::Slot>(live.size() + std::uniform_int_distribution<std::size_t>(0, 20)(rng));
            for (std::size_t h = live.size(); h < s; ++h) free_slots.push_back(static_cast<SampledModel::Slot>(h));
            live.resize(s + 1, 0);
            uv_of.resize(s + 1, Vec2::Zero());
          }
          uv_of[s] = batch == 1 ? Vec2(unit(rng), unit(rng))
                                : centre + 0.03 * Vec2(unit(rng) - 0.5, unit(rng) - 0.5);
          slots.push_back(s);
          uv.push_back(uv_of[s]);
          live[s] = 1;
          ++n_live;
        }
        if (batch == 1) sm.insert(slots[0], uv[0]);
        else sm.insert(slots, uv);
      } else {
        std::vector<SampledModel::Slot> lv;
        for (std::size_t s = 0; s < live.size(); ++s)
          if (live[s]) lv.push_back(static_cast<SampledModel::Slot>(s));
        const SampledModel::Slot s = lv[std::uniform_int_distribution<std::size_t>(0, lv.size() - 1)(rng)];
        sm.erase(s);
        live[s] = 0;
        --n_live;
        free_slots.push_back(s);
      }
    }
    std::vector<SampledModel::Slot> slots;
    std::vector<Vec2> uv;
    for (std::size_t s = 0; s < live.size(); ++s)
      if (live[s]) {
        slots.push_back(static_cast<SampledModel::Slot>(s));
        uv.push_back(uv_of[s]);
      }
    ASSERT_EQ(sm.n_points(), slots.size());
    ASSERT_EQ(sm.slot_count(), live.size());
    SampledModel scratch(c.model);
    scratch.insert(slots, uv);
    const std::vector<double> q = random_q(c.model, rng);
    const Vec3 sentinel(1e300, -1e300, 1e300);
    std::vector<Vec3> a(live.size(), sentinel), b(live.size(), sentinel);
    sm.eval(q, a);
    scratch.eval(q, b);
    for (std::size_t s = 0; s < live.size(); ++s) {
      ASSERT_EQ(sm.is_live(static_cast<SampledModel::Slot>(s)), live[s] == 1) << "slot " << s;
      ASSERT_EQ(a[s], b[s]) << "slot " << s;
      if (!live[s]) {
        ASSERT_EQ(a[s], sentinel) << "free slot " << s << " was written";
      }
    }
  }
}

TEST(SampledModel, ResolutionIndependent) {
  // The coarse grid's (u,v) are points of the fine grid, which holds them in other slots,
  // lanes and blocks, inserted in a shuffled order: the same (u,v) gives the same point.
  const Case c = every_kind();
  const auto grid = [](int n) {
    std::vector<Vec2> uv;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j) uv.emplace_back(j / static_cast<double>(n), i / static_cast<double>(n));
    return uv;
  };
  const std::vector<Vec2> coarse = grid(8), fine = grid(32);
  std::vector<SampledModel::Slot> order(fine.size());
  std::iota(order.begin(), order.end(), SampledModel::Slot{0});
  std::shuffle(order.begin(), order.end(), std::mt19937(9));
  std::vector<Vec2> fine_uv(fine.size());
  for (std::size_t i = 0; i < fine.size(); ++i) fine_uv[i] = fine[order[i]];  // slot order[i] holds fine[order[i]]
  const SampledModel a(c.model, coarse);
  SampledModel b(c.model, {.threads = 2});
  b.insert(order, fine_uv);
  std::mt19937 rng(10);
  const std::vector<double> q = random_q(c.model, rng);
  std::vector<Vec3> pa(coarse.size()), pb(fine.size());
  a.eval(q, pa);
  b.eval(q, pb);
  for (int i = 0; i <= 8; ++i)
    for (int j = 0; j <= 8; ++j) {
      const auto ic = static_cast<std::size_t>(i * 9 + j), jf = static_cast<std::size_t>(4 * i * 33 + 4 * j);
      ASSERT_EQ(coarse[ic], fine[jf]);
      ASSERT_EQ(pa[ic], pb[jf]) << "(u,v) = " << coarse[ic].transpose();
    }
}

bool same_bits(const Vec3& a, const Vec3& b) { return std::memcmp(a.data(), b.data(), sizeof(Vec3)) == 0; }

TEST(SampledModel, BlocksAndSinglePointsAgreeBitForBitAcrossTheRotationsRange) {
  // The steps run over a block's 16 points at once and over single points with the same
  // operations: the sparse case's rotation turns by -2.5 .. 2.5 radians (the polynomial sine
  // within a quarter turn, libm's beyond, and exactly 0 outside the weight's disc), and every
  // lane of every block, whole or cut by a range, gives the single point's bits.
  // Also without the pose: the lead and the rotation alone (a face with a jaw) run fused.
  for (bool pose : {true, false}) {
    Case c = sparse();
    if (!pose) c.model.set_output(c.model.n_nodes() - 2);
    const std::vector<Vec2> uv = random_uv(400, 31);
    const SampledModel sm(c.model, uv);
    std::mt19937 rng(32);
    std::size_t beyond = 0, zero = 0;
    for (double jaw : {-2.5, -0.7, 0.0, 0.3, 0.78, 1.2, 2.5}) {
      std::vector<double> q = random_q(c.model, rng);
      q[c.model.parameter("jaw")] = jaw;
      std::vector<Vec3> all(uv.size()), part(37);
      sm.eval(q, all);
      sm.eval_range(q, 5, part);
      const FieldPtr weight = c.model.nodes()[c.model.n_nodes() - 2].fields[0];
      for (std::size_t i = 0; i < uv.size(); ++i) {
        const double angle = jaw * weight->eval(uv[i]).x();
        beyond += std::abs(angle) > std::numbers::pi / 4;
        zero += angle == 0;
        ASSERT_TRUE(same_bits(all[i], sm.eval(q, static_cast<SampledModel::Slot>(i)))) << "point " << i << ", jaw " << jaw;
        if (i >= 5 && i < 42) {
          ASSERT_TRUE(same_bits(all[i], part[i - 5])) << "point " << i;
        }
      }
    }
    EXPECT_GT(beyond, 100u);
    EXPECT_GT(zero, 100u);
  }
}

TEST(SampledModel, SamplesOnlyTheOutputsChain) {
  Case c = every_kind();
  // A branch off the rest surface that fails everywhere, and the output set before it.
  const std::size_t k = c.model.add_parameter({"other", 0, -1, 1, ""});
  const auto bad = analytic_field([](const Vec2&) { return Vec3(NAN, 0, 0); });
  c.model.add_vector(0, k, bad);
  c.model.set_output(c.model.n_nodes() - 2);  // the rigid transform
  const std::vector<Vec2> uv = random_uv(100, 12);
  const SampledModel sm(c.model, uv);
  EXPECT_EQ(sm.n_terms(), 5u);
  std::mt19937 rng(13);
  const std::vector<double> q = random_q(c.model, rng);
  std::vector<Vec3> out(uv.size());
  sm.eval(q, out);
  // Model::eval evaluates every node up to the output, the failing branch included: the
  // reference is the model without it.
  const Model reference = every_kind().model;
  const std::vector<double> q0(q.begin(), q.end() - 1);
  for (std::size_t i = 0; i < uv.size(); ++i) {
    EXPECT_LE((out[i] - reference.eval(q0, uv[i])).norm(), position_bound(c, q, uv[i]));
  }
}

TEST(SampledModel, MemoryPerSlotIsAsDocumented) {
  // n = 5 terms and one weighted rotation: 12 (5 + 1) bytes of samples, 8 of weight, 1 flag.
  EXPECT_EQ(SampledModel(every_kind().model).bytes_per_slot(), 12u * 6 + 8 + 4 + 1);
  EXPECT_EQ(SampledModel(linear_only().model).bytes_per_slot(), 12u * 13 + 4 + 1);
}

TEST(SampledModel, ErrorsLeaveItUnchanged) {
  Case c = every_kind();
  const std::size_t k = c.model.add_parameter({"edge", 0, -1, 1, ""});
  // Undefined for u > 0.9; huge (beyond float) for v > 0.95.
  const auto partial = analytic_field([](const Vec2& p) {
    return Vec3(p.x() > 0.9 ? NAN : 0.0, p.y() > 0.95 ? 1e39 : 0.0, 0);
  });
  c.model.add_vector(c.model.n_nodes() - 1, k, partial);
  SampledModel sm(c.model, std::vector<Vec2>{{0.1, 0.1}, {0.2, 0.2}, {0.3, 0.3}});
  std::mt19937 rng(14);
  const std::vector<double> q = random_q(c.model, rng);
  std::vector<Vec3> before(3), after(3);
  sm.eval(q, before);
  const auto unchanged = [&] {
    EXPECT_EQ(sm.n_points(), 3u);
    EXPECT_EQ(sm.slot_count(), 3u);
    sm.eval(q, after);
    EXPECT_EQ(before, after);
  };
  using Slots = std::vector<SampledModel::Slot>;
  using Points = std::vector<Vec2>;
  EXPECT_THROW(sm.insert(1, Vec2(0.5, 0.5)), InvalidInput);  // live
  EXPECT_THROW(sm.insert(SampledModel::kNoSlot, Vec2(0.5, 0.5)), InvalidInput);
  EXPECT_THROW(sm.insert(40, Vec2(NAN, 0.5)), InvalidInput);
  EXPECT_THROW(sm.insert(40, Vec2(0.95, 0.5)), InvalidInput);  // the field is undefined there
  EXPECT_THROW(sm.insert(40, Vec2(0.5, 0.99)), InvalidInput);  // beyond float
  EXPECT_THROW(sm.insert(Slots{7, 8, 7}, Points{{0.5, 0.5}, {0.5, 0.6}, {0.5, 0.7}}), InvalidInput);  // twice
  EXPECT_THROW(sm.insert(Slots{7, 2}, Points{{0.5, 0.5}, {0.5, 0.6}}), InvalidInput);                 // 2 is live
  EXPECT_THROW(sm.insert(Slots{7, 8}, Points{{0.5, 0.5}}), InvalidInput);                             // sizes
  // A failure in the middle of a parallel batch: nothing of the batch stays.
  Slots many(500);
  std::iota(many.begin(), many.end(), SampledModel::Slot{3});
  Points many_uv = random_uv(500, 15);
  for (Vec2& p : many_uv) p *= 0.85;
  many_uv[321] = Vec2(0.97, 0.5);
  EXPECT_THROW(sm.insert(many, many_uv), InvalidInput);
  EXPECT_THROW(sm.erase(5), InvalidInput);  // not live
  unchanged();
  std::vector<Vec3> short_out(2);
  EXPECT_THROW(sm.eval(q, short_out), InvalidInput);
  std::vector<double> bad_q = q;
  bad_q[4] = 2;  // jaw in [0, 0.5]
  EXPECT_THROW(sm.eval(bad_q, after), InvalidInput);
  EXPECT_THROW((void)sm.eval(std::vector<double>{}, 0), InvalidInput);
  EXPECT_THROW((void)sm.eval(q, 9), InvalidInput);  // not live
  EXPECT_THROW(sm.set_threads(-1), InvalidInput);
  EXPECT_THROW((void)SampledModel(Model{}), InvalidInput);
  // An erased slot is reusable and the rest is untouched.
  sm.erase(1);
  sm.insert(1, Vec2(0.2, 0.2));
  unchanged();
}

}  // namespace
}  // namespace adm
