"""Baking keeps the asset: PLY (binary and ASCII) and OBJ round trips of a
textured, normal-carrying, two-mesh scene keep every property, element and
line and add AO; outputs of other formats; file normals at seams; mutated
files of every format give named errors."""
import os
import warnings

import numpy as np
import pytest
import trimesh

import asset_files
import objao
from objao.errors import InvalidOptionError, MeshFileError
from test_assets import expected_ao, quiet_load, write_scene_files


@pytest.fixture
def scene_files(tmp_path):
    return write_scene_files(tmp_path)


# -- PLY --------------------------------------------------------------------------

def test_ply_bake_keeps_every_property_and_element(scene_files):
    src, out, _, _ = scene_files
    header, vertex, face = asset_files.ply_scene()
    record = objao.bake_file(src / "scene.ply", out / "baked.ply")
    assert record["kept"] and record["colored"] == 0  # the file names a texture
    data = (out / "baked.ply").read_bytes()
    head, body = data.split(b"end_header\n", 1)
    lines = head.decode().splitlines()
    # the header line for line, two properties added after the vertex's last
    at = header.index("property double confidence") + 1
    assert lines + ["end_header"] == header[:at] + ["property float quality",
                                                     "property float ao"] + header[at:]
    out_vertex = np.frombuffer(body, vertex.dtype.descr + [("quality", "<f4"), ("ao", "<f4")],
                               len(vertex))
    for name in vertex.dtype.names:
        np.testing.assert_array_equal(out_vertex[name], vertex[name])  # same type, same bits
    rest = body[out_vertex.nbytes:]
    assert rest == face.tobytes() + np.array([1.25], "<f4").tobytes()
    # the texture it names is copied beside it
    assert (out / "textures" / "checker.png").read_bytes() == asset_files.png()
    v = np.column_stack([vertex[a] for a in "xyz"]).astype(np.float64)
    n = np.column_stack([vertex[a] for a in ("nx", "ny", "nz")]).astype(np.float64)
    expected = expected_ao([(v, face["vertex_indices"].astype(np.int64), n)])
    np.testing.assert_array_equal(out_vertex["ao"], expected)
    np.testing.assert_array_equal(out_vertex["quality"], expected)
    np.testing.assert_array_equal(objao.read_ao(out / "baked.ply"), expected)
    loaded = quiet_load(out / "baked.ply", process=False)
    np.testing.assert_array_equal(loaded.vertices, v)
    np.testing.assert_array_equal(loaded.faces, face["vertex_indices"])
    # baked again: the AO properties are replaced, not doubled
    objao.bake_file(out / "baked.ply", out / "again.ply", colors=True)
    head2 = (out / "again.ply").read_bytes().split(b"end_header")[0].decode()
    assert head2.count("property float ao") == 1 and "property uchar red" in head2


def test_ascii_ply_bake_keeps_its_text(scene_files):
    src, out, _, _ = scene_files
    objao.bake_file(src / "ascii.ply", out / "ascii.ply")
    objao.bake_file(src / "scene.ply", out / "binary.ply")
    before = (src / "ascii.ply").read_bytes().split(b"\r\n")
    after = (out / "ascii.ply").read_bytes().split(b"\r\n")  # CRLF kept
    end = before.index(b"end_header")
    at = before.index(b"property double confidence") + 1
    assert after[:end + 3] == before[:at] + [b"property float quality", b"property float ao"] \
        + before[at:end + 1]
    body_before, body_after = before[end + 1:], after[end + 3:]
    vertex_count = int(before[4].split()[2])
    ao = objao.read_ao(out / "ascii.ply")
    for k in range(vertex_count):
        words = body_after[k].split()
        assert words[:-2] == body_before[k].split()  # every value's text kept
        assert np.float32(words[-1]) == ao[k] == np.float32(words[-2])
    assert body_after[vertex_count:] == body_before[vertex_count:]  # faces, camera
    # the same numbers as the binary file (the text is the float32 values' repr)
    np.testing.assert_array_equal(ao, objao.read_ao(out / "binary.ply"))
    quiet_load(out / "ascii.ply", process=False)


def test_ply_without_texture_gets_grey_colours(tmp_path):
    m = trimesh.creation.icosphere(subdivisions=2)
    m.export(tmp_path / "plain.ply")
    objao.bake_file(tmp_path / "plain.ply", tmp_path / "o.ply", normals="angle")
    loaded = quiet_load(tmp_path / "o.ply", process=False)
    ao = objao.read_ao(tmp_path / "o.ply")
    np.testing.assert_array_equal(ao, objao.ambient_occlusion(m.vertices, m.faces))
    np.testing.assert_array_equal(loaded.visual.vertex_colors[:, 0],
                                  np.round(ao * 255).astype(np.uint8))


def test_polygons_are_baked_as_fans(tmp_path):
    """Quads (PLY and OBJ): each polygon split into a fan of triangles for the
    AO, the file's faces kept as they were."""
    box = trimesh.creation.box(extents=[1, 1, 1])
    v = np.asarray(box.vertices)
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    tris = np.array([[q[0], q[k], q[k + 1]] for q in quads for k in (1, 2)])
    if trimesh.Trimesh(v, tris, process=False).volume < 0:
        quads = [q[::-1] for q in quads]
        tris = tris[:, ::-1]
    text = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n" \
        "property float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n"
    text += "".join(f"{x} {y} {z}\n" for x, y, z in v) + "".join(
        "4 " + " ".join(map(str, q)) + "\n" for q in quads)
    (tmp_path / "q.ply").write_text(text)
    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in v) + "".join(
        "f " + " ".join(str(i + 1) for i in q) + "\n" for q in quads)
    (tmp_path / "q.obj").write_text(obj)
    tris = np.array([[q[0], q[k], q[k + 1]] for q in quads for k in (1, 2)])
    expected = objao.ambient_occlusion(v, tris)
    for name in ("q.ply", "q.obj"):
        objao.bake_file(tmp_path / name, tmp_path / ("o" + name[1:]))
        np.testing.assert_array_equal(objao.read_ao(tmp_path / ("o" + name[1:])), expected)
    assert (tmp_path / "o.ply").read_text().splitlines()[-6:] == text.splitlines()[-6:]


# -- OBJ --------------------------------------------------------------------------

def test_obj_bake_keeps_every_line_and_adds_ao_as_colours(scene_files):
    src, out, _, _ = scene_files
    record = objao.bake_file(src / "scene.obj", out / "baked.obj")
    assert record["kept"]
    before = (src / "scene.obj").read_text().splitlines()
    after = (out / "baked.obj").read_text().splitlines()
    assert len(before) == len(after)
    values = []
    for b, a in zip(before, after):
        if b.startswith("v "):
            words = a.split()
            assert words[:4] == b.split() and words[4] == words[5] == words[6]
            values.append(np.float32(words[4]))
        else:
            assert a == b
    # the AO, from the file's own text
    v, vn, faces, fn = [], [], [], {}
    for line in before:
        w = line.split()
        if w[:1] == ["v"]:
            v.append([float(x) for x in w[1:4]])
        elif w[:1] == ["vn"]:
            vn.append([float(x) for x in w[1:4]])
        elif w[:1] == ["f"]:
            corners = [tuple(int(i) - 1 for i in c.split("/")) for c in w[1:]]
            faces.append([c[0] for c in corners])
            for c in corners:
                fn[c[0]] = c[2]
    v, vn = np.array(v), np.array(vn)
    n = vn[[fn[i] for i in range(len(v))]]
    expected = expected_ao([(v, np.array(faces), n)])
    np.testing.assert_array_equal(np.array(values), expected)
    np.testing.assert_array_equal(objao.read_ao(out / "baked.obj"), expected)
    # the material library and its texture are copied beside it
    assert (out / "scene.mtl").read_bytes() == (src / "scene.mtl").read_bytes()
    assert (out / "textures" / "checker.png").read_bytes() == asset_files.png()
    # trimesh reads it, materials, texture and all, as it reads the input
    # (trimesh warns on this input too with maintain_order=True)
    loaded = quiet_load(out / "baked.obj", process=False)
    assert sorted(loaded.geometry) == ["checker", "plain"]
    assert loaded.geometry["checker"].visual.material.image is not None


def test_obj_with_vertex_colours_needs_colors_true(tmp_path):
    m = trimesh.creation.icosphere(subdivisions=1)
    text = "".join(f"v {x} {y} {z} 1 0 0\n" for x, y, z in m.vertices) + "".join(
        f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.faces)
    (tmp_path / "c.obj").write_text(text)
    with pytest.raises(MeshFileError, match="already carry colours"):
        objao.bake_file(tmp_path / "c.obj", tmp_path / "o.obj")
    assert not (tmp_path / "o.obj").exists()
    objao.bake_file(tmp_path / "c.obj", tmp_path / "o.obj", colors=True)
    assert objao.read_ao(tmp_path / "o.obj").min() > 0.99  # a convex ball
    with pytest.raises(MeshFileError, match="nothing to write"):
        objao.bake_file(tmp_path / "c.obj", tmp_path / "p.obj", colors=False)
    with pytest.raises(InvalidOptionError, match="bent normals"):
        objao.bake_file(tmp_path / "c.obj", tmp_path / "p.obj", bent_normals=True)


# -- across formats, and the choices ---------------------------------------------

def test_other_outputs_are_new_meshes(scene_files):
    src, out, _, _ = scene_files
    expected = expected_ao(asset_files.world_scene())
    record = objao.bake_file(src / "scene.glb", out / "new.ply")
    assert not record["kept"]
    np.testing.assert_array_equal(objao.read_ao(out / "new.ply"), expected)
    objao.bake_file(src / "scene.glb", out / "ao.npy")
    np.testing.assert_array_equal(np.load(out / "ao.npy"), expected)
    with pytest.raises(InvalidOptionError, match="keeps a .gltf input"):
        objao.bake_file(src / "scene.ply", out / "x.gltf")
    with pytest.raises(InvalidOptionError, match="must end in"):
        objao.bake_file(src / "scene.ply", out / "x.stl")
    assert sorted(os.listdir(out)) == ["ao.npy", "new.ply"]


def test_file_normals_remove_seams(tmp_path):
    """A smooth sphere split along a seam (as UV unwrapping does), a floor under
    it and a box beside the seam: from the faces alone, the split vertices get
    one-sided normals, and the AO jumps across the seam (0.039 here); with the
    file's normals (auto) both sides have the same AO. The exact sum, so that
    only the normals differ: with the hemisphere cells, each copy's cells are
    also laid out from its own first edge (measured: a 0.023 jump remains
    with the file's normals, 0.035 without)."""
    from trimesh.remesh import subdivide_to_size
    m = trimesh.creation.uv_sphere(radius=0.5, count=[16, 16])
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    seam = np.flatnonzero((np.abs(v[:, 1]) < 1e-9) & (v[:, 0] > 1e-9) & (np.abs(v[:, 2]) < 0.49))
    copies = {int(i): len(v) + k for k, i in enumerate(seam)}
    f2 = f.copy()
    for row in np.flatnonzero(v[f].mean(axis=1)[:, 1] < 0):
        f2[row] = [copies.get(int(i), int(i)) for i in f[row]]
    n = trimesh.Trimesh(v, f, process=False).vertex_normals
    parts = [(np.vstack([v, v[seam]]), f2, np.vstack([n, n[seam]]))]
    for mesh, shift, edge in ((trimesh.creation.box(extents=[3, 3, 0.1]), [0, 0, -0.55], 0.3),
                              (trimesh.creation.box(extents=[0.6, 0.4, 1.2]), [0.5, 0.75, 0],
                               0.2)):
        pv, pf = subdivide_to_size(mesh.vertices + shift, mesh.faces, max_edge=edge)
        parts.append((pv, pf, trimesh.Trimesh(pv, pf, process=False).vertex_normals))
    base = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    allv = np.vstack([p[0] for p in parts])
    alln = np.vstack([p[2] for p in parts])
    allf = np.vstack([p[1] + b for p, b in zip(parts, base)])
    text = "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in allv.tolist()) + \
        "".join(f"vn {x!r} {y!r} {z!r}\n" for x, y, z in alln.tolist()) + \
        "".join("f " + " ".join(f"{i + 1}//{i + 1}" for i in tri) + "\n" for tri in allf)
    (tmp_path / "seam.obj").write_text(text)
    objao.bake_file(tmp_path / "seam.obj", tmp_path / "auto.obj", method="exact")
    objao.bake_file(tmp_path / "seam.obj", tmp_path / "faces.obj", normals="angle",
                    method="exact")
    auto, faces_only = (objao.read_ao(tmp_path / n) for n in ("auto.obj", "faces.obj"))
    split = np.array([copies[int(i)] for i in seam])
    assert np.abs(auto[seam] - auto[split]).max() == 0.0  # one place, one normal, one AO
    assert np.abs(faces_only[seam] - faces_only[split]).max() > 0.02
    np.testing.assert_array_equal(auto, expected_ao(parts, method="exact"))


@pytest.mark.parametrize("name", ["scene.glb", "scene.gltf", "scene.ply", "ascii.ply",
                                  "scene.obj"])
def test_mutated_files_give_named_errors(scene_files, name):
    """Random bytes changed, cut or inserted (a fixed seed): every failure is
    one of objao's errors (or a missing file), never an IndexError, a
    struct.error or a crash; what reads at all bakes to finite AO in [0, 1].
    (A longer run of 400 per format found nothing either.)"""
    import random

    src, out, _, _ = scene_files
    data = (src / name).read_bytes()
    rng = random.Random(name)
    target = out / ("baked" + os.path.splitext(name)[1])
    for trial in range(40):
        b = bytearray(data)
        if trial % 3 == 0:
            for _ in range(rng.randint(1, 20)):
                b[rng.randrange(len(b))] = rng.randrange(256)
        elif trial % 3 == 1:
            b = b[:rng.randrange(len(b))]
        else:
            i = rng.randrange(len(b))
            b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 30)))
        (src / ("m_" + name)).write_bytes(bytes(b))
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            try:
                objao.bake_file(src / ("m_" + name), target, opening_eps=1.0)
            except (objao.ObjaoError, FileNotFoundError):
                continue
        ao = objao.read_ao(target)
        assert np.isfinite(ao).all() and ao.min() >= 0 and ao.max() <= 1
