"""Bad input gives a specific exception whose message names the problem."""
import numpy as np
import pytest
import trimesh

import objao
from objao.errors import InvalidMeshError, InvalidOptionError, MeshFileError

V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
F = np.array([[0, 1, 2], [0, 2, 3]])


def nan_vertices():
    v = V.copy()
    v[2, 1] = np.nan
    return v


def inf_vertices():
    v = V.copy()
    v[1, 0] = np.inf
    return v


CASES = [
    ("nan", lambda: objao.ambient_occlusion(nan_vertices(), F), InvalidMeshError, "NaN or inf"),
    ("inf", lambda: objao.ambient_occlusion(inf_vertices(), F), InvalidMeshError, "index 1"),
    ("face out of range", lambda: objao.ambient_occlusion(V, [[0, 1, 4]]), InvalidMeshError,
     "out of range"),
    ("negative face", lambda: objao.ambient_occlusion(V, [[0, -1, 2]]), InvalidMeshError,
     "negative"),
    ("non-integer faces", lambda: objao.ambient_occlusion(V, [[0, 1.5, 2]]), InvalidMeshError,
     "integer"),
    ("string faces", lambda: objao.ambient_occlusion(V, [["a", "b", "c"]]), InvalidMeshError,
     "integer"),
    ("quads", lambda: objao.ambient_occlusion(V, [[0, 1, 2, 3]]), InvalidMeshError, "(F, 3)"),
    ("2d vertices", lambda: objao.ambient_occlusion(V[:, :2], F), InvalidMeshError, "(V, 3)"),
    ("flat vertices", lambda: objao.ambient_occlusion(V.ravel(), F), InvalidMeshError, "(V, 3)"),
    ("no vertices", lambda: objao.ambient_occlusion(np.zeros((0, 3)), F), InvalidMeshError,
     "empty"),
    ("no faces", lambda: objao.ambient_occlusion(V, np.zeros((0, 3), int)), InvalidMeshError,
     "no triangles"),
    ("missing faces", lambda: objao.ambient_occlusion(V), InvalidMeshError, "faces are missing"),
    ("faces twice", lambda: objao.ambient_occlusion(trimesh.Trimesh(V, F), F), InvalidMeshError,
     "twice"),
    ("empty trimesh", lambda: objao.ambient_occlusion(trimesh.Trimesh()), InvalidMeshError,
     "empty"),
    ("object vertices", lambda: objao.ambient_occlusion(np.array([[1, 2, "x"]], dtype=object), F),
     InvalidMeshError, "numeric"),
    ("normals shape", lambda: objao.ambient_occlusion(V, F, normals=np.ones((3, 3))),
     InvalidMeshError, "one row per vertex"),
    ("zero normal", lambda: objao.ambient_occlusion(V, F, normals=np.zeros((4, 3))),
     InvalidMeshError, "zero-length"),
    ("nan normal", lambda: objao.ambient_occlusion(V, F, normals=np.full((4, 3), np.nan)),
     InvalidMeshError, "normals contain NaN"),
    ("unknown method", lambda: objao.ambient_occlusion(V, F, method="magic"), InvalidOptionError,
     "unknown method"),
    ("zero rays", lambda: objao.ambient_occlusion(V, F, rays=0), InvalidOptionError, "rays"),
    ("float rays", lambda: objao.ambient_occlusion(V, F, rays=2.5), InvalidOptionError, "rays"),
    ("negative seed", lambda: objao.ambient_occlusion(V, F, seed=-1), InvalidOptionError, "seed"),
    ("negative max_distance", lambda: objao.ambient_occlusion(V, F, max_distance=-1),
     InvalidOptionError, "max_distance"),
    ("nan max_distance", lambda: objao.ambient_occlusion(V, F, max_distance=float("nan")),
     InvalidOptionError, "max_distance"),
    ("bad falloff", lambda: objao.ambient_occlusion(V, F, falloff="cubic"), InvalidOptionError,
     "falloff"),
    ("negative offset", lambda: objao.ambient_occlusion(V, F, offset=-1e-3), InvalidOptionError,
     "offset"),
    ("zero workers", lambda: objao.ambient_occlusion(V, F, workers=0), InvalidOptionError,
     "workers"),
    ("bad weighting", lambda: objao.vertex_normals(V, F, weighting="random"), InvalidMeshError,
     "weighting"),
]


@pytest.mark.parametrize("name,call,exc,words", CASES, ids=[c[0] for c in CASES])
def test_bad_input_raises_named_error(name, call, exc, words):
    with pytest.raises(exc) as info:
        call()
    assert words in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        objao.load_mesh(tmp_path / "nope.obj")


def test_garbage_file(tmp_path):
    p = tmp_path / "junk.ply"
    p.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99999\n" + b"\x00" * 7)
    with pytest.raises(MeshFileError, match="junk.ply"):
        objao.load_mesh(p)


def test_unknown_extension(tmp_path):
    p = tmp_path / "m.xyzzy"
    p.write_text("hello")
    with pytest.raises(MeshFileError):
        objao.load_mesh(p)


def test_directory_is_not_a_mesh(tmp_path):
    with pytest.raises(MeshFileError, match="directory"):
        objao.load_mesh(tmp_path)


def test_save_wrong_length_and_format(tmp_path):
    with pytest.raises(InvalidMeshError, match="shape"):
        objao.save_ao(tmp_path / "a.ply", V, np.zeros(3), faces=F)
    with pytest.raises(InvalidMeshError, match="NaN"):
        objao.save_ao(tmp_path / "a.ply", V, np.full(4, np.nan), faces=F)
    with pytest.raises(MeshFileError, match="use one of"):
        objao.save_ao(tmp_path / "a.stl", V, np.zeros(4), faces=F)
    with pytest.raises(FileNotFoundError, match="folder"):
        objao.save_ao(tmp_path / "missing" / "a.ply", V, np.zeros(4), faces=F)
    assert list(tmp_path.iterdir()) == []


def test_read_ao_without_attribute(tmp_path):
    p = tmp_path / "plain.ply"
    trimesh.Trimesh(V, F, process=False).export(p)
    with pytest.raises(MeshFileError, match="no AO vertex attribute"):
        objao.read_ao(p)
