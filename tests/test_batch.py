"""Frames and files in batches, here and on a real Dask cluster on localhost."""
import contextlib
import logging
import os
import time

import numpy as np
import pytest
import trimesh

import objao
from objao.batch import bake_files, solve_frames
from objao.errors import BatchError, InvalidMeshError, InvalidOptionError, MeshFileError
from conftest import DATA

distributed = pytest.importorskip("distributed")


@contextlib.contextmanager
def local_client():
    """A client of a cluster of 2 worker processes on localhost: the mesh, the
    options and the results cross process boundaries as they would on a farm."""
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


@pytest.fixture(scope="module")
def client():
    with local_client() as c:
        yield c


@pytest.fixture
def fresh_client():
    # a cluster of its own for a test that kills a worker: the shared one would
    # have to wait for the nanny's replacement (over 120 s once, on a loaded
    # machine), and its survivor finishes the work alone
    with local_client() as c:
        yield c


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
    t0 = time.perf_counter()
    result = solve_frames(v, f, frames, chunk_frames=3, opening_eps=4.0, progress=seen.append)
    wall = time.perf_counter() - t0
    np.testing.assert_array_equal(result.ao, _loop(v, f, frames, opening_eps=4.0))
    assert seen == [3, 3, 1] and len(result.build_seconds) == 3
    assert result.first_frames.tolist() == [True, False, False, True, False, False, True]
    assert result.ao.dtype == np.float32 and result.frame_seconds.shape == (len(frames),)
    # the timings against the call they were measured in: every frame and
    # build took some time, and all of them ran inside this call
    assert np.all(result.frame_seconds > 0) and all(b > 0 for b in result.build_seconds)
    assert result.frame_seconds.sum() + sum(result.build_seconds) <= wall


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
    # mistakes of the call itself: raised before any file is read or folder made
    knight = os.path.join(DATA, "knight.off")
    with pytest.raises(InvalidOptionError, match="both be written"):
        bake_files([knight, knight], tmp_path)
    with pytest.raises(InvalidOptionError, match="format"):
        bake_files([knight], tmp_path, format=".exr")
    with pytest.raises(InvalidOptionError, match="bent normals"):
        bake_files([knight], tmp_path, format=".npy", bent_normals=True)
    with pytest.raises(InvalidOptionError, match="rays"):
        bake_files([knight], tmp_path / "a", method="raytrace", rays=0)
    with pytest.raises(InvalidOptionError, match="unexpected keyword"):
        bake_files([knight], tmp_path / "b", ryas=8)
    with pytest.raises(InvalidOptionError, match="keeps a .obj input"):
        bake_files([knight], tmp_path / "c", format=".obj")
    with pytest.raises(InvalidOptionError, match="errors"):
        bake_files([knight], tmp_path / "d", errors="ignore")
    assert not any((tmp_path / d).exists() for d in "abcd")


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


def test_solve_frames_takes_the_cell_layout(clip):
    """``cell_layout`` reaches each task's solver (the command line's --cells)."""
    v, f, frames = clip
    result = solve_frames(v, f, frames[:2], cell_layout=(4, 12))
    solver = objao.HierarchicalAO(v, f, cell_layout=(4, 12))
    for k in range(2):
        np.testing.assert_array_equal(result.ao[k], solver.solve(frames[k]))
    assert not np.array_equal(result.ao[1], objao.HierarchicalAO(v, f).solve(frames[1]))
    with pytest.raises(InvalidOptionError, match="cell_layout"):
        solve_frames(v, f, frames[:1], cell_layout=(2, 2))


def test_a_tasks_thread_limit_is_given_back(clip):
    import numba

    v, f, frames = clip
    before = numba.get_num_threads()
    solve_frames(v, f, frames[:2], threads_per_task=1)
    assert numba.get_num_threads() == before


# -- a batch goes on past its failures ------------------------------------------

def _good_files(folder, count, subdivisions=2):
    """Meshes of several kinds and sizes, written as PLY, OBJ and OFF."""
    paths = []
    for k in range(count):
        if k % 3 == 0:
            m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.5 + 0.1 * k)
        elif k % 3 == 1:
            m = trimesh.creation.box(extents=[1.0, 0.6 + 0.1 * k, 0.3])
        else:
            m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.2 + 0.02 * k) \
                if hasattr(trimesh.creation, "torus") else trimesh.creation.capsule()
        path = folder / f"good{k}.{('ply', 'obj', 'off')[k % 3]}"
        m.export(path)
        paths.append(str(path))
    return paths


def _corrupt_ply(folder):
    trimesh.creation.icosphere(subdivisions=2).export(folder / "corrupt.ply")
    data = (folder / "corrupt.ply").read_bytes()
    (folder / "corrupt.ply").write_bytes(data[:len(data) // 2])  # cut short
    return str(folder / "corrupt.ply")


def _check_written(records, **options):
    """Every written file holds what the API computes for its input."""
    for r in records:
        assert r["error"] is None and r["error_type"] is None
        direct = objao.ambient_occlusion(objao.load_mesh(r["input"]), **options)
        np.testing.assert_array_equal(objao.read_ao(r["output"]), direct)


@pytest.mark.parametrize("position", [0, 2, 5])
def test_one_bad_file_stops_nothing_else(tmp_path, position):
    paths = _good_files(tmp_path, 5)
    bad = _corrupt_ply(tmp_path)
    paths.insert(position, bad)
    seen = []
    with pytest.raises(BatchError) as info:
        bake_files(paths, tmp_path / "out", opening_eps=4.0, normals="angle",
                   progress=seen.append)
    error = info.value
    assert isinstance(error, MeshFileError) and isinstance(error, ValueError)
    assert "1 of 6 files failed (5 written)" in str(error) and bad in str(error)
    assert [r["input"] for r in error.records] == paths  # in input order
    (failed,) = error.failed
    assert failed["input"] == bad and failed["error_type"] == "MeshFileError"
    assert "truncated" in failed["error"] and failed["vertices"] is None
    assert not os.path.exists(failed["output"])
    assert len(error.succeeded) == 5 and sum(seen) == 6
    _check_written(error.succeeded, opening_eps=4.0)
    # collected instead of raised: the same records
    again = bake_files(paths, tmp_path / "again", opening_eps=4.0, normals="angle",
                       errors="collect")
    assert [r["error"] for r in again] == [r["error"] for r in error.records]
    # only names in the output folder, no temporary files left
    assert sorted(os.listdir(tmp_path / "out")) == sorted(
        os.path.basename(r["output"]) for r in error.succeeded)


def test_missing_files_and_unwritable_targets_fail_alone(tmp_path):
    paths = _good_files(tmp_path, 3)
    paths.insert(1, str(tmp_path / "missing.obj"))
    out = tmp_path / "out"
    (out / "good2_ao.ply").mkdir(parents=True)  # a folder where a file must go
    records = bake_files(paths, out, opening_eps=4.0, normals="angle", errors="collect")
    by_input = {os.path.basename(r["input"]): r for r in records}
    assert by_input["missing.obj"]["error_type"] == "FileNotFoundError"
    assert "missing.obj" in by_input["missing.obj"]["error"]
    assert by_input["good2.off"]["error_type"] in ("IsADirectoryError", "PermissionError",
                                                  "OSError")
    assert (out / "good2_ao.ply").is_dir() and not os.listdir(out / "good2_ao.ply")
    _check_written([by_input["good0.ply"], by_input["good1.obj"]], opening_eps=4.0)
    # a folder made for a batch of which nothing was written goes again
    records = bake_files([str(tmp_path / "missing.obj")], tmp_path / "none", errors="collect")
    assert records[0]["error"] and not (tmp_path / "none").exists()


def test_one_bad_file_on_a_cluster(tmp_path, client):
    paths = _good_files(tmp_path, 4)
    paths.insert(2, _corrupt_ply(tmp_path))
    with pytest.raises(BatchError, match="corrupt.ply") as info:
        bake_files(paths, tmp_path / "out", client=client, opening_eps=4.0, normals="angle",
                   threads_per_task=1)
    assert [r["input"] for r in info.value.failed] == [paths[2]]
    _check_written(info.value.succeeded, opening_eps=4.0)


def _kill_a_busy_worker(client):
    """End, as a crash would (no clean-up), the process of a worker that is
    running a task; its address."""
    busy = [w for w, keys in client.processing().items() if keys]
    assert busy, "no task was running: nothing to kill"

    async def die():  # a coroutine: run without waiting for an answer that never comes
        os._exit(1)
    client.run(die, workers=[busy[0]], wait=False)
    return busy[0]


def _kill_once(client, killed):
    def progress(_):
        if not killed:
            killed.append(_kill_a_busy_worker(client))
    return progress


def test_a_worker_dying_mid_batch_is_recovered(tmp_path, fresh_client):
    """The scheduler runs a dead worker's task again elsewhere (its nanny
    starts a new worker): every file is written, as without the death."""
    paths = _good_files(tmp_path, 8, subdivisions=5)
    killed = []
    records = bake_files(paths, tmp_path / "out", client=fresh_client, normals="angle",
                         threads_per_task=1, progress=_kill_once(fresh_client, killed))
    assert killed and all(r["error"] is None for r in records)
    _check_written(records)


def test_a_worker_dying_mid_solve_frames_is_recovered(fresh_client):
    m = trimesh.creation.icosphere(subdivisions=5)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    frames = np.stack([v * [1.0, 1.0, 1.0 - 0.05 * k] for k in range(8)])
    here = solve_frames(v, f, frames, chunk_frames=1)
    killed = []
    there = solve_frames(v, f, frames, client=fresh_client, chunk_frames=1, threads_per_task=1,
                         progress=_kill_once(fresh_client, killed))
    assert killed
    np.testing.assert_array_equal(there.ao, here.ao)  # bit for bit, as ever


def test_a_file_whose_worker_dies_fails_alone(tmp_path):
    """With no retries allowed, the task of a killed worker fails (KilledWorker)
    and only its file is reported; every other one is written whole, and no
    temporary file is left behind."""
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), local_client() as c:
        paths = _good_files(tmp_path, 8, subdivisions=5)
        killed = []
        with pytest.raises(BatchError) as info:
            bake_files(paths, tmp_path / "out", client=c, normals="angle",
                       threads_per_task=1, progress=_kill_once(c, killed))
    error = info.value
    assert killed and error.failed
    assert {r["error_type"] for r in error.failed} == {"KilledWorker"}
    assert len(error.failed) + len(error.succeeded) == len(paths)
    _check_written(error.succeeded)
    assert sorted(os.listdir(tmp_path / "out")) == sorted(
        os.path.basename(r["output"]) for r in error.succeeded)


def test_batch_cli_reports_each_failed_file(tmp_path):
    import subprocess
    import sys

    paths = _good_files(tmp_path, 3)
    paths.insert(1, _corrupt_ply(tmp_path))
    paths.append(str(tmp_path / "missing.obj"))
    r = subprocess.run([sys.executable, "-m", "objao", "batch", *paths, "-o",
                        str(tmp_path / "out"), "--eps", "4", "--normals", "angle", "-q"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr and len(lines) == 3, r.stderr
    assert lines[0].startswith(f"objao: error: {paths[1]}: ") and "truncated" in lines[0]
    assert lines[1].startswith(f"objao: error: {paths[4]}: ")
    assert lines[2].startswith("objao: 3 of 5 files baked, 2 failed")
    assert sorted(os.listdir(tmp_path / "out")) == ["good0_ao.ply", "good1_ao.ply",
                                                    "good2_ao.ply"]
    assert r.stdout == ""  # -q: nothing but the failures
    # without -q the written files get their lines on stdout
    r = subprocess.run([sys.executable, "-m", "objao", "batch", *paths[:2], "-o",
                        str(tmp_path / "out2"), "--eps", "4"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 1 and "good0.ply: " in r.stdout
