"""Paired A/B timing of two revisions of objao in one process (2026-12-24).

Copy each revision's ``objao/`` package under another name into one folder
(the package imports itself only relatively, so a copy is a whole package):

    git archive OLD objao | tar -x -C /tmp/ab && mv /tmp/ab/objao /tmp/ab/objao_p
    cp -r objao /tmp/ab/objao_q

then ``AB_DIR=/tmp/ab FIRST=p python docs/results/two_copies_ab.py 8 assembly-60 gearbox``
and again with ``FIRST=q``. Each mesh's solves of the two alternate (the order
reversed every other round); it prints whether their AO is identical and the
median of the paired ratios q / p. Which copy is imported and built first
biased an A/A run of two identical copies by up to 5 % (fandisk 1.047 one way,
0.963 the other), so read both orders. Give it its own ``NUMBA_CACHE_DIR``.
``AB_EPS=1`` solves at that ``opening_eps`` instead of the default.
"""
import os
import sys
import time

import numpy as np
import trimesh

sys.path.insert(0, os.environ.get("AB_DIR", "/tmp/ab"))
first = os.environ.get("FIRST", "p")
mods = {k: __import__("objao_" + k) for k in (first, "q" if first == "p" else "p")}
from objao_p.bench.common import load_case_mesh  # noqa: E402

rounds = int(sys.argv[1])
for name in sys.argv[2:]:
    if os.path.exists(name):
        mesh = trimesh.load(name, process=False, force="mesh")
    else:
        mesh = load_case_mesh(name)[1]
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    knob = {"opening_eps": float(os.environ["AB_EPS"])} if os.environ.get("AB_EPS") else {}
    solvers = {k: mods[k].HierarchicalAO(v, f, **knob) for k in mods}
    results = {k: s.solve() for k, s in solvers.items()}
    times = {k: [] for k in solvers}
    for r in range(rounds):
        for k in (["p", "q"] if r % 2 == 0 else ["q", "p"]):
            solver = solvers[k]
            solver._last = None  # else the same positions give the last result back
            t0 = time.perf_counter()
            solver.solve()
            times[k].append(time.perf_counter() - t0)
    ratio = np.array(times["q"]) / np.array(times["p"])
    print(f"{name:18s} first {first} identical {np.array_equal(results['p'], results['q'])}  "
          f"p {np.median(times['p']) * 1e3:7.1f} ms  q {np.median(times['q']) * 1e3:7.1f} ms  "
          f"q/p median {np.median(ratio):.3f} (quartiles {np.percentile(ratio, 25):.3f}-"
          f"{np.percentile(ratio, 75):.3f})", flush=True)
