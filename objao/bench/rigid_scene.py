"""``objao bench scene``: rigid objects on a ground slab, a few moving per frame.

A cached frame of :class:`objao.Scene` (only the pair terms that changed
recomputed) against a full recompute of the same frame: time, pair terms
computed, and the largest difference between the two (0 expected).

With ``--assembly NAME`` the scene is instead a multi-part mesh (a hard scene
of :mod:`objao.procedural` or a file) split into one rigid object per part,
parts that touch and interpenetrate: some of each part's receivers lie inside
another, and no pair walks them. Beside the cached frame and the full
recompute, one walk of the joined mesh (:class:`objao.HierarchicalAO`).
"""
import statistics
import sys

import numpy as np

from ..geometry import mesh_parts
from ..hierarchical import HierarchicalAO
from ..scene import Scene
from .common import (add_output_arguments, load_case_mesh, positive_int, print_summary, timed,
                     write_outputs)

__all__ = ["make_scene", "rigid_scene_study", "split_parts", "assembly_scene",
           "assembly_scene_study", "add_arguments", "run"]

COMMAND = "scene"
HELP = "30 rigid objects, 3 moving per frame: a cached frame against a full recompute"


def make_scene(objects=30, seed=0, wide=False):
    """A ground slab and ``objects`` boxes and spheres on it (rigid), placed at
    random: on a 12 x 12 slab, or (``wide``) on one that grows with their
    number, 1.2 sqrt(objects) on a side, so that each object has about the
    same room and most are far from any one."""
    import trimesh
    from trimesh.remesh import subdivide_to_size

    rng = np.random.default_rng(seed)
    scene = Scene()
    side = max(12.0, 1.2 * np.sqrt(objects)) if wide else 12.0
    slab = trimesh.creation.box(extents=[side, side, 0.1])
    gv, gf = subdivide_to_size(slab.vertices, slab.faces, max_edge=side / 24.0)
    scene.add(gv - [0, 0, 0.05], gf, name="ground")
    objs = []
    reach = side / 2.0 - 1.0
    for k in range(objects):
        m = trimesh.creation.icosphere(subdivisions=2, radius=0.3) if k % 2 else \
            trimesh.creation.box(extents=[0.5, 0.5, 0.5])
        t = np.eye(4)
        t[:3, 3] = [rng.uniform(-reach, reach), rng.uniform(-reach, reach), 0.35]
        objs.append(scene.add(m, motion="rigid", transform=t))
    return scene, objs


def _cached_against_full(scene, frames, move, beside=None):
    """Per frame: ``move(frame)``, then a cached frame and a full recompute of
    it, timed, and ``beside()`` timed after them if given. Returns the cached
    and full seconds, each cached frame's ``stats``, the seconds of
    ``beside`` and the largest difference between cached and full AO."""
    cached_t, full_t, stats, beside_t, worst = [], [], [], [], 0.0
    for frame in range(frames):
        move(frame)
        cached, seconds = timed(scene.solve)
        cached_t.append(seconds)
        stats.append(dict(scene.stats))
        full, seconds = timed(scene.solve, cache=False)
        full_t.append(seconds)
        worst = max(worst, max(float(np.abs(cached[o] - full[o]).max()) for o in scene.objects))
        if beside is not None:
            beside_t.append(timed(beside)[1])
        scene.solve()  # the cache again holds this frame
    return cached_t, full_t, stats, beside_t, worst


def _timing_columns(cached_t, full_t, stats):
    return {"cached_ms_median": 1e3 * statistics.median(cached_t),
            "full_ms_median": 1e3 * statistics.median(full_t),
            "ratio": statistics.median(cached_t) / statistics.median(full_t),
            "pairs": stats[-1]["pairs"],
            "pairs_computed_median": statistics.median(s["computed"] for s in stats)}


def _memory_column(scene):
    return {"kept_mb": scene.kept_bytes / 1e6}


def rigid_scene_study(objects=30, moving=3, frames=8, out=sys.stdout, wide=False):
    """``objects`` rigid objects on a ground slab (``wide``: see :func:`make_scene`),
    ``moving`` of them moving per frame: a cached frame against a full
    recompute of the same frame."""
    scene, objs = make_scene(objects, wide=wide)
    _, first = timed(scene.solve)

    def move(frame):
        for k in range(moving):
            o = objs[(frame * moving + k) % objects]
            t = o.transform.copy()
            t[:3, 3] += [0.1, 0.05, 0.0]
            scene.update(o, transform=t)

    cached_t, full_t, stats, _, worst = _cached_against_full(scene, frames, move)
    row = {"objects": objects + 1, "moving": moving, "wide": wide, "first_solve_s": first,
           **_timing_columns(cached_t, full_t, stats), **_memory_column(scene),
           "max_abs_difference": worst}
    print_summary(row, out, width=24)
    return [row]


def split_parts(vertices, faces):
    """A mesh's parts (:func:`objao.geometry.mesh_parts`) as ``(vertices, faces,
    indices)`` each, ``indices`` its vertices' places in the mesh, in order."""
    face_part, _ = mesh_parts(vertices, faces)
    out = []
    for p in range(int(face_part.max()) + 1 if len(face_part) else 0):
        f = faces[face_part == p]
        used = np.unique(f)
        local = np.full(len(vertices), -1, dtype=np.int64)
        local[used] = np.arange(len(used))
        out.append((vertices[used], local[f], used))
    return out


def assembly_scene(name):
    """A :class:`Scene` of one rigid object per part of mesh ``name``, in place
    (identity poses); with the parts' vertex indices in the joined mesh and
    the joined mesh itself."""
    _, mesh, _ = load_case_mesh(name)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    scene = Scene()
    parts = split_parts(v, f)
    objs = [scene.add(pv, pf, motion="rigid", transform=np.eye(4), name=f"part{k}")
            for k, (pv, pf, _) in enumerate(parts)]
    return scene, objs, [idx for _, _, idx in parts], (v, f)


def assembly_scene_study(name="assembly-60", moving=3, frames=6, out=sys.stdout):
    """A multi-part mesh as a scene of one rigid object per part, ``moving``
    parts shifted per frame (back and forth, 1 % of the mesh's diagonal, so that
    touching parts move into and out of each other): a cached frame, a full
    recompute of it, and one walk of the joined mesh at the same pose."""
    scene, objs, indices, (v, f) = assembly_scene(name)
    step = 0.01 * float(np.linalg.norm(np.ptp(v, axis=0)))
    _, first = timed(scene.solve)
    joined = HierarchicalAO(v, f)
    _, joined_first = timed(joined.solve)
    rng = np.random.default_rng(0)
    posed = v.copy()

    def move(frame):
        sign = 1.0 if frame % 2 == 0 else -1.0
        for k in range(moving):
            o = objs[(frame // 2 * moving + k) % len(objs)]
            t = o.transform.copy()
            t[:3, 3] += sign * step * rng.normal(size=3)
            scene.update(o, transform=t)
            posed[indices[o.index]] = o.rest + t[:3, 3]

    cached_t, full_t, stats, joined_t, worst = _cached_against_full(
        scene, frames, move, beside=lambda: joined.solve(posed))
    receivers = sum(len(o.rest) for o in objs)
    row = {"mesh": name, "objects": len(objs), "vertices": receivers, "moving": moving,
           "first_solve_s": first, "joined_first_solve_s": joined_first,
           **_timing_columns(cached_t, full_t, stats),
           "joined_ms_median": 1e3 * statistics.median(joined_t),
           "pairs_culled": stats[-1]["culled"],
           "buried_share": statistics.median(s["buried"] for s in stats) / receivers,
           **_memory_column(scene), "max_abs_difference": worst}
    print_summary(row, out, width=24)
    return [row]


def add_arguments(parser):
    parser.add_argument("--objects", type=positive_int, default=30,
                        help="rigid objects on the slab (default 30)")
    parser.add_argument("--moving", type=positive_int, default=3,
                        help="objects moved per frame (default 3)")
    parser.add_argument("--frames", type=positive_int, default=8,
                        help="frames timed (default 8)")
    parser.add_argument("--wide", action="store_true",
                        help="the slab grows with the objects (1.2 sqrt(N) on a side) instead "
                             "of 12 x 12: most objects far from any one, as in a large scene")
    parser.add_argument("--assembly", metavar="MESH", default=None,
                        help="instead, a multi-part mesh (a hard scene such as assembly-60, "
                             "box-of-balls or gearbox, or a file) as one rigid object per "
                             "part; --objects is then not used")
    add_output_arguments(parser, "scene.csv")


def run(args):
    if args.assembly is not None:
        rows = assembly_scene_study(args.assembly, moving=args.moving, frames=args.frames,
                                    out=sys.stdout)
    else:
        rows = rigid_scene_study(objects=args.objects, moving=args.moving, frames=args.frames,
                                 out=sys.stdout, wide=args.wide)
    write_outputs(rows, args)
    return rows
