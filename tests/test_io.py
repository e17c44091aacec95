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


# -- the format registries: what each format says it holds, it holds -----------

def test_every_ao_format_reads_back_what_it_was_given(tmp_path, knight):
    """Each registered AO format: written (by save_ao, or by a bake keeping an
    input of its family) and read back; bent normals where its flag says so,
    a clear error where not; colours and the mesh as its flags say."""
    from objao.io import formats
    rng = np.random.default_rng(3)
    n = len(knight.vertices)
    ao = rng.random(n).astype(np.float32)
    bent = rng.normal(size=(n, 3))
    bent = (bent / np.linalg.norm(bent, axis=1, keepdims=True)).astype(np.float32)
    assert set(formats.ao_formats()) >= {".ply", ".glb", ".gltf", ".obj", ".npy"}
    assert objao.io.AO_FORMATS == formats.ao_formats(writable=True)
    for ext in formats.ao_formats():
        fmt = formats.ao_format("X" + ext.upper())  # extensions compare in lower case
        assert fmt.extension == ext
        path = tmp_path / f"a{ext}"
        if fmt.write is not None:
            objao.save_ao(path, knight, ao, bent_normals=bent if fmt.bent_normals else None)
            np.testing.assert_array_equal(objao.read_ao(path), ao)
            if fmt.mesh:
                back = trimesh.load(path, process=False, force="mesh")
                np.testing.assert_array_equal(back.faces, knight.faces)
                grey = np.asarray(back.visual.vertex_colors)[:, 0]
                np.testing.assert_array_equal(grey, np.round(ao * 255).astype(np.uint8))
            else:
                assert np.load(path).shape == (n,)
        else:
            # only a bake of an input of its family writes it (the asset kept)
            assert fmt.keeps is not None
            source = tmp_path / f"in{ext}"
            knight.export(source)
            with pytest.raises(objao.InvalidOptionError, match="keeps a"):
                objao.bake_file(os.path.join(DATA, "knight.off"), path)
            objao.bake_file(source, path, bent_normals=fmt.bent_normals, normals="angle")
            expected = objao.ambient_occlusion(objao.load_mesh(source))
            np.testing.assert_allclose(objao.read_ao(path), expected, atol=1 / 255 if
                                       ext == ".obj" else 1e-6)  # OBJ: 8-bit colours
        if fmt.bent_normals:
            assert objao.read_bent_normals(path).shape == (n, 3)
            if fmt.write is not None:
                np.testing.assert_array_equal(objao.read_bent_normals(path), bent)
        else:
            with pytest.raises(objao.MeshFileError, match="no bent normals"):
                objao.read_bent_normals(path)
            if fmt.write is not None:
                with pytest.raises(objao.MeshFileError, match="bent normals have no place"):
                    objao.save_ao(tmp_path / f"b{ext}", knight, ao, bent_normals=bent)
                assert not (tmp_path / f"b{ext}").exists()
    with pytest.raises(objao.MeshFileError, match="use one of .ply, .glb, .npy"):
        objao.save_ao(tmp_path / "x.stl", knight, ao)


def test_frame_formats_round_trip_through_load_frames(tmp_path):
    from objao.io import formats
    frames = np.random.default_rng(4).normal(size=(3, 11, 3)).astype(np.float32)
    for ext in formats.frames_formats():
        fmt = formats.frames_format(f"f{ext}")
        path = tmp_path / f"f{ext}"
        if fmt.write is not None:
            fmt.write(path, frames)
        elif ext == ".npz":
            np.savez(path, frames=frames)
        else:
            np.save(path, frames)
        np.testing.assert_array_equal(objao.load_frames(path), frames)
    # a point cache states its times; an array holds only the frames' order
    assert formats.frames_format("a.pc2").time_samples and not formats.frames_format("a.npz").time_samples
    with pytest.raises(objao.MeshFileError, match="cannot read frames from"):
        objao.load_frames(tmp_path / "frames.abc")


def test_animation_formats_hold_what_they_say(tmp_path, knight):
    from objao.io import formats
    rng = np.random.default_rng(5)
    v, f = np.asarray(knight.vertices), np.asarray(knight.faces)
    frames = np.stack([v, v * 1.01])
    ao = rng.random((2, len(v))).astype(np.float32)
    bent = np.tile(np.float32([0, 0, 1]), (2, len(v), 1))
    for ext in formats.animation_formats():
        fmt = formats.animation_format(f"x{ext}")
        if fmt.missing() is not None:
            continue
        path = str(tmp_path / f"a{ext}")
        fmt.write(path, f, frames if fmt.positions else None, ao, 24.0, np.array([0, 5]),
                  bent if fmt.bent_normals else None)
        back = fmt.read(path)
        np.testing.assert_array_equal(back["ao"], ao)
        assert ("bent_normals" in back) == fmt.bent_normals
        assert ("frames" in back) == fmt.positions
        if fmt.positions:
            np.testing.assert_allclose(back["frames"], frames, rtol=1e-6)
        if fmt.time_samples:
            np.testing.assert_array_equal(back["time"], [0, 5])
        else:
            np.testing.assert_array_equal(back["frame"], [0, 5])
