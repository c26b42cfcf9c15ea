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
  adm::python::bind_mesh(m);
  adm::python::bind_model(m);
  adm::python::bind_vision(m);
}
