"""Invalid command lines: exit status 2, one readable line on stderr, no traceback,
no output file left behind. Run as real subprocesses."""
import os
import subprocess
import sys

import numpy as np
import pytest

import objao
from conftest import DATA

KNIGHT = os.path.join(DATA, "knight.off")


@pytest.fixture
def files(tmp_path):
    (tmp_path / "junk.obj").write_text("this is not a mesh\n")
    (tmp_path / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "range.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    frames = np.zeros((2, 502, 3))
    objao.write_pc2(tmp_path / "ok.pc2", frames)
    data = bytearray((tmp_path / "ok.pc2").read_bytes())
    data[16:20] = np.array([9999], "<i4").tobytes()
    (tmp_path / "lie.pc2").write_bytes(bytes(data))
    objao.write_pc2(tmp_path / "small.pc2", np.zeros((2, 10, 3)))
    (tmp_path / "dir").mkdir()
    return tmp_path


CASES = [
    (["bake", "{t}/missing.obj", "-o", "{t}/out.ply"], "not found"),
    (["bake", "{t}/junk.obj", "-o", "{t}/out.ply"], "junk.obj"),
    (["bake", "{t}/nan.obj", "-o", "{t}/out.ply"], "NaN"),
    (["bake", "{t}/range.obj", "-o", "{t}/out.ply"], "out of range"),
    (["bake", "{t}/dir", "-o", "{t}/out.ply"], "directory"),
    (["bake", KNIGHT, "-o", "{t}/out.stl"], "must end in"),
    (["bake", KNIGHT, "-o", "{t}/nofolder/out.ply"], "folder does not exist"),
    (["bake", KNIGHT, "-o", "{t}/out.ply", "--max-distance", "0"], "max_distance"),
    (["bake", KNIGHT, "-o", "{t}/out.ply", "--eps", "-1"], "opening_eps"),
    (["bake", KNIGHT, "-o", "{t}/out.ply", "--seed", "-3"], "seed"),
    (["animate", KNIGHT, "{t}/lie.pc2", "-o", "{t}/out.npz"], "states 2 frames of 9999"),
    (["animate", KNIGHT, "{t}/small.pc2", "-o", "{t}/out.npz"], "10 vertices but the mesh"),
    (["animate", KNIGHT, "{t}/ok.pc2", "-o", "{t}/out.ply"], "must end in .npz, .usd"),
    (["animate", KNIGHT, "{t}/ok.pc2", "-o", "{t}/out.npz", "--every", "0"], "positive"),
    (["animate", KNIGHT, "{t}/none_*.obj", "-o", "{t}/out.npz"], "no files match"),
    (["bench", "compare", "--mesh", "{t}/missing.obj", "--csv", "{t}/b.csv"], "missing.obj"),
    (["bake", KNIGHT, "-o", "{t}/out.gltf"], "keeps a .gltf input"),
    (["bake", KNIGHT, "-o", "{t}/out.ply", "--colors", "always", "--no-colors"], "different"),
    (["batch", KNIGHT, KNIGHT, "-o", "{t}/baked"], "both be written"),
    (["batch", KNIGHT, "-o", "{t}/baked", "--format", ".npy", "--bent-normals"], "bent normals"),
    (["batch", KNIGHT, "-o", "{t}/baked", "--format", ".obj"], "keeps a .obj input"),
    (["batch", KNIGHT, "-o", "{t}/baked", "--max-distance", "-1"], "max_distance"),
]


@pytest.mark.parametrize("argv,words", CASES, ids=[" ".join(c[0][:2]) + f" {i}"
                                                    for i, c in enumerate(CASES)])
def test_cli_errors(files, argv, words):
    argv = [a.replace("{t}", str(files)) for a in argv]
    before = set(os.listdir(files))
    r = subprocess.run([sys.executable, "-m", "objao", *argv], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("objao: error:"), r.stderr
    assert words in lines[0]
    assert "Traceback" not in r.stderr
    assert set(os.listdir(files)) == before  # nothing written, not even a temporary file


def test_batch_whose_files_all_fail(files):
    """Bad files in a batch are the files' failures, not the command's: one line
    each and a summary, exit status 1, and no output folder left empty."""
    r = subprocess.run([sys.executable, "-m", "objao", "batch", f"{files}/nan.obj",
                        f"{files}/junk.obj", f"{files}/missing.obj", "-o", f"{files}/baked"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr and len(lines) == 4, r.stderr
    assert "nan.obj" in lines[0] and "NaN" in lines[0]
    assert "junk.obj" in lines[1] and "missing.obj" in lines[2]
    assert lines[3].startswith("objao: 0 of 3 files baked, 3 failed")
    assert not (files / "baked").exists()
