"""``objao bench scene``: rigid objects on a ground slab, a few moving per frame.

A cached frame of :class:`objao.Scene` (only the pair terms that changed
recomputed) against a full recompute of the same frame: time, pair terms
computed, and the largest difference between the two (0 expected).
"""
import statistics
import sys

import numpy as np

from ..scene import Scene
from .common import add_output_arguments, positive_int, print_summary, timed, write_outputs

__all__ = ["make_scene", "rigid_scene_study", "add_arguments", "run"]

COMMAND = "scene"
HELP = "30 rigid objects, 3 moving per frame: a cached frame against a full recompute"


def make_scene(objects=30, seed=0):
    """A ground slab and ``objects`` boxes and spheres on it (rigid), placed at random."""
    import trimesh
    from trimesh.remesh import subdivide_to_size

    rng = np.random.default_rng(seed)
    scene = Scene()
    slab = trimesh.creation.box(extents=[12, 12, 0.1])
    gv, gf = subdivide_to_size(slab.vertices, slab.faces, max_edge=0.5)
    scene.add(gv - [0, 0, 0.05], gf, name="ground")
    objs = []
    for k in range(objects):
        m = trimesh.creation.icosphere(subdivisions=2, radius=0.3) if k % 2 else \
            trimesh.creation.box(extents=[0.5, 0.5, 0.5])
        t = np.eye(4)
        t[:3, 3] = [rng.uniform(-5, 5), rng.uniform(-5, 5), 0.35]
        objs.append(scene.add(m, motion="rigid", transform=t))
    return scene, objs


def rigid_scene_study(objects=30, moving=3, frames=8, out=sys.stdout):
    """``objects`` rigid objects on a ground slab, ``moving`` of them moving per
    frame: a cached frame against a full recompute of the same frame."""
    scene, objs = make_scene(objects)
    _, first = timed(scene.solve)
    cached_t, full_t, worst, computed = [], [], 0.0, []
    for f in range(frames):
        for k in range(moving):
            o = objs[(f * moving + k) % objects]
            t = o.transform.copy()
            t[:3, 3] += [0.1, 0.05, 0.0]
            scene.update(o, transform=t)
        cached, seconds = timed(scene.solve)
        cached_t.append(seconds)
        computed.append(scene.stats["computed"])
        pairs = scene.stats["pairs"]
        full, seconds = timed(scene.solve, cache=False)
        full_t.append(seconds)
        worst = max(worst, max(float(np.abs(cached[o] - full[o]).max()) for o in scene.objects))
        scene.solve()  # the cache again holds this frame
    row = {"objects": objects + 1, "moving": moving, "first_solve_s": first,
           "cached_ms_median": 1e3 * statistics.median(cached_t),
           "full_ms_median": 1e3 * statistics.median(full_t),
           "ratio": statistics.median(cached_t) / statistics.median(full_t),
           "pairs": pairs, "pairs_computed_median": statistics.median(computed),
           "max_abs_difference": worst}
    print_summary(row, out, width=24)
    return [row]


def add_arguments(parser):
    parser.add_argument("--objects", type=positive_int, default=30,
                        help="rigid objects on the slab (default 30)")
    parser.add_argument("--moving", type=positive_int, default=3,
                        help="objects moved per frame (default 3)")
    parser.add_argument("--frames", type=positive_int, default=8,
                        help="frames timed (default 8)")
    add_output_arguments(parser, "scene.csv")


def run(args):
    rows = rigid_scene_study(objects=args.objects, moving=args.moving, frames=args.frames,
                             out=sys.stdout)
    write_outputs(rows, args)
    return rows
