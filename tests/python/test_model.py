"""Fields and models: evaluation, Jacobians, parameters, models built from NumPy arrays and
saved (include/adm/field/*.h, include/adm/io/model_io.h)."""

import gc
import pathlib

import numpy as np
import pytest

import adm
from conftest import BUMPS


def test_load_model_parameters_are_named_records():
    model = adm.load_model(BUMPS)
    params = model.parameters
    assert len(params) == model.n_parameters > 0
    assert [p.name for p in params] == model.parameter_names
    for p in params:
        assert p.min <= p.default <= p.max
    np.testing.assert_array_equal(model.defaults(), [p.default for p in params])


def test_eval_shapes_and_parameters_as_dict_or_array():
    model = adm.load_model(BUMPS)
    uv = np.random.default_rng(1).uniform(0.05, 0.95, size=(50, 2))
    p = model.eval(None, uv)
    assert p.shape == (50, 3) and p.dtype == np.float64
    assert model.eval(None, uv[0]).shape == (3,)
    name = model.parameter_names[0]
    lo, hi = model.parameters[0].min, model.parameters[0].max
    q = model.defaults()
    q[0] = hi
    np.testing.assert_array_equal(model.eval({name: hi}, uv), model.eval(q, uv))
    with pytest.raises(ValueError, match="nonexistent"):
        model.eval({"nonexistent": 1.0}, uv)
    with pytest.raises(ValueError, match="q: expected"):
        model.eval([0.0] * (model.n_parameters + 1), uv)
    with pytest.raises(ValueError, match=name):
        model.eval({name: hi + 10 * (hi - lo) + 1}, uv)
    with pytest.raises(ValueError, match=r"uv: expected an \(N, 2\) array"):
        model.eval(None, np.zeros((4, 3)))


def test_jacobian_matches_central_differences():
    model = adm.load_model(BUMPS)
    uv = np.random.default_rng(2).uniform(0.1, 0.9, size=(20, 2))
    q = model.defaults() + 0.1 * np.array([p.max - p.min for p in model.parameters])
    J = model.jacobian(q, uv)
    assert J.shape == (20, 3, model.n_parameters)
    h = 1e-6
    for k in range(model.n_parameters):
        dq = np.zeros_like(q)
        dq[k] = h
        numeric = (model.eval(q + dq, uv) - model.eval(q - dq, uv)) / (2 * h)
        np.testing.assert_allclose(J[:, :, k], numeric, atol=1e-6)


def _built_model():
    """p = R(u,v) + a * D(u,v) + b * bump: a grid rest field from NumPy, a constant and a falloff."""
    H, W = 9, 11
    v, u = np.meshgrid(np.linspace(0, 1, H), np.linspace(0, 1, W), indexing="ij")
    samples = np.stack([u, v, 0.1 * np.sin(3 * u) * v], axis=-1)
    model = adm.Model()
    model.add_parameter("a", default=0.0, min=-1.0, max=1.0)
    model.add_parameter("b", default=0.0, min=0.0, max=2.0, description="a bump")
    rest = adm.GridField(samples, interpolation="bicubic")
    node = model.add_constant(rest, name="rest")
    node = model.add_vector(node, "a", adm.ConstantField([0, 0, 0.2]))
    bump = adm.FalloffField([[0.5, 0.5]], 0.25, [0, 0, 1.0])
    model.add_vector(node, 1, bump, name="bump")
    return model, samples, bump


def test_a_model_built_from_arrays_evaluates_its_definition():
    model, samples, bump = _built_model()
    H, W = samples.shape[:2]
    i, j = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    uv = np.stack([j / (W - 1), i / (H - 1)], axis=-1).reshape(-1, 2)
    # A grid reproduces its samples at their (u,v); the constant adds a * 0.2 in z.
    np.testing.assert_allclose(model.eval({"a": 0.5}, uv), samples.reshape(-1, 3) + [0, 0, 0.1], atol=1e-12)
    # The falloff's weight is 1 on its region and 0 beyond the radius.
    assert bump.weight([0.5, 0.5]) == 1.0 and bump.weight([0.9, 0.9]) == 0.0
    centre = model.eval({"b": 2.0}, [0.5, 0.5]) - model.eval(None, [0.5, 0.5])
    np.testing.assert_allclose(centre, [0, 0, 2.0], atol=1e-12)


def test_save_and_load_give_the_same_model(tmp_path):
    model, _, _ = _built_model()
    path = tmp_path / "built.json"
    model.save(path)
    assert (tmp_path / "built.rest.exr").exists()
    back = adm.load_model(path)
    assert back.parameter_names == ["a", "b"]
    uv = np.random.default_rng(3).uniform(0, 1, size=(100, 2))
    q = {"a": -0.3, "b": 1.2}
    np.testing.assert_array_equal(back.eval(q, uv), model.eval(q, uv))  # bit for bit (docs/model-format.md)


def test_grid_field_views_and_errors(tmp_path):
    samples = np.random.default_rng(4).normal(size=(5, 6, 3))
    g = adm.GridField(samples, interpolation="bilinear", mask=np.ones((5, 6)))
    view = g.samples
    assert not view.flags.writeable
    np.testing.assert_array_equal(view, samples)
    del g
    gc.collect()
    np.testing.assert_array_equal(view, samples)  # the view keeps the field alive
    g = adm.GridField(samples)
    g.write(tmp_path / "g.exr")
    np.testing.assert_array_equal(adm.GridField.read(tmp_path / "g.exr").samples, samples)
    with pytest.raises(ValueError, match=r"samples: expected an \(N, M, 3\) array"):
        adm.GridField(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="interpolation 'cubic'"):
        adm.GridField(samples, interpolation="cubic")
    masked = np.ones((5, 6))
    masked[2, 3] = 0
    with pytest.raises(ValueError):
        adm.GridField(samples, mask=masked).eval([3 / 5, 2 / 4])
    with pytest.raises(OSError):
        adm.GridField.read(tmp_path / "none.exr")


def test_bad_model_files(tmp_path):
    with pytest.raises(OSError):
        adm.load_model(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "adm-model", "version": 1, "parameters": [}')
    with pytest.raises(ValueError, match="bad.json"):
        adm.load_model(bad)
    with pytest.raises(ValueError):
        adm.Model().save(tmp_path / "empty.json")  # a model without nodes


def test_every_name_of_the_extension_has_a_stub_and_a_docstring():
    import re

    from adm import _adm

    stub = (pathlib.Path(adm.__file__).parent / "_adm.pyi").read_text()
    names = [n for n in dir(_adm) if not n.startswith("__")]
    assert [n for n in names if not re.search(rf"\b(class|def) {re.escape(n)}\b", stub)] == []
    assert [n for n in names if not (getattr(_adm, n).__doc__ or "").strip()] == []
    assert (pathlib.Path(adm.__file__).parent / "py.typed").exists()
