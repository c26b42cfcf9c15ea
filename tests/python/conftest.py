"""Fixtures of the Python suite (tests/python/, run by ctest in the release build: python.*).

ctest sets PYTHONPATH to <build>/python and ADM_CLI, ADM_SOURCE_DIR, ADM_TEST_OUTPUT; run by
hand from the repository's root:

    PYTHONPATH=build/release/python ADM_CLI=build/release/bin/adm /usr/bin/python3 -m pytest tests/python
"""

import os
import pathlib
import subprocess
import sys

import pytest

import adm

SOURCE = pathlib.Path(os.environ.get("ADM_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
DATA = SOURCE / "data"
EXAMPLES = SOURCE / "examples"
BUMPS = EXAMPLES / "models" / "bumps.json"


def cli() -> pathlib.Path:
    path = os.environ.get("ADM_CLI") or str(SOURCE / "build" / "release" / "bin" / "adm")
    if not os.path.exists(path):
        pytest.fail(f"the adm command is missing ({path}): build the release preset, or set ADM_CLI")
    return pathlib.Path(path)


def run_cli(*args, check=True):
    """Runs `adm ARGS...` and returns the CompletedProcess."""
    p = subprocess.run([str(cli()), *map(str, args)], capture_output=True, text=True, timeout=300)
    if check and p.returncode != 0:
        raise AssertionError(f"adm {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p


@pytest.fixture(scope="session")
def faces():
    """The shipped face models (built once per test process)."""
    return adm.face.load()


@pytest.fixture(scope="session")
def face_base(faces):
    return faces.base_mesh()


def grid_mesh(n=4, uv=True):
    """An n x n-cell grid of the unit square in the plane z = 0, two triangles per cell."""
    import numpy as np

    xs = np.linspace(0.0, 1.0, n + 1)
    V = np.array([[x, y, 0.0] for y in xs for x in xs])
    F = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i
            F += [[a, b, c], [a, c, d]]
    return V, np.array(F), (V[:, :2].copy() if uv else None)


def python() -> str:
    """The interpreter the module is built for (the one running the tests)."""
    return sys.executable
