"""Paired A/B in one process: the default call with the tree from matching
against the tree from fast-simplification, alternated (the order reversed
every other repeat); medians, and each tree's MAE, lane visits and nodes.

    python docs/results/decimation_ab.py fandisk,rocker-arm,stanford-bunny 9 out.csv

(made decimation_ab_2026-12-24_session6.csv, with elephant and nested-shells).
"""
import sys, time, functools, numpy as np
import objao
from objao.bench.common import load_case, error_stats
import objao.hierarchy.build as B
from objao.hierarchical import HierarchicalAO
levels = B.decimation_levels
def forced(which):
    return lambda v, f, r, t, decimator=None: levels(v, f, r, t, which)
variants = {"fast-simplification": forced("fast-simplification"), "matching": forced("matching")}
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 7
rows = []
for name in sys.argv[1].split(","):
    label, mesh, ref = load_case(name, cache="bench-cache")
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    t = {k: [] for k in variants}
    tb = {k: [] for k in variants}
    info = {}
    for k, fn in variants.items():
        B.decimation_levels = fn
        ao = objao.ambient_occlusion(v, f)
        s = HierarchicalAO(v, f); s.solve(v)
        info[k] = (error_stats(ao, ref)[0] if ref is not None else float("nan"),
                   s.last_visits.mean(), s.hierarchy.node_count)
    for i in range(reps):
        order = list(variants.items()) if i % 2 == 0 else list(variants.items())[::-1]
        for k, fn in order:
            B.decimation_levels = fn
            t0 = time.perf_counter(); objao.ambient_occlusion(v, f); t[k].append(time.perf_counter() - t0)
            t0 = time.perf_counter(); B.build_hierarchy(v, f); tb[k].append(time.perf_counter() - t0)
    a, b = (np.median(t[k]) for k in variants)
    ba, bb = (np.median(tb[k]) for k in variants)
    print(f"{label:22s} call {1e3*a:8.1f} -> {1e3*b:8.1f} ms ({b/a:.3f})  build {1e3*ba:7.1f} -> {1e3*bb:7.1f} ms  "
          f"MAE {info['fast-simplification'][0]:.5f} -> {info['matching'][0]:.5f}  visits {info['fast-simplification'][1]:.0f} -> {info['matching'][1]:.0f}", flush=True)
    rows.append(dict(mesh=label, call_fs_ms=1e3*a, call_matching_ms=1e3*b, ratio=b/a, build_fs_ms=1e3*ba, build_matching_ms=1e3*bb,
                     mae_fs=info['fast-simplification'][0], mae_matching=info['matching'][0],
                     visits_fs=info['fast-simplification'][1], visits_matching=info['matching'][1],
                     nodes_fs=info['fast-simplification'][2], nodes_matching=info['matching'][2], repeats=reps))
import csv
out = sys.argv[3] if len(sys.argv) > 3 else "decimation_ab.csv"
with open(out, "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0])); w.writeheader(); w.writerows(rows)
