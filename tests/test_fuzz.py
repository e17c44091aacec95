"""A bounded fuzz run of the file readers: whatever the bytes, a reader either
returns valid arrays or raises objao's MeshFileError (a ValueError) - never a
crash or another exception. Inputs that once broke a reader are kept below."""
import numpy as np
import pytest
from hypothesis import given, strategies as st

import objao
from objao.errors import MeshFileError

READERS = {
    "pc2": objao.read_pc2, "mdd": objao.read_mdd, "ply": objao.load_mesh,
    "obj": objao.load_mesh, "off": objao.load_mesh, "stl": objao.load_mesh,
    "glb": objao.load_mesh, "npz": objao.load_frames,
}


def valid_bytes(ext, tmp_path):
    frames = np.random.default_rng(0).normal(size=(2, 4, 3))
    path = tmp_path / f"seed.{ext}"
    if ext == "pc2":
        objao.write_pc2(path, frames)
    elif ext == "mdd":
        objao.write_mdd(path, frames)
    elif ext == "npz":
        np.savez(path, frames=frames)
    else:
        import trimesh
        trimesh.creation.box().export(path)
    return path.read_bytes()


def run_reader(ext, data, tmp_path):
    path = tmp_path / f"fuzz.{ext}"
    path.write_bytes(data)
    try:
        out = READERS[ext](path)
    except (MeshFileError, objao.InvalidMeshError):
        return
    if ext in ("pc2", "mdd", "npz"):
        assert out.ndim == 3 and out.shape[2] == 3 and np.isfinite(out).all()
    else:
        assert len(out.vertices) and len(out.faces)
        assert np.isfinite(out.vertices).all()
        assert out.faces.min() >= 0 and out.faces.max() < len(out.vertices)


@pytest.mark.parametrize("ext", sorted(READERS))
@given(data=st.data())
def test_mutated_files(tmp_path_factory, ext, data):
    tmp = tmp_path_factory.mktemp("fuzz")
    seed = bytearray(valid_bytes(ext, tmp))
    how = data.draw(st.sampled_from(["flip", "truncate", "extend", "random"]))
    if how == "flip" and seed:
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(seed) - 1))
            seed[i] = data.draw(st.integers(0, 255))
    elif how == "truncate":
        seed = seed[:data.draw(st.integers(0, len(seed)))]
    elif how == "extend":
        seed += data.draw(st.binary(max_size=64))
    else:
        seed = bytearray(data.draw(st.binary(max_size=256)))
    run_reader(ext, bytes(seed), tmp)


# Regression inputs found by the fuzz run (kept so they stay fixed).
REGRESSIONS = [
    ("pc2", b"POINTCACHE2\x00" + b"\x01\x00\x00\x00" + b"\xff\xff\xff\x7f" + b"\x00" * 12),
    ("mdd", b"\x7f\xff\xff\xff\x00\x00\x00\x01"),
    ("ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\nnan\n"),
    ("obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("obj", b"v 0 0 0\nv 1 0 0\nf 1 2 9\n"),
    # an npz whose member is cut short: np.load opened it and failed only on reading
    ("npz", None),
]


@pytest.mark.parametrize("ext,data", REGRESSIONS)
def test_regressions(tmp_path, ext, data):
    if data is None:
        whole = valid_bytes(ext, tmp_path)
        data = whole[:60] + whole[-120:]  # keep the zip directory, lose the member's body
    run_reader(ext, data, tmp_path)
