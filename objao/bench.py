"""Accuracy-vs-time benchmark: every speed or accuracy claim, reproducible in one command.

``python -m objao.bench --mesh fandisk rocker-arm --method raytrace:16 exact``
prints a table and writes CSV (and JSON) with, per method and mesh: vertices,
the first call's seconds (numba compile included), the median of repeated
calls, the compile time (first minus median), and MAE, 95th percentile and
bias of the error against a reference AO array.

Methods are written ``NAME[:N]``: ``raytrace:64`` (N rays), ``hierarchy:8``
(N = opening_eps, saturating cells), ``hierarchy-cull:8`` (cells with
``cull_hidden=True``), ``hierarchy-sum:8`` and ``hierarchy-bunnell:8`` (other
visibility treatments), ``exact`` and
``exact-cells``; ``embree-plain:16`` is the baseline that objao's ray mode is
compared with, a plain embreex call with numpy-made random cosine-weighted
rays, one thread. Every time covers the whole call, hierarchy build included.

Meshes are shared mesh names, files, or the procedural hard scenes of
:mod:`objao.procedural` (``assembly-60``, ``nested-shells``, ``stacked-plates``,
``box-of-balls``), whose reference is 2048 stratified rays, made once and kept
in ``--cache``.

``--study`` runs the accuracy-vs-time sweep and also writes a PNG plot and the
time ratio objao / Embree at matched MAE per mesh.
"""
import argparse
import csv
import json
import math
import os
import statistics
import sys
import time

import numpy as np

from .api import RECEIVER_OFFSET, ambient_occlusion
from .geometry import as_vertices_faces, bounding_diagonal, vertex_normals
from .io import load_mesh
from .solver import (SKIP_DEPOSITS, SKIP_EXACT_TRIANGLES, SKIP_NODES, SKIP_POINT_TRIANGLES,
                     hierarchy_occlusion)

__all__ = ["shared_meshes_dir", "resolve_mesh", "plain_embree_ao", "run_benchmark", "main"]

DEFAULT_MESHES = ("fandisk", "rocker-arm", "stanford-bunny")
DEFAULT_METHODS = ("raytrace:16", "raytrace:64", "raytrace:256", "embree-plain:16", "exact")


def shared_meshes_dir():
    """The folder of shared test meshes: ``$OBJAO_SHARED/meshes`` or ``../shared/meshes``.

    Returns None when neither exists (as on a user's machine).
    """
    candidates = []
    if os.environ.get("OBJAO_SHARED"):
        candidates.append(os.path.join(os.environ["OBJAO_SHARED"], "meshes"))
    here = os.path.dirname(os.path.abspath(__file__))
    candidates += [os.path.join(os.getcwd(), "..", "shared", "meshes"),
                   os.path.join(here, "..", "..", "shared", "meshes")]
    for c in candidates:
        if os.path.isdir(c):
            return os.path.normpath(c)
    return None


def resolve_mesh(name):
    """Mesh path and reference-AO path (or None) for a shared-mesh name or a file."""
    if os.path.exists(name):
        return name, None
    folder = shared_meshes_dir()
    if folder is None:
        raise FileNotFoundError(
            f"{name!r} is neither a file nor a shared mesh (no ../shared/meshes here)")
    for fname in sorted(os.listdir(folder)):
        stem = fname.rsplit(".", 1)[0]
        if fname == name or stem == name:
            ref = os.path.join(folder, "gt", fname + ".cos.npy")
            return os.path.join(folder, fname), (ref if os.path.exists(ref) else None)
    raise FileNotFoundError(f"no shared mesh called {name!r} in {folder}")


def plain_embree_ao(vertices, faces, normals, rays, seed=0):
    """The plain embreex loop: numpy random cosine rays for all vertices, one call.

    This is what a user would write in a few lines without objao; it is the
    baseline for the ray mode's speed.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices[faces].astype(np.float32))
    rng = np.random.default_rng(seed)
    n = len(vertices)
    u = rng.random((n * rays, 2))
    r, phi = np.sqrt(u[:, 0]), 2 * np.pi * u[:, 1]
    local = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u[:, 0])])
    nrm = np.repeat(normals, rays, axis=0)
    helper = np.where(np.abs(nrm[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(nrm, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(nrm, t)
    dirs = local[:, :1] * t + local[:, 1:2] * b + local[:, 2:] * nrm
    org = np.repeat(vertices + RECEIVER_OFFSET * bounding_diagonal(vertices) * normals, rays, axis=0)
    hit = scene.run(org.astype(np.float32), dirs.astype(np.float32), query="OCCLUDED")
    return 1.0 - (hit >= 0).reshape(n, rays).mean(axis=1)


STUDY_METHODS = ("raytrace:4", "raytrace:16", "raytrace:64", "raytrace:256",
                 "hierarchy:2", "hierarchy:4", "hierarchy:8", "hierarchy:16",
                 "hierarchy-sum:4", "hierarchy-sum:8", "hierarchy-bunnell:8",
                 "hierarchy-cull:4", "hierarchy-cull:8")
STUDY_MESHES = ("fandisk", "rocker-arm", "stanford-bunny", "assembly-60", "nested-shells",
                "stacked-plates", "box-of-balls")


def _parse_method(spec):
    name, _, arg = spec.partition(":")
    return name, (float(arg) if arg else None)


def _run_method(spec, mesh, vertices, faces, normals):
    name, arg = _parse_method(spec)
    if name == "embree-plain":
        return plain_embree_ao(vertices, faces, normals, int(arg or 64))
    if name == "raytrace":
        return ambient_occlusion(mesh, method="raytrace", rays=int(arg or 64), normals=normals)
    if name.startswith("hierarchy"):
        from .api import HierarchicalAO
        vis = {"hierarchy": "cells", "hierarchy-sum": "sum", "hierarchy-bunnell": "bunnell",
               "hierarchy-cull": "cells"}[name]
        # what ambient_occlusion does, split so that the walk's visits can be counted
        t0 = time.perf_counter()
        solver = HierarchicalAO(vertices, faces, opening_eps=arg or 8.0, visibility=vis,
                                cull_hidden=name == "hierarchy-cull")
        t1 = time.perf_counter()
        ao = solver.solve(normals=normals)
        t2 = time.perf_counter()
        visits = float(solver.last_visits.sum())
        return ao, {"build_s": t1 - t0, "solve_s": t2 - t1,
                    "visits_per_receiver": visits / max(len(vertices), 1),
                    # node and triangle visits of the last walk (Bunnell walks twice)
                    "visits_per_s": visits / max(t2 - t1, 1e-12)}
    if name == "exact-cells":
        return ambient_occlusion(mesh, method="exact", visibility="cells", normals=normals)
    return ambient_occlusion(mesh, method=name, normals=normals)


def _load_case(name, reference, cache):
    """(label, mesh, reference array or None) for a shared mesh, file or hard scene."""
    import trimesh

    from .procedural import HARD_SCENES

    if name in HARD_SCENES:
        v, f = HARD_SCENES[name]()
        mesh = trimesh.Trimesh(v, f, process=False)
        ref_path = reference or os.path.join(cache, f"{name}.ref2048.npy")
        if not os.path.exists(ref_path):
            os.makedirs(os.path.dirname(os.path.abspath(ref_path)), exist_ok=True)
            np.save(ref_path, ambient_occlusion(mesh, method="raytrace", rays=2048, seed=2048))
        return name, mesh, np.load(ref_path)
    path, ref_path = resolve_mesh(name)
    if reference is not None:
        ref_path = reference
    return os.path.basename(path), load_mesh(path), (np.load(ref_path) if ref_path else None)


def error_stats(ao, reference):
    """MAE, 95th percentile of |error| and mean error (bias) against a reference."""
    err = np.asarray(ao, np.float64) - np.asarray(reference, np.float64)
    return float(np.abs(err).mean()), float(np.percentile(np.abs(err), 95)), float(err.mean())


def _with_extra(result):
    """(ao, extra columns) from a method that may report more than its AO."""
    return result if isinstance(result, tuple) else (result, {})


def run_benchmark(meshes=DEFAULT_MESHES, methods=DEFAULT_METHODS, repeats=3, reference=None,
                  out=sys.stdout, cache="bench-cache"):
    """Time and score each method on each mesh; returns a list of row dicts."""
    rows = []
    for mesh_name in meshes:
        label, mesh, ref = _load_case(mesh_name, reference, cache)
        vertices, faces = as_vertices_faces(mesh)
        normals = vertex_normals(vertices, faces)
        for spec in methods:
            t0 = time.perf_counter()
            ao, extra = _with_extra(_run_method(spec, mesh, vertices, faces, normals))
            first = time.perf_counter() - t0
            times, extras = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                ao, extra = _with_extra(_run_method(spec, mesh, vertices, faces, normals))
                times.append(time.perf_counter() - t0)
                extras.append(extra)
            median = statistics.median(times) if times else first
            row = {"method": spec, "mesh": label, "vertices": len(vertices),
                   "faces": len(faces), "seconds": median, "first_call_s": first,
                   "compile_s": max(0.0, first - median), "repeats": repeats,
                   "us_per_vertex": 1e6 * median / len(vertices)}
            for key in (extras[0] if extras else extra):
                row[key] = statistics.median(e[key] for e in (extras or [extra]))
            if ref is not None:
                row["mae"], row["p95"], row["bias"] = error_stats(ao, ref)
            rows.append(row)
            if out is not None:
                print(_format_row(row), file=out, flush=True)
    return rows


_COLUMNS = ("method", "mesh", "vertices", "seconds", "compile_s", "us_per_vertex",
            "mae", "p95", "bias")


def _format_row(row):
    def cell(k):
        v = row.get(k, "")
        if isinstance(v, float):
            return f"{v:.4f}" if k in ("mae", "p95", "bias", "seconds", "compile_s") else f"{v:.2f}"
        return str(v)
    return "  ".join(cell(k).rjust(w) for k, w in zip(_COLUMNS, (16, 20, 8, 8, 9, 13, 7, 7, 8)))


def header():
    return "  ".join(k.rjust(w) for k, w in zip(_COLUMNS, (16, 20, 8, 8, 9, 13, 7, 7, 8)))


def write_rows(rows, csv_path=None, json_path=None):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    if csv_path:
        with open(csv_path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(rows, fh, indent=1)


def matched_ratios(rows):
    """Per mesh: seconds of objao's hierarchy / seconds of Embree at matched MAE.

    For each hierarchy setting, the Embree time at the same MAE is read off the
    log-log line through the ray counts that bracket it; a ratio below 1
    means objao is faster at that accuracy.
    """
    out = []
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        rt = sorted((r for r in rows if r["mesh"] == mesh and r["method"].startswith("raytrace")
                     and "mae" in r), key=lambda r: r["mae"])
        if len(rt) < 2:
            continue
        maes = np.log([r["mae"] for r in rt])
        secs = np.log([r["seconds"] for r in rt])
        for r in rows:
            if r["mesh"] != mesh or not r["method"].startswith("hierarchy") or "mae" not in r:
                continue
            x = math.log(r["mae"])
            inside = maes[0] <= x <= maes[-1]
            embree_s = float(np.exp(np.interp(x, maes, secs)))
            out.append({"mesh": mesh, "method": r["method"], "mae": r["mae"],
                        "seconds": r["seconds"], "embree_seconds_at_mae": embree_s,
                        "ratio": r["seconds"] / embree_s, "interpolated": bool(inside)})
    return out


def plot_study(rows, path):
    """Error against seconds (log scale), one panel per mesh."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib import pyplot as plt

    meshes = list(dict.fromkeys(r["mesh"] for r in rows if "mae" in r))
    cols = min(4, len(meshes))
    nrows = math.ceil(len(meshes) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False)
    styles = {"raytrace": ("o-", "Embree rays (objao raytrace)"),
              "hierarchy": ("s-", "objao hierarchy, cells"),
              "hierarchy-sum": ("^--", "hierarchy, plain sum"),
              "hierarchy-bunnell": ("x", "hierarchy, Bunnell 2 passes"),
              "hierarchy-cull": ("s:", "hierarchy, cells, hidden culled"),
              "exact": ("D", "exact sum"), "exact-cells": ("P", "exact, cells"),
              "embree-plain": ("v", "plain embreex loop")}
    for ax, mesh in zip(axes.ravel(), meshes):
        for family, (style, label) in styles.items():
            pts = [r for r in rows if r["mesh"] == mesh and "mae" in r
                   and _parse_method(r["method"])[0] == family]
            if not pts:
                continue
            pts.sort(key=lambda r: r["seconds"])
            ax.plot([r["seconds"] for r in pts], [r["mae"] for r in pts], style, label=label,
                    ms=5)
            for r in pts:
                arg = _parse_method(r["method"])[1]
                if arg is not None:
                    ax.annotate(f"{arg:g}", (r["seconds"], r["mae"]), fontsize=7,
                                xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        from matplotlib.ticker import NullFormatter
        ax.xaxis.set_minor_formatter(NullFormatter())
        nv = next(r["vertices"] for r in rows if r["mesh"] == mesh)
        ax.set_title(f"{mesh} ({nv} vertices)", fontsize=10)
        ax.set_xlabel("seconds per call (2 cores)")
        ax.set_ylabel("MAE vs reference")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.ravel()[len(meshes):]:
        ax.set_axis_off()
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help="shared mesh names (e.g. fandisk) or mesh files")
    parser.add_argument("--method", nargs="+", default=list(DEFAULT_METHODS),
                        help="methods as NAME[:RAYS]: raytrace:64, exact, embree-plain:16")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats after the first call")
    parser.add_argument("--reference", help="reference AO .npy (default: the shared gt array)")
    parser.add_argument("--csv", default="bench.csv", help="CSV output (default bench.csv)")
    parser.add_argument("--json", help="JSON output, optional")
    parser.add_argument("--cache", default="bench-cache",
                        help="folder for the hard scenes' reference arrays")
    parser.add_argument("--study", action="store_true",
                        help="the accuracy-vs-time sweep: hierarchy knob and visibility "
                             "options against Embree at 4-256 rays, on the shared meshes and "
                             "the hard scenes; writes CSV, a PNG plot and matched-MAE ratios")
    parser.add_argument("--plot", default="accuracy_vs_time.png", help="PNG of the study")
    parser.add_argument("--scene", action="store_true",
                        help="30 rigid objects, 3 moving per frame: cached frame against a "
                             "full recompute")
    parser.add_argument("--animation", action="store_true",
                        help="the elephant clip: per-frame time and MAE, Embree rebuild + 64 "
                             "rays beside it, flicker on consecutive frames")
    parser.add_argument("--hierarchy-error", action="store_true",
                        help="the hierarchy's own error: the default walk against 'exact' with "
                             "the same visibility (cells, inside test, offsets) at every vertex, "
                             "or 12000 random ones on larger meshes (--mesh; default the four "
                             "shared meshes)")
    parser.add_argument("--cost-floor", action="store_true",
                        help="what each part of the walk costs: the walk timed with parts "
                             "switched off (far nodes, exact triangles, point-kernel "
                             "triangles, cell deposits) at opening_eps 1-8 (--mesh; default "
                             "elephant and stanford-bunny)")
    parser.add_argument("--hbao", action="store_true",
                        help="screen space against object space and rays on the same pictures "
                             "(640x480): table, CSV (--csv) and a PNG of images and error maps "
                             "(--plot)")


def run_from_args(args):
    if args.hierarchy_error:
        meshes = args.mesh if args.mesh != list(DEFAULT_MESHES) else \
            ["fandisk", "rocker-arm", "stanford-bunny", "igea"]
        rows = hierarchy_error_study(meshes)
        write_rows(rows, args.csv, args.json)
        print(f"wrote {args.csv}")
        return 0
    if args.cost_floor:
        meshes = args.mesh if args.mesh != list(DEFAULT_MESHES) else \
            ["elephant", "stanford-bunny"]
        rows = cost_floor_study(meshes, repeats=max(1, args.repeats))
        write_rows(rows, args.csv, args.json)
        print(f"wrote {args.csv}")
        return 0
    if args.scene:
        rows = rigid_scene_study()
        write_rows(rows, args.csv, args.json)
        print(f"wrote {args.csv}")
        return 0
    if args.animation:
        rows = animation_study()
        write_rows(rows, args.csv, args.json)
        print(f"wrote {args.csv}")
        return 0
    if args.hbao:
        plot = args.plot if args.plot != "accuracy_vs_time.png" else "hbao_comparison.png"
        rows = hbao_study(repeats=max(1, args.repeats), picture=plot)
        write_rows(rows, args.csv, args.json)
        print(f"wrote {args.csv} and {plot}")
        return 0
    meshes, methods = args.mesh, args.method
    if args.study:
        if meshes == list(DEFAULT_MESHES):
            meshes = list(STUDY_MESHES)
        if methods == list(DEFAULT_METHODS):
            methods = list(STUDY_METHODS)
    print(header())
    rows = run_benchmark(meshes, methods, args.repeats, args.reference, cache=args.cache)
    write_rows(rows, args.csv, args.json)
    print(f"wrote {args.csv}" + (f" and {args.json}" if args.json else ""))
    if args.study:
        plot_study(rows, args.plot)
        ratios = matched_ratios(rows)
        ratio_csv = os.path.splitext(args.csv)[0] + "_matched.csv"
        write_rows(ratios, ratio_csv)
        print("\nobjao hierarchy / Embree seconds at matched MAE (< 1: objao faster)")
        for r in ratios:
            flag = "" if r["interpolated"] else "  (outside the ray range: extrapolated)"
            print(f"  {r['mesh']:>20} {r['method']:>20}  MAE {r['mae']:.4f}  "
                  f"{r['seconds']:.3f} s vs {r['embree_seconds_at_mae']:.3f} s  "
                  f"ratio {r['ratio']:.2f}{flag}")
        print(f"wrote {args.plot} and {ratio_csv}")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m objao.bench", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run_from_args(parser.parse_args(argv))



# ---------------------------------------------------------------------------
# Screen space against object space and rays, on the same pictures
# ---------------------------------------------------------------------------

HBAO_CONFIGS = ((4, 4, True, False), (8, 8, False, False), (8, 8, True, False),
                (8, 8, True, True), (16, 16, True, False), (16, 16, True, True))


def hierarchy_error_study(meshes, receivers=12000, seed=0, out=sys.stdout):
    """The default walk against ``"exact"`` with the same visibility treatment:
    hemisphere cells, the inside test over closed parts and the same clamped
    receiver offsets, at ``receivers`` random vertices per mesh (exact is
    O(V F), too slow for every vertex of the larger meshes)."""
    from .api import HierarchicalAO
    from .geometry import closed_triangle_mask, vertex_tangents
    from .raytrace import clamped_offsets
    from .solver import VIS_CELLS, exact_occlusion_sum, exact_winding_numbers, inside_factor

    rows = []
    for name in meshes:
        label, mesh, _ = _load_case(name, None, "bench-cache")
        v, f = as_vertices_faces(mesh)
        n = vertex_normals(v, f)
        t0 = time.perf_counter()
        hier = HierarchicalAO(v, f).solve(normals=n)
        hier_s = time.perf_counter() - t0
        pick = np.sort(np.random.default_rng(seed).choice(len(v), min(receivers, len(v)),
                                                          replace=False))
        tri = v[f]
        offset = clamped_offsets(tri, v, n, RECEIVER_OFFSET * bounding_diagonal(v))
        points = v[pick] + offset[pick, None] * n[pick]
        tangents = vertex_tangents(v, f, n)[pick]
        t0 = time.perf_counter()
        occ = exact_occlusion_sum(tri, points, n[pick], visibility=VIS_CELLS, tangents=tangents)
        closed = closed_triangle_mask(v, f)
        exact = np.clip((1.0 - occ) * inside_factor(exact_winding_numbers(tri[closed], points)),
                        0.0, 1.0)
        exact_s = time.perf_counter() - t0
        err = np.abs(hier[pick].astype(np.float64) - exact)
        row = {"mesh": label, "vertices": len(v), "receivers": len(pick),
               "mae": float(err.mean()), "p95": float(np.percentile(err, 95)),
               "max": float(err.max()), "bias": float((hier[pick] - exact).mean()),
               "hierarchy_s": hier_s, "exact_s": exact_s}
        rows.append(row)
        if out is not None:
            print(f"{label:>22}  hierarchy vs exact (cells) at {len(pick)} vertices: MAE "
                  f"{row['mae']:.4f}  p95 {row['p95']:.4f}  max {row['max']:.4f}  bias "
                  f"{row['bias']:+.4f}", file=out)
    return rows


# what cost_floor_study times: the walk with these parts of it switched off
COST_PARTS = (("whole walk", 0),
              ("without far-field deposits", SKIP_DEPOSITS),
              ("without far-field node evaluations", SKIP_NODES),
              ("without exact triangles", SKIP_EXACT_TRIANGLES),
              ("exact triangles and traversal only", SKIP_NODES | SKIP_POINT_TRIANGLES),
              ("traversal only", SKIP_NODES | SKIP_POINT_TRIANGLES | SKIP_EXACT_TRIANGLES))


def cost_floor_study(meshes, eps_values=(1.0, 2.0, 4.0, 8.0), repeats=3, out=sys.stdout):
    """What the parts of the walk cost, and so the least a walk can cost.

    For each mesh and ``opening_eps`` the walk (visibility ``"cells"``) is timed
    whole and with parts switched off: far-field node evaluations, exact
    triangles, point-kernel triangles, cell deposits. "Traversal only" keeps
    the opening decisions and nothing else: no walk that makes those
    decisions per receiver can be cheaper. The whole ``HierarchicalAO.solve``
    (refit, normals, offsets, inside test and walk) is timed beside it.
    Medians of ``repeats`` after a first call; 2 us per vertex is the
    hierarchy issue's target.
    """
    from .api import HierarchicalAO
    from .geometry import vertex_tangents
    from .raytrace import clamped_offsets

    rows = []
    for name in meshes:
        label, mesh, _ = _load_case(name, None, "bench-cache")
        v, f = as_vertices_faces(mesh)
        n = vertex_normals(v, f)
        offset = clamped_offsets(v[f], v, n, RECEIVER_OFFSET * bounding_diagonal(v))
        points = v + offset[:, None] * n
        tangents = vertex_tangents(v, f, n)
        for eps in eps_values:
            solver = HierarchicalAO(v, f, opening_eps=eps)
            def solve():
                solver._last = None  # a real solve each time, not the held-pose shortcut
                solver.solve(normals=n)

            solve()
            solve_s = _median_time(solve, repeats)
            h, d = solver.hierarchy, solver._data
            for part, mask in COST_PARTS:
                def walk(mask=mask):
                    return hierarchy_occlusion(h, d, points, n, opening_eps=eps,
                                               tangents=tangents, _skip=mask)

                _, visits = walk()
                seconds = _median_time(walk, repeats)
                row = {"mesh": label, "vertices": len(v), "opening_eps": eps, "part": part,
                       "skip_mask": mask, "seconds": seconds,
                       "us_per_vertex": seconds / len(v) * 1e6,
                       "visits_per_receiver": float(visits.mean()), "solve_s": solve_s}
                rows.append(row)
                if out is not None:
                    print(f"{label:>20} eps {eps:>4g}  {part:<36} {seconds * 1e3:8.1f} ms "
                          f"{row['us_per_vertex']:6.1f} us/vertex", file=out, flush=True)
            if out is not None:
                print(f"{label:>20} eps {eps:>4g}  {'whole solve (refit, offsets, inside)':<36} "
                      f"{solve_s * 1e3:8.1f} ms {solve_s / len(v) * 1e6:6.1f} us/vertex",
                      file=out, flush=True)
    return rows


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def hbao_scenes():
    """(name, vertices, faces) of the comparison scenes that exist here."""
    import trimesh

    from .procedural import box_of_balls
    from .skinning import skin

    out = []
    m = load_mesh(_bundled("default_scene.ply"))
    out.append(("mesh on a ground plane", np.asarray(m.vertices), np.asarray(m.faces)))
    folder = shared_meshes_dir()
    clip = os.path.join(folder, "elephant-anim.npz") if folder else None
    if clip and os.path.exists(clip):
        c = np.load(clip)
        v = skin(c["rest_vertices"], c["weights"], c["bone_matrices"][200])
        lo, hi = v.min(axis=0), v.max(axis=0)
        size = 1.6 * (hi - lo).max()
        g = trimesh.creation.box(extents=[size, size, 0.01 * size])
        from trimesh.remesh import subdivide_to_size
        gv, gf = subdivide_to_size(g.vertices, g.faces, max_edge=size / 30)
        # the clip is y-up: lay the slab flat (swapping two axes mirrors it,
        # so the winding is reversed to keep its normals outward)
        gv = gv[:, [0, 2, 1]] + [0.5 * (lo[0] + hi[0]), lo[1] - 0.005 * size, 0.5 * (lo[2] + hi[2])]
        out.append(("elephant on a ground plane", *_join(v, c["faces"], gv, gf[:, ::-1])))
    v, f = box_of_balls()
    out.append(("box of balls", v[:, [0, 2, 1]], f[:, ::-1]))
    return out


def _bundled(name):
    from .io import bundled_file
    return bundled_file(name)


def _join(v1, f1, v2, f2):
    return np.vstack([v1, v2]), np.vstack([np.asarray(f1), np.asarray(f2) + len(v1)])


def _scene_camera(vertices, width, height):
    from .screenspace import PinholeCamera

    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    size = np.linalg.norm(hi - lo)
    eye = centre + size * np.array([0.55, 0.45, 0.75])
    return PinholeCamera(eye, centre, up=(0, 1, 0), fov=40, width=width, height=height)


def hbao_study(width=640, height=480, repeats=3, rays=256, radius_fraction=0.08, out=sys.stdout,
               picture=None):
    """Per scene: HBAO settings timed and scored against per-pixel rays with the
    same radius and falloff, and objao's object-space AO interpolated."""
    from .screenspace import hbao, object_space_pixel_ao, raytraced_pixel_ao, render_buffers

    rows, panels, titles = [], [], []
    for name, v, f in hbao_scenes():
        cam = _scene_camera(v, width, height)
        buf = render_buffers(v, f, cam)
        r = radius_fraction * float(np.linalg.norm(np.ptp(v, axis=0)))
        t0 = time.perf_counter()
        ref = raytraced_pixel_ao(buf, v, f, radius=r, rays=rays)
        ref_s = time.perf_counter() - t0
        mask = buf.mask
        ambient_occlusion(v[:3], np.array([[0, 1, 2]]), max_distance=r)  # compile first
        t0 = time.perf_counter()
        vao = ambient_occlusion(v, f, max_distance=r, falloff="quadratic")
        obj_s = time.perf_counter() - t0
        obj = object_space_pixel_ao(buf, f, vao)
        base = {"scene": name, "width": width, "height": height, "radius": r,
                "pixels": int(mask.sum())}
        rows.append({**base, "method": "object space (hierarchy, per vertex)",
                     "ms": 1e3 * obj_s, "mae": float(np.abs(obj - ref)[mask].mean())})
        rows.append({**base, "method": f"ray traced reference ({rays} rays)", "ms": 1e3 * ref_s,
                     "mae": 0.0})
        best = None
        for dirs, steps, blur, half in HBAO_CONFIGS:
            hbao(buf.depth, cam, buf.normal, radius=r, directions=dirs, steps=steps, blur=blur,
                 half_resolution=half)
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                img = hbao(buf.depth, cam, buf.normal, radius=r, directions=dirs, steps=steps,
                           blur=blur, half_resolution=half)
                times.append(time.perf_counter() - t0)
            label = f"HBAO {dirs} dirs x {steps} steps" + (", blur" if blur else "") + \
                (", half res" if half else "")
            err = np.abs(img - ref)[mask]
            rows.append({**base, "method": label, "ms": 1e3 * statistics.median(times),
                         "mae": float(err.mean())})
            if (dirs, steps, blur, half) == (8, 8, True, False):
                best = img
        if out is not None:
            for r_ in rows[-(2 + len(HBAO_CONFIGS)):]:
                print(f"{r_['scene']:>28}  {r_['method']:>42}  {r_['ms']:9.1f} ms  "
                      f"MAE {r_['mae']:.4f}", file=out, flush=True)
        if picture is not None:
            from matplotlib import colormaps
            grey = lambda a: np.repeat(np.where(mask, a, 1.0)[..., None], 3, axis=2)
            errmap = lambda a: colormaps["magma"](np.clip(np.abs(a - ref) / 0.3, 0, 1))[..., :3] * \
                mask[..., None] + (~mask[..., None]) * 1.0
            panels.append([grey(ref), grey(best), grey(obj), errmap(best), errmap(obj)])
            titles.append(name)
    if picture is not None and panels:
        import matplotlib
        matplotlib.use("Agg", force=False)
        from matplotlib import pyplot as plt
        cols = ["rays (reference)", "HBAO 8x8 + blur", "object space", "|HBAO - rays|",
                "|object - rays|"]
        fig, axes = plt.subplots(len(panels), 5, figsize=(20, 3.2 * len(panels)), squeeze=False)
        for r_i, row in enumerate(panels):
            for c_i, img in enumerate(row):
                ax = axes[r_i, c_i]
                ax.imshow(img)
                ax.set_axis_off()
                ax.set_title(f"{titles[r_i]}: {cols[c_i]}" if c_i == 0 else cols[c_i], fontsize=9)
        fig.tight_layout()
        fig.savefig(picture, dpi=80)
        plt.close(fig)
    return rows


def animation_study(first=100, count=20, repeats=1, eps=None, out=sys.stdout):
    """The elephant clip: per-frame time and MAE on the reference frames, Embree
    rebuild + 64 rays per frame beside it, and flicker on consecutive frames."""
    from .api import DEFAULT_OPENING_EPS, HierarchicalAO
    from .skinning import skin

    folder = shared_meshes_dir()
    if folder is None or not os.path.exists(os.path.join(folder, "elephant-anim.npz")):
        raise FileNotFoundError("the animation study needs ../shared/meshes/elephant-anim.npz")
    clip = np.load(os.path.join(folder, "elephant-anim.npz"))
    gt = np.load(os.path.join(folder, "gt", "elephant-anim.cos.npz"))
    rest, faces, weights, bones = (clip["rest_vertices"], clip["faces"], clip["weights"],
                                   clip["bone_matrices"])
    eps = DEFAULT_OPENING_EPS if eps is None else eps
    t0 = time.perf_counter()
    solver = HierarchicalAO(rest, faces, opening_eps=eps)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    solver.solve(skin(rest, weights, bones[0]))
    first_call = time.perf_counter() - t0
    rows = []
    objao_t, embree_t, maes, maes64 = [], [], [], []
    for key in sorted(gt.files):
        f = int(key.split("_")[1])
        v = skin(rest, weights, bones[f])
        t0 = time.perf_counter()
        ao = solver.solve(v)
        objao_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        rt = ambient_occlusion(v, faces, method="raytrace", rays=64, seed=f)
        embree_t.append(time.perf_counter() - t0)
        maes.append(float(np.abs(ao - gt[key]).mean()))
        maes64.append(float(np.abs(rt - gt[key]).mean()))
    summary = {"frames_timed": len(objao_t), "build_s": build, "first_call_s": first_call,
               "objao_ms_median": 1e3 * statistics.median(objao_t),
               "embree64_ms_median": 1e3 * statistics.median(embree_t),
               "ratio": statistics.median(objao_t) / statistics.median(embree_t),
               "objao_mae_mean": float(np.mean(maes)), "objao_mae_max": float(np.max(maes)),
               "embree64_mae_mean": float(np.mean(maes64))}
    # flicker on consecutive frames against a 1024-ray reference (fixed seed)
    seqs = {"objao": [], "rays16-fixed": [], "rays16-per-frame": [], "rays64-fixed": [],
            "rays64-per-frame": [], "reference": []}
    for k, f in enumerate(range(first, first + count)):
        v = skin(rest, weights, bones[f])
        seqs["objao"].append(solver.solve(v))
        seqs["reference"].append(ambient_occlusion(v, faces, method="raytrace", rays=1024, seed=1))
        for rays in (16, 64):
            seqs[f"rays{rays}-fixed"].append(ambient_occlusion(v, faces, method="raytrace",
                                                               rays=rays, seed=7))
            seqs[f"rays{rays}-per-frame"].append(ambient_occlusion(
                v, faces, method="raytrace", rays=rays, seed=1000 + k))
    ref = seqs.pop("reference")
    for name, seq in seqs.items():
        fl = [float(np.abs((seq[k] - seq[k - 1]) - (ref[k] - ref[k - 1])).mean())
              for k in range(1, len(seq))]
        summary[f"flicker_{name}"] = float(np.mean(fl))
    rows.append(summary)
    if out is not None:
        for k, v in summary.items():
            print(f"{k:>28}: {v:.5g}" if isinstance(v, float) else f"{k:>28}: {v}", file=out)
    return rows


def rigid_scene_study(objects=30, moving=3, frames=8, out=sys.stdout):
    """30 rigid objects on a ground slab, 3 of them moving per frame: a cached frame
    against a full recompute of the same frame (time and largest difference)."""
    import trimesh
    from trimesh.remesh import subdivide_to_size

    from .scene import Scene

    rng = np.random.default_rng(0)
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
    t0 = time.perf_counter()
    scene.solve()
    first = time.perf_counter() - t0
    cached_t, full_t, worst, computed = [], [], 0.0, []
    for f in range(frames):
        for k in range(moving):
            o = objs[(f * moving + k) % objects]
            t = o.transform.copy()
            t[:3, 3] += [0.1, 0.05, 0.0]
            scene.update(o, transform=t)
        t0 = time.perf_counter()
        cached = scene.solve()
        cached_t.append(time.perf_counter() - t0)
        computed.append(scene.stats["computed"])
        pairs = scene.stats["pairs"]
        t0 = time.perf_counter()
        full = scene.solve(cache=False)
        full_t.append(time.perf_counter() - t0)
        worst = max(worst, max(float(np.abs(cached[o] - full[o]).max()) for o in scene.objects))
        scene.solve()  # the cache again holds this frame
    row = {"objects": objects + 1, "moving": moving, "first_solve_s": first,
           "cached_ms_median": 1e3 * statistics.median(cached_t),
           "full_ms_median": 1e3 * statistics.median(full_t),
           "ratio": statistics.median(cached_t) / statistics.median(full_t),
           "pairs": pairs, "pairs_computed_median": statistics.median(computed),
           "max_abs_difference": worst}
    if out is not None:
        for k, v in row.items():
            print(f"{k:>24}: {v:.5g}" if isinstance(v, float) else f"{k:>24}: {v}", file=out)
    return [row]


if __name__ == "__main__":
    raise SystemExit(main())
