"""A bounded fuzz run of the file readers: whatever the bytes, a reader either
returns valid arrays or raises objao's MeshFileError (a ValueError) - never a
crash or another exception. Inputs that once broke a reader are kept below.

The unmutated seed files are read back first (a reader that rejected every
file would pass the fuzz run), and a few mutations that keep a file valid
must still load."""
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


FRAMES = np.random.default_rng(0).normal(size=(2, 4, 3))


def valid_bytes(ext, tmp_path):
    frames = FRAMES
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


@pytest.mark.parametrize("ext", sorted(READERS))
def test_unmutated_seed_files_read_back(tmp_path, ext):
    import trimesh
    seed = valid_bytes(ext, tmp_path)
    path = tmp_path / f"back.{ext}"
    path.write_bytes(seed)
    out = READERS[ext](path)
    if ext in ("pc2", "mdd"):
        np.testing.assert_array_equal(out, FRAMES.astype(np.float32))
    elif ext == "npz":
        np.testing.assert_array_equal(out, FRAMES)
    else:
        box = trimesh.creation.box()
        assert len(out.faces) == len(box.faces)
        # the box's corners, whatever order a format keeps (STL keeps a soup)
        got = np.unique(np.round(np.asarray(out.vertices, float), 6), axis=0)
        np.testing.assert_allclose(got, np.unique(np.asarray(box.vertices), axis=0), atol=1e-6)


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_a_changed_coordinate_still_reads(tmp_path, ext):
    # the last bytes of a point cache are its last coordinate: another finite
    # value there is still a valid file, and reads back with that value
    data = bytearray(valid_bytes(ext, tmp_path))
    order = "<f4" if ext == "pc2" else ">f4"
    data[-4:] = np.array([1.5], order).tobytes()
    (tmp_path / f"changed.{ext}").write_bytes(bytes(data))
    out = READERS[ext](tmp_path / f"changed.{ext}")
    assert out[-1, -1, -1] == 1.5
    np.testing.assert_array_equal(out.reshape(-1)[:-1], FRAMES.astype(np.float32).reshape(-1)[:-1])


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
