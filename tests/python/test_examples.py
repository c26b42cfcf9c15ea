"""Each script of examples/python/ runs and writes what it says (run as a user would, with the
interpreter the module is built for)."""

import os
import subprocess

import pytest

import adm
from conftest import DATA, EXAMPLES, python

SCRIPTS = EXAMPLES / "python"


def run(script, *args, cwd):
    env = dict(os.environ)
    # The package this suite imports, by absolute path (the scripts run in another directory).
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(adm.__file__)))
    env["PYTHONPATH"] = os.pathsep.join([package_root, env.get("PYTHONPATH", "")])
    p = subprocess.run([python(), str(SCRIPTS / script), *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, timeout=600, env=env)
    assert p.returncode == 0, f"{script} failed:\n{p.stdout}\n{p.stderr}"
    return p.stdout


def test_adapt_face_plots_the_uv_mesh(tmp_path):
    out = run("adapt_face.py", "--out", tmp_path / "uv.png", cwd=tmp_path)
    assert "triangles" in out
    assert (tmp_path / "uv.png").read_bytes().startswith(b"\x89PNG")


def test_fit_photo_prints_the_expression(tmp_path):
    landmarks, truth = adm.vision.synthesize("pca", seed=3, noise=0.3)
    path = tmp_path / "l.json"
    landmarks.write(path)
    out = run("fit_photo.py", "--landmarks", path, "--json", tmp_path / "fit.json", cwd=tmp_path)
    assert "expression:" in out and "jaw_open" in out and "smile_left" in out
    assert (tmp_path / "fit.json").exists()


def test_fit_photo_on_a_photo(tmp_path):
    out = run("fit_photo.py", DATA / "face" / "photos" / "grace_hopper.jpg", cwd=tmp_path)
    assert "468 landmarks" in out and "expression:" in out


def test_export_gltf(tmp_path):
    out = run("export_gltf.py", "--out", tmp_path / "face.glb", cwd=tmp_path)
    assert "textured" in out
    mesh = adm.Mesh.read(tmp_path / "face.glb")
    assert mesh.n_faces > 0 and mesh.has_uv


def test_batch_fit_with_dask(tmp_path):
    pytest.importorskip("distributed")
    out = run("batch_fit_dask.py", "--synthetic", 8, "--workers", 2, "--csv", tmp_path / "fits.csv", cwd=tmp_path)
    assert "8 inputs on 2 workers" in out and "0 failed" in out
    assert len((tmp_path / "fits.csv").read_text().splitlines()) == 9
