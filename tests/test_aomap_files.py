"""AO maps in and out of files: PNG, EXR and .npy maps, glTF occlusionTexture
with the asset kept, and ``objao bake --map`` (objao.io.ao_maps,
objao.assets.gltf_maps, objao.map_bake, the CLI)."""
import io
import json

import numpy as np
import pytest
import trimesh
from PIL import Image

import asset_files
import objao
from objao.cli import main
from objao.texels import sample_bilinear
from objao.uv_layout import planar_unwrap
from test_assets import accessor_values, khronos_report, quiet_load, read_gltf


def ramp_map(nan_corner=True):
    image = np.linspace(0, 1, 48 * 40, dtype=np.float32).reshape(48, 40)
    if nan_corner:
        image[:5, :7] = np.nan
    return image


# -- map files ---------------------------------------------------------------------

@pytest.mark.parametrize("bits", [8, 16])
def test_png_maps_hold_the_levels_pillow_reads(tmp_path, bits):
    image = ramp_map()
    objao.save_ao_map(tmp_path / "m.png", image, bits=bits)
    with Image.open(tmp_path / "m.png") as im:
        assert im.mode == ("L" if bits == 8 else "I;16")
        levels = np.asarray(im).astype(np.int64)
    top = 2 ** bits - 1
    expect = np.round(np.nan_to_num(image, nan=1.0) * top).astype(np.int64)  # NaN: background 1
    assert np.array_equal(levels, expect)
    back = objao.read_ao_map(tmp_path / "m.png")
    assert back.shape == image.shape and np.abs(back - expect / top).max() < 1e-6


def test_exr_maps_are_float(tmp_path):
    openexr = pytest.importorskip("OpenEXR")
    image = ramp_map()
    objao.save_ao_map(tmp_path / "m.exr", image, background=0.5)
    with openexr.File(str(tmp_path / "m.exr")) as f:       # read by OpenEXR itself
        pixels = f.channels()["Y"].pixels
    assert pixels.dtype == np.float32
    assert np.array_equal(pixels, np.nan_to_num(image, nan=0.5))
    assert np.array_equal(objao.read_ao_map(tmp_path / "m.exr"), pixels)
    objao.save_ao_map(tmp_path / "h.exr", image, bits=16)
    assert np.abs(objao.read_ao_map(tmp_path / "h.exr") - np.nan_to_num(image, nan=1)).max() \
        < 1e-3                                              # half floats: 11 bits


def test_npy_maps_keep_nan(tmp_path):
    image = ramp_map()
    objao.save_ao_map(tmp_path / "m.npy", image)
    back = np.load(tmp_path / "m.npy")
    assert back.dtype == np.float32 and np.array_equal(np.isnan(back), np.isnan(image))
    assert np.array_equal(back[~np.isnan(back)], image[~np.isnan(image)])


def test_map_files_refuse_what_they_cannot_hold(tmp_path):
    with pytest.raises(objao.InvalidOptionError, match="bits"):
        objao.save_ao_map(tmp_path / "m.png", ramp_map(), bits=32)
    with pytest.raises(objao.InvalidOptionError, match=r"\.png"):
        objao.save_ao_map(tmp_path / "m.tga", ramp_map())
    with pytest.raises(objao.InvalidMeshError, match="H, W"):
        objao.save_ao_map(tmp_path / "m.png", np.zeros(5))
    assert not list(tmp_path.iterdir())


# -- glTF: the map as occlusionTexture, the asset kept -------------------------------

def props_gltf():
    """(doc, blob) of two meshes with UVs: a floor with two boxes (material 0,
    which has an ORM texture as its occlusion already) and a box lifted by a
    node's translation, without a material."""
    ground = planar_unwrap(asset_files_props(), 128, padding=4)
    lid = planar_unwrap(trimesh.creation.box(extents=(0.8, 0.8, 0.3)), 128, padding=4)
    blob = bytearray()
    views, accessors = [], []

    def add(array, component, typ, target):
        data = np.ascontiguousarray(array).tobytes()
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data),
                      **({"target": target} if target else {})})
        blob.extend(data)
        acc = {"bufferView": len(views) - 1, "componentType": component,
               "count": len(array), "type": typ}
        if typ == "VEC3" and target == 34962:
            acc["min"], acc["max"] = array.min(0).tolist(), array.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    def primitive(mesh):
        v = np.asarray(mesh.vertices, np.float32)
        uv = mesh.visual.uv.astype(np.float32).copy()
        uv[:, 1] = 1 - uv[:, 1]           # glTF: v = 0 at the image's top
        return {"attributes": {"POSITION": add(v, 5126, "VEC3", 34962),
                               "TEXCOORD_0": add(uv, 5126, "VEC2", 34962)},
                "indices": add(np.asarray(mesh.faces, np.uint32).ravel(), 5125, "SCALAR",
                               34963)}

    ground_prim = dict(primitive(ground), material=0)
    lid_prim = primitive(lid)
    png = asset_files.png()
    blob.extend(b"\0" * (-len(blob) % 4))
    views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(png)})
    blob.extend(png)
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"name": "ground", "mesh": 0},
                  {"name": "lid", "mesh": 1, "translation": [0.3, 0.0, 1.25]}],
        "meshes": [{"primitives": [ground_prim]}, {"primitives": [lid_prim]}],
        "materials": [{"name": "orm", "occlusionTexture": {"index": 0, "strength": 0.5},
                       "pbrMetallicRoughness": {"metallicRoughnessTexture": {"index": 0}}}],
        "textures": [{"source": 0}], "images": [{"bufferView": len(views) - 1,
                                                 "mimeType": "image/png"}],
        "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}],
    }
    return doc, bytes(blob), ground, lid


def asset_files_props():
    floor = trimesh.creation.box(extents=(4, 4, 0.2))
    floor.apply_translation((0, 0, -0.1))
    a = trimesh.creation.box(extents=(1, 1, 1))
    a.apply_translation((0.3, 0, 0.5))
    return trimesh.util.concatenate([floor, a])


def _texture_image(doc, buffers, index):
    image = doc["images"][doc["textures"][index]["source"]]
    view = doc["bufferViews"][image["bufferView"]]
    data = buffers[view["buffer"]][view.get("byteOffset", 0):][:view["byteLength"]]
    assert image["mimeType"] == "image/png"
    return np.asarray(Image.open(io.BytesIO(data))).astype(np.float64) / 255.0


def _centroid_check(image, mesh, offset_translation, scene_v, scene_f):
    """The map read at each triangle's centroid (glTF UVs, as a renderer reads
    them) against AO computed at the world-space centroid."""
    v = np.asarray(mesh.vertices) + offset_translation
    f = np.asarray(mesh.faces)
    uv = mesh.visual.uv.copy()
    uv[:, 1] = 1 - uv[:, 1]
    w = np.full((len(f), 3), 1 / 3)
    centre = v[f].mean(axis=1)
    normal = np.cross(v[f][:, 1] - v[f][:, 0], v[f][:, 2] - v[f][:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    at_uv = np.einsum("tk,tkd->td", w, uv[f])
    sampled = sample_bilinear(image, at_uv, flip_v=False)
    upside_down = sample_bilinear(image, at_uv, flip_v=True)
    at = objao.ambient_occlusion_at(scene_v, centre, normal, scene_f)
    return sampled, upside_down, at


def test_glb_map_bake_keeps_the_asset_and_adds_occlusion_textures(tmp_path):
    doc_in, blob, ground, lid = props_gltf()
    asset_files.write_glb(tmp_path / "in.glb", doc_in, blob)
    record = objao.bake_map_file(tmp_path / "in.glb", tmp_path / "out.glb", 128)
    assert record["kept"] and record["maps"] == 2 and record["replaced"] == 1
    assert record["new_materials"] == 1 and record["overlaps"] == 0
    doc, buffers = read_gltf(tmp_path / "out.glb")
    # every accessor of the input reads back bit for bit; the old ORM texture
    # and its image stay, the metallic-roughness channel still points at it
    for k in range(len(doc_in["accessors"])):
        assert doc["accessors"][k] == doc_in["accessors"][k]
        assert np.array_equal(accessor_values(doc, buffers, k),
                              accessor_values(doc_in, {0: blob}, k))
    ground_mat = doc["materials"][0]
    assert ground_mat["pbrMetallicRoughness"] == doc_in["materials"][0]["pbrMetallicRoughness"]
    assert ground_mat["occlusionTexture"]["index"] != 0 and "strength" not in \
        ground_mat["occlusionTexture"]
    lid_prim = doc["meshes"][1]["primitives"][0]
    lid_mat = doc["materials"][lid_prim["material"]]
    assert lid_prim["material"] == 1 and set(lid_mat) == {"name", "occlusionTexture"}
    # the maps, read where glTF's UVs say, are the AO of the world-space scene
    scene = trimesh.util.concatenate([ground, lid.copy().apply_translation((0.3, 0, 1.25))])
    sv, sf = np.asarray(scene.vertices), np.asarray(scene.faces)
    for mat, mesh, shift in ((ground_mat, ground, 0.0), (lid_mat, lid, (0.3, 0, 1.25))):
        image = _texture_image(doc, buffers, mat["occlusionTexture"]["index"])
        assert image.shape == (128, 128)
        sampled, upside_down, at = _centroid_check(image, mesh, shift, sv, sf)
        # centroids of large triangles: the map's interpolation and 8-bit
        # levels against the exact point; the map read upside down is far off
        assert np.abs(sampled - at).mean() < 0.01
        assert np.abs(upside_down - at).mean() > 0.05
    # the lid's underside sees the box below it: its map has a dark part
    lid_image = _texture_image(doc, buffers, lid_mat["occlusionTexture"]["index"])
    assert lid_image.min() < 0.7
    quiet_load(tmp_path / "out.glb")
    try:
        report = khronos_report(tmp_path / "out.glb")
    except pytest.skip.Exception:
        return
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report


def test_gltf_map_bake_to_gltf_and_an_image(tmp_path):
    doc_in, blob, ground, lid = props_gltf()
    asset_files.write_glb(tmp_path / "in.glb", doc_in, blob)
    record = objao.bake_map_file(tmp_path / "in.glb", tmp_path / "out.gltf", 64)
    assert record["kept"] and record["maps"] == 2
    doc, buffers = read_gltf(tmp_path / "out.gltf")
    gltf_map = _texture_image(doc, buffers, doc["materials"][0]["occlusionTexture"]["index"])
    # an image output from the same asset: one map of both materials' texels
    # (the two layouts overlap, both fill the same 0..1 square, and the first
    # material's centre texels win over both its border texels and the
    # other's); its ground texels equal the .gltf's ground map
    record = objao.bake_map_file(tmp_path / "in.glb", tmp_path / "out.png", 64)
    assert record["maps"] == 1 and record["overlaps"] > 0
    png = objao.read_ao_map(tmp_path / "out.png")
    ground_texels = objao.aomap.texel_receivers(
        ground.vertices, ground.faces, ground.visual.uv,
        np.tile((0, 0, 1.0), (len(ground.vertices), 1)), (64, 64))
    inside = ground_texels.inside
    r, c = ground_texels.rows[inside], ground_texels.cols[inside]
    assert np.abs(png[r, c] - gltf_map[r, c]).max() <= 1 / 255 + 1e-6


def test_gltf_without_uvs_is_told_so(tmp_path):
    doc, blob = asset_files.gltf_scene()
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            prim["attributes"].pop("TEXCOORD_0", None)
    asset_files.write_glb(tmp_path / "in.glb", doc, blob)
    with pytest.raises(objao.MeshFileError, match="TEXCOORD_0"):
        objao.bake_map_file(tmp_path / "in.glb", tmp_path / "out.glb", 32)
    assert not (tmp_path / "out.glb").exists()


# -- the command line ------------------------------------------------------------------

def test_cli_bakes_maps_to_png_and_glb(tmp_path, capsys):
    doc_in, blob, ground, lid = props_gltf()
    src = tmp_path / "part.glb"
    asset_files.write_glb(src, doc_in, blob)
    assert main(["bake", str(src), "-o", str(tmp_path / "part_ao.png"), "--map", "64"]) == 0
    out = capsys.readouterr().out
    assert "texels" in out and "part_ao.png" in out
    png = objao.read_ao_map(tmp_path / "part_ao.png")
    assert png.shape == (64, 64) and png.min() < 0.5
    assert main(["bake", str(src), "-o", str(tmp_path / "part_baked.glb"), "--map", "64",
                 "--padding", "2", "-q"]) == 0
    doc, _ = read_gltf(tmp_path / "part_baked.glb")
    assert "occlusionTexture" in doc["materials"][0]
    assert main(["bake", str(src), "-o", str(tmp_path / "p16.png"), "--map", "32", "--bits",
                 "16", "-q"]) == 0
    with Image.open(tmp_path / "p16.png") as im:
        assert im.mode == "I;16"


def test_cli_adaptive_map_matches_the_full_bake_within_its_tolerance(tmp_path, capsys):
    doc_in, blob, _, _ = props_gltf()
    src = tmp_path / "part.glb"
    asset_files.write_glb(src, doc_in, blob)
    assert main(["bake", str(src), "-o", str(tmp_path / "full.npy"), "--map", "96", "-q"]) == 0
    assert main(["bake", str(src), "-o", str(tmp_path / "fast.npy"), "--map", "96",
                 "--adaptive"]) == 0
    assert "solved, the rest interpolated" in capsys.readouterr().out
    full = objao.read_ao_map(tmp_path / "full.npy")
    fast = objao.read_ao_map(tmp_path / "fast.npy")
    assert np.array_equal(np.isnan(full), np.isnan(fast))
    diff = np.abs(full - fast)[np.isfinite(full)]
    # interpolated where the neighbours span at most 0.02 (measured here: max
    # 0.023, mean 0.0003, 47 % of the texels solved); a texel solved in both
    # is the same float
    assert diff.max() <= 0.03 and diff.mean() <= 0.002 and (diff == 0).mean() > 0.25
    record = objao.bake_map_file(src, tmp_path / "fast.glb", 96, adaptive=True)
    assert 0.25 <= record["solved"] < 1.0


def test_cli_map_from_an_obj_makes_a_new_glb(tmp_path):
    mesh = planar_unwrap(asset_files_props(), 64, padding=2)
    mesh.export(tmp_path / "part.obj")
    assert main(["bake", str(tmp_path / "part.obj"), "-o", str(tmp_path / "part.glb"), "--map",
                 "64", "-q"]) == 0
    loaded = quiet_load(tmp_path / "part.glb", force="mesh")
    assert loaded.visual.material.occlusionTexture.size == (64, 64)
    doc, _ = read_gltf(tmp_path / "part.glb")
    assert doc["materials"][0]["occlusionTexture"]["index"] == 0


@pytest.mark.parametrize("argv, message", [
    (["--map", "32", "--bent-normals"], "--bent-normals"),
    (["--padding", "2"], "--map"),
    (["--adaptive"], "--map"),
    (["--map", "32", "--normals", "area"], "area"),
    (["--map", "32", "--unwrap"], "unwrap"),
    (["--map", "32", "--bits", "32"], "bits"),
])
def test_cli_map_mistakes_end_in_one_line(tmp_path, capsys, argv, message):
    doc_in, blob, _, _ = props_gltf()
    asset_files.write_glb(tmp_path / "part.glb", doc_in, blob)
    out = tmp_path / "x.png"
    assert main(["bake", str(tmp_path / "part.glb"), "-o", str(out)] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("objao: error:") and message in err[0]
    assert not out.exists()


def test_cli_mesh_without_uvs(tmp_path, capsys):
    trimesh.creation.icosphere().export(tmp_path / "ball.ply")
    assert main(["bake", str(tmp_path / "ball.ply"), "-o", str(tmp_path / "b.png"),
                 "--map", "32"]) == 2
    assert "no UVs" in capsys.readouterr().err


def test_cli_unwraps_into_a_new_glb(tmp_path):
    pytest.importorskip("xatlas")
    trimesh.creation.icosphere(subdivisions=1).export(tmp_path / "ball.ply")
    assert main(["bake", str(tmp_path / "ball.ply"), "-o", str(tmp_path / "b.glb"),
                 "--map", "32", "--unwrap", "-q"]) == 0
    doc, _ = read_gltf(tmp_path / "b.glb")
    assert "TEXCOORD_0" in doc["meshes"][0]["primitives"][0]["attributes"]
    assert json.dumps(doc).count("occlusionTexture") == 1


def test_a_material_s_own_occlusion_uv_set_is_kept(tmp_path):
    # material 0's occlusionTexture reads TEXCOORD_1 (a light-map layout):
    # the map is baked in that set and written with texCoord 1; --uv-set 0
    # asks for the other
    doc, blob, ground, lid = props_gltf()
    prim = doc["meshes"][0]["primitives"][0]
    prim["attributes"]["TEXCOORD_1"] = prim["attributes"]["TEXCOORD_0"]
    doc["materials"][0]["occlusionTexture"]["texCoord"] = 1
    asset_files.write_glb(tmp_path / "in.glb", doc, blob)
    objao.bake_map_file(tmp_path / "in.glb", tmp_path / "out.glb", 32)
    out, _ = read_gltf(tmp_path / "out.glb")
    assert out["materials"][0]["occlusionTexture"]["texCoord"] == 1
    assert "texCoord" not in out["materials"][1]["occlusionTexture"]   # the lid: set 0
    assert main(["bake", str(tmp_path / "in.glb"), "-o", str(tmp_path / "o0.glb"), "--map",
                 "32", "--uv-set", "0", "-q"]) == 0
    out, _ = read_gltf(tmp_path / "o0.glb")
    assert "texCoord" not in out["materials"][0]["occlusionTexture"]


def test_bench_aomap_scores_methods_at_the_same_texels(tmp_path, capsys):
    pytest.importorskip("xatlas")
    import csv

    from conftest import DATA
    knight = str(__import__("os").path.join(DATA, "knight.off"))
    assert main(["bench", "aomap", "--mesh", knight, "--size", "64", "--method", "raytrace:4",
                 "raytrace:64", "hierarchy:4", "--points", "400", "--cache", str(tmp_path),
                 "--csv", str(tmp_path / "a.csv")]) == 0
    assert "wrote" in capsys.readouterr().out
    with open(tmp_path / "a.csv") as fh:
        rows = {r["method"]: r for r in csv.DictReader(fh)}
    assert len({r["texels"] for r in rows.values()}) == 1          # the same receivers
    assert float(rows["raytrace:64"]["mae"]) < float(rows["raytrace:4"]["mae"])
    assert (tmp_path / "a_matched.csv").exists()
    assert list(tmp_path.glob("knight.off.xatlas64p4.npz"))         # the layout kept


def test_cli_map_bake_shows_a_progress_bar_in_texels(tmp_path, monkeypatch):
    import objao.api

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    mesh = planar_unwrap(asset_files_props(), 96, padding=2)
    mesh.export(tmp_path / "part.obj")
    monkeypatch.setattr(objao.api, "_POINT_CHUNK", 2000)    # several updates
    # each update drawn, however fast (tqdm reads its TQDM_* variables once,
    # when it is first imported, so they cannot be set here)
    import functools
    import tqdm
    monkeypatch.setattr(tqdm, "tqdm", functools.partial(tqdm.tqdm, mininterval=0, miniters=1))
    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert main(["bake", str(tmp_path / "part.obj"), "-o", str(tmp_path / "p.png"), "--map",
                 "96"]) == 0
    shown = terminal.getvalue().split("\r")
    bars = [line for line in shown if line.startswith("AO map (hierarchy)")]
    # the bar counts texels, of all 4081 ("4.08k"), chunk after chunk
    assert len(bars) >= 3 and all("/4.08k" in b and "texel" in b for b in bars)
    percent = [int(b.split(":")[1].split("%")[0]) for b in bars]
    assert percent == sorted(percent) and percent[0] == 0 and percent[-1] >= 90
