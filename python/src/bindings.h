// The parts of the extension module adm._adm, one per area of the library.
#pragma once

#include <pybind11/pybind11.h>

namespace adm::python {

namespace py = pybind11;

void bind_mesh(py::module_& m);    // adm.Mesh, adm.rbmt (mesh.cpp)
void bind_model(py::module_& m);   // fields, adm.Model, adm.AdaptiveModel, the face (model.cpp)
void bind_vision(py::module_& m);  // landmarks, the detector, fitting (vision.cpp)

}  // namespace adm::python
