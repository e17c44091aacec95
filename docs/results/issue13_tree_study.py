"""Old tree against new, same run: build, visits, exact elements, MAE and times.

    NUMBA_NUM_THREADS=1 python docs/results/issue13_tree_study.py \
        --old-commit a5ddb66 --csv docs/results/issue13_tree.csv

The old tree is ``objao/hierarchy/build.py`` at ``--old-commit`` (read with
``git show``), fed to today's refit and walks; the new one is this checkout's.
Times are ``time.process_time()`` (CPU seconds of the process, all threads),
medians of ``--repeats``, old and new interleaved; with NUMBA_NUM_THREADS=1
they are single-core times that a busy machine disturbs little. Exact
elements per receiver come from ``tests/walk_counts.py`` (the walk's opening
rule replayed in numpy; a test checks it against the kernel's visits) on
``--sample`` receivers, at the vertices pushed out by 1e-4 of the diagonal.
References: ``../shared/meshes/gt`` for the shared meshes, 2048 stratified
rays (``bench-cache/NAME.ref2048.npy``, made as ``objao bench`` makes them)
for the procedural scenes.
"""
import argparse
import csv
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests"))

import objao  # noqa: E402
import objao.api as api  # noqa: E402
from objao.api import RECEIVER_OFFSET, WINDING_EPS  # noqa: E402
from objao.geometry import bounding_diagonal, vertex_tangents  # noqa: E402
from objao.hierarchy import Hierarchy, build_hierarchy, refit  # noqa: E402
from objao.procedural import HARD_SCENES  # noqa: E402
from objao.solver import hierarchy_occlusion, surface_above, winding_numbers  # noqa: E402
from walk_counts import walk_counts  # noqa: E402

SHARED = os.path.normpath(os.path.join(ROOT, "..", "shared", "meshes"))
MESHES = ["gearbox", "assembly-60", "nested-shells", "stacked-plates", "box-of-balls",
          "fandisk.obj", "rocker-arm.obj", "elephant.obj", "stanford-bunny.obj"]


def old_builder(commit):
    src = subprocess.run(["git", "-C", ROOT, "show", f"{commit}:objao/hierarchy/build.py"],
                         check=True, capture_output=True, text=True).stdout
    src = src.replace("from ..geometry import", "from objao.geometry import")
    path = os.path.join(tempfile.mkdtemp(), "old_build.py")
    with open(path, "w") as fh:
        fh.write(src)
    spec = importlib.util.spec_from_file_location("old_build", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)

    def build(v, f):
        o = module.build_hierarchy(v, f)
        h = Hierarchy(o.faces, o.vertex_count, o.tri_order, o.child_start, o.child_count,
                      o.tri_start, o.tri_count, o.level, o.decimated_levels,
                      o.decimation_level, o.tri_closed)
        h.closed_part_root[:] = 0   # the old winding walk: no part skipped
        return h
    return build


def load(name, cache):
    if name in HARD_SCENES:
        v, f = HARD_SCENES[name]()
        path = os.path.join(cache, f"{name}.ref2048.npy")
        if not os.path.exists(path):
            import trimesh
            os.makedirs(cache, exist_ok=True)
            np.save(path, objao.ambient_occlusion(trimesh.Trimesh(v, f, process=False),
                                                  method="raytrace", rays=2048, seed=2048))
        return v, f, np.load(path)
    m = objao.load_mesh(os.path.join(SHARED, name))
    return (np.asarray(m.vertices), np.asarray(m.faces),
            np.load(os.path.join(SHARED, "gt", name + ".cos.npy")))


def cpu(fn):
    t = time.process_time()
    out = fn()
    return time.process_time() - t, out


def measure(name, builders, repeats, sample, eps, cache):
    v, f, ref = load(name, cache)
    n = objao.vertex_normals(v, f)
    points = v + RECEIVER_OFFSET * bounding_diagonal(v) * n
    tangents = vertex_tangents(v, f, n)
    idx = np.random.default_rng(0).choice(len(v), min(sample, len(v)), replace=False)
    times = {label: {k: [] for k in ("build", "call", "walk", "winding", "offset")}
             for label in builders}
    rows = {}
    for rep in range(repeats):
        for label, build in builders.items():
            t = times[label]
            seconds, h = cpu(lambda: build(v, f))
            t["build"].append(seconds)

            def whole_call():
                # what ambient_occlusion does: build, refit, offsets, walk, inside test
                s = objao.HierarchicalAO(v, f, opening_eps=eps)
                return s, s.solve()
            api.build_hierarchy = build   # the constructor builds this tree
            try:
                seconds, (solver, ao) = cpu(whole_call)
            finally:
                api.build_hierarchy = build_hierarchy
            t["call"].append(seconds)
            d = solver._data
            seconds, _ = cpu(lambda: hierarchy_occlusion(h, d, points, n, opening_eps=eps,
                                                         tangents=tangents))
            t["walk"].append(seconds)
            seconds, _ = cpu(lambda: winding_numbers(h, d, points, opening_eps=WINDING_EPS))
            t["winding"].append(seconds)
            offset = RECEIVER_OFFSET * bounding_diagonal(v)
            seconds, _ = cpu(lambda: surface_above(h, d, v, n, offset * 1e-3, 2 * offset))
            t["offset"].append(seconds)
            if rep == 0:
                counts = walk_counts(h, d, points[idx], n[idx], opening_eps=eps)
                bottom = h.child_count == 0
                rows[label] = {
                    "mesh": name, "tree": label, "vertices": len(v), "faces": len(f),
                    "elements": h.element_count, "nodes": h.node_count,
                    "parts": h.part_count, "max_leaf": int(h.tri_count[bottom].max()),
                    "mean_leaf": float(h.tri_count[bottom].mean()),
                    "visits": float(solver.last_visits.mean()),
                    "exact_elements": float(counts["exact_elements"].mean()),
                    "exact_calls": float(counts["exact_calls"].mean()),
                    "far_nodes": float(counts["far_nodes"].mean()),
                    "point_elements": float(counts["point_elements"].mean()),
                    "mae": float(np.abs(ao.astype(float) - ref).mean()),
                    "bias": float((ao.astype(float) - ref).mean())}
    for label in builders:
        for k, values in times[label].items():
            rows[label][f"{k}_s"] = statistics.median(values)
    return list(rows.values())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mesh", nargs="+", default=MESHES)
    p.add_argument("--old-commit", default="a5ddb66")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--sample", type=int, default=300)
    p.add_argument("--eps", type=float, default=8.0)
    p.add_argument("--cache", default=os.path.join(ROOT, "bench-cache"))
    p.add_argument("--csv")
    p.add_argument("--new", default="", help="build_hierarchy keywords, e.g. 'aspect=4'")
    args = p.parse_args(argv)
    new_kw = eval(f"dict({args.new})")
    builders = {"old": old_builder(args.old_commit),
                "new": lambda v, f: build_hierarchy(v, f, **new_kw)}
    rows = []
    cols = ["mesh", "tree", "build_s", "visits", "exact_elements", "exact_calls", "mae",
            "call_s", "walk_s", "winding_s", "offset_s", "max_leaf", "elements", "parts"]
    print(" | ".join(cols), flush=True)
    for name in args.mesh:
        for row in measure(name, builders, args.repeats, args.sample, args.eps, args.cache):
            rows.append(row)
            print(" | ".join(f"{row[c]:.4g}" if isinstance(row[c], float) else str(row[c])
                             for c in cols), flush=True)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
