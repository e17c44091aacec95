"""Paired A/B timing of two revisions of objao, each in processes of its own
(2026-12-25, session 12).

``two_copies_ab.py`` solves both copies in one process. There the order in
which the two were imported and compiled moved a ratio by up to 13 % on the
elephant and 28 % on the gearbox (README "Levers measured in session 12").
Here every round starts one fresh process per copy, in alternating order
(p q, q p, p q, ...); each loads its copy, solves once (the cache warm from
the round before; the first round's compile is not timed) and then times
``SOLVES`` solves, median. The machine's drift falls on both copies of a
round alike; the result is the median over rounds of the per-round ratio
q / p, and whether the AO of the two agreed bit for bit.

Copy each revision's ``objao/`` under another name into one folder, as for
``two_copies_ab.py``:

    git archive OLD objao | tar -x -C /tmp/ab && mv /tmp/ab/objao /tmp/ab/objao_p
    cp -r objao /tmp/ab/objao_q

then ``AB_DIR=/tmp/ab python docs/results/process_pairs_ab.py 6 elephant gearbox``
(rounds, then meshes: names of the study's cases or files). ``AB_EPS``: an
``opening_eps`` instead of the default; ``SOLVES`` (default 5). Every run
compiles into a new, empty numba cache of its own (``AB_CACHE``: a folder to
use instead, which must be empty): numba checks a cached kernel against its
own file's time stamp and size only, and ``git archive`` stamps every file
with the commit's time, so a kernel whose file did not change came back from
a shared cache as compiled with the last experiment's callees (a walk with
the last copy's inlined ``log_far``).
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

_CHILD = r"""
import hashlib, json, os, sys, time
import numpy as np, trimesh
sys.path.insert(0, os.environ.get("AB_DIR", "/tmp/ab"))
mod = __import__("objao_" + sys.argv[1])
name = sys.argv[2]
if os.path.exists(name):
    mesh = trimesh.load(name, process=False, force="mesh")
else:
    common = __import__("objao_" + sys.argv[1] + ".bench.common", fromlist=["load_case_mesh"])
    mesh = common.load_case_mesh(name)[1]
knob = {"opening_eps": float(os.environ["AB_EPS"])} if os.environ.get("AB_EPS") else {}
solver = mod.HierarchicalAO(np.asarray(mesh.vertices), np.asarray(mesh.faces), **knob)
ao = solver.solve()
times = []
for _ in range(int(os.environ.get("SOLVES", "5"))):
    solver._last = None  # else the same positions give the last result back
    t0 = time.perf_counter()
    solver.solve()
    times.append(time.perf_counter() - t0)
print(json.dumps({"median": float(np.median(times)),
                  "ao": hashlib.sha1(np.ascontiguousarray(ao).tobytes()).hexdigest()}))
"""


def _run(copy, name, cache):
    out = subprocess.run([sys.executable, "-c", _CHILD, copy, name], capture_output=True,
                         text=True, check=True, env=dict(os.environ, NUMBA_CACHE_DIR=cache))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    rounds = int(sys.argv[1])
    cache = os.environ.get("AB_CACHE") or tempfile.mkdtemp(prefix="ab_numba_cache_")
    if os.listdir(cache):
        sys.exit(f"AB_CACHE {cache} is not empty: give each experiment a new cache")
    for name in sys.argv[2:]:
        # a first process of each compiles into the cache; not timed
        _run("p", name, cache)
        _run("q", name, cache)
        ratios, medians, same = [], {"p": [], "q": []}, True
        for r in range(rounds):
            result = {}
            for copy in (["p", "q"] if r % 2 == 0 else ["q", "p"]):
                result[copy] = _run(copy, name, cache)
                medians[copy].append(result[copy]["median"])
            same &= result["p"]["ao"] == result["q"]["ao"]
            ratios.append(result["q"]["median"] / result["p"]["median"])
        ratios = np.array(ratios)
        print(f"{name:18s} identical {same}  p {np.median(medians['p']) * 1e3:7.1f} ms  "
              f"q {np.median(medians['q']) * 1e3:7.1f} ms  q/p median {np.median(ratios):.3f} "
              f"(quartiles {np.percentile(ratios, 25):.3f}-{np.percentile(ratios, 75):.3f}, "
              f"{rounds} rounds)", flush=True)


if __name__ == "__main__":
    main()
