"""The command line, run for real (in-process and as a subprocess)."""
import os
import subprocess
import sys

import numpy as np
import pytest

import objao
from objao.cli import main
from conftest import DATA

KNIGHT = os.path.join(DATA, "knight.off")


def test_bake_ply_and_picture(tmp_path, capsys):
    out, png = tmp_path / "k.ply", tmp_path / "k.png"
    assert main(["bake", KNIGHT, "-o", str(out), "--method", "raytrace", "--rays", "32",
                 "--picture", str(png)]) == 0
    ao = objao.read_ao(out)
    mesh = objao.load_mesh(KNIGHT)
    np.testing.assert_array_equal(ao, objao.ambient_occlusion(mesh, method="raytrace", rays=32))
    from matplotlib.image import imread
    img = imread(png)
    assert img.ndim == 3 and img.shape[1] > img.shape[0]
    assert "vertices" in capsys.readouterr().out


def test_bake_default_method_equals_api(tmp_path):
    out = tmp_path / "h.npy"
    assert main(["bake", KNIGHT, "-o", str(out), "--eps", "8", "-q"]) == 0
    np.testing.assert_array_equal(objao.read_ao(out),
                                  objao.ambient_occlusion(objao.load_mesh(KNIGHT), opening_eps=8))


@pytest.mark.parametrize("ext", ["glb", "npy"])
def test_bake_other_formats_exact(tmp_path, ext):
    out = tmp_path / f"k.{ext}"
    assert main(["bake", KNIGHT, "-o", str(out), "--method", "exact", "-q"]) == 0
    np.testing.assert_allclose(objao.read_ao(out),
                               objao.ambient_occlusion(objao.load_mesh(KNIGHT), method="exact"))


@pytest.mark.parametrize("argv,words", [
    (["bake", "missing.obj", "-o", "x.ply"], "not found"),
    (["bake", KNIGHT, "-o", "x.stl"], "must end in"),
    (["bake", KNIGHT, "-o", "x.ply", "--max-distance", "-2"], "max_distance"),
])
def test_bake_errors_are_one_line(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("objao: error:") and words in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []


def test_bad_option_value_exits_nonzero(capsys):
    with pytest.raises(SystemExit) as info:
        main(["bake", KNIGHT, "-o", "x.ply", "--rays", "0"])
    assert info.value.code != 0
    assert "positive integer" in capsys.readouterr().err


def test_demo_as_subprocess(tmp_path):
    r = subprocess.run([sys.executable, "-m", "objao", "demo", "-o", str(tmp_path / "d"),
                        "--rays", "16"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ply, png = tmp_path / "d" / "default_scene_ao.ply", tmp_path / "d" / "default_scene_ao.png"
    ao = objao.read_ao(ply)
    assert ao.shape == (len(objao.load_mesh(ply).vertices),)
    assert 0.2 < ao.mean() < 0.95 and ao.min() < 0.3  # the scene has contact shadows
    assert png.stat().st_size > 20000


def test_bake_keeps_a_gltf_asset(tmp_path, capsys):
    import asset_files

    doc, blob = asset_files.gltf_scene()
    asset_files.write_glb(tmp_path / "s.glb", doc, blob)
    out, png = tmp_path / "o.glb", tmp_path / "o.png"
    assert main(["bake", str(tmp_path / "s.glb"), "-o", str(out), "--eps", "4",
                 "--picture", str(png)]) == 0
    said = capsys.readouterr().out
    assert "690 vertices in 3 meshes" in said and "the asset kept, AO added" in said
    record = objao.bake_file(tmp_path / "s.glb", tmp_path / "api.glb", opening_eps=4.0)
    np.testing.assert_array_equal(objao.read_ao(out), objao.read_ao(record["output"]))
    assert png.stat().st_size > 10000
    assert main(["bake", str(tmp_path / "s.glb"), "-o", str(tmp_path / "n.ply"),
                 "--colors", "never"]) == 0
    said = capsys.readouterr().out
    assert "a new mesh: positions, faces and AO; write .glb or .gltf to keep the asset" in said
    header = (tmp_path / "n.ply").read_bytes().split(b"end_header")[0]
    assert b"red" not in header and b"property float ao" in header


def test_cells_option_reaches_the_solver(tmp_path):
    """``--cells`` is the API's ``cell_layout``: bake and animate give what the
    solver gives with it, and not what the default layout gives (the knight is
    one part: 6 x 12 by default)."""
    mesh = objao.load_mesh(KNIGHT)
    out = tmp_path / "k.npy"
    assert main(["bake", KNIGHT, "-o", str(out), "--cells", "4x12", "-q"]) == 0
    coarse = objao.ambient_occlusion(mesh, cell_layout=(4, 12))
    np.testing.assert_array_equal(objao.read_ao(out), coarse)
    assert not np.array_equal(coarse, objao.ambient_occlusion(mesh))

    v = np.asarray(mesh.vertices)
    frames = np.stack([v + [0.02 * k, 0, 0] for k in range(2)])
    frames[1, :, 1] *= 1.1  # a deforming frame
    objao.write_mdd(tmp_path / "k.mdd", frames)
    assert main(["animate", KNIGHT, str(tmp_path / "k.mdd"), "-o", str(tmp_path / "a.npz"),
                 "--cells", "4x12", "-q"]) == 0
    solver = objao.HierarchicalAO(v, mesh.faces, cell_layout=(4, 12))
    ao = np.load(tmp_path / "a.npz")["ao"]
    for k in range(2):
        # the frames went through MDD's float32
        np.testing.assert_allclose(ao[k], solver.solve(frames[k].astype(np.float32)), atol=1e-6)


@pytest.mark.parametrize("value", ["3x3", "4by12", "0x12"])
def test_cells_option_rejects_a_bad_layout(value, capsys):
    with pytest.raises(SystemExit) as info:
        main(["bake", KNIGHT, "-o", "x.ply", "--cells", value])
    assert info.value.code == 2
    assert "cell" in capsys.readouterr().err
