"""The face case study [GVV §3.4, §6]: the shipped face models (adm/face/face_model.h).

    faces = adm.face.load()              # built once per process and cached
    faces.names                          # ['canonical', 'astronaut', 'hopper', 'pca']
    model = faces.model("hopper")        # an adm.Model
    faces.parameter_names("hopper")      # its parameters: the muscles, jaw_open (pca: pca_0, pca_1 too)
    base = faces.base_mesh()             # the base polyhedron in (u,v), RBMT form
    am = adm.AdaptiveModel(model, base, strategy="contour", avg_error=1e-3)

The data is $ADM_FACE_DATA if set, else the share/adm/face/ of an installed adm beside the
package (<prefix>/share/adm/face), else data/face/ of the source tree the module was built from.
"""

from __future__ import annotations

import os
import threading
from typing import Dict, Optional, Tuple

from ._adm import FaceModels as _FaceModels

__all__ = ["FaceModels", "load", "VARIANTS"]

#: The variants adm builds: one per person of data/face/ and the PCA face.
VARIANTS = ("canonical", "astronaut", "hopper", "pca")

def _share(name: str) -> Optional[str]:
    """<prefix>/share/adm/<name> of the tree this package is in: the build tree's
    (<build>/python/adm -> <build>/share/adm) or an install's
    (<prefix>/lib/python3.X/dist-packages/adm -> <prefix>/share/adm), if it exists."""
    here = os.path.dirname(os.path.abspath(__file__))
    for up in (2, 4):
        root = here
        for _ in range(up):
            root = os.path.dirname(root)
        candidate = os.path.join(root, "share", "adm", name)
        if os.path.isdir(candidate):
            return candidate
    return None


_cache: Dict[Tuple[str, int], "FaceModels"] = {}
_lock = threading.Lock()


class FaceModels:
    """The face models: every variant is a person's rest field (a geometry image) followed by
    the same muscles in (u,v), so the same parameters drive every person. Made by load()."""

    def __init__(self, native: _FaceModels):
        self._native = native
        self._models: Dict[str, object] = {}

    @property
    def native(self) -> _FaceModels:
        """The underlying adm._adm.FaceModels (what adm.vision.LandmarkModel takes)."""
        return self._native

    @property
    def names(self):
        """The variants' names: canonical, astronaut, hopper, pca."""
        return list(self._native.names)

    def model(self, name: str = "pca"):
        """The variant's adm.Model (built once; each call returns the same object, so do not
        modify it: Model.copy() first). ValueError for an unknown name."""
        if name not in self._models:
            self._models[name] = self._native.model(name)
        return self._models[name]

    def parameter_names(self, name: str = "pca"):
        """The variant's parameter names in model order."""
        return list(self.model(name).parameter_names)

    def description(self, name: str) -> str:
        return self._native.description(name)

    def texture(self, name: str) -> Optional[str]:
        """The variant's texture, a PNG in the face's (u,v) (None for canonical)."""
        t = self._native.texture(name)
        return None if t is None else str(t)

    @property
    def muscles(self):
        """The muscle parameters: the AddVector muscles, then jaw_open."""
        return list(self._native.muscles)

    @property
    def coefficients(self):
        """Each person's PCA coefficients (pca_0, pca_1), in standard deviations."""
        return self._native.coefficients

    @property
    def directory(self) -> str:
        return str(self._native.directory)

    def base_mesh(self, rbmt: bool = True):
        """The face's base mesh in (u,v), a new adm.Mesh: the constrained Delaunay triangulation
        with the mouth and the eyes as holes, in RBMT form (rbmt=False: the triangulation)."""
        return self._native.base_mesh(rbmt)

    def __repr__(self) -> str:
        return f"<adm.face.FaceModels: {', '.join(self.names)} from {self.directory}>"


def load(directory: Optional[str] = None, geometry_image: int = 512) -> FaceModels:
    """The face models built from the face data in `directory` (default: $ADM_FACE_DATA, else
    an installed share/adm/face, else the source tree's data/face/), with rest geometry images of geometry_image² samples.
    Built once per process and argument pair (a few seconds), then cached. Releases the GIL
    while building. OSError for missing data files, ValueError for inconsistent ones."""
    if directory is None and not os.environ.get("ADM_FACE_DATA"):
        directory = _share("face")
    key = (os.path.abspath(directory) if directory else "", int(geometry_image))
    with _lock:
        faces = _cache.get(key)
        if faces is None:
            faces = FaceModels(_FaceModels(directory, geometry_image))
            _cache[key] = faces
        return faces
