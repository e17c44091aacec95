"""``objao animate`` and ``objao batch``: many frames or many files, here or on a Dask
cluster."""
import contextlib
import os
import sys
import time

from ..io import load_mesh
from ..io.formats import animation_format, animation_formats, one_of
from .common import _CliError, _ao_options, _colors, _kept_note, _positive_int, _warm_up

def _frames_for(mesh, source, every, limit):
    """Frames from a point cache, an npz of frames, a pattern of meshes, or
    skinning data; and the skinning data itself, (rest, weights, bone matrices)
    or None, so that a solver can keep its rigid pieces' terms."""
    import numpy as np

    from ..io import load_frames
    from ..skinning import skin

    n = len(mesh.vertices)
    if str(source).lower().endswith(".npz") and os.path.exists(source):
        with np.load(source, allow_pickle=False) as data:
            if {"weights", "bone_matrices"} <= set(data.files):
                rest = data["rest_vertices"] if "rest_vertices" in data.files else mesh.vertices
                weights = data["weights"]
                bones = data["bone_matrices"][::every]
                if limit:
                    bones = bones[:limit]
                if len(rest) != n:
                    raise _CliError(f"{source}: skinning data has {len(rest)} vertices, the "
                                    f"mesh {n}")
                return ((skin(rest, weights, b) for b in bones), len(bones),
                        (rest, weights, bones))
    frames = load_frames(source, vertex_count=n)[::every]
    if limit:
        frames = frames[:limit]
    return frames, len(frames), None


def _cmd_animate(args):
    import numpy as np

    from ..api import HierarchicalAO
    from ..rigid_motion import find_rigid_pieces

    out_format = animation_format(args.output)
    if out_format is None:
        raise _CliError(f"output {args.output!r} must end in "
                        f"{one_of(animation_formats())}")
    # checked before hours of frames, not after them
    if out_format.missing() is not None:
        raise _CliError(out_format.missing())
    if args.every < 1 or (args.limit is not None and args.limit < 1):
        raise _CliError("--every and --limit must be positive")
    if args.rigid_tolerance is not None and (args.workers or args.scheduler):
        raise _CliError("--rigid-pieces keeps terms between the frames of one solver: it "
                        "solves here, not with --workers or --scheduler")
    if args.rigid_tolerance is not None and not args.rigid_tolerance >= 0.0:
        raise _CliError("--rigid-pieces takes a tolerance >= 0")
    mesh = load_mesh(args.mesh)
    frames, count, skinning = _frames_for(mesh, args.frames, args.every, args.limit)
    from tqdm import tqdm

    bar = tqdm(total=count, desc="frames", unit="frame", leave=False,
               disable=None if not args.quiet else True)
    with bar:
        if args.workers or args.scheduler:
            out, bent, positions, times, build = _animate_on_cluster(mesh, frames, args,
                                                                     bar.update)
        else:
            _warm_up(args)
            t0 = time.perf_counter()
            if skinning is not None:
                # skinning data: the rigid pieces keep their own terms between frames
                rest, weights, bone_frames = skinning
                solver = HierarchicalAO(rest, mesh.faces, opening_eps=args.eps, weights=weights,
                                        cell_layout=args.cells)
                frames = zip(frames, bone_frames)
            else:
                # frames as positions: rigid pieces found from the frames, if asked
                tolerance = args.rigid_tolerance
                kept = ({} if tolerance is None else
                        {"pieces": find_rigid_pieces(mesh.vertices, frames, tolerance=tolerance),
                         "rigid_tolerance": tolerance})
                solver = HierarchicalAO(mesh.vertices, mesh.faces, opening_eps=args.eps,
                                        cell_layout=args.cells, **kept)
                frames = ((frame, None) for frame in frames)
            build = time.perf_counter() - t0
            out, times, positions, bent, reuse = [], [], [], [], []
            for frame, bones in frames:
                t0 = time.perf_counter()
                if bones is not None:
                    result = solver.solve(bone_matrices=bones, bent_normals=args.bent_normals)
                else:
                    result = solver.solve(frame, bent_normals=args.bent_normals)
                times.append(time.perf_counter() - t0)
                if solver.last_reuse is not None:
                    reuse.append(solver.last_reuse)
                if args.bent_normals:
                    result, b = result
                    bent.append(b)
                out.append(result)
                if out_format.positions:
                    positions.append(np.asarray(frame, dtype=np.float32))
                bar.update(1)
    out_format.write(args.output, mesh.faces,
                     np.stack(positions) if out_format.positions else None, np.stack(out),
                     args.fps, np.arange(count) * args.every, np.stack(bent) if bent else None)
    if not args.quiet:
        if args.workers or args.scheduler:
            first, rest = times
            where = (f"on {args.workers} local workers" if args.workers
                     else f"on {args.scheduler}")
            print(f"{count} frames of {len(mesh.vertices)} vertices -> {args.output}, {where}; "
                  f"{len(build)} tasks, build {np.median(build):.2f} s each; first frames of "
                  f"tasks median {np.median(first) * 1e3:.0f} ms (loading kernels included); "
                  f"then median {np.median(rest) * 1e3:.1f} ms, min {np.min(rest) * 1e3:.1f} ms, "
                  f"max {np.max(rest) * 1e3:.1f} ms per frame (refit + walk, where it ran)")
            return 0
        rest = times[1:] or times
        print(f"{count} frames of {len(mesh.vertices)} vertices -> {args.output}; build "
              f"{build:.2f} s once; first frame {times[0] * 1e3:.0f} ms (numba compilation "
              f"included); then median {np.median(rest) * 1e3:.1f} ms, min "
              f"{np.min(rest) * 1e3:.1f} ms, max {np.max(rest) * 1e3:.1f} ms per frame "
              "(refit + walk)" + (f"; kept rigid-piece terms for {np.mean(reuse):.0%} of the "
                                  "receivers" if reuse else ""))
    return 0


def _add_cluster_options(parser, what):
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, default=None,
                       help=f"{what}, on a Dask cluster of this many worker processes started "
                            "on this machine (needs objao[dask])")
    where.add_argument("--scheduler", default=None,
                       help=f"{what}, on the Dask cluster at this scheduler address, e.g. "
                            "tcp://10.0.0.5:8786 (needs objao[dask])")


@contextlib.contextmanager
def _cluster(args):
    """(client, numba threads per task) for ``--workers`` (a local cluster, closed
    afterwards) or ``--scheduler`` (an address the batch functions connect to)."""
    if not args.workers:
        yield args.scheduler, None
        return
    import logging

    try:
        import distributed
    except ImportError:
        raise _CliError("--workers and --scheduler need dask.distributed: "
                        "pip install 'objao[dask]'") from None
    cluster = distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                       processes=True, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
    client = distributed.Client(cluster)
    try:
        # the workers share this machine's cores
        yield client, max(1, (os.cpu_count() or 1) // args.workers)
    finally:
        client.close()
        cluster.close()


def _animate_on_cluster(mesh, frames, args, update):
    """The frames in chunks on Dask workers: a local cluster or a scheduler's."""
    import numpy as np

    from ..batch import solve_frames

    arr = np.stack([np.asarray(f, dtype=np.float64) for f in frames])
    with _cluster(args) as (client, threads):
        result = solve_frames(mesh.vertices, mesh.faces, arr, client=client,
                              bent_normals=args.bent_normals, threads_per_task=threads,
                              progress=update, opening_eps=args.eps, cell_layout=args.cells)
    secs = result.frame_seconds
    rest = secs[~result.first_frames]
    times = (secs[result.first_frames], rest if len(rest) else secs)
    bent = list(result.bent_normals) if args.bent_normals else []
    return list(result.ao), bent, arr.astype(np.float32), times, result.build_seconds


def _cmd_batch(args):
    from tqdm import tqdm

    from ..batch import bake_files

    t0 = time.perf_counter()
    with _cluster(args) as (client, threads), \
            tqdm(total=len(args.inputs), desc="files", unit="file", leave=False,
                 disable=None if not args.quiet else True) as bar:
        records = bake_files(args.inputs, args.output_dir, format=args.format, client=client,
                             errors="collect", colors=_colors(args), normals=args.normals,
                             bent_normals=args.bent_normals, threads_per_task=threads,
                             progress=bar.update, **_ao_options(args))
    failed = [r for r in records if r["error"]]
    if not args.quiet:
        for r in records:
            if not r["error"]:
                print(f"{r['input']}: {r['vertices']} vertices, {r['seconds']:.2f} s, mean AO "
                      f"{r['mean_ao']:.3f} -> {r['output']}"
                      + _kept_note(r["input"], r["output"], r))

    # the failures, and the summary when there are any, always (-q too), on stderr
    for r in failed:
        print(f"objao: error: {r['input']}: {r['error']}", file=sys.stderr)
    n, seconds = len(records), time.perf_counter() - t0
    if failed:
        print(f"objao: {n - len(failed)} of {n} file{'' if n == 1 else 's'} baked, "
              f"{len(failed)} failed, in {seconds:.1f} s", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"{n} file{'' if n == 1 else 's'} in {seconds:.1f} s")
    return 0
