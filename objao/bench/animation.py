"""``objao bench animation``: the elephant clip (shared ``elephant-anim.npz``).

Per-frame time and MAE on the clip's reference frames, an Embree rebuild and
64 rays per frame beside it, and flicker on consecutive frames: the mean
absolute difference between a method's frame-to-frame change and a 1024-ray
reference's.
"""
import os
import statistics
import sys

import numpy as np

from ..api import DEFAULT_OPENING_EPS, HierarchicalAO, ambient_occlusion
from ..skinning import skin
from .common import add_output_arguments, print_summary, shared_meshes_dir, timed, \
    write_outputs

__all__ = ["load_clip", "time_reference_frames", "flicker_sequences", "flicker",
           "animation_study", "add_arguments", "run"]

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


def time_reference_frames(solver, rest, faces, weights, bones, frames, skinned=None):
    """Per reference frame (``frame_NNN`` keys): objao's and Embree's (64 rays,
    BVH rebuilt) AO and seconds, the two alternating; and, given a solver
    built with the skinning weights, its AO, seconds and share of receivers
    reusing kept terms."""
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
        out.append(row)
    return out


def flicker_sequences(solver, rest, faces, weights, bones, first, count, skinned=None):
    """AO of ``count`` consecutive frames from ``first``: objao's (and with kept
    rigid-piece terms, given ``skinned``), 16 and 64 rays with a fixed seed and
    with a seed per frame, and a 1024-ray reference."""
    seqs = {"objao": [], "rays16-fixed": [], "rays16-per-frame": [], "rays64-fixed": [],
            "rays64-per-frame": [], "reference": []}
    if skinned is not None:
        seqs["objao-kept"] = []
    for k, f in enumerate(range(first, first + count)):
        v = skin(rest, weights, bones[f])
        seqs["objao"].append(solver.solve(v))
        if skinned is not None:
            seqs["objao-kept"].append(skinned.solve(bone_matrices=bones[f]))
        seqs["reference"].append(ambient_occlusion(v, faces, method="raytrace", rays=1024, seed=1))
        for rays in (16, 64):
            seqs[f"rays{rays}-fixed"].append(ambient_occlusion(v, faces, method="raytrace",
                                                               rays=rays, seed=7))
            seqs[f"rays{rays}-per-frame"].append(ambient_occlusion(
                v, faces, method="raytrace", rays=rays, seed=1000 + k))
    return seqs


def flicker(seq, ref):
    """Mean over consecutive frames of ``|(a_k - a_k-1) - (r_k - r_k-1)|``, averaged."""
    fl = [float(np.abs((seq[k] - seq[k - 1]) - (ref[k] - ref[k - 1])).mean())
          for k in range(1, len(seq))]
    return float(np.mean(fl))


def animation_study(first=100, count=20, repeats=1, eps=None, out=sys.stdout):
    """The elephant clip: one summary row (times, MAE, flicker)."""
    rest, faces, weights, bones, gt = load_clip()
    eps = DEFAULT_OPENING_EPS if eps is None else eps
    solver, build = timed(HierarchicalAO, rest, faces, opening_eps=eps)
    _, first_call = timed(solver.solve, skin(rest, weights, bones[0]))
    skinned, skinned_build = timed(HierarchicalAO, rest, faces, opening_eps=eps, weights=weights)
    _, kept_first = timed(skinned.solve, bone_matrices=bones[0])  # makes the kept terms
    timed_frames = time_reference_frames(solver, rest, faces, weights, bones, gt, skinned)
    # rows: key, AO, seconds, Embree's AO, its seconds, then the kept-term solve's
    objao_t = [row[2] for row in timed_frames]
    embree_t = [row[4] for row in timed_frames]
    maes = [float(np.abs(row[1] - gt[row[0]]).mean()) for row in timed_frames]
    maes64 = [float(np.abs(row[3] - gt[row[0]]).mean()) for row in timed_frames]
    summary = {"frames_timed": len(objao_t), "build_s": build, "first_call_s": first_call,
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
    seqs = flicker_sequences(solver, rest, faces, weights, bones, first, count, skinned)
    ref = seqs.pop("reference")
    for name, seq in seqs.items():
        summary[f"flicker_{name}"] = flicker(seq, ref)
    print_summary(summary, out)
    return [summary]


def add_arguments(parser):
    parser.add_argument("--first", type=int, default=100,
                        help="first frame of the flicker run (default 100)")
    parser.add_argument("--count", type=int, default=20,
                        help="consecutive frames of the flicker run (default 20)")
    parser.add_argument("--eps", type=float, default=DEFAULT_OPENING_EPS,
                        help=f"opening_eps (default {DEFAULT_OPENING_EPS:g})")
    add_output_arguments(parser, "animation.csv")


def run(args):
    rows = animation_study(first=args.first, count=args.count, eps=args.eps, out=sys.stdout)
    write_outputs(rows, args)
    return rows
