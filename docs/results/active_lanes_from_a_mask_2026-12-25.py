"""The far-field log's loop over a packet's lanes: a branch per lane against
the active lanes taken from a mask (2026-12-25, session 15).

Captures the lane rows that the elephant's walk hands ``log_far`` (the first
8000 calls of a default solve, run as plain Python under NUMBA_DISABLE_JIT in
a child process), then times, compiled, three ways of logging them: the loop
of session 14 (a branch per lane on its value, another on one cell or wider),
every lane's entry stored and the counts advanced by masks (no branch), and
the active lanes taken one lowest bit at a time from a mask
(``packets.lowest_lane``; the entry written into both logs, counted in its
own), which is ``solver.deposits.log_far`` now. The harness resets a lane's
counts before its log fills (the flush is not timed).

    python docs/results/active_lanes_from_a_mask_2026-12-25.py

Printed on 2026-12-25 (2 cores, AMD EPYC; medians of 7 runs of 20 passes;
three runs, a noisy spell):

    captured 8000 calls, active lanes 0.257 of 16
    a branch per lane         96-152 ns a call
    no branch (masks)         98-114 ns a call
    from a mask (now)         74-81 ns a call

In whole solves, separate processes (docs/results/process_pairs_ab.py 12,
AO identical): the elephant 0.955 (quartiles 0.934-0.980), fandisk 0.951
(0.859-0.992).
"""
import os
import subprocess
import sys
import time

import numpy as np

CAPTURE = r"""
import os, sys, numpy as np
os.environ["NUMBA_DISABLE_JIT"] = "1"
import trimesh
import objao.solver.walk as W
from objao.solver.lanes import VALUE, SPREAD, D_X, D_Y
from objao.solver.packets import LANES as L
from objao.hierarchical import HierarchicalAO
rec = []
orig = W.log_far
class Enough(Exception):
    pass
def patched(ln, m, *a):
    rec.append(np.concatenate([ln[r * L:(r + 1) * L] for r in (VALUE, SPREAD, D_X, D_Y)]))
    if len(rec) >= int(sys.argv[2]):
        raise Enough
    return orig(ln, m, *a)
W.log_far = patched
m = trimesh.load(sys.argv[1], process=False)
try:
    HierarchicalAO(np.asarray(m.vertices), np.asarray(m.faces)).solve()
except Enough:
    pass
np.save(sys.argv[3], np.array(rec))
"""


def main(mesh="../shared/meshes/elephant.obj", calls=8000, path="/tmp/log_far_lanes.npy"):
    if not os.path.exists(path):
        subprocess.run([sys.executable, "-c", CAPTURE, mesh, str(calls), path], check=True,
                       stderr=subprocess.DEVNULL)
    import numba

    from objao.kernels.cells import _ONE_CELL as ONE_CELL, tiny_value
    from objao.solver import deposits
    from objao.solver.lanes import D_X, D_Y, LANE_ROWS, SPREAD, VALUE
    from objao.solver.packets import LANES as L

    LOG = deposits.LOG_ENTRIES

    flush = deposits._flush

    @numba.njit(inline="always")
    def branch_per_lane(ln, m, cov, far, counts, cells, rings, sectors, cell_size, enx, eny,
                        enz, flat, held, splat_from):
        # log_far as it was in session 14 (480faa8)
        single = ONE_CELL * cell_size
        tiny = tiny_value(cell_size)
        for l in range(m):
            v = ln[VALUE * L + l]
            if v <= 0.0:
                continue
            spread = ln[SPREAD * L + l]
            one_cell = spread <= single or v <= tiny
            if one_cell:
                n = counts[l, 2]
                if n == LOG:
                    flush(cov, held, ln, l, far, n, cells, rings, sectors, cell_size,
                          splat_from, one_cell)
                    n = 0
                far[l, 8, n] = ln[D_X * L + l]
                far[l, 9, n] = ln[D_Y * L + l]
                far[l, 10, n] = v
                counts[l, 2] = n + 1
                continue
            n = counts[l, 0]
            if n == LOG:
                flush(cov, held, ln, l, far, n, cells, rings, sectors, cell_size, splat_from,
                      one_cell)
                n = 0
            far[l, 0, n] = ln[D_X * L + l]
            far[l, 1, n] = ln[D_Y * L + l]
            far[l, 2, n] = spread
            far[l, 3, n] = v
            far[l, 4, n] = enx
            far[l, 5, n] = eny
            far[l, 6, n] = enz
            far[l, 7, n] = flat
            counts[l, 0] = n + 1

    @numba.njit(inline="always")
    def no_branch(ln, m, cov, far, counts, cells, rings, sectors, cell_size, enx, eny, enz,
                  flat, held, splat_from):
        single = ONE_CELL * cell_size
        tiny = tiny_value(cell_size)
        for l in range(m):
            v = ln[VALUE * L + l]
            spread = ln[SPREAD * L + l]
            take = v > 0.0
            one = (spread <= single) | (v <= tiny)
            n2 = counts[l, 2]
            n0 = counts[l, 0]
            far[l, 8, n2] = ln[D_X * L + l]
            far[l, 9, n2] = ln[D_Y * L + l]
            far[l, 10, n2] = v
            far[l, 0, n0] = ln[D_X * L + l]
            far[l, 1, n0] = ln[D_Y * L + l]
            far[l, 2, n0] = spread
            far[l, 3, n0] = v
            far[l, 4, n0] = enx
            far[l, 5, n0] = eny
            far[l, 6, n0] = enz
            far[l, 7, n0] = flat
            counts[l, 2] = n2 + (take & one)
            counts[l, 0] = n0 + (take & (not one))

    def harness(fn):
        @numba.njit
        def run(blocks, reps, cell_size):
            far, _, _, counts, cells = deposits.deposit_log(LOG)
            cov = np.zeros((L, 72))
            held = np.zeros((0, L, 72))
            for _ in range(reps):
                for b in range(blocks.shape[0]):
                    for l in range(L):
                        if counts[l, 0] >= LOG - 1 or counts[l, 2] >= LOG - 1:
                            counts[l, 0] = 0
                            counts[l, 2] = 0
                    fn(blocks[b], L, cov, far, counts, cells, 6, 12, cell_size, 0.1, 0.2, 0.3,
                       0.5, held, 1e9)
            return counts.sum()
        return run

    rec = np.load(path)
    blocks = np.zeros((rec.shape[0], LANE_ROWS * L))
    for k, row in enumerate((VALUE, SPREAD, D_X, D_Y)):
        blocks[:, row * L:(row + 1) * L] = rec[:, k * L:(k + 1) * L]
    print(f"captured {len(rec)} calls, active lanes {np.mean(rec[:, :L] > 0):.3f} of {L}")
    cell_size = 0.2089  # the elephant's default layout, 6 x 12
    for name, fn in (("a branch per lane", branch_per_lane), ("no branch (masks)", no_branch),
                     ("from a mask (now)", deposits.log_far)):
        run = harness(fn)
        run(blocks, 1, cell_size)
        times = []
        for _ in range(7):
            t = time.perf_counter()
            run(blocks, 20, cell_size)
            times.append((time.perf_counter() - t) / (20 * len(blocks)))
        print(f"{name:24s} {np.median(times) * 1e9:6.1f} ns a call")


if __name__ == "__main__":
    main(*sys.argv[1:2])
