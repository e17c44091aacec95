"""Point caches and frame sequences, written for real and read back; objao animate."""
import os

import numpy as np
import pytest
import trimesh

import objao
from objao.cli import main
from objao.errors import MeshFileError
from conftest import DATA, SHARED_MESHES


@pytest.fixture
def frames(rng):
    return rng.normal(size=(5, 40, 3))


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_point_cache_roundtrip(tmp_path, frames, ext):
    path = tmp_path / f"a.{ext}"
    getattr(objao, f"write_{ext}")(path, frames)
    back = getattr(objao, f"read_{ext}")(path)
    np.testing.assert_allclose(back, frames.astype(np.float32), rtol=0, atol=0)
    np.testing.assert_allclose(objao.load_frames(path), back)


def test_pc2_header_layout(tmp_path, frames):
    # POINTCACHE2\\0, version 1, points, start, rate, samples: 32 bytes, then float32 xyz
    path = tmp_path / "a.pc2"
    objao.write_pc2(path, frames, start=3.0, sample_rate=0.5)
    data = path.read_bytes()
    assert data[:12] == b"POINTCACHE2" + bytes([0])
    assert np.frombuffer(data[12:20], "<i4").tolist() == [1, 40]
    assert np.frombuffer(data[20:28], "<f4").tolist() == [3.0, 0.5]
    assert np.frombuffer(data[28:32], "<i4").tolist() == [5]
    assert len(data) == 32 + 5 * 40 * 12


def test_lying_headers_and_truncation(tmp_path, frames):
    pc2 = tmp_path / "a.pc2"
    objao.write_pc2(pc2, frames)
    data = bytearray(pc2.read_bytes())
    data[16:20] = np.array([41], "<i4").tobytes()   # claims 41 points
    (tmp_path / "lie.pc2").write_bytes(bytes(data))
    with pytest.raises(MeshFileError, match="states 5 frames of 41 points"):
        objao.read_pc2(tmp_path / "lie.pc2")
    (tmp_path / "short.pc2").write_bytes(pc2.read_bytes()[:-7])
    with pytest.raises(MeshFileError, match="bytes"):
        objao.read_pc2(tmp_path / "short.pc2")
    (tmp_path / "junk.pc2").write_bytes(b"hello world, not a cache at all")
    with pytest.raises(MeshFileError, match="POINTCACHE2"):
        objao.read_pc2(tmp_path / "junk.pc2")
    mdd = tmp_path / "a.mdd"
    objao.write_mdd(mdd, frames)
    data = bytearray(mdd.read_bytes())
    data[0:4] = np.array([7], ">i4").tobytes()     # claims 7 frames
    (tmp_path / "lie.mdd").write_bytes(bytes(data))
    with pytest.raises(MeshFileError, match="states 7 frames"):
        objao.read_mdd(tmp_path / "lie.mdd")
    data = bytearray(mdd.read_bytes())
    data[0:4] = np.array([-2], ">i4").tobytes()
    (tmp_path / "neg.mdd").write_bytes(bytes(data))
    with pytest.raises(MeshFileError, match="-2 frames"):
        objao.read_mdd(tmp_path / "neg.mdd")
    with pytest.raises(FileNotFoundError):
        objao.read_mdd(tmp_path / "none.mdd")


def test_numbered_mesh_sequence(tmp_path):
    box = trimesh.creation.box()
    for k in (10, 2, 1):   # numeric order, not text order
        m = trimesh.Trimesh(box.vertices + [k, 0, 0], box.faces, process=False)
        m.export(tmp_path / f"frame_{k}.obj")
    got = objao.load_frames(str(tmp_path / "frame_*.obj"))
    assert got.shape == (3, 8, 3)
    np.testing.assert_allclose(got[:, 0, 0] - box.vertices[0, 0], [1, 2, 10], atol=1e-6)
    other = trimesh.creation.icosphere(subdivisions=0)
    other.export(tmp_path / "frame_11.obj")
    with pytest.raises(MeshFileError):
        objao.load_frames(str(tmp_path / "frame_*.obj"))


def test_frames_with_another_vertex_count(tmp_path, frames):
    objao.write_pc2(tmp_path / "a.pc2", frames)
    with pytest.raises(objao.InvalidMeshError, match="40 vertices but the mesh has 8"):
        objao.load_frames(tmp_path / "a.pc2", vertex_count=8)


def test_animate_cli_matches_the_solver(tmp_path, capsys):
    knight = objao.load_mesh(os.path.join(DATA, "knight.off"))
    v = np.asarray(knight.vertices)
    frames = np.stack([v + [0.02 * k, 0, 0] for k in range(3)])
    frames[2, :, 1] *= 1.1  # a deforming frame
    objao.write_mdd(tmp_path / "k.mdd", frames)
    out = tmp_path / "ao.npz"
    assert main(["animate", os.path.join(DATA, "knight.off"), str(tmp_path / "k.mdd"), "-o",
                 str(out)]) == 0
    assert "median" in capsys.readouterr().out
    data = np.load(out)
    assert data["ao"].shape == (3, len(v))
    assert "bent_normals" not in data.files  # not asked, not written
    solver = objao.HierarchicalAO(v, knight.faces)
    for k in range(3):
        np.testing.assert_allclose(data["ao"][k], solver.solve(frames[k].astype(np.float32)),
                                   atol=1e-6)


def test_animate_cli_errors(tmp_path, capsys):
    assert main(["animate", os.path.join(DATA, "knight.off"), str(tmp_path / "none.pc2"),
                 "-o", str(tmp_path / "x.npz")]) == 2
    assert "not found" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_animate_skinning_clip(tmp_path):
    clip = os.path.join(SHARED_MESHES, "elephant-anim.npz")
    if not os.path.exists(clip):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    mesh = os.path.join(SHARED_MESHES, "elephant.obj")
    out = tmp_path / "e.npz"
    assert main(["animate", mesh, clip, "-o", str(out), "--every", "228", "-q"]) == 0
    ao = np.load(out)["ao"]
    ref = np.load(os.path.join(SHARED_MESHES, "gt", "elephant-anim.cos.npz"))
    assert ao.shape[0] == 3
    for row, key in zip(ao, ("frame_000", "frame_228", "frame_456")):
        assert np.abs(row - ref[key]).mean() < 0.015


# USD: written for real with usd-core and read back both through objao and
# through pxr directly (skipped where usd-core is not installed)

def test_usd_animation_roundtrip(tmp_path, frames, rng):
    pxr = pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom
    faces = rng.integers(0, 40, size=(30, 3))
    ao = rng.random((5, 40)).astype(np.float32)
    bent = rng.normal(size=(5, 40, 3)).astype(np.float32)
    for ext in (".usda", ".usdc"):
        path = tmp_path / f"anim{ext}"
        objao.write_usd_animation(path, faces, frames, ao, fps=30, frame_index=[0, 2, 4, 6, 8],
                                  bent_normals=bent)
        back = objao.read_usd_animation(path)
        np.testing.assert_array_equal(back["faces"], faces)
        np.testing.assert_array_equal(back["frames"], frames.astype(np.float32))
        np.testing.assert_array_equal(back["ao"], ao)
        np.testing.assert_array_equal(back["bent_normals"], bent)
        assert back["time"].tolist() == [0, 2, 4, 6, 8] and back["fps"] == 30
        # what another USD reader sees: time samples of points and primvars:ao
        stage = Usd.Stage.Open(str(path))
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/objao/mesh"))
        assert mesh.GetPointsAttr().GetTimeSamples() == [0, 2, 4, 6, 8]
        primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("ao")
        assert primvar.GetInterpolation() == UsdGeom.Tokens.vertex
        np.testing.assert_array_equal(np.asarray(primvar.Get(Usd.TimeCode(4))), ao[2])
        # the extent holds the frame's points (checked by USD's own bound)
        lo, hi = np.asarray(mesh.GetExtentAttr().Get(Usd.TimeCode(6)))
        np.testing.assert_allclose(lo, frames[3].min(axis=0), rtol=1e-6)
        np.testing.assert_allclose(hi, frames[3].max(axis=0), rtol=1e-6)
    assert pxr is not None


def test_usd_bad_input(tmp_path, frames):
    pytest.importorskip("pxr")
    faces = np.array([[0, 1, 2]])
    with pytest.raises(objao.InvalidMeshError, match="must end in"):
        objao.write_usd_animation(tmp_path / "a.ply", faces, frames, np.zeros((5, 40)))
    with pytest.raises(objao.InvalidMeshError, match=r"ao must have shape \(5, 40\)"):
        objao.write_usd_animation(tmp_path / "a.usda", faces, frames, np.zeros((4, 40)))
    with pytest.raises(objao.InvalidMeshError, match="outside"):
        objao.write_usd_animation(tmp_path / "a.usda", [[0, 1, 40]], frames, np.zeros((5, 40)))
    bad = np.zeros((5, 40))
    bad[1, 3] = np.nan
    with pytest.raises(objao.InvalidMeshError, match="NaN"):
        objao.write_usd_animation(tmp_path / "a.usda", faces, frames, bad)
    assert not list(tmp_path.iterdir())  # nothing half-written
    (tmp_path / "junk.usda").write_text("this is not USD")
    with pytest.raises(MeshFileError):
        objao.read_usd_animation(tmp_path / "junk.usda")


def test_animate_cli_writes_usd(tmp_path):
    pytest.importorskip("pxr")
    knight = objao.load_mesh(os.path.join(DATA, "knight.off"))
    v = np.asarray(knight.vertices)
    frames = np.stack([v + [0.05 * k, 0, 0] for k in range(3)])
    objao.write_pc2(tmp_path / "k.pc2", frames)
    out = tmp_path / "k.usda"
    assert main(["animate", os.path.join(DATA, "knight.off"), str(tmp_path / "k.pc2"), "-o",
                 str(out), "--fps", "12", "-q", "--bent-normals"]) == 0
    back = objao.read_usd_animation(out)
    solver = objao.HierarchicalAO(v, knight.faces)
    _, bent = solver.solve(frames[1].astype(np.float32), bent_normals=True)
    np.testing.assert_allclose(back["bent_normals"][1], bent, atol=1e-6)
    np.testing.assert_array_equal(back["faces"], knight.faces)
    np.testing.assert_allclose(back["frames"], frames.astype(np.float32))
    solver = objao.HierarchicalAO(v, knight.faces)
    for k in range(3):
        np.testing.assert_allclose(back["ao"][k], solver.solve(frames[k].astype(np.float32)),
                                   atol=1e-6)
    assert back["fps"] == 12
