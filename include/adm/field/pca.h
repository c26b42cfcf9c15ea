// Principal component analysis of registered shapes [GVV §3.3 Example 2]: a PCA face is the
// mean plus a linear combination of components, p = mean(u,v) + sum_k q_k C_k(u,v).
//
// Input: N registered samples — N grid fields of equal size over the same (u,v) grid, or N
// arrays of P points each (point i of every sample is the same model point). A sample is a
// vector x_i of D numbers (x, y, z of every point / valid grid sample); with the mean m and
// the centred N x D data matrix X (row i: x_i - m), the SVD X = U S W^T (Eigen's JacobiSVD)
// gives:
//   singular_values  s_1 >= s_2 >= ... (min(N, D) of them; at most N - 1 are non-zero),
//   variance         s_j^2 / (N - 1): the sample variance of the data along direction w_j,
//   variance_ratio   variance / total, with total = |X|_F^2 / (N - 1) (all 0 if total is 0),
//   cumulative_ratio the running sum of variance_ratio,
//   component k      C_k = sigma_k w_k, sigma_k = s_k / sqrt(N - 1), so that q_k is in units of
//                    standard deviations: sample i is m + sum_k q_ik C_k with q_ik = sqrt(N-1) U_ik,
//                    and q_k has unit sample variance over the inputs. The sign of w_k is
//                    chosen so that its entry of largest magnitude (the first such) is positive.
// A component of zero variance (rank-deficient data) is zero.
// Cost: O(D N^2) time, O(D N) memory.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "adm/field/grid_field.h"
#include "adm/field/model.h"

namespace adm {

struct PcaSpectrum {
  Eigen::VectorXd singular_values;   ///< decreasing, min(N, D) of them
  Eigen::VectorXd variance;          ///< s_j^2 / (N - 1), same length
  Eigen::VectorXd variance_ratio;    ///< variance / total_variance (0 if the total is 0)
  Eigen::VectorXd cumulative_ratio;  ///< running sum of variance_ratio
  double total_variance = 0;         ///< |X|_F^2 / (N - 1)
};

/// PCA of per-point arrays: mean and components are P points each.
struct PointPca {
  std::vector<Vec3> mean;
  std::vector<std::vector<Vec3>> components;  ///< k of them, C_k = sigma_k w_k
  PcaSpectrum spectrum;
};

/// PCA of grid fields: mean and components are grids of the samples' size, mask and (the
/// first sample's) interpolation; masked samples take no part and are 0 in the outputs.
struct GridPca {
  std::shared_ptr<const GridField> mean;
  std::vector<std::shared_ptr<const GridField>> components;  ///< k of them
  PcaSpectrum spectrum;
};

/// The mean and the first k components of N >= 2 samples of P >= 1 points each.
/// \throws InvalidInput for fewer than 2 samples, k == 0, k > N - 1 or k > D = 3P, samples of
///   different sizes or a non-finite coordinate (each named).
[[nodiscard]] PointPca point_pca(std::span<const std::vector<Vec3>> samples, std::size_t k);

/// The mean and the first k components of N >= 2 grid fields.
/// \throws InvalidInput as point_pca(), for a null grid, or grids of different sizes or masks.
[[nodiscard]] GridPca grid_pca(std::span<const std::shared_ptr<const GridField>> samples, std::size_t k);

struct PcaModelOptions {
  /// Parameter k is named prefix + k ("pca_0", "pca_1", ...).
  std::string prefix = "pca_";
  /// Each parameter's range is [-range, range] standard deviations; its default is 0.
  double range = 3;
};

/// Adds to model the parameters prefix0 .. prefix{k-1}, a Constant node of mean and a
/// LinearCombination node p = mean + sum_k q_k components[k]. \returns the latter node.
/// \throws InvalidInput for no components, a null field, a non-positive or non-finite range
///   or a parameter name already in the model; then the model is unchanged.
Model::NodeId add_pca(Model& model, FieldPtr mean, std::span<const FieldPtr> components,
                      const PcaModelOptions& options = {});
/// add_pca() with a grid PCA's mean and components.
Model::NodeId add_pca(Model& model, const GridPca& pca, const PcaModelOptions& options = {});

}  // namespace adm
