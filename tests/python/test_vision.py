"""adm.vision: landmarks in and out, fitting synthetic ground truth, the result's views, the
detector on a shipped photo, and the errors (include/adm/vision/*.h, docs/vision.md)."""

import gc
import json
import sys

import numpy as np
import pytest

import adm
from conftest import DATA, run_cli

PHOTO = DATA / "face" / "photos" / "astronaut.png"


@pytest.fixture(scope="module")
def case():
    landmarks, truth = adm.vision.synthesize("pca", seed=7, noise=0.5, max_yaw=20, max_pitch=10, max_roll=10,
                                             min_iod=120, max_iod=160)
    return landmarks, truth


def test_landmark_files_round_trip(tmp_path, case):
    landmarks, _ = case
    assert len(landmarks) == 468 and landmarks.n_present == 468 and landmarks.units == "px"
    path = tmp_path / "l.json"
    landmarks.write(path)
    back = adm.vision.Landmarks.read(path)
    np.testing.assert_array_equal(back.points, landmarks.points)
    doc = json.loads(path.read_text())
    assert doc["format"] == "adm-landmarks" and len(doc["points"]) == 468
    arr = landmarks.points[:, :2].copy()
    arr[5] = np.nan  # a missing landmark
    made = adm.vision.Landmarks.from_array(arr, width=landmarks.image_width, height=landmarks.image_height)
    assert made.n_present == 467 and not made.present[5]


def test_fit_recovers_the_truth(case):
    landmarks, truth = case
    r = adm.vision.fit(landmarks, model="pca")
    assert r.converged and r.n_used == 468
    assert abs(r.pose["yaw"] - truth["yaw"]) < 2 and abs(r.pose["roll"] - truth["roll"]) < 2
    # Half a pixel of noise: the residuals are about that, the expression close to the truth.
    assert r.rms < 1.5
    for name, value in r.expression.items():
        assert abs(value - truth["parameters"][name]) < 0.25, name
    assert set(r.parameters) == set(r.std) == set(r.names)
    assert all(np.isfinite(r.std[n]) and r.std[n] > 0 for n in r.free)
    assert r.pose["rotation"].shape == (3, 3)
    np.testing.assert_allclose(r.pose["rotation"] @ r.pose["rotation"].T, np.eye(3), atol=1e-9)
    assert json.loads(r.to_json())["format"] == "adm-fit"


def test_held_groups_and_fixed_values(case):
    landmarks, _ = case
    r = adm.vision.fit(landmarks, free="pose,camera,expression", fixed={"pca_0": 0.5})
    assert r.parameters["pca_0"] == 0.5 and "pca_0" not in r.free and np.isnan(r.std["pca_0"])


def test_same_fit_as_adm_fit(tmp_path, case):
    landmarks, _ = case
    path = tmp_path / "l.json"
    landmarks.write(path)
    run_cli("fit", "--landmarks", path, "--out", tmp_path / "out")
    cpp = json.loads((tmp_path / "out" / "fit.json").read_text())
    r = adm.vision.fit(path)
    for name, value in r.parameters.items():
        assert value == pytest.approx(cpp["parameters"][name], abs=1e-9), name
    assert r.rms == pytest.approx(cpp["residuals"]["rms"], rel=1e-9)


def test_result_views_outlive_the_result(case):
    landmarks, _ = case
    r = adm.vision.fit(landmarks)
    refs = sys.getrefcount(r)
    v = r.residuals
    assert sys.getrefcount(r) == refs + 1  # the view holds its owner ...
    del v
    assert sys.getrefcount(r) == refs  # ... and lets it go
    res, fitted, q = r.residuals, r.fitted, r.q
    assert res.shape == (468,) and fitted.shape == (468, 2) and q.shape == (len(r.names),)
    assert not res.flags.writeable and not fitted.flags.writeable
    expected = (res.copy(), fitted.copy())
    with pytest.raises(ValueError):
        res[0] = 1.0  # read-only
    del r
    gc.collect()
    np.testing.assert_array_equal(res, expected[0])
    np.testing.assert_array_equal(fitted, expected[1])


def test_errors(tmp_path, case):
    with pytest.raises(OSError):
        adm.vision.fit(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "adm-landmarks", "version": 1, "points": []}')
    with pytest.raises(ValueError, match="bad.json"):
        adm.vision.fit(bad)
    with pytest.raises(ValueError, match="free"):
        adm.vision.fit(case[0], free="pose,everything")
    with pytest.raises(ValueError, match="model 'nobody'"):
        adm.vision.fit(case[0], model="nobody")
    with pytest.raises(ValueError, match="Landmarks.from_array"):
        adm.vision.fit(np.zeros((468, 2)))
    with pytest.raises(ValueError, match=r"points: expected an \(N, 2\) or \(N, 3\)"):
        adm.vision.Landmarks.from_array(np.zeros((468, 4)), width=10, height=10)


def test_detect_a_photo_and_fit_it():
    landmarks = adm.vision.detect(PHOTO)
    assert landmarks.n_present == 468 and landmarks.faces >= 1
    assert 0 < landmarks.score <= 1
    r = adm.vision.fit(landmarks)
    assert r.converged and r.nme < 0.05
    with pytest.raises(ValueError):
        adm.vision.detect(DATA / "face" / "mesh_annotations.json")  # not an image


def test_track_a_still_head_pools_the_identity_and_reports_loss(case):
    """adm.vision.track over the same synthetic face seen 40 times, a gap of no face, then again:
    every face frame is tracked, the identity is pooled after identity_frames and held, the gap
    is reported lost, and the estimate stays near the truth (the same landmarks each frame)."""
    landmarks, truth = case
    frames = [landmarks] * 40 + [None] * 3 + [landmarks] * 5
    out = adm.vision.track(frames, model="pca", identity_frames=10)
    assert len(out) == len(frames)
    assert [f["tracked"] for f in out] == [True] * 40 + [False] * 3 + [True] * 5
    assert out[40]["status"] == "lost: no face"
    assert not out[5]["identity_held"] and out[20]["identity_held"]
    assert out[41]["parameters"] is not None  # predicted through the loss
    last = out[39]
    assert last["fit"] is not None and last["fit"].converged
    for name in ("jaw_open", "smile_left", "brow_raise_right"):
        assert abs(last["parameters"][name] - truth["parameters"][name]) < 0.1, name
    assert abs(last["pose"]["yaw"] - truth["yaw"]) < 2
    assert last["pose"]["rotation"].shape == (3, 3)
    assert np.isfinite(last["std"]["jaw_open"]) and last["std"]["jaw_open"] > 0
    # times: increasing only
    t = adm.vision.tracker("pca")
    t.track(landmarks, 1.0)
    with pytest.raises(ValueError, match="not after"):
        t.track(landmarks, 0.5)
    with pytest.raises(ValueError, match="filter"):
        adm.vision.tracker("pca", filter="kalmann")
    # the IMM filter's still model and the warm fits' bound (TrackerOptions), checked as in C++
    with pytest.raises(ValueError, match="drift"):
        adm.vision.tracker("pca", expression_drift=-1.0)
    with pytest.raises(ValueError, match="warm_iterations"):
        adm.vision.tracker("pca", warm_iterations=-1)
    bounded = adm.vision.tracker("pca", warm_iterations=1)
    first, second = bounded.track(landmarks, 0.0), bounded.track(landmarks, 1 / 30)
    assert first["fit"].iterations > 1 and second["fit"].iterations <= 1
