"""adm — adaptive deformable models, for Python.

A C++20 library (this package binds it with pybind11) for surfaces that deform and re-mesh
themselves: deformation-field models over a normalized (u,v) domain, a half-edge mesh kept a
restricted 4-8 hierarchy by the stellar operators, a deformable face, and fitting that face to
2D landmarks. NumPy in, NumPy out. The API tour is docs/python.md; the C++ headers under
include/adm/ are the contracts the docstrings repeat.

    import adm
    model = adm.load_model("examples/models/bumps.json")
    am = adm.AdaptiveModel(model, strategy="contour", avg_error=1.5e-3)
    am.adapt()
    V, F, uv = am.arrays()

Modules: adm (meshes, fields, models, adaptive models), adm.face (the shipped face models),
adm.vision (landmarks, detection, fitting, batch fits on Dask).

Errors: adm.InvalidInput (a ValueError) for invalid input, with the C++ message; adm.IOError (an
OSError) when a file cannot be read or written; adm.TopologyError (a RuntimeError) for a broken
invariant. Long calls (adapt, set_parameters, fits, detection, file I/O) release the GIL.
"""

from ._adm import (  # noqa: F401  (the public names)
    AdaptiveModel,
    ConstantField,
    FalloffField,
    GridField,
    InvalidInput,
    IOError,
    Mesh,
    Model,
    Parameter,
    RbmtReport,
    TopologyError,
    VectorField,
    load_model,
    rbmt,
    scaled_field,
    sum_field,
)
from . import _adm
from . import face, vision  # noqa: E402,F401


def _public_module(names, module):
    # help() and repr() name the package a user imports, not the extension.
    for name in names:
        try:
            getattr(_adm, name).__module__ = module
        except (AttributeError, TypeError):
            pass


_public_module(["AdaptiveModel", "ConstantField", "FalloffField", "GridField", "InvalidInput", "IOError", "Mesh",
                "Model", "Parameter", "RbmtReport", "TopologyError", "VectorField", "FaceModels"], "adm")
_public_module(["Detector", "FitResult", "LandmarkModel", "Landmarks"], "adm.vision")

__version__ = "0.1.0"

__all__ = [
    "AdaptiveModel",
    "ConstantField",
    "FalloffField",
    "GridField",
    "InvalidInput",
    "IOError",
    "Mesh",
    "Model",
    "Parameter",
    "RbmtReport",
    "TopologyError",
    "VectorField",
    "face",
    "load_model",
    "rbmt",
    "scaled_field",
    "sum_field",
    "vision",
]
