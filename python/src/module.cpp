// The extension module adm._adm; the package adm (python/adm/__init__.py) re-exports it.
//
// Exceptions: adm's hierarchy maps onto Python's built-in ones (STYLE.md habit 6), through
// subclasses that keep the C++ names:
//   adm::InvalidInput  (std::invalid_argument) -> adm.InvalidInput(ValueError)
//   adm::IOError       (std::runtime_error)    -> adm.IOError(OSError)
//   adm::TopologyError (std::logic_error)      -> adm.TopologyError(RuntimeError)
// with the C++ message as the text. Other std exceptions keep pybind11's mapping
// (std::invalid_argument -> ValueError, std::bad_alloc -> MemoryError, others -> RuntimeError).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>
#include <string>

#include "adm/core/error.h"
#include "bindings.h"

PYBIND11_MODULE(_adm, m) {
  namespace py = pybind11;
  m.doc() = "adm's C++ library (adaptive deformable models) for Python: see the package adm.";
  auto& invalid = py::register_exception<adm::InvalidInput>(m, "InvalidInput", PyExc_ValueError);
  auto& io_error = py::register_exception<adm::IOError>(m, "IOError", PyExc_OSError);
  auto& topology = py::register_exception<adm::TopologyError>(m, "TopologyError", PyExc_RuntimeError);
  invalid.attr("__doc__") =
      "Invalid input (a ValueError): a malformed file or array, an out-of-range value, a violated precondition.";
  io_error.attr("__doc__") = "A file could not be read or written (an OSError): missing, permissions, disk full.";
  topology.attr("__doc__") = "A broken invariant of a data structure (a RuntimeError): a bug, reported by validate().";
  // For the tests of this mapping: no public call can be made to break an invariant.
  m.def(
      "_raise",
      [](const std::string& kind, const std::string& message) {
        if (kind == "invalid") throw adm::InvalidInput(message);
        if (kind == "io") throw adm::IOError(message);
        if (kind == "topology") throw adm::TopologyError(message);
        throw std::invalid_argument("kind: expected invalid, io or topology");
      },
      py::arg("kind"), py::arg("message"), "Throws the C++ exception of `kind` (tests of the exception mapping).");
  adm::python::bind_mesh(m);
  adm::python::bind_model(m);
  adm::python::bind_vision(m);
}
