#include "adm/field/pca.h"

#include <Eigen/SVD>
#include <cmath>

#include "adm/core/check.h"

namespace adm {

namespace {

struct Decomposition {
  Eigen::VectorXd mean;        // D
  Eigen::MatrixXd components;  // D x k, column k = sigma_k w_k
  PcaSpectrum spectrum;
};

// PCA of the columns of data (D x N, one sample per column; centred in place).
Decomposition decompose(Eigen::MatrixXd& data, std::size_t k) {
  const Eigen::Index n = data.cols();
  ADM_CHECK(k >= 1 && k <= static_cast<std::size_t>(n - 1), "pca: ", k, " components asked of ", n,
            " samples (1 to N - 1 = ", n - 1, ")");
  ADM_CHECK(k <= static_cast<std::size_t>(data.rows()), "pca: ", k, " components asked of data of dimension ",
            data.rows());
  Decomposition d;
  d.mean = data.rowwise().mean();
  data.colwise() -= d.mean;
  // The SVD of the transposed centred data X^T = W S U^T: its left singular vectors are the
  // principal directions.
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(data, Eigen::ComputeThinU);
  const double dof = static_cast<double>(n - 1);
  PcaSpectrum& s = d.spectrum;
  s.singular_values = svd.singularValues();
  s.variance = s.singular_values.array().square() / dof;
  s.total_variance = data.squaredNorm() / dof;
  s.variance_ratio = s.total_variance > 0 ? Eigen::VectorXd(s.variance / s.total_variance)
                                          : Eigen::VectorXd::Zero(s.variance.size());
  s.cumulative_ratio.resize(s.variance_ratio.size());
  double sum = 0;
  for (Eigen::Index j = 0; j < s.variance_ratio.size(); ++j) s.cumulative_ratio[j] = sum += s.variance_ratio[j];
  const auto kk = static_cast<Eigen::Index>(k);
  d.components = svd.matrixU().leftCols(kk);
  for (Eigen::Index j = 0; j < kk; ++j) {
    Eigen::Index largest = 0;
    d.components.col(j).cwiseAbs().maxCoeff(&largest);
    const double sign = d.components(largest, j) < 0 ? -1 : 1;
    d.components.col(j) *= sign * std::sqrt(s.variance[j]);
  }
  return d;
}

Vec3 point_of(const Eigen::VectorXd& x, std::size_t i) {
  const auto r = static_cast<Eigen::Index>(3 * i);
  return {x[r], x[r + 1], x[r + 2]};
}

}  // namespace

PointPca point_pca(std::span<const std::vector<Vec3>> samples, std::size_t k) {
  ADM_CHECK(samples.size() >= 2, "pca: ", samples.size(), " samples; at least 2 are needed");
  const std::size_t p = samples[0].size();
  ADM_CHECK(p >= 1, "pca: sample 0 has no points");
  Eigen::MatrixXd data(static_cast<Eigen::Index>(3 * p), static_cast<Eigen::Index>(samples.size()));
  for (std::size_t i = 0; i < samples.size(); ++i) {
    ADM_CHECK(samples[i].size() == p, "pca: sample ", i, " has ", samples[i].size(), " points, sample 0 has ", p);
    for (std::size_t j = 0; j < p; ++j) {
      ADM_CHECK(samples[i][j].allFinite(), "pca: sample ", i, ", point ", j, " is not finite");
      data.block<3, 1>(static_cast<Eigen::Index>(3 * j), static_cast<Eigen::Index>(i)) = samples[i][j];
    }
  }
  const Decomposition d = decompose(data, k);
  PointPca out;
  out.mean.resize(p);
  for (std::size_t j = 0; j < p; ++j) out.mean[j] = point_of(d.mean, j);
  out.components.resize(k);
  for (std::size_t c = 0; c < k; ++c) {
    const Eigen::VectorXd col = d.components.col(static_cast<Eigen::Index>(c));
    out.components[c].resize(p);
    for (std::size_t j = 0; j < p; ++j) out.components[c][j] = point_of(col, j);
  }
  out.spectrum = d.spectrum;
  return out;
}

GridPca grid_pca(std::span<const std::shared_ptr<const GridField>> samples, std::size_t k) {
  ADM_CHECK(samples.size() >= 2, "pca: ", samples.size(), " grids; at least 2 are needed");
  for (std::size_t i = 0; i < samples.size(); ++i) ADM_CHECK(samples[i] != nullptr, "pca: grid ", i, " is null");
  const GridField& g0 = *samples[0];
  const int h = g0.height(), w = g0.width();
  // The valid samples, the same in every grid: they are the data's points.
  std::vector<std::size_t> valid;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (g0.sample_valid(r, c)) valid.push_back(static_cast<std::size_t>(r) * static_cast<std::size_t>(w) + static_cast<std::size_t>(c));
  ADM_CHECK(!valid.empty(), "pca: grid 0 has no valid sample");
  Eigen::MatrixXd data(static_cast<Eigen::Index>(3 * valid.size()), static_cast<Eigen::Index>(samples.size()));
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const GridField& g = *samples[i];
    ADM_CHECK(g.height() == h && g.width() == w, "pca: grid ", i, " is ", g.height(), " x ", g.width(), ", grid 0 is ",
              h, " x ", w);
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        ADM_CHECK(g.sample_valid(r, c) == g0.sample_valid(r, c), "pca: the mask of grid ", i,
                  " differs from grid 0's at (row ", r, ", column ", c, ")");
    for (std::size_t j = 0; j < valid.size(); ++j)
      data.block<3, 1>(static_cast<Eigen::Index>(3 * j), static_cast<Eigen::Index>(i)) = g.samples()[valid[j]];
  }
  const Decomposition d = decompose(data, k);
  const auto to_grid = [&](const Eigen::VectorXd& x) {
    std::vector<Vec3> s(static_cast<std::size_t>(h) * static_cast<std::size_t>(w), Vec3::Zero());
    for (std::size_t j = 0; j < valid.size(); ++j) s[valid[j]] = point_of(x, j);
    return std::make_shared<const GridField>(h, w, std::move(s), g0.interpolation(), g0.mask());
  };
  GridPca out;
  out.mean = to_grid(d.mean);
  for (std::size_t c = 0; c < k; ++c) out.components.push_back(to_grid(d.components.col(static_cast<Eigen::Index>(c))));
  out.spectrum = d.spectrum;
  return out;
}

Model::NodeId add_pca(Model& model, FieldPtr mean, std::span<const FieldPtr> components, const PcaModelOptions& options) {
  ADM_CHECK(!components.empty(), "add_pca: no components");
  ADM_CHECK(mean != nullptr, "add_pca: the mean is null");
  for (std::size_t c = 0; c < components.size(); ++c)
    ADM_CHECK(components[c] != nullptr, "add_pca: component ", c, " is null");
  ADM_CHECK(std::isfinite(options.range) && options.range > 0, "add_pca: the range ", options.range,
            " is not a positive number");
  std::vector<std::string> names;
  for (std::size_t c = 0; c < components.size(); ++c) {
    names.push_back(detail::concat(options.prefix, c));
    for (const Parameter& p : model.parameters())
      ADM_CHECK(p.name != names.back(), "add_pca: the model already has a parameter '", p.name, "'");
  }
  std::vector<std::size_t> ks;
  for (std::size_t c = 0; c < components.size(); ++c)
    ks.push_back(model.add_parameter({names[c], 0, -options.range, options.range,
                                      detail::concat("principal component ", c, " (standard deviations)")}));
  const Model::NodeId base = model.add_constant(std::move(mean));
  return model.add_linear_combination(base, std::move(ks), std::vector<FieldPtr>(components.begin(), components.end()));
}

Model::NodeId add_pca(Model& model, const GridPca& pca, const PcaModelOptions& options) {
  const std::vector<FieldPtr> components(pca.components.begin(), pca.components.end());
  return add_pca(model, pca.mean, components, options);
}

}  // namespace adm
