"""Many frames, or many files, in one call: here, or spread over a Dask cluster.

Once a mesh's hierarchy is built, the frames of an animation with fixed faces
are independent of each other, and so are the files of a batch. The two
functions here cut such work into tasks and run them in this process, or,
given a ``dask.distributed`` client, on its workers (``pip install
'objao[dask]'``). The results do not depend on where they were computed: the
kernels write each receiver's result into its own slot, so a frame solved on a
worker equals, bit for bit, the frame solved here.

* :func:`solve_frames`: per-frame AO of a deforming mesh. Frames are cut into
  contiguous chunks; each task builds the hierarchy once and refits it for
  each frame of its chunk, as :class:`objao.HierarchicalAO` does in a loop.
* :func:`bake_files`: AO of many mesh files, each written next to the others
  in an output folder (the paths must be reachable from the workers: a shared
  file system, or a cluster on this machine). A file that fails (unreadable,
  bad geometry, an unwritable target, a worker that died on it) stops only
  itself: every other file is baked and written whole, and the failures are
  reported together at the end, as ``make -k`` does.
"""
import contextlib
import glob
import math
import os
import time

import numpy as np

from .api import HierarchicalAO, ambient_occlusion
from .assets.common import check_colors, temporary_prefix
from .bake import BAKE_FORMATS, NORMAL_CHOICES, _check_output, bake_file
from .errors import BackendUnavailableError, BatchError, InvalidMeshError, InvalidOptionError
from .geometry import as_vertices_faces
from .io.formats import ao_format, require_bent_normals
from .validation import check_choice, check_flag, check_positive_int, checked_solver_settings

__all__ = ["solve_frames", "bake_files", "FramesResult", "BATCH_FORMATS"]

# what bake_files writes: a bake format, or "same" (each input's own, where it
# is an asset format, else .ply)
BATCH_FORMATS = BAKE_FORMATS + ("same",)
_ERRORS = ("raise", "collect")

_SOLVER_OPTIONS = ("opening_eps", "visibility", "max_distance", "falloff", "offset",
                   "cull_hidden", "cell_layout", "hole_caps")


class FramesResult:
    """What :func:`solve_frames` returns.

    Attributes
    ----------
    ao : (F, V) float32
    bent_normals : (F, V, 3) float32 or None
        Only when asked for.
    frame_seconds : (F,) float64
        Refit and walk of each frame, measured where it ran.
    build_seconds : list of float
        Hierarchy builds, one per task.
    first_frames : (F,) bool
        Frames that were the first of their task; their time includes what the
        task paid once (numba loading its compiled kernels, in a new worker).
    """

    def __init__(self, ao, bent_normals, frame_seconds, build_seconds, first_frames):
        self.ao = ao
        self.bent_normals = bent_normals
        self.frame_seconds = frame_seconds
        self.build_seconds = build_seconds
        self.first_frames = first_frames

    def __repr__(self):
        return (f"FramesResult({self.ao.shape[0]} frames of {self.ao.shape[1]} vertices, "
                f"{len(self.build_seconds)} tasks)")


def _check_solver_options(options):
    unknown = sorted(set(options) - set(_SOLVER_OPTIONS))
    if unknown:
        raise InvalidOptionError(f"unknown option(s) {', '.join(unknown)}: solve_frames takes "
                                 f"{', '.join(_SOLVER_OPTIONS)}")
    # checked here, before any work is sent out, as each task's solver will
    checked_solver_settings(**{k: v for k, v in options.items() if k != "hole_caps"})


def _as_frames(frames, vertex_count):
    """An (F, V, 3) float64 array from an array or a sequence of frames, checked."""
    try:
        arr = np.asarray(frames if isinstance(frames, np.ndarray) else list(frames),
                         dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidMeshError("frames must be an (F, V, 3) array of numbers, or a sequence of "
                               "(V, 3) arrays") from None
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidMeshError(f"frames must have shape (F, V, 3), got {arr.shape}")
    if arr.shape[1] != vertex_count:
        raise InvalidMeshError(f"frame has {arr.shape[1]} vertices but the mesh has "
                               f"{vertex_count}: a frame must keep the topology")
    bad = ~np.isfinite(arr).all(axis=(1, 2))
    if bad.any():
        raise InvalidMeshError(f"frames hold NaN or inf coordinates (first in frame "
                               f"{int(np.argmax(bad))})")
    return arr


def _chunks(count, chunk_frames):
    return [(s, min(s + chunk_frames, count)) for s in range(0, count, chunk_frames)]


class _numba_threads:
    """numba's thread count for one task, given back afterwards (a worker's
    thread runs many tasks, and the next may not ask for a limit)."""

    def __init__(self, threads):
        self.threads = threads

    def __enter__(self):
        if self.threads:
            import numba
            self.before = numba.get_num_threads()
            numba.set_num_threads(min(int(self.threads), numba.config.NUMBA_NUM_THREADS))

    def __exit__(self, *exc):
        if self.threads:
            import numba
            numba.set_num_threads(self.before)
        return False


def _solve_chunk(vertices, faces, frames, options, bent_normals, threads):
    """One task: build once, then refit and walk for each frame of the chunk."""
    with _numba_threads(threads):
        return _solve_chunk_here(vertices, faces, frames, options, bent_normals)


def _solve_chunk_here(vertices, faces, frames, options, bent_normals):
    t0 = time.perf_counter()
    solver = HierarchicalAO(vertices, faces, **options)
    build = time.perf_counter() - t0
    ao = np.empty((len(frames), len(vertices)), dtype=np.float32)
    bent = np.empty((len(frames), len(vertices), 3), dtype=np.float32) if bent_normals else None
    seconds = np.empty(len(frames))
    for k, frame in enumerate(frames):
        t0 = time.perf_counter()
        result = solver.solve(frame, bent_normals=bent_normals)
        seconds[k] = time.perf_counter() - t0
        if bent_normals:
            ao[k], bent[k] = result
        else:
            ao[k] = result
    return ao, bent, seconds, build


@contextlib.contextmanager
def _connected(client):
    """The ``dask.distributed.Client`` to run on: None (run here), a given Client,
    or one connected to a scheduler address for the duration and closed after."""
    if client is None:
        yield None
        return
    try:
        import distributed
    except ImportError:
        raise BackendUnavailableError(
            "running on a Dask cluster needs dask.distributed: pip install 'objao[dask]'") \
            from None
    if isinstance(client, str):
        with distributed.Client(client) as connected:
            yield connected
        return
    if not isinstance(client, distributed.Client):
        raise InvalidOptionError(f"client must be a dask.distributed.Client or a scheduler "
                                 f"address, got {type(client).__name__}")
    yield client


def _run_tasks(client, fn, task_args, sizes, progress, shared=(), on_error=None):
    """Results of ``fn(*shared, *args)`` for each entry of ``task_args``, in order,
    here (``client`` None) or on the cluster; ``progress(size)`` as each ends.

    A task that fails on the cluster (its exception, or a worker lost with it
    more often than the scheduler retries) raises here, once the others are
    cancelled; with ``on_error``, its result is ``on_error(k, exception)``
    instead and the others go on."""
    results = [None] * len(task_args)
    if client is None:
        for k, args in enumerate(task_args):
            results[k] = fn(*shared, *args)
            if progress is not None:
                progress(sizes[k])
        return results
    import distributed

    # the mesh goes to the cluster once, not with every task; the scheduler copies
    # it to each worker that needs it. Not broadcast=True: that can hang (seen
    # here in CI; dask/distributed#4907), and the memory manager drops the copies
    shared_futures = client.scatter(list(shared), hash=False) if shared else []
    futures = [client.submit(fn, *shared_futures, *args, pure=False) for args in task_args]
    index = {f.key: k for k, f in enumerate(futures)}
    for future in distributed.as_completed(futures):
        k = index[future.key]
        try:
            results[k] = future.result()  # a worker's exception is raised here, as it was
        except Exception as exc:
            if on_error is None:
                client.cancel(futures)
                raise
            results[k] = on_error(k, exc)
        if progress is not None:
            progress(sizes[k])
    return results


def solve_frames(vertices, faces, frames, *, client=None, chunk_frames=None, bent_normals=False,
                 threads_per_task=None, progress=None, **options):
    """Per-frame AO of a mesh whose vertices move and whose faces stay.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Rest positions, from which the hierarchy is built.
    faces : (F_t, 3) array_like of int
    frames : (F, V, 3) array_like, or a sequence of (V, 3) arrays
        Positions per frame, in the order of ``vertices``.
    client : dask.distributed.Client or str, optional
        Run the chunks on this cluster (a Client, or a scheduler address to
        connect to and close afterwards). Default: here, one chunk after another.
    chunk_frames : int, optional
        Frames per task. Default: all frames in one task here; on a cluster,
        about four tasks per worker thread, so that faster workers take more.
        Each task builds the hierarchy once (bunny: 0.15 s).
    bent_normals : bool
        Also return per-frame bent normals.
    threads_per_task : int, optional
        numba threads each task may use (``numba.set_num_threads``); set it
        when several workers share a machine's cores. Default: numba's own.
    progress : callable, optional
        Called with a number of frames as each task ends.
    **options
        ``opening_eps``, ``visibility``, ``max_distance``, ``falloff``,
        ``offset``, ``cull_hidden`` and ``cell_layout``, as for
        :class:`objao.HierarchicalAO`.

    Returns
    -------
    FramesResult
        ``.ao`` (F, V) float32 in frame order; ``.bent_normals`` when asked;
        per-frame timings measured where each frame ran.
    """
    vertices, faces = as_vertices_faces(vertices, faces)
    _check_solver_options(options)
    bent_normals = check_flag("bent_normals", bent_normals)
    if threads_per_task is not None:
        threads_per_task = check_positive_int("threads_per_task", threads_per_task)
    if chunk_frames is not None:
        chunk_frames = check_positive_int("chunk_frames", chunk_frames)
    arr = _as_frames(frames, len(vertices))
    count = len(arr)
    with _connected(client) as cluster:
        if chunk_frames is None:
            if cluster is None:
                chunk_frames = max(count, 1)
            else:
                workers = max(1, sum(cluster.nthreads().values()))
                chunk_frames = max(1, math.ceil(count / (4 * workers)))
        spans = _chunks(count, chunk_frames)
        task_args = [(arr[s:e], options, bent_normals, threads_per_task)
                     for s, e in spans]
        results = _run_tasks(cluster, _solve_chunk, task_args, [e - s for s, e in spans],
                             progress, shared=(vertices, faces))
    v = len(vertices)
    ao = np.empty((count, v), dtype=np.float32)
    bent = np.empty((count, v, 3), dtype=np.float32) if bent_normals else None
    seconds = np.empty(count)
    first = np.zeros(count, dtype=bool)
    builds = []
    for (s, e), (chunk_ao, chunk_bent, chunk_s, build) in zip(spans, results):
        ao[s:e] = chunk_ao
        if bent_normals:
            bent[s:e] = chunk_bent
        seconds[s:e] = chunk_s
        first[s] = True
        builds.append(build)
    return FramesResult(ao, bent, seconds, builds, first)


def _failed(path, output, exc):
    """The record of a file that was not baked, and why."""
    return {"input": path, "output": output, "vertices": None, "parts": None, "seconds": None,
            "mean_ao": None, "kept": None, "colored": None, "file_normals": None,
            "error": str(exc) or type(exc).__name__, "error_type": type(exc).__name__}


def _bake_one(path, output, options, threads):
    """One task: a file baked, or the record of why not (it never raises, so
    that one bad file stops nothing else; KeyboardInterrupt still stops)."""
    try:
        with _numba_threads(threads):
            record = bake_file(path, output, **options)
    except Exception as exc:
        return _failed(path, output, exc)
    record.update(error=None, error_type=None)
    return record


_ONE_TRIANGLE = (np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                 np.array([[0, 1, 2]]))


def _check_bake_options(options, bent_normals):
    """The AO options, checked once on one triangle before any file is read:
    a mistake there is the call's, and would fail every file alike."""
    try:
        ambient_occlusion(*_ONE_TRIANGLE, bent_normals=bent_normals, **options)
    except TypeError as exc:
        raise InvalidOptionError(f"bake_files: {exc}") from None


def _output_path(path, output_dir, suffix, fmt):
    if fmt == "same":
        # the input's own format where a bake keeps its asset, else a new PLY
        own = ao_format(path)
        fmt = own.extension if own is not None and own.keeps is not None else ".ply"
    return os.path.join(output_dir, os.path.splitext(os.path.basename(path))[0] + suffix + fmt)


def bake_files(paths, output_dir, *, format=".ply", suffix="_ao", client=None, errors="raise",
               colors="auto", normals="auto", bent_normals=False, threads_per_task=None,
               progress=None, **options):
    """AO of many mesh files, each written to ``output_dir``; one failing file
    stops nothing else.

    Parameters
    ----------
    paths : sequence of str
        Mesh files (any format :func:`objao.load_mesh` reads).
    output_dir : str
        Folder for the results, made if missing: ``NAME{suffix}{format}`` for
        each input ``NAME.ext``. Two inputs may not map to one output.
    format : {".ply", ".glb", ".gltf", ".obj", ".npy", "same"}
        As for :func:`objao.bake_file`: an output of the input's own format
        keeps its asset (a glTF scene, a PLY's or OBJ's attributes) with AO
        added; ``"same"`` picks each input's own format (``.ply`` for the
        others, such as OFF or STL).
    client : dask.distributed.Client or str, optional
        Run one task per file on this cluster; the workers must see the same
        paths. Default: here, one file after another.
    errors : {"raise", "collect"}
        What happens once every file has been tried, when some failed:
        ``"raise"`` raises :class:`objao.errors.BatchError`, which names every
        failed file and why and carries every record (``.succeeded``,
        ``.failed``); ``"collect"`` returns the records, a failed file's with
        its ``error``. Either way every other file is baked and written whole.
    colors, normals, bent_normals
        As for :func:`objao.bake_file`.
    threads_per_task, progress
        As for :func:`solve_frames` (progress counts files, failed ones too).
    **options
        Passed to :func:`objao.ambient_occlusion` (``method``, ``opening_eps``,
        ``rays``, ``max_distance``...).

    Returns
    -------
    list of dict
        Per file, in input order: :func:`objao.bake_file`'s record (``input``,
        ``output``, ``vertices``, ``parts``, ``seconds`` (the AO computation,
        measured where it ran), ``mean_ao``, ``kept``...) with ``error`` None;
        a failed file's has ``error`` (why) and ``error_type`` (the
        exception's class name), and None for the measures.

    Raises
    ------
    objao.errors.BatchError
        With ``errors="raise"``, after the batch, when any file failed.
    objao.errors.InvalidOptionError
        Before any file is read, when the call itself is wrong: an unknown
        format or option, two inputs for one output, an output format that
        cannot hold what a file needs.
    """
    paths = [os.fspath(p) for p in paths]
    fmt = format.lower() if format == "same" or format.startswith(".") else "." + format.lower()
    if fmt not in BATCH_FORMATS:
        raise InvalidOptionError(f"format must be one of {', '.join(BATCH_FORMATS)}, got "
                                 f"{format!r}")
    if errors not in _ERRORS:
        raise InvalidOptionError(f"errors must be 'raise' or 'collect', got {errors!r}")
    check_colors(colors)
    check_choice("normals", normals, NORMAL_CHOICES)
    bent_normals = check_flag("bent_normals", bent_normals)
    if threads_per_task is not None:
        threads_per_task = check_positive_int("threads_per_task", threads_per_task)
    outputs = [_output_path(p, output_dir, suffix, fmt) for p in paths]
    seen = {}
    for p, o in zip(paths, outputs):
        if o in seen:
            raise InvalidOptionError(f"{seen[o]} and {p} would both be written to {o}")
        seen[o] = p
        _check_output(p, o)
        if bent_normals:
            require_bent_normals(o, BAKE_FORMATS)
    _check_bake_options(options, bent_normals)
    created = not os.path.isdir(output_dir)
    os.makedirs(output_dir, exist_ok=True)  # only once the batch is known to be sound
    bake_options = dict(options, colors=colors, normals=normals, bent_normals=bent_normals)
    task_args = [(p, o, bake_options, threads_per_task) for p, o in zip(paths, outputs)]
    try:
        with _connected(client) as cluster:
            records = _run_tasks(cluster, _bake_one, task_args, [1] * len(paths), progress,
                                 on_error=lambda k, exc: _failed(*task_args[k][:2], exc))
    finally:
        # a worker killed while it wrote left its temporary file: no one
        # writes these targets now
        for o in outputs:
            stray = os.path.join(glob.escape(os.path.dirname(o)),
                                 glob.escape(temporary_prefix(o)) + "*")
            for tmp in glob.glob(stray):
                with contextlib.suppress(OSError):
                    os.remove(tmp)
        # files written stay (each was written whole); a folder made for
        # nothing goes
        if created and os.path.isdir(output_dir) and not os.listdir(output_dir):
            os.rmdir(output_dir)
    if errors == "raise" and any(r["error"] for r in records):
        raise BatchError(records)
    return records
