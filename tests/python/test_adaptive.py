"""adm.AdaptiveModel against the C++ results (`adm refine`, the same model and thresholds), the
counts the theory gives, re-adaptation, and the face (include/adm/adapt/*.h)."""

import numpy as np
import pytest

import adm
from conftest import BUMPS, run_cli


@pytest.mark.parametrize("strategy, py_options, cli_options", [
    ("contour", dict(avg_error=1.5e-3), ["--avg-error", "1.5e-3"]),
    ("normals", dict(angle=35), ["--angle", "35"]),
    ("contour", dict(avg_error=1e-3, max_error=5e-3, parameters={"bump": 0.9, "ridge": -0.5}),
     ["--avg-error", "1e-3", "--max-error", "5e-3", "--param", "bump=0.9", "--param", "ridge=-0.5"]),
])
def test_same_mesh_as_adm_refine(tmp_path, strategy, py_options, cli_options):
    out = tmp_path / "refined.obj"
    run_cli("refine", BUMPS, "--strategy", strategy, *cli_options, "--out", out)
    cpp = adm.Mesh.read(out)
    am = adm.AdaptiveModel(adm.load_model(BUMPS), strategy=strategy, **py_options)
    stats = am.adapt()
    assert stats["stop"] == "converged"
    V, F, uv = am.arrays()
    V2, F2, uv2 = cpp.to_arrays()
    assert (len(V), len(F)) == (cpp.n_vertices, cpp.n_faces)
    np.testing.assert_array_equal(F, F2)
    np.testing.assert_array_equal(uv, uv2)
    np.testing.assert_array_equal(V, V2)  # the OBJ keeps 17 significant digits: exact
    am.validate()


def test_uniform_depth_multiplies_the_faces_by_powers_of_two():
    model = adm.load_model(BUMPS)
    base_faces = adm.AdaptiveModel(model, strategy="uniform", depth=0).n_faces
    for depth in (1, 3):
        am = adm.AdaptiveModel(model, strategy="uniform", depth=depth)
        am.adapt()
        assert am.n_faces == base_faces * 2 ** depth
        assert am.max_level == depth


def test_set_parameters_takes_a_dict_or_an_array_and_readapts():
    model = adm.load_model(BUMPS)
    am = adm.AdaptiveModel(model, strategy="contour", avg_error=2e-3)
    am.adapt()
    flat = am.n_faces
    s = am.set_parameters({"bump": 1.0, "dent": 1.0})
    assert am.parameters["bump"] == 1.0 and am.parameters["dent"] == 1.0
    assert am.parameters["ridge"] == model.defaults()[model.parameter("ridge")]  # kept
    assert s["splits"] > 0 and am.n_faces > flat  # more relief, more faces
    am.set_parameters(model.defaults())
    assert am.parameters["dent"] == 0.0
    assert am.set_parameters(model.defaults())["splits"] == 0  # the same q again changes nothing
    with pytest.raises(ValueError, match="bump"):
        am.set_parameters({"bump": 7.0})
    with pytest.raises(ValueError, match="unknown"):
        am.set_parameters({"unknown": 1.0})
    assert am.parameters["dent"] == 0.0  # nothing changed
    am.validate()


def test_positions_are_the_model_at_the_vertices_uv():
    model = adm.load_model(BUMPS)
    q = {"bump": 0.8, "ridge": 0.3}
    am = adm.AdaptiveModel(model, strategy="normals", angle=30, parameters=q)
    am.adapt()
    V, F, uv = am.arrays()
    # Vertex positions come from float samples of the fields (SampledModel's bound, 1e-7 of the size).
    np.testing.assert_allclose(V, model.eval(q, uv), atol=1e-6)
    assert (F < len(V)).all()
    m = am.mesh()
    assert m.n_faces == len(F) and m.has_uv


def test_options_are_checked():
    model = adm.load_model(BUMPS)
    with pytest.raises(TypeError, match="unknown option 'avg_eror'"):
        adm.AdaptiveModel(model, strategy="contour", avg_eror=1e-3)
    with pytest.raises(TypeError, match="'angle'"):
        adm.AdaptiveModel(model, strategy="contour", angle=10)
    with pytest.raises(ValueError, match="strategy 'fancy'"):
        adm.AdaptiveModel(model, strategy="fancy")
    with pytest.raises(ValueError):
        adm.AdaptiveModel(model, strategy="contour", avg_error=-1.0)
    with pytest.raises(ValueError, match="no \\(u,v\\)|uv"):
        V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
        adm.AdaptiveModel(model, adm.Mesh.from_arrays(V, [[0, 1, 2]]))


def test_face_adapts_over_its_base(faces, face_base):
    assert faces.names == ["canonical", "astronaut", "hopper", "pca"]
    names = faces.parameter_names("hopper")
    assert "jaw_open" in names and all(m in names for m in faces.muscles)
    assert {"pca_0", "pca_1"} <= set(faces.parameter_names("pca"))
    model = faces.model("hopper")
    am = adm.AdaptiveModel(model, face_base, strategy="contour", avg_error=1e-3, max_level=6)
    am.adapt()
    closed = am.n_faces
    assert closed > face_base.n_faces
    s = am.set_parameters({"jaw_open": 0.7, "smile_left": 1.0, "smile_right": 1.0})
    assert s["splits"] + s["welds"] > 0
    V, F, uv = am.arrays()
    np.testing.assert_allclose(V, model.eval(am.parameters, uv), atol=1e-5)
    am.validate()


def test_an_adaptive_model_keeps_its_own_copy_of_the_model():
    model = adm.load_model(BUMPS)
    am = adm.AdaptiveModel(model, strategy="uniform", depth=2)
    model.add_parameter("later")  # changes the caller's model only
    del model
    import gc

    gc.collect()
    am.adapt()
    assert "later" not in am.parameters and am.model.n_parameters == 3
    am.validate()
