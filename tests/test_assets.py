"""Baking keeps the asset: GLB and glTF round trips of a textured,
normal-carrying, two-mesh scene keep every attribute bit for bit and add AO
(PLY and OBJ: test_assets_ply_obj.py, which uses the helpers here).

The input files are written by tests/asset_files.py (numpy, json, struct), the
outputs read back by code of these tests, by trimesh and by pygltflib (and by
the Khronos glTF validator where node and its gltf-validator package are
installed), never only by objao's own readers.
"""
import copy
import json
import logging
import shutil
import struct
import subprocess
import warnings

import numpy as np
import pytest
import trimesh

import asset_files
import objao
from objao.errors import InvalidOptionError, MeshFileError

pygltflib = pytest.importorskip("pygltflib")

_DTYPES = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


# -- reading glTF back, independently of objao ---------------------------------

def read_gltf(path):
    """(document, {buffer index: bytes}) of a .glb or .gltf, by hand."""
    data = path.read_bytes()
    buffers = {}
    if data[:4] == b"glTF":
        n = struct.unpack_from("<I", data, 12)[0]
        doc = json.loads(data[20:20 + n])
        if len(data) > 20 + n:
            m = struct.unpack_from("<I", data, 20 + n)[0]
            buffers[0] = data[28 + n:28 + n + m]
    else:
        doc = json.loads(data)
    import base64
    import urllib.parse
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            continue
        if uri.startswith("data:"):
            buffers[i] = base64.b64decode(uri.split(",", 1)[1])
        else:
            buffers[i] = (path.parent / urllib.parse.unquote(uri)).read_bytes()
    return doc, buffers


def accessor_elements(doc, buffers, index):
    """The bytes of each element of an accessor, (count, element size) uint8."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_DTYPES[acc["componentType"]])
    size = dtype.itemsize * _WIDTH[acc["type"]]
    stride = view.get("byteStride", size)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    raw = np.frombuffer(buffers[view["buffer"]], np.uint8)
    rows = start + stride * np.arange(acc["count"])[:, None] + np.arange(size)
    return raw[rows]


def accessor_values(doc, buffers, index):
    acc = doc["accessors"][index]
    dtype = np.dtype(_DTYPES[acc["componentType"]])
    raw = accessor_elements(doc, buffers, index)
    return np.frombuffer(raw.tobytes(), dtype).reshape(acc["count"], -1)


def undo_bake(doc_in, doc_out):
    """The output document less what a bake adds: its accessors, the _AO,
    COLOR_0 and _BENT_NORMAL attributes it added, the mesh copies for
    instanced meshes; and less buffers, bufferViews and images, which a GLB
    made from a .gltf holds in other places (their bytes are compared apart).
    What is left must be the input document."""
    out = copy.deepcopy(doc_out)
    n_acc, n_meshes = len(doc_in["accessors"]), len(doc_in["meshes"])
    out["accessors"] = out["accessors"][:n_acc]
    for node, before in zip(out["nodes"], doc_in["nodes"]):
        if "mesh" in node and node["mesh"] >= n_meshes:
            node["mesh"] = before["mesh"]
    out["meshes"] = out["meshes"][:n_meshes]
    for mesh, before in zip(out["meshes"], doc_in["meshes"]):
        for prim, prim_before in zip(mesh["primitives"], before["primitives"]):
            for name in ("_AO", "COLOR_0", "_BENT_NORMAL"):
                if name not in prim_before["attributes"]:
                    prim["attributes"].pop(name, None)
    for key in ("buffers", "bufferViews", "images"):
        out.pop(key)
    return out


def without_storage(doc):
    return {k: v for k, v in doc.items() if k not in ("buffers", "bufferViews", "images")}


def image_bytes(path, doc, buffers):
    image = doc["images"][0]
    if "uri" in image:
        return (path.parent / image["uri"]).read_bytes()
    view = doc["bufferViews"][image["bufferView"]]
    return buffers[view["buffer"]][view["byteOffset"]:view["byteOffset"] + view["byteLength"]]


def expected_ao(parts, **options):
    """AO of the joined world-space parts with their own unit normals."""
    v = np.vstack([p[0] for p in parts])
    base = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    f = np.vstack([p[1] + b for p, b in zip(parts, base)])
    n = np.vstack([p[2] for p in parts])
    return objao.ambient_occlusion(v, f, normals=n / np.linalg.norm(n, axis=1, keepdims=True),
                                   **options)


def quiet_load(path, **kw):
    """trimesh.load, failing on any warning or logged warning."""
    records = []

    class Catch(logging.Handler):
        def emit(self, record):
            records.append(record)
    handler = Catch(level=logging.WARNING)
    logger = logging.getLogger("trimesh")
    logger.addHandler(handler)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loaded = trimesh.load(path, **kw)
    finally:
        logger.removeHandler(handler)
    assert not records, [r.getMessage() for r in records]
    return loaded


def khronos_report(path):
    """The Khronos glTF validator's report, or a skip where it is not installed
    (node, and the npm package gltf-validator on NODE_PATH)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the Khronos validator is not run")
    script = """
const v = require('gltf-validator'), fs = require('fs'), p = require('path');
const f = process.argv[1];
v.validateBytes(new Uint8Array(fs.readFileSync(f)), {uri: p.basename(f),
  externalResourceFunction: (u) => new Promise((ok, no) => fs.readFile(
    p.resolve(p.dirname(f), decodeURIComponent(u)), (e, d) => e ? no(e.toString()) :
    ok(new Uint8Array(d))))}).then((r) => console.log(JSON.stringify(r.issues)));
"""
    r = subprocess.run([node, "-e", script, str(path)], capture_output=True, text=True,
                       timeout=120)
    if "Cannot find module 'gltf-validator'" in r.stderr:
        pytest.skip("the npm package gltf-validator is not on NODE_PATH")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def write_scene_files(tmp_path):
    """The scene in every format, in tmp_path/src; an empty tmp_path/out."""
    src = tmp_path / "src"
    src.mkdir()
    doc, blob = asset_files.gltf_scene()
    asset_files.write_glb(src / "scene.glb", doc, blob)
    asset_files.write_gltf(src / "scene.gltf", doc, blob)
    asset_files.write_ply(src / "scene.ply")
    asset_files.write_ply_ascii(src / "ascii.ply")
    asset_files.write_obj(src / "scene.obj")
    (tmp_path / "out").mkdir()
    return src, tmp_path / "out", doc, blob


@pytest.fixture
def scene_files(tmp_path):
    return write_scene_files(tmp_path)


# -- glTF and GLB ---------------------------------------------------------------

@pytest.mark.parametrize("source, target", [("scene.glb", "baked.glb"),
                                            ("scene.gltf", "baked.gltf"),
                                            ("scene.glb", "baked.gltf"),
                                            ("scene.gltf", "baked.glb")])
def test_gltf_bake_keeps_every_attribute_and_adds_ao(scene_files, source, target):
    src, out, doc_in, blob = scene_files
    record = objao.bake_file(src / source, out / target)
    assert record["kept"] and record["parts"] == 3 and record["vertices"] == 366 + 2 * 162
    path = out / target
    doc, buffers = read_gltf(path)

    # nothing of the input changed: the document less the bake's additions is
    # the input; every byte of every input accessor, and of the texture, is
    # there again
    doc_src, buffers_src = read_gltf(src / source)
    assert undo_bake(doc_src, doc) == without_storage(doc_src)
    for k in range(len(doc_in["accessors"])):
        np.testing.assert_array_equal(accessor_elements(doc, buffers, k),
                                      accessor_elements(doc_src, buffers_src, k))
    assert image_bytes(path, doc, buffers) == asset_files.png()
    if target.endswith(".glb"):
        # a GLB holds everything: one buffer, the BIN chunk, and no file uri
        assert len(doc["buffers"]) == 1 and "uri" not in doc["buffers"][0]
        assert all("uri" not in i for i in doc["images"])
    if source[-4:] == target[-4:]:  # the same container: even the views stay
        n = len(doc_src["bufferViews"])
        assert doc["bufferViews"][:n] == doc_src["bufferViews"]
        assert doc["images"] == doc_src["images"]
    if target.endswith(".gltf") and source.endswith(".gltf"):
        # written to another folder: the files it refers to are copied beside it
        assert doc["buffers"][0]["uri"] == "scene_data.bin"
        assert (out / "scene_data.bin").read_bytes() == (src / "scene_data.bin").read_bytes()
        assert (out / "textures" / "checker.png").read_bytes() == asset_files.png()

    # the AO: one _AO per node's mesh, as the joined world-space scene gives it
    # (exact transforms, the file's normals: bit for bit)
    world = asset_files.world_scene()
    expected = expected_ao(world)
    floor_p, ball_p = (doc["meshes"][m]["primitives"][0] for m in (0, 1))
    copy_mesh = doc["nodes"][3]["mesh"]
    assert copy_mesh == len(doc_in["meshes"])  # the second instance's own entry
    copy_p = doc["meshes"][copy_mesh]["primitives"][0]
    got = [accessor_values(doc, buffers, p["attributes"]["_AO"])[:, 0]
           for p in (floor_p, ball_p, copy_p)]
    np.testing.assert_array_equal(np.concatenate(got), expected)
    np.testing.assert_array_equal(objao.read_ao(path), expected)
    # the floor is shadowed by the balls: darker than alone
    alone = expected_ao(world[:1])
    assert (alone - got[0]).max() > 0.1 and np.all(got[0] <= alone + 1e-6)
    assert not np.array_equal(got[1], got[2])  # two instances, two results
    # COLOR_0 only where there was neither colour nor material: the balls
    assert "COLOR_0" not in floor_p["attributes"]
    for p, ao in ((ball_p, got[1]), (copy_p, got[2])):
        colours = accessor_values(doc, buffers, p["attributes"]["COLOR_0"])
        assert doc["accessors"][p["attributes"]["COLOR_0"]]["normalized"]
        np.testing.assert_array_equal(colours[:, 0], np.round(ao * 255).astype(np.uint8))
        np.testing.assert_array_equal(colours[:, 3], 255)

    # other readers open it without a warning and see the same data
    loaded = quiet_load(path)
    assert sorted(loaded.graph.nodes_geometry) == ["ball", "ball copy", "floor"]
    floor = loaded.geometry[loaded.graph["floor"][1]]
    fv, ff, fn, fuv, _ = asset_files.floor_mesh()
    np.testing.assert_array_equal(floor.vertices, fv)
    # trimesh turns glTF's texture coordinates (v down) into its own (v up)
    np.testing.assert_allclose(floor.visual.uv, np.column_stack([fuv[:, 0], 1 - fuv[:, 1]]),
                               atol=1e-7)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g = pygltflib.GLTF2().load(str(path))
    from pygltflib.validator import validate
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "pygltf.utils.validator is a provisional")
        validate(g)  # raises on what it finds wrong
    assert len(g.meshes) == 3 and g.materials[0].name == "checker"


def test_gltf_output_passes_the_khronos_validator(scene_files):
    src, out, _, _ = scene_files
    for source in ("scene.glb", "scene.gltf"):
        before = khronos_report(src / source)
        assert before["numErrors"] == 0 and before["numWarnings"] == 0, before["messages"]
        for target in ("k.glb", "k.gltf"):
            objao.bake_file(src / source, out / target, bent_normals=True)
            report = khronos_report(out / target)
            assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]
            # no hint or info that the input had not (the .gltf input has an
            # unused buffer view, its image's in the GLB, which stays)
            assert {(m["code"], m.get("pointer")) for m in report["messages"]} <= \
                {(m["code"], m.get("pointer")) for m in before["messages"]}, report["messages"]


def test_gltf_colors_options_and_bent_normals(scene_files):
    src, out, doc_in, _ = scene_files
    objao.bake_file(src / "scene.glb", out / "all.glb", colors=True, bent_normals=True)
    doc, buffers = read_gltf(out / "all.glb")
    floor = doc["meshes"][0]["primitives"][0]["attributes"]
    assert "COLOR_0" in floor  # asked for: on the textured floor too
    ao = accessor_values(doc, buffers, floor["_AO"])[:, 0]
    bent = accessor_values(doc, buffers, floor["_BENT_NORMAL"])
    np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(objao.read_bent_normals(out / "all.glb")[:len(ao)], bent)
    objao.bake_file(src / "scene.glb", out / "none.glb", colors=False)
    doc, _ = read_gltf(out / "none.glb")
    assert all("COLOR_0" not in p["attributes"] for m in doc["meshes"] for p in m["primitives"])
    # baking a baked file again: its COLOR_0 (grey, a colour now) is kept, and
    # with colors=True moved to COLOR_1 beside the new one
    objao.bake_file(out / "all.glb", out / "again.glb", colors=True)
    doc2, buffers2 = read_gltf(out / "again.glb")
    ball = doc2["meshes"][1]["primitives"][0]["attributes"]
    assert ball["COLOR_1"] == doc["meshes"][1]["primitives"][0]["attributes"].get(
        "COLOR_0", ball["COLOR_1"])
    with pytest.raises(InvalidOptionError, match="colors"):
        objao.bake_file(src / "scene.glb", out / "x.glb", colors="some")


def test_mirrored_node_keeps_the_outside_out(tmp_path):
    """A node that mirrors its mesh turns its triangles' winding (glTF): the
    bake must turn it back, or a closed mesh's receivers look inside it."""
    doc, blob = asset_files.gltf_scene()
    doc["nodes"][2] = {"name": "ball", "mesh": 1, "scale": [-1.0, 1.0, 1.0],
                       "translation": [0.25, -0.25, 0.7]}
    asset_files.write_glb(tmp_path / "m.glb", doc, blob)
    objao.bake_file(tmp_path / "m.glb", tmp_path / "o.glb")
    world = asset_files.world_scene()
    bv, bf, bn, _, _ = asset_files.ball_mesh()
    flip = np.array([-1.0, 1.0, 1.0])
    mirrored = (bv.astype(np.float64) * flip + [0.25, -0.25, 0.7],
                bf.reshape(-1, 3).astype(np.int64)[:, ::-1], bn.astype(np.float64) * flip)
    expected = expected_ao([world[0], mirrored, world[2]])
    np.testing.assert_array_equal(objao.read_ao(tmp_path / "o.glb"), expected)
    ball = expected[len(world[0][0]):len(world[0][0]) + len(bv)]
    assert ball.max() > 0.99  # the ball's top is open (inside out it would be 0)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.update(extensionsRequired=["KHR_draco_mesh_compression"]), "draco"),
    (lambda d: d["meshes"][0]["primitives"][0].update(indices=99), "accessors 99"),
    (lambda d: d["meshes"][1]["primitives"][0].update(mode=0) or
     d["meshes"][0]["primitives"][0].update(mode=1), "no triangle mesh"),
    (lambda d: d["asset"].update(version="1.0"), "only 2.0"),
    (lambda d: d["nodes"][0].update(children=[1, 2, 3, 0]), "appears twice"),
])
def test_bad_gltf_files(tmp_path, edit, words):
    doc, blob = asset_files.gltf_scene()
    edit(doc)
    asset_files.write_glb(tmp_path / "bad.glb", doc, blob)
    with pytest.raises(MeshFileError, match=words):
        objao.bake_file(tmp_path / "bad.glb", tmp_path / "o.glb")
    assert not (tmp_path / "o.glb").exists()


def test_truncated_glb(tmp_path):
    doc, blob = asset_files.gltf_scene()
    asset_files.write_glb(tmp_path / "s.glb", doc, blob)
    data = (tmp_path / "s.glb").read_bytes()
    (tmp_path / "t.glb").write_bytes(data[:len(data) // 2])
    with pytest.raises(MeshFileError, match="truncated"):
        objao.bake_file(tmp_path / "t.glb", tmp_path / "o.glb")


def _append(doc, blob, array, component, typ):
    """An accessor for ``array`` added to a test document (its own buffer view)."""
    data = np.ascontiguousarray(array).tobytes()
    pad = -len(blob) % 4
    blob += b"\0" * pad
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
    blob += data
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1,
                             "componentType": component, "count": len(array), "type": typ})
    doc["buffers"][0]["byteLength"] = len(blob)
    return len(doc["accessors"]) - 1, blob


def test_morph_targets_and_skins_are_baked_as_drawn(tmp_path):
    """Morph targets at the mesh's default weights; a skinned mesh at its bind
    pose (joint transforms times inverse bind matrices; the node's own transform
    is ignored, as glTF says)."""
    doc, blob = asset_files.gltf_scene()
    bv, bf, bn, _, _ = asset_files.ball_mesh()
    lift = np.tile(np.float32([0.0, 0.0, 0.4]), (len(bv), 1))
    target, blob = _append(doc, blob, lift, 5126, "VEC3")
    doc["meshes"][1]["primitives"][0]["targets"] = [{"POSITION": target}]
    doc["meshes"][1]["weights"] = [0.5]
    # the copy skinned to one joint, a node half a unit along +x and up 1
    doc["nodes"].append({"name": "joint", "translation": [0.5, 0.0, 1.0]})
    doc["nodes"][0]["children"].append(4)
    joints, blob = _append(doc, blob, np.zeros((len(bv), 4), np.uint8), 5121, "VEC4")
    weights, blob = _append(doc, blob, np.tile(np.float32([1, 0, 0, 0]), (len(bv), 1)),
                            5126, "VEC4")
    ibm, blob = _append(doc, blob, np.eye(4, dtype=np.float32).reshape(1, 16), 5126, "MAT4")
    doc["skins"] = [{"joints": [4], "inverseBindMatrices": ibm}]
    skinned = copy.deepcopy(doc["meshes"][1])
    skinned["primitives"][0]["attributes"].update(JOINTS_0=joints, WEIGHTS_0=weights)
    del skinned["weights"], skinned["primitives"][0]["targets"]
    doc["meshes"].append(skinned)
    doc["nodes"][3].update(mesh=2, skin=0)
    asset_files.write_glb(tmp_path / "m.glb", doc, blob)
    parts = objao.assets.read_asset(tmp_path / "m.glb").parts
    ball = asset_files.BALL_MATRIX
    morphed = (bv.astype(np.float64) + 0.5 * lift) @ ball[:3, :3].T + ball[:3, 3]
    np.testing.assert_allclose(parts[1].vertices, morphed, atol=1e-12)
    np.testing.assert_allclose(parts[2].vertices, bv.astype(np.float64) + [0.5, 0.0, 1.0],
                               atol=1e-12)
    np.testing.assert_allclose(parts[2].normals, bn / np.linalg.norm(bn, axis=1,
                                                                     keepdims=True),
                               atol=1e-12)
    objao.bake_file(tmp_path / "m.glb", tmp_path / "o.glb")
    world = asset_files.world_scene()
    expected = expected_ao([world[0], (parts[1].vertices, world[1][1], world[1][2]),
                            (parts[2].vertices, world[2][1], bn.astype(np.float64))])
    np.testing.assert_array_equal(objao.read_ao(tmp_path / "o.glb"), expected)
