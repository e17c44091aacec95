"""Files written for real and read back: PLY, GLB, NPY, and mesh loading order."""
import os
import struct

import numpy as np
import pytest
import trimesh

import objao
from conftest import DATA


@pytest.fixture
def knight():
    return objao.load_mesh(os.path.join(DATA, "knight.off"))


@pytest.mark.parametrize("ext", ["ply", "glb", "npy"])
def test_roundtrip(tmp_path, knight, ext):
    ao = np.random.default_rng(1).random(len(knight.vertices)).astype(np.float32)
    path = tmp_path / f"out.{ext}"
    objao.save_ao(path, knight, ao)
    np.testing.assert_array_equal(objao.read_ao(path), ao)
    if ext != "npy":
        back = trimesh.load(path, process=False, force="mesh")
        # positions are stored as float32 by both formats
        np.testing.assert_allclose(back.vertices, knight.vertices, atol=1e-6)
        np.testing.assert_array_equal(back.faces, knight.faces)
        grey = np.asarray(back.visual.vertex_colors)[:, 0]
        np.testing.assert_array_equal(grey, np.round(ao * 255).astype(np.uint8))


def test_ply_has_meshlab_quality_property(tmp_path, knight):
    path = tmp_path / "q.ply"
    objao.save_ao(path, knight, np.full(len(knight.vertices), 0.5, np.float32), colors=False)
    header = path.read_bytes().split(b"end_header")[0].decode()
    assert "property float quality" in header and "property float ao" in header
    assert "red" not in header


def test_glb_has_ao_attribute(tmp_path, knight):
    path = tmp_path / "a.glb"
    objao.save_ao(path, knight, np.linspace(0, 1, len(knight.vertices)))
    data = path.read_bytes()
    length = struct.unpack("<I", data[12:16])[0]
    import json
    gltf = json.loads(data[20:20 + length])
    attrs = gltf["meshes"][0]["primitives"][0]["attributes"]
    assert "_AO" in attrs and "COLOR_0" in attrs


def test_obj_vertex_order_is_kept(tmp_path):
    # an OBJ whose faces visit vertices out of order, with a duplicate vertex
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nv 1 1 0\nf 3 1 2\nf 5 3 2\nf 4 2 3\n"
    p = tmp_path / "m.obj"
    p.write_text(text)
    m = objao.load_mesh(p)
    np.testing.assert_array_equal(m.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [1, 1, 0]])
    np.testing.assert_array_equal(m.faces, [[2, 0, 1], [4, 2, 1], [3, 1, 2]])


def test_failed_write_leaves_no_file(tmp_path, knight, monkeypatch):
    path = tmp_path / "x.ply"

    def broken(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(trimesh.Trimesh, "export", broken)
    with pytest.raises(OSError):
        objao.save_ao(path, knight, np.zeros(len(knight.vertices)))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("ext", ["ply", "glb"])
def test_bent_normals_roundtrip(tmp_path, knight, ext):
    rng = np.random.default_rng(2)
    ao = rng.random(len(knight.vertices)).astype(np.float32)
    bent = rng.normal(size=(len(knight.vertices), 3))
    bent = (bent / np.linalg.norm(bent, axis=1, keepdims=True)).astype(np.float32)
    path = tmp_path / f"b.{ext}"
    objao.save_ao(path, knight, ao, bent_normals=bent)
    np.testing.assert_array_equal(objao.read_ao(path), ao)
    np.testing.assert_array_equal(objao.read_bent_normals(path), bent)
    if ext == "ply":
        header = path.read_bytes().split(b"end_header")[0].decode()
        assert all(f"property float bent_{a}" in header for a in "xyz")
    # a file without them says so; .npy cannot hold them
    objao.save_ao(tmp_path / f"plain.{ext}", knight, ao)
    with pytest.raises(objao.MeshFileError, match="no bent normals"):
        objao.read_bent_normals(tmp_path / f"plain.{ext}")
    with pytest.raises(objao.MeshFileError, match=".npy holds the AO array alone"):
        objao.save_ao(tmp_path / "x.npy", knight, ao, bent_normals=bent)
    with pytest.raises(objao.InvalidMeshError, match="bent_normals must have shape"):
        objao.save_ao(tmp_path / "y.ply", knight, ao, bent_normals=bent[:-1])
    assert not (tmp_path / "x.npy").exists() and not (tmp_path / "y.ply").exists()


def test_bake_cli_writes_bent_normals(tmp_path):
    from objao.cli import main
    out = tmp_path / "k.ply"
    assert main(["bake", os.path.join(DATA, "knight.off"), "-o", str(out), "--bent-normals",
                 "-q"]) == 0
    knight = objao.load_mesh(os.path.join(DATA, "knight.off"))
    ao, bent = objao.ambient_occlusion(knight, bent_normals=True)
    np.testing.assert_allclose(objao.read_ao(out), ao, atol=1e-6)
    np.testing.assert_allclose(objao.read_bent_normals(out), bent, atol=1e-6)
    assert main(["bake", os.path.join(DATA, "knight.off"), "-o", str(tmp_path / "k.npy"),
                 "--bent-normals", "-q"]) == 2


def test_a_gltf_scene_loads_as_its_bake_joins_it(tmp_path):
    """load_mesh of a glTF scene gives the meshes in world space in node order,
    the order in which bake_file joins them and read_ao reads their AO back."""
    import asset_files

    doc, blob = asset_files.gltf_scene()
    asset_files.write_glb(tmp_path / "s.glb", doc, blob)
    mesh = objao.load_mesh(tmp_path / "s.glb")
    world = asset_files.world_scene()
    np.testing.assert_array_equal(mesh.vertices, np.vstack([w[0] for w in world]))
    objao.bake_file(tmp_path / "s.glb", tmp_path / "o.glb", normals="angle")
    np.testing.assert_array_equal(objao.read_ao(tmp_path / "o.glb"),
                                  objao.ambient_occlusion(mesh))
