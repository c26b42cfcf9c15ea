// Deformation fields and models [GVV §3.1–3.2]: p = F(q; u, v), a cascade (a DAG) of
// operations fed by vector fields, with named parameters q.
//
// Node kinds (each gives its value and its derivative with respect to every parameter):
//   Constant(V)                    p = V(u,v)
//   AddVector(in, k, V)            p = in + q_k V(u,v)                               [GVV eq. 4]
//   LinearCombination(in, ks, Vs)  p = in + sum_i q_{k_i} V_i(u,v)                   (a PCA face)
//   RigidTransform(in, r, t)       p = R(q_rx, q_ry, q_rz) in + (q_tx, q_ty, q_tz)   (head pose;
//                                  R = Rz Ry Rx, angles in radians)
//   WeightedRotation(in, k, w, c, a)  p = c + Rot(a, q_k w(u,v)) (in - c)           (a jaw:
//                                  rotation about the axis through c along unit a, by an angle
//                                  that the weight field's first component scales)
// Nodes are added in order and may only take earlier nodes as input, so a Model is a DAG by
// construction; its output is the last node unless set otherwise.
//
// A model may also carry what its file says about it (model_io.h): names for its nodes and
// fields, and its base polyhedron's file. They change nothing in evaluation.
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "adm/field/vector_field.h"

namespace adm {

struct Parameter {
  std::string name;
  double default_value = 0;
  double min = -1;
  double max = 1;
  std::string description;
};

/// 3 x P: column k is dp/dq_k.
using Jacobian = Eigen::Matrix<double, 3, Eigen::Dynamic>;

class Model {
 public:
  using NodeId = std::size_t;

  /// \throws InvalidInput for an empty or duplicate name, min > max, a default outside
  /// [min, max] or non-finite numbers. \returns the parameter's index.
  std::size_t add_parameter(const Parameter& p);
  [[nodiscard]] const std::vector<Parameter>& parameters() const noexcept { return params_; }
  /// The index of a parameter. \throws InvalidInput naming an unknown one.
  [[nodiscard]] std::size_t parameter(const std::string& name) const;
  /// The default parameter vector.
  [[nodiscard]] std::vector<double> defaults() const;

  NodeId add_constant(FieldPtr field);
  NodeId add_vector(NodeId input, std::size_t k, FieldPtr field);
  NodeId add_linear_combination(NodeId input, std::vector<std::size_t> ks, std::vector<FieldPtr> fields);
  /// rotation: the indices of (rx, ry, rz); translation: of (tx, ty, tz).
  NodeId add_rigid_transform(NodeId input, std::array<std::size_t, 3> rotation, std::array<std::size_t, 3> translation);
  NodeId add_weighted_rotation(NodeId input, std::size_t k, FieldPtr weight, const Vec3& centre, const Vec3& axis);
  void set_output(NodeId node);
  [[nodiscard]] std::size_t n_nodes() const noexcept { return nodes_.size(); }

  /// Names a node ("" removes its name), as the model file names it; save_model writes it.
  /// \throws InvalidInput for a node that does not exist, or a name another node has.
  void set_node_name(NodeId node, std::string name);
  /// The node's name, "" when it has none. \throws InvalidInput for a node that does not exist.
  [[nodiscard]] const std::string& node_name(NodeId node) const;
  /// Names a field ("" removes its name); the model keeps the field alive with its name, and
  /// save_model writes it if a node reaches the field. Fields are shared, so the name belongs
  /// to this model, not to the field. \throws InvalidInput for a null field, or a name
  /// another field has.
  void set_field_name(const FieldPtr& field, std::string name);
  /// The field's name in this model, "" when it has none.
  [[nodiscard]] const std::string& field_name(const VectorField& field) const;

  /// The base polyhedron the model is meant to be adapted over [GVV §5.1]: the file of a
  /// triangle mesh with (u,v) ("v:uv"); empty when the model names none. A relative path is
  /// relative to the current directory (load_model resolves the file's own relative path
  /// against the model file's directory). Not read or checked here.
  void set_base(std::filesystem::path file) { base_ = std::move(file); }
  [[nodiscard]] const std::filesystem::path& base() const noexcept { return base_; }

  /// p = F(q; uv). \throws InvalidInput if q has the wrong size, a value is non-finite or
  /// outside its parameter's range (named), or a field is undefined at uv.
  [[nodiscard]] Vec3 eval(std::span<const double> q, const Vec2& uv) const;
  /// p and dp/dq (3 x P).
  [[nodiscard]] Vec3 eval(std::span<const double> q, const Vec2& uv, Jacobian& jacobian) const;
  /// eval() at every point (out.size() == uv.size()), bit-identical to it: evaluated node by
  /// node over chunks of the batch, each field once over all of a chunk's points
  /// (VectorField::eval_batch_within, with the chunk's box found once: the grid's stencils
  /// vectorised, a falloff field whose support box misses the chunk skipped), with eval()'s
  /// expressions in eval()'s order per point. q is checked once.
  /// \throws InvalidInput as eval() would at some point of the batch (the message names one:
  /// a non-finite uv by its index in the batch).
  /// Cost: per node one pass over the points, in chunks of 64; memory O(nodes alive at once),
  /// in place (no allocation) for models of up to 32 nodes of which at most 3 are alive at
  /// once (a chain, such as the face's, has 1).
  void eval_batch(std::span<const double> q, std::span<const Vec2> uv, std::span<Vec3> out) const;

 public:
  enum class Kind { kConstant, kAddVector, kLinear, kRigid, kWeightedRotation };
  /// A node as stored (read-only view for serialisation and the sampled evaluator):
  ///   kConstant:         fields = {V}
  ///   kAddVector:        ks = {k}, fields = {V}
  ///   kLinear:           ks = {k_1..k_n}, fields = {V_1..V_n}
  ///   kRigid:            ks = {rx, ry, rz, tx, ty, tz}, no fields
  ///   kWeightedRotation: ks = {k}, fields = {w}, centre, axis (unit: the given axis
  ///                      normalized, or kept as given if |axis|^2 is within 4 ulps of 1, so
  ///                      passing a node's axis again reproduces it bit for bit)
  /// `input` is meaningless for kConstant.
  struct Node {
    Kind kind;
    NodeId input = 0;
    std::vector<std::size_t> ks;
    std::vector<FieldPtr> fields;
    Vec3 centre = Vec3::Zero(), axis = Vec3::UnitZ();
  };
  [[nodiscard]] const std::vector<Node>& nodes() const noexcept { return nodes_; }
  /// \throws InvalidInput if q has the wrong size, or a value is non-finite or outside its
  /// parameter's range (named).
  void check_q(std::span<const double> q) const;
  /// The output node (the last one unless set_output() chose another).
  [[nodiscard]] NodeId output() const noexcept { return output_set_ ? output_ : nodes_.size() - 1; }

 private:
  NodeId push(Node n);
  Vec3 run(std::span<const double> q, const Vec2& uv, Jacobian* jacobian) const;

  std::vector<Parameter> params_;
  std::vector<Node> nodes_;
  NodeId output_ = 0;
  bool output_set_ = false;
  std::vector<std::string> node_names_;  // parallel to nodes_
  struct NamedField {
    FieldPtr field;  // keeps the key alive
    std::string name;
  };
  std::map<const VectorField*, NamedField> field_names_;
  std::filesystem::path base_;
};

}  // namespace adm
