// Conversions between NumPy arrays and adm's types for the Python module, and the rules they
// follow (docs/python.md, "Arrays"):
//   - inputs: any array-like of the right kind; numeric dtypes are converted to float64 (to
//     uint32 for indices, which must be integers), a non-contiguous array is copied; a wrong
//     shape, a wrong kind (strings, complex, float indices) or an out-of-range index is an
//     adm::InvalidInput (ValueError) whose message names the argument, e.g.
//     "F: expected an (N, 3) array, got shape (4, 2)";
//   - outputs: new arrays own their memory (a capsule holding the std::vector they were built
//     in: no copy after the computation), or are read-only views into an immutable C++ result
//     that keep the Python object owning it alive.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "adm/core/error.h"
#include "adm/core/types.h"
#include "adm/face/face_data.h"
#include "adm/field/model.h"
#include "adm/mesh/mesh.h"

namespace py = pybind11;

namespace adm::python {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// `obj` as a C-contiguous float64 array of `ndim` dimensions whose last dimension is `cols`
/// (cols < 0: any), converted if needed. \throws InvalidInput naming `name` otherwise.
DoubleArray as_doubles(py::handle obj, const std::string& name, py::ssize_t ndim, py::ssize_t cols);

/// Points (N, D) as Eigen vectors; a single point (D,) is accepted as N = 1 and `single` set.
std::vector<Vec2> as_vec2s(py::handle obj, const std::string& name, bool* single = nullptr);
std::vector<Vec3> as_vec3s(py::handle obj, const std::string& name, bool* single = nullptr);
/// One point of D = 2 or 3 coordinates.
Vec2 as_vec2(py::handle obj, const std::string& name);
Vec3 as_vec3(py::handle obj, const std::string& name);

/// (N, 3) integer indices, each in [0, bound). \throws InvalidInput naming `name` for a
/// non-integer dtype, a wrong shape, a negative index or one >= bound.
std::vector<std::array<std::uint32_t, 3>> as_triangles(py::handle obj, const std::string& name, std::size_t bound);

/// A new array owning `data` (moved into a capsule), of the given shape (C order).
template <class T>
py::array_t<T> owned(std::vector<T>&& data, std::vector<py::ssize_t> shape) {
  auto* held = new std::vector<T>(std::move(data));
  py::capsule owner(held, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, held->data(), owner);
}

/// A read-only view of memory owned by the Python object `owner` (kept alive by the view).
template <class T>
py::array_t<T> view(const T* data, std::vector<py::ssize_t> shape, std::vector<py::ssize_t> strides,
                    py::handle owner) {
  py::array_t<T> a(shape, strides, data, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

/// (N, 3) float64 from points (a copy into a new array).
py::array_t<double> points_array(const std::vector<Vec3>& p, bool single = false);

/// The parameter vector for `model` from None (the defaults, or `start` when given), a mapping
/// {name: value} (the others from the defaults or `start`), or a sequence of K numbers. Ranges
/// are checked by the model. \throws InvalidInput naming an unknown parameter or a wrong size.
std::vector<double> parameters_from(const Model& model, py::handle q, const std::vector<double>* start = nullptr);
/// {name: value} of q.
py::dict parameters_dict(const Model& model, const std::vector<double>& q);

/// The live vertices, faces and "v:uv" of a mesh compacted in index order (as io::write_mesh
/// writes them): V (N, 3) float64, F (M, 3) uint32, uv (N, 2) float64 or None. Copies.
py::tuple mesh_arrays(const Mesh& mesh);

/// The face data of an adm.FaceModels object (model.cpp). \throws a cast error otherwise.
const face::FaceData& face_data_of(py::handle face_models);

/// A mesh from arrays (build_mesh: every check of adm/mesh/build.h, messages naming V or F).
Mesh mesh_from_arrays(py::handle V, py::handle F, py::handle uv);

}  // namespace adm::python
