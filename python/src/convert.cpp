#include "convert.h"

#include <cmath>
#include <sstream>

#include "adm/core/check.h"
#include "adm/mesh/build.h"

namespace adm::python {

namespace {

std::string shape_text(const py::array& a) {
  std::ostringstream os;
  os << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  if (a.ndim() == 1) os << ",";
  os << ")";
  return os.str();
}

std::string dtype_text(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

// `obj` as a NumPy array, without converting its dtype yet.
py::array as_array(py::handle obj, const std::string& name) {
  if (obj.is_none()) throw InvalidInput(detail::concat(name, ": expected an array, got None"));
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw InvalidInput(detail::concat(name, ": expected an array, got ", py::str(py::type::of(obj)).cast<std::string>()));
  }
  return a;
}

std::string expected_shape(py::ssize_t ndim, py::ssize_t cols) {
  if (ndim == 1) return cols < 0 ? "(N,)" : detail::concat("(", cols, ",)");
  std::string s = "(N";
  for (py::ssize_t i = 1; i + 1 < ndim; ++i) s += ", M";
  return s + (cols < 0 ? ", K)" : detail::concat(", ", cols, ")"));
}

template <int D>
std::vector<Eigen::Matrix<double, D, 1>> as_points(py::handle obj, const std::string& name, bool* single) {
  py::array a = as_array(obj, name);
  const bool one = a.ndim() == 1;
  if (single) *single = one;
  const DoubleArray d = as_doubles(a, name, one ? 1 : 2, D);
  const std::size_t n = one ? 1 : static_cast<std::size_t>(d.shape(0));
  std::vector<Eigen::Matrix<double, D, 1>> out(n);
  const double* p = d.data();
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < D; ++k) out[i][k] = p[D * i + static_cast<std::size_t>(k)];
  return out;
}

}  // namespace

DoubleArray as_doubles(py::handle obj, const std::string& name, py::ssize_t ndim, py::ssize_t cols) {
  py::array a = as_array(obj, name);
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'b')
    throw InvalidInput(detail::concat(name, ": expected a real numeric array, got dtype ", dtype_text(a)));
  if (a.ndim() != ndim || (cols >= 0 && a.shape(ndim - 1) != cols))
    throw InvalidInput(detail::concat(name, ": expected an ", expected_shape(ndim, cols), " array, got shape ",
                                      shape_text(a)));
  DoubleArray d = DoubleArray::ensure(a);
  if (!d) {
    PyErr_Clear();
    throw InvalidInput(detail::concat(name, ": cannot convert dtype ", dtype_text(a), " to float64"));
  }
  return d;
}

std::vector<Vec2> as_vec2s(py::handle obj, const std::string& name, bool* single) { return as_points<2>(obj, name, single); }
std::vector<Vec3> as_vec3s(py::handle obj, const std::string& name, bool* single) { return as_points<3>(obj, name, single); }

Vec2 as_vec2(py::handle obj, const std::string& name) {
  const DoubleArray d = as_doubles(obj, name, 1, 2);
  return {d.at(0), d.at(1)};
}

Vec3 as_vec3(py::handle obj, const std::string& name) {
  const DoubleArray d = as_doubles(obj, name, 1, 3);
  return {d.at(0), d.at(1), d.at(2)};
}

std::vector<std::array<std::uint32_t, 3>> as_triangles(py::handle obj, const std::string& name, std::size_t bound) {
  py::array a = as_array(obj, name);
  const char kind = a.dtype().kind();
  if (kind != 'i' && kind != 'u')
    throw InvalidInput(detail::concat(name, ": expected an integer array of vertex indices, got dtype ", dtype_text(a)));
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw InvalidInput(detail::concat(name, ": expected an (N, 3) array, got shape ", shape_text(a)));
  using Int64Array = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;
  Int64Array d;
  if (kind == 'u' && a.dtype().itemsize() == 8) {  // uint64 beyond int64 would wrap: check first
    using U64 = py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>;
    const U64 u = U64::ensure(a);
    for (py::ssize_t i = 0; i < u.size(); ++i)
      if (u.data()[i] >= bound)
        throw InvalidInput(detail::concat(name, "[", i / 3, "][", i % 3, "] = ", u.data()[i], " is out of range (",
                                          bound, " vertices)"));
  }
  d = Int64Array::ensure(a);
  const std::size_t n = static_cast<std::size_t>(d.shape(0));
  std::vector<std::array<std::uint32_t, 3>> t(n);
  const std::int64_t* p = d.data();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < 3; ++k) {
      const std::int64_t x = p[3 * i + k];
      if (x < 0 || static_cast<std::uint64_t>(x) >= bound)
        throw InvalidInput(detail::concat(name, "[", i, "][", k, "] = ", x, " is out of range (", bound, " vertices)"));
      t[i][k] = static_cast<std::uint32_t>(x);
    }
  return t;
}

py::array_t<double> points_array(const std::vector<Vec3>& p, bool single) {
  std::vector<double> flat(3 * p.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k) flat[3 * i + k] = p[i][static_cast<Eigen::Index>(k)];
  if (single) return owned(std::move(flat), {3});
  return owned(std::move(flat), {static_cast<py::ssize_t>(p.size()), 3});
}

std::vector<double> parameters_from(const Model& model, py::handle q, const std::vector<double>* start) {
  std::vector<double> out = start ? *start : model.defaults();
  const std::size_t k = model.parameters().size();
  if (q.is_none()) return out;
  if (py::isinstance<py::dict>(q)) {
    for (auto [key, value] : py::reinterpret_borrow<py::dict>(q)) {
      if (!py::isinstance<py::str>(key))
        throw InvalidInput(detail::concat("q: parameter names must be strings, got ",
                                          py::str(py::type::of(key)).cast<std::string>()));
      const std::string name = key.cast<std::string>();
      double x = 0;
      try {
        x = value.cast<double>();
      } catch (const py::cast_error&) {
        throw InvalidInput(detail::concat("q['", name, "']: expected a number"));
      }
      out[model.parameter(name)] = x;  // InvalidInput naming an unknown parameter
    }
    return out;
  }
  const DoubleArray d = as_doubles(q, "q", 1, -1);
  if (static_cast<std::size_t>(d.shape(0)) != k)
    throw InvalidInput(detail::concat("q: expected ", k, " parameters (the model's), got ", d.shape(0)));
  out.assign(d.data(), d.data() + k);
  return out;
}

py::dict parameters_dict(const Model& model, const std::vector<double>& q) {
  py::dict d;
  for (std::size_t k = 0; k < q.size() && k < model.parameters().size(); ++k) d[py::str(model.parameters()[k].name)] = q[k];
  return d;
}

py::tuple mesh_arrays(const Mesh& mesh) {
  std::vector<std::uint32_t> index(mesh.vertices_size(), Vertex::kInvalidIndex);
  std::vector<double> V;
  V.reserve(3 * mesh.n_vertices());
  const auto uv_attr = mesh.find_attribute<Vertex, Vec2>("v:uv");
  std::vector<double> uv;
  std::uint32_t next = 0;
  for (Vertex v : mesh.vertices()) {
    index[v.idx()] = next++;
    const Vec3& p = mesh.point(v);
    V.insert(V.end(), {p.x(), p.y(), p.z()});
    if (uv_attr) {
      const Vec2& t = (*uv_attr)[v];
      uv.insert(uv.end(), {t.x(), t.y()});
    }
  }
  std::vector<std::uint32_t> F;
  F.reserve(3 * mesh.n_faces());
  for (Face f : mesh.faces())
    for (Vertex v : mesh.vertices(f)) F.push_back(index[v.idx()]);
  const auto nv = static_cast<py::ssize_t>(next);
  const auto nf = static_cast<py::ssize_t>(F.size() / 3);
  py::object uv_out = py::none();
  if (uv_attr) uv_out = owned(std::move(uv), {nv, 2});
  return py::make_tuple(owned(std::move(V), {nv, 3}), owned(std::move(F), {nf, 3}), uv_out);
}

Mesh mesh_from_arrays(py::handle V, py::handle F, py::handle uv) {
  const std::vector<Vec3> points = as_vec3s(V, "V");
  if (py::array::ensure(V).ndim() != 2) throw InvalidInput("V: expected an (N, 3) array of vertex positions");
  const auto triangles = as_triangles(F, "F", points.size());
  std::vector<Vec2> uvs;
  if (!uv.is_none()) {
    uvs = as_vec2s(uv, "uv");
    if (uvs.size() != points.size())
      throw InvalidInput(detail::concat("uv: expected one (u,v) per vertex (", points.size(), "), got ", uvs.size()));
  }
  BuildOptions options;
  options.keep_isolated_vertices = true;  // so vertex i of the mesh is row i of V
  Mesh mesh;
  {
    py::gil_scoped_release release;
    try {
      mesh = build_mesh(points, triangles, options);
    } catch (const MeshInputError& e) {
      throw InvalidInput(detail::concat(e.element() == MeshInputError::Element::kVertex ? "V[" : "F[", e.index(),
                                        "]: ", e.what()));
    }
    if (!uvs.empty()) {
      auto a = mesh.add_attribute<Vertex, Vec2>("v:uv");
      for (std::size_t i = 0; i < uvs.size(); ++i) {
        if (!uvs[i].allFinite()) throw InvalidInput(detail::concat("uv[", i, "] is not finite"));
        a[Vertex(static_cast<std::uint32_t>(i))] = uvs[i];
      }
    }
  }
  return mesh;
}

}  // namespace adm::python
