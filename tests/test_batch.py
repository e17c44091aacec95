"""Frames and files in batches, here and on a real Dask cluster on localhost."""
import logging
import os

import numpy as np
import pytest
import trimesh

import objao
from objao.batch import bake_files, solve_frames
from objao.errors import InvalidMeshError, InvalidOptionError
from conftest import DATA

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    # real worker processes: the mesh, the options and the results cross
    # process boundaries as they would on a farm
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def clip():
    mesh = objao.load_mesh(os.path.join(DATA, "knight.off"))
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    frames = []
    for k in range(7):
        bend = v.copy()
        bend[:, 0] += 0.05 * np.sin(0.7 * k) * (bend[:, 1] - bend[:, 1].mean())
        frames.append(bend)
    frames[4] = frames[3].copy()  # a held pose
    return v, f, np.stack(frames)


def _loop(v, f, frames, **kw):
    solver = objao.HierarchicalAO(v, f, **kw)
    return np.stack([solver.solve(fr) for fr in frames])


def test_frames_here_equal_a_plain_loop(clip):
    v, f, frames = clip
    seen = []
    result = solve_frames(v, f, frames, chunk_frames=3, opening_eps=4.0, progress=seen.append)
    np.testing.assert_array_equal(result.ao, _loop(v, f, frames, opening_eps=4.0))
    assert seen == [3, 3, 1] and len(result.build_seconds) == 3
    assert result.first_frames.tolist() == [True, False, False, True, False, False, True]
    assert result.ao.dtype == np.float32 and np.all(result.frame_seconds >= 0)


def test_frames_on_a_cluster_equal_frames_here(clip, client):
    v, f, frames = clip
    here = solve_frames(v, f, frames, bent_normals=True)
    seen = []
    there = solve_frames(v, f, list(frames), client=client, chunk_frames=2, bent_normals=True,
                         threads_per_task=1, progress=seen.append)
    # bit for bit: each receiver's result is written into its own slot
    np.testing.assert_array_equal(there.ao, here.ao)
    np.testing.assert_array_equal(there.bent_normals, here.bent_normals)
    assert sorted(seen) == [1, 2, 2, 2] and len(there.build_seconds) == 4
    # the default chunking on a cluster: several tasks, same answer
    np.testing.assert_array_equal(solve_frames(v, f, frames, client=client).ao, here.ao)
    # a scheduler's address: connected to, used, and closed again
    by_address = solve_frames(v, f, frames, client=client.scheduler.address, chunk_frames=4)
    np.testing.assert_array_equal(by_address.ao, here.ao)


def test_a_workers_error_reaches_the_caller(client):
    # a mesh whose faces point past its vertices fails in the worker, and the
    # caller gets the same named error
    v = np.zeros((3, 3))
    v[1, 0] = v[2, 1] = 1.0
    with pytest.raises(InvalidMeshError, match="out of range"):
        solve_frames(v, [[0, 1, 5]], v[None], client=client)


@pytest.mark.parametrize("call, exc, words", [
    (lambda v, f: solve_frames(v, f, np.zeros((2, 5, 3))), InvalidMeshError, "frame has 5"),
    (lambda v, f: solve_frames(v, f, np.full((1, len(v), 3), np.nan)), InvalidMeshError, "NaN"),
    (lambda v, f: solve_frames(v, f, np.zeros((2, len(v)))), InvalidMeshError, "shape"),
    (lambda v, f: solve_frames(v, f, [v], opening_eps=-1), InvalidOptionError, "opening_eps"),
    (lambda v, f: solve_frames(v, f, [v], rays=8), InvalidOptionError, "rays"),
    (lambda v, f: solve_frames(v, f, [v], chunk_frames=0), InvalidOptionError, "chunk_frames"),
    (lambda v, f: solve_frames(v, f, [v], client=42), InvalidOptionError, "client"),
])
def test_bad_batch_input(clip, call, exc, words):
    v, f, _ = clip
    with pytest.raises(exc, match=words):
        call(v, f)


def test_files_on_a_cluster_are_written_and_read_back(tmp_path, client):
    knight = os.path.join(DATA, "knight.off")
    box = tmp_path / "box.obj"
    trimesh.creation.box().export(box)
    records = bake_files([knight, str(box)], tmp_path / "out", client=client, opening_eps=4.0)
    assert [os.path.basename(r["output"]) for r in records] == ["knight_ao.ply", "box_ao.ply"]
    for r in records:
        direct = objao.ambient_occlusion(objao.load_mesh(r["input"]), opening_eps=4.0)
        # PLY stores float32: the file holds exactly what was computed
        np.testing.assert_array_equal(objao.read_ao(r["output"]), direct)
        assert r["vertices"] == len(direct) and r["seconds"] > 0
    here = bake_files([knight], tmp_path / "here", format="npy", opening_eps=4.0)
    np.testing.assert_array_equal(np.load(here[0]["output"]),
                                  objao.read_ao(records[0]["output"]))


def test_bad_file_batches(tmp_path):
    knight = os.path.join(DATA, "knight.off")
    with pytest.raises(FileNotFoundError, match="no such mesh file"):
        bake_files([knight, str(tmp_path / "nope.obj")], tmp_path)
    with pytest.raises(InvalidOptionError, match="both be written"):
        bake_files([knight, knight], tmp_path)
    with pytest.raises(InvalidOptionError, match="format"):
        bake_files([knight], tmp_path, format=".exr")
    with pytest.raises(InvalidOptionError, match="bent normals"):
        bake_files([knight], tmp_path, format=".npy", bent_normals=True)


def test_animate_and_batch_cli_on_local_workers(tmp_path, capsys, clip):
    from objao.cli import main

    v, f, frames = clip
    knight = os.path.join(DATA, "knight.off")
    objao.write_pc2(tmp_path / "k.pc2", frames)
    assert main(["animate", knight, str(tmp_path / "k.pc2"), "-o", str(tmp_path / "here.npz"),
                 "-q"]) == 0
    assert main(["animate", knight, str(tmp_path / "k.pc2"), "-o", str(tmp_path / "there.npz"),
                 "--workers", "2", "--bent-normals"]) == 0
    assert "on 2 local workers" in capsys.readouterr().out
    here, there = np.load(tmp_path / "here.npz"), np.load(tmp_path / "there.npz")
    np.testing.assert_array_equal(there["ao"], here["ao"])
    np.testing.assert_array_equal(there["frame"], here["frame"])
    assert there["bent_normals"].shape == (len(frames), len(v), 3)

    box = tmp_path / "box.obj"
    trimesh.creation.box().export(box)
    assert main(["batch", knight, str(box), "-o", str(tmp_path / "baked"), "--workers", "2",
                 "--format", ".glb", "--eps", "4"]) == 0
    assert "2 files in" in capsys.readouterr().out
    for name, path in (("knight", knight), ("box", str(box))):
        np.testing.assert_array_equal(
            objao.read_ao(str(tmp_path / "baked" / f"{name}_ao.glb")),
            objao.ambient_occlusion(objao.load_mesh(path), opening_eps=4.0))
    with pytest.raises(SystemExit):  # one place to run, not two
        main(["animate", knight, str(tmp_path / "k.pc2"), "-o", str(tmp_path / "x.npz"),
              "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])


def test_a_tasks_thread_limit_is_given_back(clip):
    import numba

    v, f, frames = clip
    before = numba.get_num_threads()
    solve_frames(v, f, frames[:2], threads_per_task=1)
    assert numba.get_num_threads() == before
