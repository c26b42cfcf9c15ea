#include "adm/field/pca.h"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <bit>
#include <cmath>
#include <random>

#include "adm/core/error.h"

namespace adm {
namespace {

constexpr std::size_t kN = 8;                      // samples
const std::array<double, 3> kA = {3.0, 2.0, 0.5};  // coefficient scales of the 3 true components

// Sylvester's Hadamard matrix: H(i, j) = (-1)^popcount(i & j). Columns 1..7 have zero mean
// and are orthogonal, with squared norm N.
double hadamard(std::size_t i, std::size_t j) { return std::popcount(i & j) % 2 ? -1.0 : 1.0; }

// Samples x_i = m + sum_k kA[k] H(i, k + 1) e_k with orthonormal e_k (D x 3). Then the centred
// data is sum_k (kA[k] H_{k+1}) e_k^T: singular values kA[k] sqrt(N), directions e_k,
// variances kA[k]^2 N / (N - 1), and rank 3 < N - 1 (zero trailing variance).
struct Known {
  Eigen::VectorXd mean;
  Eigen::MatrixXd e;
  std::vector<Eigen::VectorXd> x;
};

Known known(Eigen::Index d, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::MatrixXd r(d, 3);
  for (Eigen::Index i = 0; i < r.size(); ++i) r.data()[i] = g(rng);
  Known k;
  k.e = Eigen::HouseholderQR<Eigen::MatrixXd>(r).householderQ() * Eigen::MatrixXd::Identity(d, 3);
  k.mean.resize(d);
  for (Eigen::Index i = 0; i < d; ++i) k.mean[i] = g(rng);
  for (std::size_t i = 0; i < kN; ++i) {
    Eigen::VectorXd x = k.mean;
    for (std::size_t c = 0; c < 3; ++c) x += kA[c] * hadamard(i, c + 1) * k.e.col(static_cast<Eigen::Index>(c));
    k.x.push_back(x);
  }
  return k;
}

Eigen::VectorXd flat(const std::vector<Vec3>& p) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(3 * p.size()));
  for (std::size_t j = 0; j < p.size(); ++j) v.segment<3>(static_cast<Eigen::Index>(3 * j)) = p[j];
  return v;
}

std::vector<Vec3> points(const Eigen::VectorXd& v) {
  std::vector<Vec3> p(static_cast<std::size_t>(v.size() / 3));
  for (std::size_t j = 0; j < p.size(); ++j) p[j] = v.segment<3>(static_cast<Eigen::Index>(3 * j));
  return p;
}

void expect_known_spectrum(const PcaSpectrum& s) {
  const double n = kN, sum_a2 = kA[0] * kA[0] + kA[1] * kA[1] + kA[2] * kA[2];
  ASSERT_EQ(s.singular_values.size(), static_cast<Eigen::Index>(kN));
  EXPECT_NEAR(s.total_variance, sum_a2 * n / (n - 1), 1e-12);
  double cumulative = 0;
  for (Eigen::Index j = 0; j < 3; ++j) {
    const double a = kA[static_cast<std::size_t>(j)];
    EXPECT_NEAR(s.singular_values[j], a * std::sqrt(n), 1e-12);
    EXPECT_NEAR(s.variance[j], a * a * n / (n - 1), 1e-12);
    EXPECT_NEAR(s.variance_ratio[j], a * a / sum_a2, 1e-14);
    cumulative += a * a / sum_a2;
    EXPECT_NEAR(s.cumulative_ratio[j], cumulative, 1e-14);
  }
  for (Eigen::Index j = 3; j < s.singular_values.size(); ++j) {  // rank 3: nothing left
    EXPECT_LT(s.singular_values[j], 1e-12);
    EXPECT_LT(s.variance_ratio[j], 1e-24);
    EXPECT_NEAR(s.cumulative_ratio[j], 1, 1e-14);
  }
}

TEST(Pca, PointPcaRecoversKnownComponentsAndVariance) {
  const Known k = known(3 * 20, 1);
  std::vector<std::vector<Vec3>> samples;
  for (const Eigen::VectorXd& x : k.x) samples.push_back(points(x));
  const PointPca pca = point_pca(samples, 5);
  EXPECT_LT((flat(pca.mean) - k.mean).norm(), 1e-13);
  expect_known_spectrum(pca.spectrum);
  ASSERT_EQ(pca.components.size(), 5u);
  const double n = kN;
  for (std::size_t c = 0; c < 3; ++c) {
    // C_k = sigma_k e_k up to sign, sigma_k = kA[k] sqrt(N / (N - 1)).
    const Eigen::VectorXd got = flat(pca.components[c]);
    const Eigen::VectorXd want = kA[c] * std::sqrt(n / (n - 1)) * k.e.col(static_cast<Eigen::Index>(c));
    EXPECT_LT(std::min((got - want).norm(), (got + want).norm()), 1e-12) << "component " << c;
    // The sign convention: the entry of largest magnitude is positive.
    Eigen::Index i = 0;
    got.cwiseAbs().maxCoeff(&i);
    EXPECT_GT(got[i], 0);
  }
  for (std::size_t c = 3; c < 5; ++c) EXPECT_LT(flat(pca.components[c]).norm(), 1e-12) << "component " << c;
}

TEST(Pca, CoefficientsAreInStandardDeviations) {
  // Project each sample on the components: q_ik = <x_i - m, C_k> / |C_k|^2 has unit sample
  // variance, and m + sum_k q_ik C_k gives x_i back (the data has rank 3).
  const Known k = known(3 * 7, 2);
  std::vector<std::vector<Vec3>> samples;
  for (const Eigen::VectorXd& x : k.x) samples.push_back(points(x));
  const PointPca pca = point_pca(samples, 3);
  const Eigen::VectorXd m = flat(pca.mean);
  for (std::size_t c = 0; c < 3; ++c) {
    const Eigen::VectorXd C = flat(pca.components[c]);
    double mean = 0, sq = 0;
    for (const Eigen::VectorXd& x : k.x) {
      const double q = (x - m).dot(C) / C.squaredNorm();
      mean += q;
      sq += q * q;
    }
    EXPECT_NEAR(mean / kN, 0, 1e-12);
    EXPECT_NEAR(sq / (kN - 1), 1, 1e-12) << "component " << c;
  }
  for (const Eigen::VectorXd& x : k.x) {
    Eigen::VectorXd r = m;
    for (std::size_t c = 0; c < 3; ++c) {
      const Eigen::VectorXd C = flat(pca.components[c]);
      r += (x - m).dot(C) / C.squaredNorm() * C;
    }
    EXPECT_LT((r - x).norm(), 1e-12);
  }
}

TEST(Pca, GridPcaGivesGridsAndAPcaModel) {
  // 5 x 6 grids with the corner sample masked: D = 3 * 29.
  const int h = 5, w = 6;
  std::vector<std::uint8_t> mask(h * w, 1);
  mask[0] = 0;
  const Known k = known(3 * (h * w - 1), 3);
  std::vector<std::shared_ptr<const GridField>> grids;
  for (const Eigen::VectorXd& x : k.x) {
    std::vector<Vec3> s(h * w, Vec3::Zero());
    for (std::size_t j = 1; j < s.size(); ++j) s[j] = x.segment<3>(static_cast<Eigen::Index>(3 * (j - 1)));
    grids.push_back(std::make_shared<const GridField>(h, w, s, Interpolation::kBilinear, mask));
  }
  const GridPca pca = grid_pca(grids, 3);
  expect_known_spectrum(pca.spectrum);
  ASSERT_EQ(pca.components.size(), 3u);
  EXPECT_EQ(pca.mean->mask(), mask);
  EXPECT_EQ(pca.mean->interpolation(), Interpolation::kBilinear);
  // The model mean + sum_k q_k C_k with each sample's coefficients reproduces that sample
  // at the grid's (u,v) (a grid reproduces its samples exactly there).
  Model model;
  add_pca(model, pca);
  ASSERT_EQ(model.parameters().size(), 3u);
  EXPECT_EQ(model.parameters()[2].name, "pca_2");
  EXPECT_EQ(model.parameters()[0].min, -3);
  EXPECT_EQ(model.parameters()[0].max, 3);
  for (std::size_t i = 0; i < kN; ++i) {
    std::vector<double> q(3);
    for (std::size_t c = 0; c < 3; ++c) {
      double dot = 0, norm2 = 0;
      for (int r = 0; r < h; ++r)
        for (int col = 0; col < w; ++col) {
          const Vec3 C = pca.components[c]->sample(r, col);
          dot += (grids[i]->sample(r, col) - pca.mean->sample(r, col)).dot(C);
          norm2 += C.squaredNorm();
        }
      q[c] = dot / norm2;
    }
    for (int r = 1; r < h; ++r)
      for (int col = 1; col < w; ++col) {
        const Vec2 uv(col / (w - 1.0), r / (h - 1.0));
        EXPECT_LT((model.eval(q, uv) - grids[i]->sample(r, col)).norm(), 1e-12) << "sample " << i;
      }
  }
}

TEST(Pca, IdenticalSamplesHaveNoVariance) {
  const std::vector<std::vector<Vec3>> samples(4, std::vector<Vec3>{Vec3(1, 2, 3), Vec3(4, 5, 6)});
  const PointPca pca = point_pca(samples, 2);
  EXPECT_EQ(pca.spectrum.total_variance, 0);
  EXPECT_TRUE(pca.spectrum.variance_ratio.isZero(0));
  EXPECT_EQ(pca.spectrum.variance_ratio.size(), 4);
  EXPECT_EQ(pca.components[0][1], Vec3::Zero());
  EXPECT_EQ(pca.mean[1], Vec3(4, 5, 6));
}

TEST(Pca, Errors) {
  const std::vector<Vec3> a{Vec3(0, 0, 0), Vec3(1, 0, 0)}, b{Vec3(0, 1, 0), Vec3(1, 1, 1)};
  using S = std::vector<std::vector<Vec3>>;
  EXPECT_THROW((void)point_pca(S{a}, 1), InvalidInput);                                  // one sample
  EXPECT_THROW((void)point_pca(S{a, b}, 0), InvalidInput);                               // k = 0
  EXPECT_THROW((void)point_pca(S{a, b, a}, 3), InvalidInput);                            // k > N - 1
  EXPECT_THROW((void)point_pca(S{{Vec3(0, 0, 0)}, {Vec3(1, 0, 0)}, {Vec3(0, 1, 0)}, {Vec3(0, 0, 1)}, {Vec3(1, 1, 1)}}, 4),
               InvalidInput);                                                           // k > D = 3
  EXPECT_THROW((void)point_pca(S{a, {Vec3(0, 0, 0)}}, 1), InvalidInput);                 // sizes differ
  EXPECT_THROW((void)point_pca(S{a, {Vec3(0, 0, 0), Vec3(NAN, 0, 0)}}, 1), InvalidInput);  // not finite
  EXPECT_THROW((void)point_pca(S{{}, {}}, 1), InvalidInput);                             // no points
  try {
    (void)point_pca(S{a, b, {Vec3(0, 0, 0), Vec3(0, INFINITY, 0)}}, 1);
    ADD_FAILURE() << "no exception";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("sample 2, point 1"), std::string::npos) << e.what();
  }

  const auto grid = [](int h, int w, std::vector<std::uint8_t> mask = {}) {
    return std::make_shared<const GridField>(h, w, std::vector<Vec3>(static_cast<std::size_t>(h * w), Vec3::Ones()),
                                             Interpolation::kBicubic, std::move(mask));
  };
  using G = std::vector<std::shared_ptr<const GridField>>;
  EXPECT_THROW((void)grid_pca(G{grid(3, 3)}, 1), InvalidInput);
  EXPECT_THROW((void)grid_pca(G{grid(3, 3), nullptr}, 1), InvalidInput);
  EXPECT_THROW((void)grid_pca(G{grid(3, 3), grid(3, 4)}, 1), InvalidInput);
  EXPECT_THROW((void)grid_pca(G{grid(2, 2), grid(2, 2, {1, 1, 0, 1})}, 1), InvalidInput);  // masks differ
  EXPECT_THROW((void)grid_pca(G{grid(3, 3), grid(3, 3)}, 2), InvalidInput);                 // k > N - 1
  EXPECT_NO_THROW((void)grid_pca(G{grid(2, 2, {1, 1, 0, 1}), grid(2, 2, {1, 1, 0, 1})}, 1));

  Model m;
  const FieldPtr c = constant_field(Vec3::Ones());
  m.add_parameter({"pca_1", 0, -1, 1, ""});
  const std::vector<FieldPtr> two{c, c};
  EXPECT_THROW(add_pca(m, c, two), InvalidInput);  // pca_1 exists
  EXPECT_EQ(m.parameters().size(), 1u);            // unchanged
  EXPECT_EQ(m.n_nodes(), 0u);
  EXPECT_THROW(add_pca(m, c, std::vector<FieldPtr>{}), InvalidInput);
  EXPECT_THROW(add_pca(m, nullptr, two), InvalidInput);
  EXPECT_THROW(add_pca(m, c, std::vector<FieldPtr>{c, nullptr}, {.prefix = "id_"}), InvalidInput);
  EXPECT_THROW(add_pca(m, c, two, {.prefix = "id_", .range = 0}), InvalidInput);
  EXPECT_EQ(add_pca(m, c, two, {.prefix = "id_", .range = 2}), 1u);
  EXPECT_EQ(m.parameter("id_1"), 2u);
  EXPECT_EQ(m.parameters()[2].max, 2);
}

}  // namespace
}  // namespace adm
