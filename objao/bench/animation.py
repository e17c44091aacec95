"""``objao bench animation``: the elephant clip (shared ``elephant-anim.npz``).

Per-frame time and MAE on the clip's reference frames, an Embree rebuild and
64 rays per frame beside it, and flicker on consecutive frames: the mean
absolute difference between a method's frame-to-frame change and a 1024-ray
reference's. ``--eps`` and ``--cells`` take several values: a row per
setting, in one run (the rays' sequences made once), so that the knobs for
animation compare at one state of the machine. ``--split`` prints instead
where a frame's time goes, part by part (:func:`frame_time_split`), for
frames given as positions, for skinned frames with kept piece terms and for
positions with the rigid pieces found in them (a point cache's path).
"""
import os
import statistics
import sys

import numpy as np

from ..api import DEFAULT_OPENING_EPS, HierarchicalAO, ambient_occlusion
from ..rigid_motion import find_rigid_pieces
from ..skinning import skin
from ..validation import cell_layout_argument
from .common import add_output_arguments, print_summary, shared_meshes_dir, timed, \
    write_outputs

__all__ = ["load_clip", "time_reference_frames", "fitted_solver", "flicker_sequences", "flicker",
           "animation_study", "animation_sweep", "frame_time_split", "SPLIT_PARTS",
           "cell_layout_argument", "add_arguments", "run"]

# the parts of a frame that frame_time_split reports: (name, file the
# function is defined in, function name)
SPLIT_PARTS = (("walk", "solver/walk.py", "walk"),
               ("winding", "solver/winding.py", "_winding_kernel"),   # the inside test's walk
               # the offset search, and on a mesh of one closed part (the elephant) the
               # inside test's escape rays, cast by the same walk since 2026-12-25
               # (before, a row "inside_rays" of their own)
               ("offsets", "solver/segments.py", "surface_above"),
               ("refit", "hierarchy/refit.py", "_refit_kernel"),
               ("normals", "geometry.py", "vertex_normals"),
               ("tangents", "geometry.py", "vertex_tangents"),
               ("skinning", "skinning.py", "_skin_kernel"),
               ("rigid_fit", "rigid_motion.py", "fit_pieces"))

COMMAND = "animation"
HELP = ("the elephant clip: per-frame time and MAE, Embree rebuild + 64 rays beside it, "
        "flicker on consecutive frames")


def load_clip():
    """(rest, faces, weights, bone matrices, reference frames) of the elephant clip."""
    folder = shared_meshes_dir()
    if folder is None or not os.path.exists(os.path.join(folder, "elephant-anim.npz")):
        raise FileNotFoundError("the animation study needs ../shared/meshes/elephant-anim.npz")
    clip = np.load(os.path.join(folder, "elephant-anim.npz"))
    gt = np.load(os.path.join(folder, "gt", "elephant-anim.cos.npz"))
    return (clip["rest_vertices"], clip["faces"], clip["weights"], clip["bone_matrices"],
            {key: gt[key] for key in sorted(gt.files)})


def time_reference_frames(solver, rest, faces, weights, bones, frames, skinned=None,
                          fitted=None):
    """Per reference frame (``frame_NNN`` keys): objao's and Embree's (64 rays,
    BVH rebuilt) AO and seconds, the two alternating; and, given a solver
    built with the skinning weights, its AO, seconds and share of receivers
    reusing kept terms; and the same of a solver given the frames as
    positions with rigid pieces found from them (``fitted``; needs
    ``skinned``)."""
    out = []
    for key in frames:
        f = int(key.split("_")[1])
        v = skin(rest, weights, bones[f])
        ao, objao_s = timed(solver.solve, v)
        rt, embree_s = timed(ambient_occlusion, v, faces, method="raytrace", rays=64, seed=f)
        row = (key, ao, objao_s, rt, embree_s)
        if skinned is not None:
            kept, kept_s = timed(skinned.solve, bone_matrices=bones[f])
            row += (kept, kept_s, skinned.last_reuse)
        if fitted is not None:
            found, found_s = timed(fitted.solve, v)
            row += (found, found_s, fitted.last_reuse)
        out.append(row)
    return out


def fitted_solver(rest, faces, weights, bones, **knobs):
    """The clip's frames as a point cache gives them: a solver with the rigid
    pieces :func:`objao.find_rigid_pieces` finds in the positions of all of
    them, and the seconds that search took."""
    frames = np.stack([skin(rest, weights, b) for b in bones])
    pieces, search = timed(find_rigid_pieces, rest, frames)
    return HierarchicalAO(rest, faces, pieces=pieces, **knobs), search


def flicker_sequences(solver, rest, faces, weights, bones, first, count, skinned=None,
                      rays=None, fitted=None):
    """AO of ``count`` consecutive frames from ``first``: objao's (and with kept
    rigid-piece terms, given ``skinned``; with rigid pieces found in the
    positions, given ``fitted``), 16 and 64 rays with a fixed seed and
    with a seed per frame, and a 1024-ray reference. Given ``rays``, the
    sequences of an earlier call on the same frames, its ray sequences are
    taken over instead of traced again."""
    ray_keys = ("rays16-fixed", "rays16-per-frame", "rays64-fixed", "rays64-per-frame",
                "reference")
    seqs = {"objao": []}
    if skinned is not None:
        seqs["objao-kept"] = []
    if fitted is not None:
        seqs["objao-fitted"] = []
    seqs.update({key: [] if rays is None else rays[key] for key in ray_keys})
    for k, f in enumerate(range(first, first + count)):
        v = skin(rest, weights, bones[f])
        seqs["objao"].append(solver.solve(v))
        if skinned is not None:
            seqs["objao-kept"].append(skinned.solve(bone_matrices=bones[f]))
        if fitted is not None:
            seqs["objao-fitted"].append(fitted.solve(v))
        if rays is not None:
            continue
        seqs["reference"].append(ambient_occlusion(v, faces, method="raytrace", rays=1024, seed=1))
        for n in (16, 64):
            seqs[f"rays{n}-fixed"].append(ambient_occlusion(v, faces, method="raytrace",
                                                            rays=n, seed=7))
            seqs[f"rays{n}-per-frame"].append(ambient_occlusion(
                v, faces, method="raytrace", rays=n, seed=1000 + k))
    return seqs


def flicker(seq, ref):
    """Mean over consecutive frames of ``|(a_k - a_k-1) - (r_k - r_k-1)|``, averaged."""
    fl = [float(np.abs((seq[k] - seq[k - 1]) - (ref[k] - ref[k - 1])).mean())
          for k in range(1, len(seq))]
    return float(np.mean(fl))


def animation_study(first=100, count=20, repeats=1, eps=None, out=sys.stdout, cells=None,
                    rays=None):
    """The elephant clip: one summary row (times, MAE, flicker) for the solver
    at ``opening_eps=eps`` and ``cell_layout=cells`` (None: its defaults).
    ``rays``: a dict that keeps the flicker run's ray sequences, filled by the
    first call that is given it and taken over by later ones."""
    rest, faces, weights, bones, gt = load_clip()
    eps = DEFAULT_OPENING_EPS if eps is None else eps
    knobs = {"opening_eps": eps} if cells is None else {"opening_eps": eps,
                                                         "cell_layout": tuple(cells)}
    solver, build = timed(HierarchicalAO, rest, faces, **knobs)
    _, first_call = timed(solver.solve, skin(rest, weights, bones[0]))
    skinned, skinned_build = timed(HierarchicalAO, rest, faces, weights=weights, **knobs)
    _, kept_first = timed(skinned.solve, bone_matrices=bones[0])  # makes the kept terms
    fitted, search = fitted_solver(rest, faces, weights, bones, **knobs)
    _, fitted_first = timed(fitted.solve, skin(rest, weights, bones[0]))
    timed_frames = time_reference_frames(solver, rest, faces, weights, bones, gt, skinned,
                                         fitted)
    # rows: key, AO, seconds, Embree's AO, its seconds, then the kept-term solve's
    objao_t = [row[2] for row in timed_frames]
    embree_t = [row[4] for row in timed_frames]
    maes = [float(np.abs(row[1] - gt[row[0]]).mean()) for row in timed_frames]
    maes64 = [float(np.abs(row[3] - gt[row[0]]).mean()) for row in timed_frames]
    layout = solver.cell_layout
    summary = {"opening_eps": float(eps), "cells": f"{layout[0]}x{layout[1]}",
               "frames_timed": len(objao_t), "build_s": build, "first_call_s": first_call,
               "objao_ms_median": 1e3 * statistics.median(objao_t),
               "embree64_ms_median": 1e3 * statistics.median(embree_t),
               "ratio": statistics.median(objao_t) / statistics.median(embree_t),
               "objao_mae_mean": float(np.mean(maes)), "objao_mae_max": float(np.max(maes)),
               "embree64_mae_mean": float(np.mean(maes64))}
    kept_t = [row[6] for row in timed_frames]
    kept_maes = [float(np.abs(row[5] - gt[row[0]]).mean()) for row in timed_frames]
    summary.update({
        "kept_first_call_s": kept_first,
        "kept_ms_median": 1e3 * statistics.median(kept_t),
        "kept_ratio": statistics.median(kept_t) / statistics.median(embree_t),
        "kept_reuse_share": float(np.mean([row[7] for row in timed_frames])),
        "kept_mae_mean": float(np.mean(kept_maes)), "kept_mae_max": float(np.max(kept_maes)),
        "kept_vs_full_mean": float(np.mean([np.abs(row[5] - row[1]).mean()
                                            for row in timed_frames]))})
    # the frames as positions, rigid pieces found from them (a point cache's path)
    fitted_t = [row[9] for row in timed_frames]
    fitted_maes = [float(np.abs(row[8] - gt[row[0]]).mean()) for row in timed_frames]
    summary.update({
        "fitted_search_s": search, "fitted_first_call_s": fitted_first,
        "fitted_ms_median": 1e3 * statistics.median(fitted_t),
        "fitted_ratio": statistics.median(fitted_t) / statistics.median(embree_t),
        "fitted_reuse_share": float(np.mean([row[10] for row in timed_frames])),
        "fitted_mae_mean": float(np.mean(fitted_maes)),
        "fitted_mae_max": float(np.max(fitted_maes)),
        "fitted_vs_full_mean": float(np.mean([np.abs(row[8] - row[1]).mean()
                                              for row in timed_frames]))})
    # an empty dict is filled with this run's ray sequences, a full one lends them
    seqs = flicker_sequences(solver, rest, faces, weights, bones, first, count, skinned,
                             rays=rays or None, fitted=fitted)
    if rays is not None and not rays:
        rays.update({k: v for k, v in seqs.items() if not k.startswith("objao")})
    ref = seqs.pop("reference")
    for name, seq in seqs.items():
        summary[f"flicker_{name}"] = flicker(seq, ref)
    print_summary(summary, out)
    return [summary]


def animation_sweep(eps_values, layouts=(None,), first=100, count=20, out=sys.stdout):
    """:func:`animation_study` for every opening_eps in ``eps_values`` and
    cell layout in ``layouts`` (None: the solver's own), in one run: a row per
    setting, every row's Embree frames timed beside its own, the flicker
    run's rays traced once."""
    rays, rows = {}, []
    for eps in eps_values:
        for cells in layouts:
            rows += animation_study(first=first, count=count, eps=eps, cells=cells, out=out,
                                    rays=rays)
            if out is not None:
                print(file=out)
    return rows


def frame_time_split(first=61, count=20, step=3, eps=None, cells=None):
    """Where a frame's time goes: the clip's frames ``first, first + step,
    ...`` solved as positions (``solve(vertices)``, as from a point cache) and
    as poses of the skinned solver (kept piece terms), under cProfile; per
    path a row of the mean milliseconds per frame of each part
    (``SPLIT_PARTS``: the cumulative time of its function), the rest, the
    whole frame, and the share of receivers reusing kept terms. ``cells``: a
    ``(rings, sectors)`` layout (default: the solver's own)."""
    import cProfile
    import pstats
    import time

    rest, faces, weights, bones, _ = load_clip()
    eps = DEFAULT_OPENING_EPS if eps is None else eps
    frames = list(range(first, min(first + count * step, len(bones)), step))
    layout = {} if cells is None else {"cell_layout": cells}
    plain = HierarchicalAO(rest, faces, opening_eps=eps, **layout)
    skinned = HierarchicalAO(rest, faces, opening_eps=eps, weights=weights, **layout)
    plain.solve(skin(rest, weights, bones[0]))        # compiled, built, kept terms made
    skinned.solve(bone_matrices=bones[0])
    fitted, _ = fitted_solver(rest, faces, weights, bones, opening_eps=eps, **layout)
    fitted.solve(skin(rest, weights, bones[0]))
    positions = {f: skin(rest, weights, bones[f]) for f in frames}
    reuse = {"positions": [0.0], "skinned, kept piece terms": [],
             "positions, rigid pieces found": []}

    def pose(f):
        skinned.solve(bone_matrices=bones[f])
        reuse["skinned, kept piece terms"].append(skinned.last_reuse)

    def found(f):
        fitted.solve(positions[f])
        reuse["positions, rigid pieces found"].append(fitted.last_reuse)

    rows = []
    for path, solve in (("positions", lambda f: plain.solve(positions[f])),
                        ("skinned, kept piece terms", pose),
                        ("positions, rigid pieces found", found)):
        profile = cProfile.Profile()
        t0 = time.perf_counter()
        profile.enable()
        for f in frames:
            solve(f)
        profile.disable()
        whole = (time.perf_counter() - t0) / len(frames)
        stats = pstats.Stats(profile).stats
        row = {"path": path, "frames": len(frames), "opening_eps": eps,
               "cells": "x".join(str(c) for c in plain.cell_layout)}
        for name, file, func in SPLIT_PARTS:
            row[f"{name}_ms"] = 1e3 * sum(
                v[3] for (path_, _, fn), v in stats.items()
                if fn == func and path_.replace(os.sep, "/").endswith(file)) / len(frames)
        row["rest_ms"] = 1e3 * whole - sum(row[f"{name}_ms"] for name, _, _ in SPLIT_PARTS)
        row["frame_ms"] = 1e3 * whole
        row["reuse_share"] = float(np.mean(reuse[path]))
        rows.append(row)
    return rows


def add_arguments(parser):
    parser.add_argument("--first", type=int, default=100,
                        help="first frame of the flicker run (default 100)")
    parser.add_argument("--count", type=int, default=20,
                        help="consecutive frames of the flicker run (default 20)")
    parser.add_argument("--eps", type=float, nargs="+", default=[DEFAULT_OPENING_EPS],
                        help=f"opening_eps, one or several (a row each; default "
                             f"{DEFAULT_OPENING_EPS:g})")
    parser.add_argument("--cells", type=cell_layout_argument, nargs="+", default=[None],
                        metavar="RxS",
                        help="cell layouts, one or several (a row each), as RINGSxSECTORS "
                             "or auto (the solver's own; the default)")
    parser.add_argument("--split", action="store_true",
                        help="where a frame's time goes, part by part (frames --first, every "
                             "third, --count of them), as positions, skinned and as positions "
                             "with the rigid pieces found in them, at one --eps "
                             "and one --cells")
    add_output_arguments(parser, "animation.csv")


def run(args):
    if args.split:
        if len(args.eps) > 1 or len(args.cells) > 1:
            raise SystemExit("objao bench animation --split takes one --eps and one --cells")
        rows = frame_time_split(first=args.first, count=args.count, eps=args.eps[0],
                                cells=args.cells[0])
        for row in rows:
            print_summary(row, sys.stdout)
            print()
        write_outputs(rows, args)
        return rows
    rows = animation_sweep(args.eps, args.cells, first=args.first, count=args.count,
                           out=sys.stdout)
    write_outputs(rows, args)
    return rows
