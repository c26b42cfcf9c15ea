"""adm.Mesh: arrays in and out, the file formats, the stellar operators, adm.rbmt, and the
errors for bad arrays and bad files (include/adm/mesh/*.h, include/adm/io/mesh_io.h)."""

import gc
import pathlib

import numpy as np
import pytest

import adm
from conftest import DATA, grid_mesh

FACE_OBJ = DATA / "face" / "canonical_face_468.obj"


def test_from_arrays_round_trip():
    V, F, uv = grid_mesh(3)
    m = adm.Mesh.from_arrays(V, F, uv)
    assert (m.n_vertices, m.n_faces) == (16, 18)
    V2, F2, uv2 = m.to_arrays()
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(F2, F)
    np.testing.assert_array_equal(uv2, uv)
    assert V2.dtype == np.float64 and F2.dtype == np.uint32 and uv2.shape == (16, 2)
    m.validate()


def test_conversions_of_dtype_and_layout():
    V, F, _ = grid_mesh(2)
    # int32 indices, float32 positions, a Fortran-ordered copy, nested lists: all converted.
    m = adm.Mesh.from_arrays(np.asfortranarray(V.astype(np.float32)), F.astype(np.int32).tolist())
    assert m.n_faces == 8 and not m.has_uv
    assert m.to_arrays()[2] is None


def test_info_counts_follow_topology():
    V, F, uv = grid_mesh(4)
    info = adm.Mesh.from_arrays(V, F, uv).info()
    assert info["vertices"] == 25 and info["faces"] == 32
    assert info["edges"] == 25 + 32 - 1  # a disc: V - E + F = 1
    assert info["euler_characteristic"] == 1 and info["boundary_loops"] == 1 and not info["closed"]
    assert info["has_uv"] and "v:uv" in info["vertex_attributes"]


@pytest.mark.parametrize("bad, message", [
    (dict(V=np.zeros((4, 2))), r"V: expected an \(N, 3\) array, got shape \(4, 2\)"),
    (dict(V=np.array(["a", "b", "c"])), "V: expected a real numeric array"),
    (dict(F=np.array([[0, 1, 2.0]])), "F: expected an integer array"),
    (dict(F=np.array([[0, 1]])), r"F: expected an \(N, 3\) array"),
    (dict(F=np.array([[0, 1, 7]])), r"F\[0\]\[2\] = 7 is out of range \(4 vertices\)"),
    (dict(F=np.array([[0, 1, -1]])), r"F\[0\]\[2\] = -1 is out of range"),
    (dict(F=np.array([[0, 1, 1]])), r"F\[0\]"),
    (dict(uv=np.zeros((3, 2))), "uv: expected one"),
    (dict(V=np.array([[0, 0, 0], [1, 0, 0], [0, 1, np.nan], [1, 1, 0]])), r"V\[2\]"),
    (dict(V=None), "V: expected an array, got None"),
])
def test_bad_arrays_are_value_errors_naming_the_argument(bad, message):
    args = dict(V=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]), F=np.array([[0, 1, 2], [1, 3, 2]]),
                uv=None)
    args.update(bad)
    with pytest.raises(ValueError, match=message) as e:
        adm.Mesh.from_arrays(args["V"], args["F"], args["uv"])
    assert isinstance(e.value, adm.InvalidInput)


def test_non_manifold_input_is_refused():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0]])
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # edge 0-1 in three triangles
    with pytest.raises(ValueError, match="F"):
        adm.Mesh.from_arrays(V, F)


@pytest.mark.parametrize("ext", [".obj", ".ply", ".glb", ".gltf"])
def test_every_format_round_trips(tmp_path, ext):
    m = adm.Mesh.read(FACE_OBJ)
    path = tmp_path / f"face{ext}"
    m.write(path)
    back = adm.Mesh.read(path)
    assert (back.n_vertices, back.n_faces) == (m.n_vertices, m.n_faces)
    V, F, uv = m.to_arrays()
    V2, F2, uv2 = back.to_arrays()
    np.testing.assert_array_equal(F2, F)
    if ext in (".glb", ".gltf"):  # glTF stores 32-bit floats
        np.testing.assert_allclose(V2, V, rtol=0, atol=1e-5)
        np.testing.assert_allclose(uv2, uv, rtol=0, atol=1e-6)
    else:
        np.testing.assert_array_equal(V2, V)
        np.testing.assert_array_equal(uv2, uv)


def test_ascii_ply_and_svg(tmp_path):
    m = adm.Mesh.read(FACE_OBJ)
    m.write(tmp_path / "a.ply", ascii=True)
    assert (tmp_path / "a.ply").read_bytes().startswith(b"ply\nformat ascii")
    m.write(tmp_path / "w.svg")
    m.write(tmp_path / "xy.svg", space="xy")
    assert b"<svg" in (tmp_path / "w.svg").read_bytes()
    with pytest.raises(ValueError, match="space 'uvw'"):
        m.write(tmp_path / "bad.svg", space="uvw")


def test_bad_files(tmp_path):
    with pytest.raises(OSError) as e:
        adm.Mesh.read(tmp_path / "missing.obj")
    assert isinstance(e.value, adm.IOError) and "missing.obj" in str(e.value)
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(ValueError, match="bad.obj"):
        adm.Mesh.read(bad)
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a gltf at all")
    with pytest.raises(ValueError, match="junk.glb"):
        adm.Mesh.read(junk)
    with pytest.raises(ValueError):
        adm.Mesh.read(FACE_OBJ).write(tmp_path / "face.xyz")
    with pytest.raises(OSError):
        adm.Mesh.read(FACE_OBJ).write(tmp_path / "no" / "such" / "dir" / "face.obj")


def _rotated_to_min(F):
    F = np.asarray(F)
    k = F.argmin(axis=1)
    return np.array([np.roll(t, -i) for t, i in zip(F, k)])


def test_edge_split_and_weld_are_inverses():
    V, F, uv = grid_mesh(3)
    m = adm.Mesh.from_arrays(V, F, uv)
    before = m.to_arrays()
    chi = m.info()["euler_characteristic"]
    interior = [e for e in m.edges() if not m.is_boundary_edge(int(e))]
    boundary = [e for e in m.edges() if m.is_boundary_edge(int(e))]
    e = int(interior[0])
    a, b = m.edge_vertices(e)
    w = m.edge_split(e)
    assert m.n_faces == 18 + 2 and m.valence(w) == 4  # an interior edge's 2 faces become 4
    np.testing.assert_allclose(m.point(w), (V[a] + V[b]) / 2)
    assert m.info()["euler_characteristic"] == chi
    m.validate()
    assert m.can_edge_weld(w)
    m.edge_weld(w)
    m.validate()
    m.garbage_collection()
    after = m.to_arrays()
    np.testing.assert_array_equal(after[0], before[0])
    # The same triangles, each possibly rotated (mesh.h: when the split edge was not its first).
    np.testing.assert_array_equal(_rotated_to_min(after[1]), _rotated_to_min(before[1]))
    wb = m.edge_split(int(boundary[0]), p=[9, 9, 9])
    assert m.n_faces == 18 + 1 and m.is_boundary_vertex(wb)  # a boundary edge's face becomes 2
    np.testing.assert_array_equal(m.point(wb), [9, 9, 9])


def test_face_split_and_weld():
    V, F, uv = grid_mesh(2)
    m = adm.Mesh.from_arrays(V, F, uv)
    c = m.face_split(0)
    assert m.n_faces == 10 and m.valence(c) == 3
    np.testing.assert_allclose(m.point(c), V[F[0]].mean(axis=0))
    m.validate()
    m.face_weld(c)
    assert m.n_faces == 8
    m.validate()


def test_operators_refuse_dead_or_bad_elements():
    V, F, uv = grid_mesh(2)
    m = adm.Mesh.from_arrays(V, F, uv)
    with pytest.raises(ValueError, match="edge 1000 is not a live edge"):
        m.edge_split(1000)
    with pytest.raises(ValueError, match="out of range"):
        m.edge_split(-1)
    with pytest.raises(ValueError, match="cannot be welded"):
        m.edge_weld(4)  # the grid's centre: valence 6... (whatever its valence, not weldable here)
    w = m.edge_split(0)
    m.edge_weld(w)
    with pytest.raises(ValueError, match=f"vertex {w} is not a live vertex"):
        m.edge_weld(w)
    assert not m.can_edge_weld(w) and not m.can_edge_split(10_000)


def test_rbmt_counts_follow_the_split_rule():
    m = adm.Mesh.read(FACE_OBJ)
    for method in ("matching", "greedy"):
        out, r = adm.rbmt(m, method=method)
        k, b, u = r.interior_splits, r.boundary_splits, r.face_splits
        assert 2 * k + b + u == m.n_faces
        assert out.n_faces == r.faces_out == 4 * k + 2 * b + 3 * u
        assert out.n_vertices == m.n_vertices + k + b + u
        assert r.optimal == (u == 0)
        out.validate()
        assert r.to_dict()["faces_out"] == out.n_faces
    assert m.n_faces == 898  # the input is not changed
    again, r2 = adm.rbmt(out)
    assert r2.already_rbmt and again.n_faces == out.n_faces
    with pytest.raises(ValueError, match="method 'best'"):
        adm.rbmt(m, method="best")


def test_arrays_outlive_their_mesh():
    m = adm.Mesh.read(FACE_OBJ)
    V, F, uv = m.to_arrays()
    expected = V.sum()
    del m
    gc.collect()
    assert V.sum() == expected and F.max() == 467 and uv.shape == (468, 2)
    V[0, 0] = 1.0  # arrays that own their memory are writable, and change nothing else


def test_help_reads_like_the_header():
    doc = adm.Mesh.edge_split.__doc__
    assert "Stellar edge split" in doc and "Inverse: edge_weld" in doc
    assert "half-edge" in adm.Mesh.__doc__


@pytest.mark.parametrize("kind, python_type, adm_type", [
    ("invalid", ValueError, adm.InvalidInput),
    ("io", OSError, adm.IOError),
    ("topology", RuntimeError, adm.TopologyError),
])
def test_cpp_exceptions_map_to_python_ones(kind, python_type, adm_type):
    from adm import _adm

    with pytest.raises(python_type, match="^the C\\+\\+ message$") as e:
        _adm._raise(kind, "the C++ message")
    assert type(e.value) is adm_type
