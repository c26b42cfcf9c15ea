// Vector fields, adm.Model, adm.AdaptiveModel and the face (adm/field, adm/adapt, adm/face).
#include <chrono>
#include <mutex>
#include <numbers>
#include <set>

#include "adm/adapt/criteria.h"
#include "adm/adapt/deformable_surface.h"
#include "adm/core/check.h"
#include "adm/face/base_mesh.h"
#include "adm/face/face_data.h"
#include "adm/face/face_model.h"
#include "adm/field/falloff_field.h"
#include "adm/field/grid_field.h"
#include "adm/io/field_io.h"
#include "adm/io/mesh_io.h"
#include "adm/io/model_io.h"
#include "adm/mesh/build.h"
#include "bindings.h"
#include "convert.h"

namespace adm::python {

namespace {

// Fields are immutable and shared (FieldPtr = shared_ptr<const VectorField>); the Python
// classes hold them through non-const shared pointers, and no method mutates one.
using MutableField = std::shared_ptr<VectorField>;
FieldPtr field_arg(const MutableField& f, const char* name) {
  ADM_CHECK(f != nullptr, name, ": expected a field, got None");
  return f;
}
MutableField to_python(FieldPtr f) { return std::const_pointer_cast<VectorField>(std::move(f)); }

Interpolation interpolation_arg(const std::string& s) {
  if (s == "bicubic") return Interpolation::kBicubic;
  if (s == "bilinear") return Interpolation::kBilinear;
  throw InvalidInput(detail::concat("interpolation '", s, "': expected 'bicubic' or 'bilinear'"));
}

std::size_t parameter_arg(const Model& model, py::handle p, const char* what) {
  if (py::isinstance<py::str>(p)) return model.parameter(p.cast<std::string>());
  if (py::isinstance<py::int_>(p)) {
    const auto k = p.cast<std::int64_t>();
    ADM_CHECK(k >= 0 && static_cast<std::size_t>(k) < model.parameters().size(), what, ": parameter index ", k,
              " is out of range (", model.parameters().size(), " parameters)");
    return static_cast<std::size_t>(k);
  }
  throw InvalidInput(detail::concat(what, ": expected a parameter name or index"));
}

Model::NodeId node_arg(const Model& model, std::int64_t node, const char* what) {
  ADM_CHECK(node >= 0 && static_cast<std::size_t>(node) < model.n_nodes(), what, ": node ", node,
            " does not exist (", model.n_nodes(), " nodes)");
  return static_cast<Model::NodeId>(node);
}


template <class T>
T kwarg(py::dict& kw, const char* name, T fallback, std::set<std::string>& used) {
  used.insert(name);
  if (!kw.contains(name)) return fallback;
  try {
    return kw[name].cast<T>();
  } catch (const py::cast_error&) {
    throw InvalidInput(detail::concat(name, ": expected a ", std::is_integral_v<T> ? "whole number" : "number"));
  }
}

struct PyAdaptive {
  std::shared_ptr<const Model> model;
  std::unique_ptr<AdaptiveModel> am;
  std::string strategy;
  std::mutex mutex;  // one call at a time: the GIL is released while it runs
};

py::dict stats_dict(const AdaptiveStats& s) {
  py::dict d;
  d["splits"] = s.adapt.splits;
  d["welds"] = s.adapt.welds;
  d["refinements"] = s.adapt.refinements;
  d["rank_evaluations"] = s.adapt.rank_evaluations;
  d["stop"] = s.adapt.stop_reason();
  d["max_level_reached"] = s.adapt.max_level_reached;
  d["adapt_seconds"] = s.adapt.seconds;
  d["seconds"] = s.seconds;
  d["field_evaluations"] = s.field_evaluations;
  return d;
}

struct FaceHandle {
  face::FaceData data;
  face::FaceModels models;
  std::optional<face::BaseMesh> base;
  std::mutex mutex;
};

}  // namespace

const face::FaceData& face_data_of(py::handle face_models) { return face_models.cast<FaceHandle&>().data; }

void bind_model(py::module_& m) {
  // ---- fields
  py::class_<VectorField, MutableField>(m, "VectorField", R"doc(
A vector field V: (u,v) -> R^3 over the normalized parameter domain [GVV §3]: an input of
deformation fields. Immutable once built and shared; evaluation is thread-safe.)doc")
      .def(
          "eval",
          [](const VectorField& f, py::handle uv) {
            bool single = false;
            const std::vector<Vec2> points = as_vec2s(uv, "uv", &single);
            std::vector<Vec3> out(points.size());
            {
              py::gil_scoped_release release;
              f.eval_batch(points, out);
            }
            return points_array(out, single);
          },
          py::arg("uv"), R"doc(
The field at (u,v) points: uv (N, 2) gives a new (N, 3) array, one point (2,) a (3,) array.
Raises ValueError for a non-finite uv or where the field is undefined (a grid's mask).)doc")
      .def_property_readonly("kind", &VectorField::kind, "The field's kind: \"constant\", \"grid\", \"falloff\", ...");

  py::class_<ConstantField, VectorField, std::shared_ptr<ConstantField>>(m, "ConstantField", "V(u,v) = value.")
      .def(py::init([](py::handle value) { return std::make_shared<ConstantField>(as_vec3(value, "value")); }),
           py::arg("value"))
      .def_property_readonly("value", [](const ConstantField& f) { return points_array({f.value()}, true); });

  py::class_<GridField, VectorField, std::shared_ptr<GridField>>(m, "GridField", R"doc(
A grid field (geometry image): H x W samples of a vector field over the unit square. Sample
(i, j), row i and column j, sits at (u, v) = (j / (W - 1), i / (H - 1)); outside [0,1]^2 the
field is clamped. "bilinear" or "bicubic" (Catmull-Rom) interpolation; an optional mask marks
samples without data, where evaluation raises ValueError.)doc")
      .def(py::init([](py::handle samples, const std::string& interpolation, py::handle mask) {
             const DoubleArray s = as_doubles(samples, "samples", 3, 3);
             const auto h = s.shape(0), w = s.shape(1);
             std::vector<Vec3> v(static_cast<std::size_t>(h * w));
             for (std::size_t i = 0; i < v.size(); ++i) v[i] = Vec3(s.data()[3 * i], s.data()[3 * i + 1], s.data()[3 * i + 2]);
             std::vector<std::uint8_t> bytes;
             if (!mask.is_none()) {
               const DoubleArray k = as_doubles(mask, "mask", 2, -1);
               ADM_CHECK(k.shape(0) == h && k.shape(1) == w, "mask: expected shape (", h, ", ", w, ") like samples, got (",
                         k.shape(0), ", ", k.shape(1), ")");
               bytes.resize(v.size());
               for (std::size_t i = 0; i < v.size(); ++i) bytes[i] = k.data()[i] != 0 ? 1 : 0;
             }
             return std::make_shared<GridField>(static_cast<int>(h), static_cast<int>(w), std::move(v),
                                                interpolation_arg(interpolation), std::move(bytes));
           }),
           py::arg("samples"), py::arg("interpolation") = "bicubic", py::arg("mask") = py::none(), R"doc(
samples: an (H, W, 3) array (H, W >= 2), copied; mask: None or an (H, W) array, nonzero = valid.
Raises ValueError for a wrong shape or a non-finite valid sample (named by row and column).)doc")
      .def_property_readonly("height", &GridField::height)
      .def_property_readonly("width", &GridField::width)
      .def_property_readonly("interpolation", [](const GridField& g) {
        return g.interpolation() == Interpolation::kBicubic ? "bicubic" : "bilinear";
      })
      .def_property_readonly(
          "samples",
          [](py::object self) {
            const auto& g = self.cast<const GridField&>();
            return view<double>(g.samples().data()->data(), {g.height(), g.width(), 3},
                                {static_cast<py::ssize_t>(sizeof(Vec3)) * g.width(), static_cast<py::ssize_t>(sizeof(Vec3)),
                                 static_cast<py::ssize_t>(sizeof(double))}, self);
          },
          "The (H, W, 3) samples: a read-only view (no copy) that keeps the field alive.")
      .def_static(
          "read",
          [](const std::filesystem::path& path) {
            py::gil_scoped_release release;
            return std::const_pointer_cast<GridField>(io::read_grid_field_exr(path));
          },
          py::arg("path"), "Reads an OpenEXR grid field (adm's, exactly, or a plain R,G,B image). OSError, ValueError.")
      .def(
          "write",
          [](const GridField& g, const std::filesystem::path& path) {
            py::gil_scoped_release release;
            io::write_grid_field_exr(g, path);
          },
          py::arg("path"), "Writes the field as OpenEXR (doubles exactly), atomically.");

  py::class_<FalloffField, VectorField, std::shared_ptr<FalloffField>>(m, "FalloffField", R"doc(
A falloff field for hand-designed deformations [GVV §3.4]: direction times a weight that is 1 on a
region of the (u,v) domain, decreases smoothly (C2 smootherstep) to 0 at distance `radius` from
it, and is 0 beyond. The region is points, a polyline or a polygon (inside included).)doc")
      .def(py::init([](py::handle region, double radius, py::object direction, const std::string& kind,
                       py::handle scale, std::vector<py::object> barriers) {
             FalloffRegion r;
             if (kind == "points") r.kind = FalloffRegion::Kind::kPoints;
             else if (kind == "polyline") r.kind = FalloffRegion::Kind::kPolyline;
             else if (kind == "polygon") r.kind = FalloffRegion::Kind::kPolygon;
             else throw InvalidInput(detail::concat("kind '", kind, "': expected points, polyline or polygon"));
             r.points = as_vec2s(region, "region");
             FalloffOptions o;
             o.scale = as_vec2(scale, "scale");
             for (std::size_t i = 0; i < barriers.size(); ++i)
               o.barriers.push_back(as_vec2s(barriers[i], detail::concat("barriers[", i, "]")));
             if (py::isinstance<VectorField>(direction))
               return std::make_shared<FalloffField>(std::move(r), radius, direction.cast<MutableField>(), o);
             return std::make_shared<FalloffField>(std::move(r), radius, as_vec3(direction, "direction"), o);
           }),
           py::arg("region"), py::arg("radius"), py::arg("direction"), py::kw_only(), py::arg("kind") = "points",
           py::arg("scale") = py::make_tuple(1.0, 1.0), py::arg("barriers") = std::vector<py::object>{}, R"doc(
region: (N, 2) (u,v) points; radius > 0 in the metric |diag(scale) (p - q)|; direction: a (3,)
vector or a VectorField; kind: "points", "polyline" (N >= 2) or "polygon" (N >= 3); barriers:
polylines in (u,v) a path to the region may not cross. Raises ValueError for bad arguments.)doc")
      .def("weight", [](const FalloffField& f, py::handle uv) { return f.weight(as_vec2(uv, "uv")); }, py::arg("uv"),
           "The weight in [0, 1] at one (u,v).")
      .def("distance", [](const FalloffField& f, py::handle uv) { return f.distance(as_vec2(uv, "uv")); },
           py::arg("uv"), "Distance from (u,v) to the region in the field's metric, around its barriers.")
      .def_property_readonly("radius", &FalloffField::radius);

  m.def("scaled_field", [](const MutableField& f, double s) { return to_python(scaled_field(field_arg(f, "field"), s)); },
        py::arg("field"), py::arg("s"), "V = s * field.");
  m.def(
      "sum_field",
      [](const std::vector<MutableField>& fs) {
        std::vector<FieldPtr> v;
        for (const auto& f : fs) v.push_back(field_arg(f, "fields"));
        return to_python(sum_field(std::move(v)));
      },
      py::arg("fields"), "V = the sum of the fields (at least one), added in order.");

  // ---- the model
  py::class_<Parameter>(m, "Parameter", "A model parameter: name, default, range [min, max], description.")
      .def(py::init([](std::string name, double default_value, double min, double max, std::string description) {
             return Parameter{std::move(name), default_value, min, max, std::move(description)};
           }),
           py::arg("name"), py::arg("default") = 0.0, py::arg("min") = -1.0, py::arg("max") = 1.0,
           py::arg("description") = "")
      .def_readonly("name", &Parameter::name)
      .def_readonly("default", &Parameter::default_value)
      .def_readonly("min", &Parameter::min)
      .def_readonly("max", &Parameter::max)
      .def_readonly("description", &Parameter::description)
      .def("__repr__", [](const Parameter& p) {
        return detail::concat("Parameter(name='", p.name, "', default=", p.default_value, ", min=", p.min, ", max=", p.max,
                              ")");
      });

  py::class_<Model, std::shared_ptr<Model>>(m, "Model", R"doc(
A deformation-field model [GVV §3.1-3.2]: p = F(q; u, v), a cascade (a DAG) of operations fed by
vector fields, with named parameters q (adm/field/model.h). Nodes are added in order and take
earlier nodes as input; the output is the last node unless set_output() says otherwise:
  add_constant(V)                         p = V(u,v)
  add_vector(input, k, V)                 p = in + q_k V(u,v)                  [GVV eq. 4]
  add_linear_combination(input, ks, Vs)   p = in + sum_i q_{k_i} V_i(u,v)      (a PCA face)
  add_rigid_transform(input, r, t)        p = R(q_rx, q_ry, q_rz) in + (q_tx, q_ty, q_tz)
  add_weighted_rotation(input, k, w, c, a)  p = c + Rot(a, q_k w(u,v)) (in - c)
Parameters are given by name or index. q, wherever a method takes one, is None (the defaults),
a dict {name: value} (the others at their defaults) or a sequence of K numbers; values are
checked against the ranges (ValueError naming the parameter).)doc")
      .def(py::init<>(), "An empty model: add parameters and nodes.")
      .def(
          "add_parameter",
          [](Model& self, std::string name, double default_value, double min, double max, std::string description) {
            return self.add_parameter({std::move(name), default_value, min, max, std::move(description)});
          },
          py::arg("name"), py::arg("default") = 0.0, py::arg("min") = -1.0, py::arg("max") = 1.0,
          py::arg("description") = "",
          "Adds a parameter; returns its index. ValueError for an empty or duplicate name, min > max, a default outside the range.")
      .def_property_readonly("parameters", &Model::parameters, "The parameters as a list of adm.Parameter records (copies).")
      .def_property_readonly(
          "parameter_names",
          [](const Model& self) {
            std::vector<std::string> names;
            for (const auto& p : self.parameters()) names.push_back(p.name);
            return names;
          },
          "The parameter names in model order.")
      .def_property_readonly("n_parameters", [](const Model& self) { return self.parameters().size(); })
      .def_property_readonly("n_nodes", &Model::n_nodes)
      .def("parameter", &Model::parameter, py::arg("name"), "The index of a parameter (ValueError for an unknown name).")
      .def("defaults", [](const Model& self) { return owned(self.defaults(), {static_cast<py::ssize_t>(self.parameters().size())}); },
           "The default parameter vector, a new (K,) array.")
      .def(
          "parameters_dict",
          [](const Model& self, py::handle q) { return parameters_dict(self, parameters_from(self, q)); },
          py::arg("q") = py::none(), "q (None, a dict or K numbers) as a complete {name: value} dict, checked.")
      .def(
          "add_constant",
          [](Model& self, const MutableField& f, std::string name) {
            const FieldPtr field = field_arg(f, "field");
            if (!name.empty()) self.set_field_name(field, std::move(name));
            return self.add_constant(field);
          },
          py::arg("field"), py::arg("name") = "", "Adds p = V(u,v); returns the node. `name` names the field (its file name on save).")
      .def(
          "add_vector",
          [](Model& self, std::int64_t input, py::handle parameter, const MutableField& f, std::string name) {
            const FieldPtr field = field_arg(f, "field");
            const auto node = node_arg(self, input, "input");
            const auto k = parameter_arg(self, parameter, "parameter");
            if (!name.empty()) self.set_field_name(field, std::move(name));
            return self.add_vector(node, k, field);
          },
          py::arg("input"), py::arg("parameter"), py::arg("field"), py::arg("name") = "",
          "Adds p = in + q_k V(u,v) (AddVector); returns the node.")
      .def(
          "add_linear_combination",
          [](Model& self, std::int64_t input, std::vector<py::object> parameters, std::vector<MutableField> fields) {
            const auto node = node_arg(self, input, "input");
            std::vector<std::size_t> ks;
            for (const auto& p : parameters) ks.push_back(parameter_arg(self, p, "parameters"));
            std::vector<FieldPtr> fs;
            for (const auto& f : fields) fs.push_back(field_arg(f, "fields"));
            return self.add_linear_combination(node, std::move(ks), std::move(fs));
          },
          py::arg("input"), py::arg("parameters"), py::arg("fields"), "Adds p = in + sum_i q_{k_i} V_i(u,v); returns the node.")
      .def(
          "add_rigid_transform",
          [](Model& self, std::int64_t input, std::vector<py::object> rotation, std::vector<py::object> translation) {
            ADM_CHECK(rotation.size() == 3 && translation.size() == 3,
                      "rotation and translation: expected 3 parameters each (rx, ry, rz and tx, ty, tz)");
            std::array<std::size_t, 3> r{}, t{};
            for (std::size_t i = 0; i < 3; ++i) {
              r[i] = parameter_arg(self, rotation[i], "rotation");
              t[i] = parameter_arg(self, translation[i], "translation");
            }
            return self.add_rigid_transform(node_arg(self, input, "input"), r, t);
          },
          py::arg("input"), py::arg("rotation"), py::arg("translation"),
          "Adds p = R(rx, ry, rz) in + (tx, ty, tz), R = Rz Ry Rx, radians; returns the node.")
      .def(
          "add_weighted_rotation",
          [](Model& self, std::int64_t input, py::handle parameter, const MutableField& weight, py::handle centre,
             py::handle axis) {
            return self.add_weighted_rotation(node_arg(self, input, "input"), parameter_arg(self, parameter, "parameter"),
                                              field_arg(weight, "weight"), as_vec3(centre, "centre"),
                                              as_vec3(axis, "axis"));
          },
          py::arg("input"), py::arg("parameter"), py::arg("weight"), py::arg("centre"), py::arg("axis"),
          "Adds p = c + Rot(axis, q_k w(u,v)) (in - c) (a jaw); returns the node.")
      .def("set_output", [](Model& self, std::int64_t node) { self.set_output(node_arg(self, node, "node")); },
           py::arg("node"), "Makes `node` the model's output.")
      .def("set_node_name", [](Model& self, std::int64_t node, std::string name) { self.set_node_name(node_arg(self, node, "node"), std::move(name)); },
           py::arg("node"), py::arg("name"))
      .def("set_field_name", [](Model& self, const MutableField& f, std::string name) { self.set_field_name(field_arg(f, "field"), std::move(name)); },
           py::arg("field"), py::arg("name"))
      .def_property(
          "base", [](const Model& self) -> py::object {
            if (self.base().empty()) return py::none();
            return py::cast(self.base());
          },
          [](Model& self, std::optional<std::filesystem::path> p) { self.set_base(p.value_or(std::filesystem::path())); },
          "The base polyhedron's file (a mesh with (u,v)) the model is meant to be adapted over, or None.")
      .def(
          "eval",
          [](const Model& self, py::handle q, py::handle uv) {
            const std::vector<double> qv = parameters_from(self, q);
            bool single = false;
            const std::vector<Vec2> points = as_vec2s(uv, "uv", &single);
            std::vector<Vec3> out(points.size());
            {
              py::gil_scoped_release release;
              self.eval_batch(qv, points, out);
            }
            return points_array(out, single);
          },
          py::arg("q"), py::arg("uv"), R"doc(
p = F(q; u, v) at (u,v) points: uv (N, 2) gives a new (N, 3) array (one point (2,): (3,)).
Raises ValueError for a bad q (size, non-finite, out of range: named) or where a field is
undefined. Releases the GIL.)doc")
      .def(
          "jacobian",
          [](const Model& self, py::handle q, py::handle uv) {
            const std::vector<double> qv = parameters_from(self, q);
            bool single = false;
            const std::vector<Vec2> points = as_vec2s(uv, "uv", &single);
            const std::size_t k = self.parameters().size();
            std::vector<double> out(points.size() * 3 * k);
            {
              py::gil_scoped_release release;
              Jacobian J(3, static_cast<Eigen::Index>(k));
              for (std::size_t i = 0; i < points.size(); ++i) {
                (void)self.eval(qv, points[i], J);
                for (std::size_t r = 0; r < 3; ++r)
                  for (std::size_t c = 0; c < k; ++c)
                    out[(i * 3 + r) * k + c] = J(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c));
              }
            }
            const auto kk = static_cast<py::ssize_t>(k);
            if (single) return owned(std::move(out), {3, kk});
            return owned(std::move(out), {static_cast<py::ssize_t>(points.size()), 3, kk});
          },
          py::arg("q"), py::arg("uv"), R"doc(
dp/dq at (u,v) points from the model's analytic Jacobians: a new (N, 3, K) array, J[i, :, k] =
dp_i/dq_k (one point (2,): (3, K)). Releases the GIL.)doc")
      .def(
          "save",
          [](const Model& self, const std::filesystem::path& path) {
            py::gil_scoped_release release;
            io::save_model(self, path);
          },
          py::arg("path"), R"doc(
Writes the model as adm-model JSON (docs/model-format.md) with each grid field in
"<stem>.<field name>.exr" beside it; atomically per file. ValueError for a model without nodes
or with a field that has no file form; OSError if writing fails. Releases the GIL.)doc")
      .def("copy", [](const Model& self) { return std::make_shared<Model>(self); }, "A copy (fields are shared).")
      .def("__repr__", [](const Model& self) {
        return detail::concat("<adm.Model: ", self.parameters().size(), " parameters, ", self.n_nodes(), " nodes>");
      });

  m.def(
      "load_model",
      [](const std::filesystem::path& path) {
        py::gil_scoped_release release;
        return std::make_shared<Model>(io::load_model(path));
      },
      py::arg("path"), R"doc(
Reads an adm-model JSON file (docs/model-format.md); grid files and the optional "base" are found
relative to it (Model.base). OSError if a file cannot be read; ValueError naming the file, the
JSON path and the item for malformed content. Releases the GIL.)doc");

  // ---- adaptive models
  py::class_<PyAdaptive>(m, "AdaptiveModel", R"doc(
An adaptive deformable model [GVV §5]: a Model's surface p(u,v) = F(q; u, v) over a base
polyhedron in (u,v), kept as a restricted 4-8 mesh that refines and simplifies itself by a
criterion (adm/adapt/deformable_surface.h, criteria.h).

AdaptiveModel(model, base=None, strategy="contour", **options)
  model     an adm.Model (copied: later changes to it do not reach this object)
  base      an adm.Mesh with "v:uv" (any triangulation: converted to RBMT form), or None: the
            model's own base file (Model.base), else the unit square as 4 x 4 cells (adm refine's
            defaults). For the face: adm.face.load().base_mesh().
  strategy  "uniform" (depth=4), "normals" (angle=20 and boundary_angle=angle, degrees;
            hysteresis=0.1) or "contour" (avg_error=1e-3 and max_error=0, fractions of the
            surface's bounding-box diagonal; hysteresis=0.1, quadrature_level=2, threads=0: all
            cores) — the options and defaults of `adm refine`
  options   also parameters= (q: None, dict or K numbers), max_level=24, max_faces=1000000
            (0: no limit). An unknown option is a TypeError.
Construction samples the base; call adapt() to refine. Calls release the GIL and hold a lock of
their own, so different AdaptiveModels run in parallel threads.)doc")
      .def(py::init([](const std::shared_ptr<Model>& model, py::object base, const std::string& strategy,
                       py::kwargs kwargs) {
             ADM_CHECK(model != nullptr, "model: expected an adm.Model, got None");
             py::dict kw = kwargs;
             std::set<std::string> used;
             auto out = std::make_unique<PyAdaptive>();
             out->model = std::make_shared<const Model>(*model);
             out->strategy = strategy;
             const py::object given_q = kw.contains("parameters") ? py::object(kw["parameters"]) : py::object(py::none());
             const std::vector<double> q = parameters_from(*out->model, given_q);
             used.insert("parameters");
             AdaptOptions limits;
             limits.max_level = kwarg<int>(kw, "max_level", 24, used);
             limits.max_faces = kwarg<std::size_t>(kw, "max_faces", 1'000'000, used);
             std::unique_ptr<Criterion> criterion;
             if (strategy == "uniform") {
               criterion = uniform_criterion(kwarg<int>(kw, "depth", 4, used));
             } else if (strategy == "normals") {
               NormalsOptions n;
               const double angle = kwarg<double>(kw, "angle", 20, used);
               n.ridge_angle = angle * std::numbers::pi / 180;
               n.boundary_angle = kwarg<double>(kw, "boundary_angle", angle, used) * std::numbers::pi / 180;
               n.hysteresis = kwarg<double>(kw, "hysteresis", 0.1, used);
               criterion = normals_criterion(n);
             } else if (strategy == "contour") {
               ContourOptions c;
               c.avg_error = kwarg<double>(kw, "avg_error", 1e-3, used);
               c.max_error = kwarg<double>(kw, "max_error", 0, used);
               c.hysteresis = kwarg<double>(kw, "hysteresis", 0.1, used);
               c.quadrature_level = kwarg<int>(kw, "quadrature_level", 2, used);
               c.threads = kwarg<int>(kw, "threads", 0, used);
               criterion = contour_criterion(c);
             } else {
               throw InvalidInput(detail::concat("strategy '", strategy, "': expected 'uniform', 'normals' or 'contour'"));
             }
             for (auto item : kw) {
               const std::string key = item.first.cast<std::string>();
               if (!used.count(key)) {
                 std::string allowed;
                 for (const auto& u : used) allowed += (allowed.empty() ? "" : ", ") + u;
                 throw py::type_error(detail::concat("AdaptiveModel: unknown option '", key, "' for strategy '",
                                                     strategy, "' (options: ", allowed, ")"));
               }
             }
             Mesh base_mesh;
             const bool given = !base.is_none();
             if (given) base_mesh = base.cast<const Mesh&>();
             py::gil_scoped_release release;
             if (!given) base_mesh = out->model->base().empty() ? unit_square_mesh(4) : io::read_mesh(out->model->base());
             out->am = std::make_unique<AdaptiveModel>(out->model, std::move(base_mesh), std::move(criterion), limits, q);
             return out;
           }),
           py::arg("model"), py::arg("base") = py::none(), py::arg("strategy") = "contour")
      .def(
          "adapt",
          [](PyAdaptive& self) {
            AdaptiveStats s;
            {
              py::gil_scoped_release release;
              std::lock_guard lock(self.mutex);
              s = self.am->adapt();
            }
            return stats_dict(s);
          },
          R"doc(
Simplify (welds whose coarser faces pass with the hysteresis margin), then refine (front edges
whose rank reaches 1), within max_level and max_faces. At a fixed q a second call changes
nothing. Returns the statistics as a dict: splits, welds, refinements, rank_evaluations, stop
("converged", "max_level" or "max_faces"), max_level_reached, seconds, adapt_seconds,
field_evaluations. Releases the GIL.)doc")
      .def(
          "set_parameters",
          [](PyAdaptive& self, py::handle q) {
            const std::vector<double> current(self.am->surface().parameters().begin(), self.am->surface().parameters().end());
            const std::vector<double> qv = parameters_from(*self.model, q, &current);
            AdaptiveStats s;
            {
              py::gil_scoped_release release;
              std::lock_guard lock(self.mutex);
              s = self.am->set_parameters(qv);
            }
            return stats_dict(s);
          },
          py::arg("q"), R"doc(
Re-adaptation [GVV §5.2]: sets q (a dict updates the named parameters and keeps the others; a
sequence gives all K), re-evaluates every vertex, then adapt(); returns adapt()'s statistics.
ValueError for a bad q, and nothing changes then. Releases the GIL.)doc")
      .def(
          "arrays",
          [](PyAdaptive& self) {
            std::lock_guard lock(self.mutex);
            return mesh_arrays(self.am->mesh());
          },
          R"doc(
The current mesh as (V, F, uv), new arrays (copies): V (N, 3) float64, F (M, 3) uint32, uv (N, 2)
float64; live vertices in index order, as the mesh would be written (adm refine --out).)doc")
      .def(
          "mesh",
          [](PyAdaptive& self) {
            std::lock_guard lock(self.mutex);
            return Mesh(self.am->mesh());
          },
          "A copy of the current mesh as an adm.Mesh (with \"v:uv\").")
      .def_property_readonly("parameters", [](PyAdaptive& self) {
        const auto q = self.am->surface().parameters();
        return parameters_dict(*self.model, std::vector<double>(q.begin(), q.end()));
      }, "The current q as {name: value}.")
      .def_property_readonly("model", [](const PyAdaptive& self) { return std::make_shared<Model>(*self.model); },
                             "A copy of the model.")
      .def_property_readonly("strategy", [](const PyAdaptive& self) { return self.strategy; })
      .def_property_readonly("n_faces", [](const PyAdaptive& self) { return self.am->mesh().n_faces(); })
      .def_property_readonly("n_vertices", [](const PyAdaptive& self) { return self.am->mesh().n_vertices(); })
      .def_property_readonly("max_level", [](const PyAdaptive& self) { return self.am->hierarchy().max_level(); })
      .def_property_readonly("diagonal", [](const PyAdaptive& self) { return self.am->surface().diagonal(); },
                             "The surface's bounding-box diagonal at construction: the unit of avg_error / max_error.")
      .def_property_readonly("conversion", [](const PyAdaptive& self) { return self.am->adaptive_mesh().conversion(); },
                             "The base's RBMT conversion (adm.RbmtReport).")
      .def(
          "validate",
          [](PyAdaptive& self) {
            std::lock_guard lock(self.mutex);
            self.am->adaptive_mesh().validate();
          },
          "Checks the mesh, the 4-8 hierarchy and both fronts; RuntimeError (adm.TopologyError) naming a broken invariant.")
      .def("__repr__", [](const PyAdaptive& self) {
        return detail::concat("<adm.AdaptiveModel: ", self.strategy, ", ", self.am->mesh().n_vertices(), " vertices, ",
                              self.am->mesh().n_faces(), " faces>");
      });

  m.def(
      "_time_set_parameters",
      [](PyAdaptive& self, py::handle Q) {
        // The C++ side of benchmarks/python/set_parameters_overhead.py: the same calls as the
        // Python loop, timed one by one in C++.
        const DoubleArray qs = as_doubles(Q, "Q", 2, static_cast<py::ssize_t>(self.model->parameters().size()));
        const auto n = static_cast<std::size_t>(qs.shape(0));
        const std::size_t k = self.model->parameters().size();
        std::vector<double> seconds(n);
        {
          py::gil_scoped_release release;
          std::lock_guard lock(self.mutex);
          for (std::size_t i = 0; i < n; ++i) {
            const auto t0 = std::chrono::steady_clock::now();
            (void)self.am->set_parameters(std::span<const double>(qs.data() + i * k, k));
            seconds[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          }
        }
        return owned(std::move(seconds), {static_cast<py::ssize_t>(n)});
      },
      py::arg("adaptive_model"), py::arg("Q"), "Benchmark helper: AdaptiveModel::set_parameters on each row of Q, timed in C++.");

  // ---- the face
  py::class_<FaceHandle>(m, "FaceModels", R"doc(
The face case study's models [GVV §3.4, §6] (adm/face/face_model.h): every variant — one per
person ("canonical", "astronaut", "hopper") and the PCA face ("pca") — is the person's rest
field followed by the same muscles in (u,v). Made by adm.face.load().)doc")
      .def(py::init([](std::optional<std::filesystem::path> directory, int geometry_image) {
             auto h = std::make_unique<FaceHandle>();
             py::gil_scoped_release release;
             h->data = face::load_face_data(directory.value_or(face::default_data_directory()));
             face::FaceModelOptions o;
             o.geometry_image = geometry_image;
             h->models = face::build_face_models(h->data, o);
             return h;
           }),
           py::arg("directory") = py::none(), py::arg("geometry_image") = 512)
      .def_property_readonly("names", [](const FaceHandle& h) {
        std::vector<std::string> names;
        for (const auto& v : h.models.variants) names.push_back(v.name);
        return names;
      }, "The variants' names.")
      .def("model", [](const FaceHandle& h, const std::string& name) { return std::make_shared<Model>(*h.models.variant(name).model); },
           py::arg("name"), "A variant's model (a copy; fields shared). ValueError for an unknown name.")
      .def("description", [](const FaceHandle& h, const std::string& name) { return h.models.variant(name).description; },
           py::arg("name"))
      .def("texture", [](const FaceHandle& h, const std::string& name) -> py::object {
        const auto& t = h.models.variant(name).texture;
        if (t.empty()) return py::none();
        return py::cast(t);
      }, py::arg("name"), "The variant's texture (a PNG in the face's (u,v)), or None.")
      .def_property_readonly("muscles", [](const FaceHandle& h) { return face::muscle_parameters(h.models.muscles); },
                             "The muscle parameter names, the AddVector muscles then \"jaw_open\".")
      .def_property_readonly("coefficients", [](const FaceHandle& h) { return h.models.coefficients; },
                             "Each person's PCA coefficients (pca_0, pca_1), in standard deviations.")
      .def_property_readonly("directory", [](const FaceHandle& h) { return h.data.directory; })
      .def(
          "base_mesh",
          [](FaceHandle& h, bool rbmt) {
            py::gil_scoped_release release;
            std::lock_guard lock(h.mutex);
            if (!h.base) h.base = face::face_base_mesh(h.data);
            return Mesh(rbmt ? h.base->rbmt : h.base->triangulation);
          },
          py::arg("rbmt") = true, R"doc(
The face's base mesh in (u,v) (a copy): the constrained Delaunay triangulation of the annotated
regions with the mouth and eyes as holes, in RBMT form (rbmt=False: the triangulation).)doc");
}

}  // namespace adm::python
