"""Where a default call's time goes: build, offset search, walk, inside test.

    python docs/results/phase_split.py --csv docs/results/phase_split.csv gearbox assembly-60

Each case is solved once to compile, then 3 times (``HierarchicalAO(v, f)``
and ``.solve()``, the whole default call); the solver's own calls to
``prepare_receivers`` (normals' offsets: the segment search that clamps them),
``hierarchy_occlusion`` (the walk) and ``winding_numbers`` (the inside test)
are timed where ``objao.hierarchical`` calls them. Wall seconds, medians of 3,
all numba threads. References as ``objao bench`` loads them (``--cache``: the
procedural scenes' 2048-ray references).
"""
import argparse
import statistics
import time

import numpy as np

import objao.hierarchical as solver_module
from objao.bench.common import load_case, write_rows

PHASES = ("build", "receivers", "walk", "winding", "solve")


def phase_split(name, cache, repeats=3):
    _, mesh, ref = load_case(name, cache=cache)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    solver_module.HierarchicalAO(v, f).solve()  # compile
    runs = {k: [] for k in PHASES}
    originals = {k: getattr(solver_module, k) for k in
                 ("hierarchy_occlusion", "winding_numbers", "prepare_receivers")}
    keys = {"hierarchy_occlusion": "walk", "winding_numbers": "winding",
            "prepare_receivers": "receivers"}
    try:
        for _ in range(repeats):
            spent = dict.fromkeys(PHASES, 0.0)
            for attr, fn in originals.items():
                def timed(*a, _fn=fn, _key=keys[attr], **k):
                    t = time.perf_counter()
                    out = _fn(*a, **k)
                    spent[_key] += time.perf_counter() - t
                    return out
                setattr(solver_module, attr, timed)
            t0 = time.perf_counter()
            s = solver_module.HierarchicalAO(v, f)
            spent["build"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            ao = s.solve()
            spent["solve"] = time.perf_counter() - t0
            for k in PHASES:
                runs[k].append(spent[k])
    finally:
        for attr, fn in originals.items():
            setattr(solver_module, attr, fn)
    row = {"mesh": name, "vertices": len(v), "mae": float(np.abs(ao - ref).mean()),
           "exact_per_receiver": float(s.last_exact.mean())}
    row.update({f"{k}_s": statistics.median(x) for k, x in runs.items()})
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh", nargs="+")
    ap.add_argument("--cache", default="bench-cache")
    ap.add_argument("--csv")
    args = ap.parse_args()
    rows = []
    for name in args.mesh:
        row = phase_split(name, args.cache)
        rows.append(row)
        print(f"{name:16s} MAE {row['mae']:.5f} exact/rcv {row['exact_per_receiver']:6.1f} "
              + " ".join(f"{k} {row[k + '_s']:.3f}" for k in PHASES), flush=True)
    write_rows(rows, args.csv)


if __name__ == "__main__":
    main()
