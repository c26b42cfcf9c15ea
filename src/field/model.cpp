#include "adm/field/model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "adm/core/check.h"
#include "rotation.h"
#include "small_buffer.h"

namespace adm {

std::size_t Model::add_parameter(const Parameter& p) {
  ADM_CHECK(!p.name.empty(), "model: a parameter needs a name");
  for (const Parameter& q : params_) ADM_CHECK(q.name != p.name, "model: duplicate parameter '", p.name, "'");
  ADM_CHECK(std::isfinite(p.min) && std::isfinite(p.max) && std::isfinite(p.default_value), "model: parameter '",
            p.name, "' has a non-finite default or range");
  ADM_CHECK(p.min <= p.max, "model: parameter '", p.name, "' has min ", p.min, " > max ", p.max);
  ADM_CHECK(p.default_value >= p.min && p.default_value <= p.max, "model: parameter '", p.name, "' has default ",
            p.default_value, " outside its range [", p.min, ", ", p.max, "]");
  params_.push_back(p);
  return params_.size() - 1;
}

std::size_t Model::parameter(const std::string& name) const {
  for (std::size_t i = 0; i < params_.size(); ++i)
    if (params_[i].name == name) return i;
  detail::throw_invalid_input(detail::concat("model: unknown parameter '", name, "'"));
}

std::vector<double> Model::defaults() const {
  std::vector<double> q;
  for (const Parameter& p : params_) q.push_back(p.default_value);
  return q;
}

Model::NodeId Model::push(Node n) {
  if (n.kind != Kind::kConstant) ADM_CHECK(n.input < nodes_.size(), "model: input node ", n.input, " does not exist yet");
  for (std::size_t k : n.ks) ADM_CHECK(k < params_.size(), "model: parameter index ", k, " does not exist");
  for (const FieldPtr& f : n.fields) ADM_CHECK(f != nullptr, "model: a node has a null field");
  nodes_.push_back(std::move(n));
  node_names_.emplace_back();
  return nodes_.size() - 1;
}

Model::NodeId Model::add_constant(FieldPtr field) { return push({Kind::kConstant, 0, {}, {std::move(field)}}); }

Model::NodeId Model::add_vector(NodeId input, std::size_t k, FieldPtr field) {
  return push({Kind::kAddVector, input, {k}, {std::move(field)}});
}

Model::NodeId Model::add_linear_combination(NodeId input, std::vector<std::size_t> ks, std::vector<FieldPtr> fields) {
  ADM_CHECK(ks.size() == fields.size() && !ks.empty(), "model: a linear combination needs one parameter per field");
  return push({Kind::kLinear, input, std::move(ks), std::move(fields)});
}

Model::NodeId Model::add_rigid_transform(NodeId input, std::array<std::size_t, 3> r, std::array<std::size_t, 3> t) {
  return push({Kind::kRigid, input, {r[0], r[1], r[2], t[0], t[1], t[2]}, {}});
}

Model::NodeId Model::add_weighted_rotation(NodeId input, std::size_t k, FieldPtr weight, const Vec3& centre,
                                           const Vec3& axis) {
  ADM_CHECK(centre.allFinite() && axis.allFinite() && axis.norm() > 0, "model: a weighted rotation needs a finite centre and a non-zero axis");
  Node n{Kind::kWeightedRotation, input, {k}, {std::move(weight)}};
  n.centre = centre;
  // Normalizing is not idempotent in floating point (about a third of normalized vectors move
  // by an ulp when normalized again), so an axis already unit to rounding (normalized()
  // leaves |a|^2 within 3 ulps of 1) is kept bit for bit: a reloaded model rotates alike.
  n.axis = std::abs(axis.squaredNorm() - 1) <= 4 * std::numeric_limits<double>::epsilon() ? axis : axis.normalized();
  return push(std::move(n));
}

void Model::set_output(NodeId node) {
  ADM_CHECK(node < nodes_.size(), "model: output node ", node, " does not exist");
  output_ = node;
  output_set_ = true;
}

void Model::set_node_name(NodeId node, std::string name) {
  ADM_CHECK(node < nodes_.size(), "model: node ", node, " does not exist");
  if (!name.empty())
    for (std::size_t i = 0; i < nodes_.size(); ++i)
      ADM_CHECK(i == node || node_names_[i] != name, "model: node ", i, " is already named '", name, "'");
  node_names_[node] = std::move(name);
}

const std::string& Model::node_name(NodeId node) const {
  ADM_CHECK(node < nodes_.size(), "model: node ", node, " does not exist");
  return node_names_[node];
}

void Model::set_field_name(const FieldPtr& field, std::string name) {
  ADM_CHECK(field != nullptr, "model: cannot name a null field");
  if (name.empty()) {
    field_names_.erase(field.get());
    return;
  }
  for (const auto& [f, named] : field_names_)
    ADM_CHECK(f == field.get() || named.name != name, "model: another field is already named '", name, "'");
  field_names_[field.get()] = {field, std::move(name)};
}

const std::string& Model::field_name(const VectorField& field) const {
  static const std::string kNone;
  const auto it = field_names_.find(&field);
  return it == field_names_.end() ? kNone : it->second.name;
}

void Model::check_q(std::span<const double> q) const {
  ADM_CHECK(q.size() == params_.size(), "model: ", q.size(), " parameter values for ", params_.size(), " parameters");
  for (std::size_t i = 0; i < q.size(); ++i)
    ADM_CHECK(std::isfinite(q[i]) && q[i] >= params_[i].min && q[i] <= params_[i].max, "model: parameter '",
              params_[i].name, "' = ", q[i], " is outside its range [", params_[i].min, ", ", params_[i].max, "]");
}

Vec3 Model::run(std::span<const double> q, const Vec2& uv, Jacobian* jacobian) const {
  ADM_CHECK(!nodes_.empty(), "model: no nodes");
  check_q(q);
  const std::size_t P = params_.size();
  const NodeId out = output_set_ ? output_ : nodes_.size() - 1;
  std::vector<Vec3> value(out + 1);
  std::vector<Jacobian> jac(jacobian ? out + 1 : 0);
  for (NodeId i = 0; i <= out; ++i) {
    const Node& n = nodes_[i];
    Jacobian* J = jacobian ? &jac[i] : nullptr;
    const Vec3 in = n.kind == Kind::kConstant ? Vec3::Zero() : value[n.input];
    switch (n.kind) {
      case Kind::kConstant:
        value[i] = n.fields[0]->eval(uv);
        if (J) *J = Jacobian::Zero(3, static_cast<Eigen::Index>(P));
        break;
      case Kind::kAddVector:
      case Kind::kLinear: {
        value[i] = in;
        if (J) *J = jac[n.input];
        for (std::size_t m = 0; m < n.ks.size(); ++m) {
          const Vec3 v = n.fields[m]->eval(uv);
          value[i] += q[n.ks[m]] * v;
          if (J) J->col(static_cast<Eigen::Index>(n.ks[m])) += v;
        }
        break;
      }
      case Kind::kRigid: {
        const double rx = q[n.ks[0]], ry = q[n.ks[1]], rz = q[n.ks[2]];
        const Eigen::Matrix3d R = detail::rot_z(rz) * detail::rot_y(ry) * detail::rot_x(rx);
        value[i] = R * in + Vec3(q[n.ks[3]], q[n.ks[4]], q[n.ks[5]]);
        if (J) {
          *J = R * jac[n.input];
          J->col(static_cast<Eigen::Index>(n.ks[0])) += detail::rot_z(rz) * detail::rot_y(ry) * detail::drot_x(rx) * in;
          J->col(static_cast<Eigen::Index>(n.ks[1])) += detail::rot_z(rz) * detail::drot_y(ry) * detail::rot_x(rx) * in;
          J->col(static_cast<Eigen::Index>(n.ks[2])) += detail::drot_z(rz) * detail::rot_y(ry) * detail::rot_x(rx) * in;
          for (int a = 0; a < 3; ++a) (*J)(a, static_cast<Eigen::Index>(n.ks[3 + static_cast<std::size_t>(a)])) += 1;
        }
        break;
      }
      case Kind::kWeightedRotation: {
        const double w = n.fields[0]->eval(uv).x();
        const double angle = q[n.ks[0]] * w;
        const Vec3 d = in - n.centre;
        value[i] = n.centre + detail::rotate(d, n.axis, angle);
        if (J) {
          // Rotating every column of the input's Jacobian, plus the angle's own derivative.
          *J = Jacobian(3, static_cast<Eigen::Index>(P));
          for (Eigen::Index c = 0; c < static_cast<Eigen::Index>(P); ++c)
            J->col(c) = detail::rotate(jac[n.input].col(c), n.axis, angle);
          J->col(static_cast<Eigen::Index>(n.ks[0])) += w * n.axis.cross(value[i] - n.centre);
        }
        break;
      }
    }
    ADM_CHECK(value[i].allFinite(), "model: node ", i, " is not finite at (u,v) = (", uv.x(), ", ", uv.y(), ")");
  }
  if (jacobian) *jacobian = jac[out];
  return value[out];
}

Vec3 Model::eval(std::span<const double> q, const Vec2& uv) const { return run(q, uv, nullptr); }

Vec3 Model::eval(std::span<const double> q, const Vec2& uv, Jacobian& jacobian) const { return run(q, uv, &jacobian); }

void Model::eval_batch(std::span<const double> q, std::span<const Vec2> uv, std::span<Vec3> out) const {
  ADM_CHECK(uv.size() == out.size(), "model: ", uv.size(), " points but room for ", out.size(), " values");
  ADM_CHECK(!nodes_.empty(), "model: no nodes");
  check_q(q);
  if (uv.empty()) return;
  // Node by node over chunks of the batch, each field evaluated once over a chunk's points
  // (its eval_batch_within, with the chunk's box found once), each point's arithmetic the
  // expressions and order of run(): bit-identical.
  //
  // Where the values live: a node that is its input's last reader updates the input's buffer
  // in place (a chain, such as the face's, needs one buffer for the values and one for a
  // field's); any other node has a buffer of its own, freed when no later node reads it.
  const NodeId last = output();
  constexpr std::size_t kChunk = 64, kInPlaceBuffers = 4;
  constexpr auto kNone = static_cast<std::size_t>(-1);
  detail::SmallBuffer<std::size_t, 32> buffer_of;
  buffer_of.resize(last + 1);
  std::size_t n_buffers = 1;  // buffer 0: a field's values
  {
    detail::SmallBuffer<NodeId, 32> last_use;  // kNone: never read after it is made
    detail::SmallBuffer<std::size_t, 32> free;
    last_use.resize(last + 1);
    free.resize(last + 1);
    std::size_t n_free = 0;
    for (NodeId i = 0; i <= last; ++i) last_use[i] = kNone;
    for (NodeId i = 0; i <= last; ++i)
      if (nodes_[i].kind != Kind::kConstant) last_use[nodes_[i].input] = i;
    for (NodeId i = 0; i <= last; ++i) {
      const Node& nd = nodes_[i];
      if (nd.kind != Kind::kConstant && last_use[nd.input] == i) buffer_of[i] = buffer_of[nd.input];
      else buffer_of[i] = n_free > 0 ? free[--n_free] : n_buffers++;
      // A value no node reads (other than the output) is made, as eval() makes it (its
      // fields may throw), and its buffer freed at once.
      if (last_use[i] == kNone && i != last) free[n_free++] = buffer_of[i];
    }
  }
  std::array<Vec3, kChunk * kInPlaceBuffers> in_place;  // not initialised: written before read
  std::vector<Vec3> on_heap(n_buffers > kInPlaceBuffers ? kChunk * n_buffers : 0);
  Vec3* const store = n_buffers > kInPlaceBuffers ? on_heap.data() : in_place.data();
  const auto buffer = [&](std::size_t b) { return store + b * kChunk; };
  // Per buffer, whether it is known to hold no -0 (see kAddVector below).
  detail::SmallBuffer<unsigned char, 32> no_negative_zero;
  no_negative_zero.resize(n_buffers);
  for (std::size_t c0 = 0; c0 < uv.size(); c0 += kChunk) {
    const std::size_t n = std::min(kChunk, uv.size() - c0);
    const std::span<const Vec2> u = uv.subspan(c0, n);
    UVBounds box;
    try {
      box = bounds_of(u);
    } catch (const InvalidInput&) {
      (void)bounds_of(uv);  // names the point by its index in the whole batch
      throw;
    }
    const std::span<Vec3> field(buffer(0), n);
    for (NodeId i = 0; i <= last; ++i) {
      const Node& nd = nodes_[i];
      Vec3* const v = buffer(buffer_of[i]);
      unsigned char& clean = no_negative_zero[buffer_of[i]];
      if (nd.kind != Kind::kConstant && buffer_of[i] != buffer_of[nd.input]) {
        std::copy_n(buffer(buffer_of[nd.input]), n, v);
        clean = no_negative_zero[buffer_of[nd.input]];
      }
      switch (nd.kind) {
        case Kind::kConstant:
          (void)nd.fields[0]->eval_batch_within(u, std::span(v, n), box);
          clean = 0;
          break;
        case Kind::kAddVector:
        case Kind::kLinear:
          // v += q_k V, coordinate by coordinate over the packed values (the same operations
          // per coordinate as run()'s Vec3 expression).
          for (std::size_t m = 0; m < nd.ks.size(); ++m) {
            const bool zero = nd.fields[m]->eval_batch_within(u, field, box);
            const double qk = q[nd.ks[m]];
            double* const x = v->data();
            const double* const f = field.data()->data();
            if (!zero) {
              // A sum is -0 only when both terms are: a buffer with no -0 keeps none.
              for (std::size_t j = 0; j < 3 * n; ++j) x[j] += qk * f[j];
            } else if (!std::signbit(qk) && !clean) {
              // q_k (+0) = +0, and x + (+0) is x but for x = -0, which becomes +0: once done,
              // the buffer holds no -0, and later such terms leave it as it is.
              for (std::size_t j = 0; j < 3 * n; ++j) x[j] += 0.0;
              clean = 1;
            }  // else q_k (+0) = -0, and x + (-0) is x
          }
          break;
        case Kind::kRigid: {
          const double rx = q[nd.ks[0]], ry = q[nd.ks[1]], rz = q[nd.ks[2]];
          const Eigen::Matrix3d R = detail::rot_z(rz) * detail::rot_y(ry) * detail::rot_x(rx);
          const Vec3 t(q[nd.ks[3]], q[nd.ks[4]], q[nd.ks[5]]);
          for (std::size_t p = 0; p < n; ++p) v[p] = R * v[p] + t;
          clean = 0;
          break;
        }
        case Kind::kWeightedRotation: {
          (void)nd.fields[0]->eval_batch_within(u, field, box);
          const double qk = q[nd.ks[0]];
          for (std::size_t p = 0; p < n; ++p) {
            const double angle = qk * field[p].x();
            // cos 0 and sin 0 are exactly 1 and 0: the same rotate() without the sincos.
            v[p] = nd.centre + (angle == 0 ? detail::rotate(v[p] - nd.centre, nd.axis, 1.0, 0.0)
                                           : detail::rotate(v[p] - nd.centre, nd.axis, angle));
          }
          clean = 0;
          break;
        }
      }
    }
    // A node that is not finite leaves the output not finite (these nodes turn an infinity or
    // a NaN into an infinity or a NaN, never into a number), so only the output is tested;
    // eval() then names the node.
    const Vec3* const result = buffer(buffer_of[last]);
    for (std::size_t p = 0; p < n; ++p)
      if (!result[p].allFinite()) {
        (void)run(q, u[p], nullptr);
        ADM_CHECK(false, "model: not finite at (u,v) = (", u[p].x(), ", ", u[p].y(), ")");
      }
    std::copy_n(result, n, out.begin() + static_cast<std::ptrdiff_t>(c0));
  }
}

}  // namespace adm
