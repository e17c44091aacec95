"""``objao bench study``: the accuracy-vs-time sweep, its plot and matched-MAE ratios.

The hierarchy's knob and visibility options against Embree at 4-256 rays, on
the shared meshes and the hard scenes: the table and CSV of ``compare``, a
PNG of error against seconds per mesh, and per mesh the time ratio objao /
Embree at matched MAE (``<csv stem>_matched.csv``).
"""
import math
import os
import sys

import numpy as np

from .common import Column, Table, write_rows
from .compare import add_arguments as add_compare_arguments
from .compare import run_benchmark
from .methods import parse_method

__all__ = ["STUDY_METHODS", "STUDY_MESHES", "matched_ratios", "plot_study", "add_arguments",
           "run"]

COMMAND = "study"
HELP = "the accuracy-vs-time sweep: table, CSV, PNG plot and matched-MAE ratios"

STUDY_METHODS = ("raytrace:4", "raytrace:16", "raytrace:64", "raytrace:256",
                 "hierarchy:2", "hierarchy:4", "hierarchy:8", "hierarchy:16",
                 "hierarchy-sum:4", "hierarchy-sum:8", "hierarchy-bunnell:8",
                 "hierarchy-cull:4", "hierarchy-cull:8")
STUDY_MESHES = ("fandisk", "rocker-arm", "stanford-bunny", "assembly-60", "nested-shells",
                "stacked-plates", "box-of-balls")

RATIO_COLUMNS = (Column("mesh", width=20), Column("method", width=20), Column("mae", width=7),
                 Column("seconds", fmt=".3f"),
                 Column("embree_seconds_at_mae", "embree s at mae", fmt=".3f"),
                 Column("ratio", fmt=".2f"), Column("interpolated"))


def matched_ratios(rows):
    """Per mesh: seconds of objao's hierarchy / seconds of Embree at matched MAE.

    For each hierarchy setting, the Embree time at the same MAE is read off the
    log-log line through the ray counts that bracket it; a ratio below 1
    means objao is faster at that accuracy.
    """
    out = []
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        # Embree's curve: plain rays per receiver (not an adaptive map's)
        rt = sorted((r for r in rows if r["mesh"] == mesh
                     and r["method"].partition(":")[0] == "raytrace" and "mae" in r),
                    key=lambda r: r["mae"])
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


_STYLES = {"raytrace": ("o-", "Embree rays (objao raytrace)"),
           "hierarchy": ("s-", "objao hierarchy, cells"),
           "hierarchy-sum": ("^--", "hierarchy, plain sum"),
           "hierarchy-bunnell": ("x", "hierarchy, Bunnell 2 passes"),
           "hierarchy-cull": ("s:", "hierarchy, cells, hidden culled"),
           "exact": ("D", "exact sum"), "exact-cells": ("P", "exact, cells"),
           "embree-plain": ("v", "plain embreex loop")}


def plot_study(rows, path):
    """Error against seconds (log scale), one panel per mesh."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib import pyplot as plt
    from matplotlib.ticker import NullFormatter

    meshes = list(dict.fromkeys(r["mesh"] for r in rows if "mae" in r))
    cols = min(4, len(meshes))
    nrows = math.ceil(len(meshes) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False)
    for ax, mesh in zip(axes.ravel(), meshes):
        for family, (style, label) in _STYLES.items():
            pts = [r for r in rows if r["mesh"] == mesh and "mae" in r
                   and parse_method(r["method"])[0] == family]
            if not pts:
                continue
            pts.sort(key=lambda r: r["seconds"])
            ax.plot([r["seconds"] for r in pts], [r["mae"] for r in pts], style, label=label,
                    ms=5)
            for r in pts:
                arg = parse_method(r["method"])[1]
                if arg is not None:
                    ax.annotate(f"{arg:g}", (r["seconds"], r["mae"]), fontsize=7,
                                xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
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
    add_compare_arguments(parser, STUDY_MESHES, STUDY_METHODS, csv="study.csv")
    parser.add_argument("--plot", default="accuracy_vs_time.png",
                        help="PNG of error against seconds (default accuracy_vs_time.png)")


def run(args):
    rows = run_benchmark(args.mesh, args.method, args.repeats, args.reference, out=sys.stdout,
                         cache=args.cache, interleave=args.interleave)
    write_rows(rows, args.csv, args.json)
    ratios = matched_ratios(rows)
    ratio_csv = os.path.splitext(args.csv)[0] + "_matched.csv"
    write_rows(ratios, ratio_csv)
    print("\nobjao hierarchy / Embree seconds at matched MAE (< 1: objao faster; "
          "interpolated False: outside the ray range, extrapolated)")
    Table(RATIO_COLUMNS, sys.stdout).print(ratios)
    written = [args.csv] + ([args.json] if args.json else []) + [ratio_csv]
    if any("mae" in r for r in rows):
        plot_study(rows, args.plot)
        written.append(args.plot)
    print("wrote " + ", ".join(written))
    return rows
