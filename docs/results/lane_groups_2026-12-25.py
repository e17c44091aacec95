"""Lane loops over groups of four lanes that have work, measured and not kept
(2026-12-25, session 15).

A packet's lane loops run over all 16 lanes; a lane whose weight at a node is
0 computes zeros. This script (1) counts, in the elephant's default walk run
as plain Python (a child process under NUMBA_DISABLE_JIT, the first 60000
node and triangle decisions), how many lanes and groups of four lanes have a
weight, and (2) times the far-field term loop compiled both ways: over all 16
lanes (``solver.lanes.far_terms``) and over the groups in a mask, four lanes
at a time (the form of docs/results/lane_groups_terms_2026-12-25.patch).

    python docs/results/lane_groups_2026-12-25.py

Printed on 2026-12-25 (2 cores, AMD EPYC):

    node decisions 28327: lanes with a weight 0.607, their span 0.718, groups of four 0.771
    triangle decisions 31673: lanes with a weight 0.423, their span 0.542, groups of four 0.627
    far_terms, 16 lanes: 65-68 ns; in groups, 4 / 3 / 2 / 1 groups: 67-69 / 51-55 / 32-34 /
    16-17 ns (two runs)

So the far-field terms' cost follows the groups; but in the walk the decisions'
loops (decide_node, decide_triangle, fan_lanes, restrict_to_pieces) written over
groups of four lost their SIMD code: LLVM unrolls a four-trip loop and leaves
it scalar (``objao bench simd``: the walk kernel's packed ymm instructions 4152
-> 1504), and whole solves were 1.13 (elephant) and 1.19 (fandisk) times as
long (docs/results/process_pairs_ab.py 6, AO identical). With the decisions
over 16 lanes as before and only the terms, the logs and the exact deposits
over groups (the patch): the elephant 0.974 (quartiles 0.943-1.081), fandisk
1.048 (0.966-1.096), 6 rounds; not kept.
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
from objao.solver.lanes import NEAR
from objao.solver.packets import LANES as L
from objao.hierarchical import HierarchicalAO
rec = []
node, tri = W.decide_node, W.decide_triangle
class Enough(Exception):
    pass
def decide_node(ln, weights, offset, *a):
    rec.append((0, weights[offset:offset + L] > 0))
    if len(rec) >= int(sys.argv[2]):
        raise Enough
    return node(ln, weights, offset, *a)
def decide_triangle(ln, *a):
    rec.append((1, ln[NEAR * L:(NEAR + 1) * L] > 0))
    return tri(ln, *a)
W.decide_node, W.decide_triangle = decide_node, decide_triangle
m = trimesh.load(sys.argv[1], process=False)
try:
    HierarchicalAO(np.asarray(m.vertices), np.asarray(m.faces)).solve()
except Enough:
    pass
np.savez(sys.argv[3], kind=np.array([k for k, _ in rec]), active=np.array([a for _, a in rec]))
"""


def lane_shares(mesh="../shared/meshes/elephant.obj", calls=60000, path="/tmp/lane_groups.npz"):
    if not os.path.exists(path):
        subprocess.run([sys.executable, "-c", CAPTURE, mesh, str(calls), path], check=True,
                       stderr=subprocess.DEVNULL)
    data = np.load(path)
    lanes = data["active"].shape[1]
    for k, name in ((0, "node"), (1, "triangle")):
        a = data["active"][data["kind"] == k]
        n = a.sum(1)
        lo, hi = np.argmax(a, 1), lanes - np.argmax(a[:, ::-1], 1)
        span = np.where(n > 0, hi - lo, 0)
        groups = a.reshape(len(a), lanes // 4, 4).any(2).mean()
        print(f"{name} decisions {len(a)}: lanes with a weight {n.mean() / lanes:.3f}, "
              f"their span {span.mean() / lanes:.3f}, groups of four {groups:.3f}")


def far_terms_in_groups():
    import math

    import numba

    from objao._numba import jit_serial
    from objao.kernels import falloff_weight, node_term_coefficients, projected_area_from
    from objao.solver.lanes import (B_X, B_Y, B_Z, D2, D_X, D_Y, DIST, FAR, N_X, N_Y, N_Z,
                                    SPREAD, T_X, T_Y, T_Z, TOTAL, U_X, U_Y, U_Z, V_X, V_Y, V_Z,
                                    VALUE, W, far_terms, lane_block)
    from objao.solver.packets import LANES as L, lowest_lane

    @jit_serial
    def grouped(ln, groups, coeffs, weight, rad, two_sided, max_distance, falloff_mode):
        inv_pi = 1.0 / math.pi
        while groups != 0:
            g = lowest_lane(groups)
            groups &= groups - 1
            for j in range(4):
                l = 4 * g + j
                d = math.sqrt(ln[D2 * L + l])
                inv_d = 1.0 / d
                ux = ln[V_X * L + l] * inv_d
                uy = ln[V_Y * L + l] * inv_d
                uz = ln[V_Z * L + l] * inv_d
                cos_r = ux * ln[N_X * L + l] + uy * ln[N_Y * L + l] + uz * ln[N_Z * L + l]
                far = ln[FAR * L + l]
                w = ln[W * L + l]
                v = (projected_area_from(coeffs, ux, uy, uz, two_sided) * cos_r
                     * (inv_pi * inv_d * inv_d) * w * far * weight
                     * falloff_weight(d, max_distance, falloff_mode))
                v = v if (far > 0.0) & (w > 0.0) & (cos_r > 0.0) else 0.0
                ln[VALUE * L + l] = v
                ln[TOTAL * L + l] += v
                ln[U_X * L + l] = ux
                ln[U_Y * L + l] = uy
                ln[U_Z * L + l] = uz
                ln[DIST * L + l] = d
                ln[SPREAD * L + l] = rad * inv_d
                ln[D_X * L + l] = ux * ln[T_X * L + l] + uy * ln[T_Y * L + l] + uz * ln[T_Z * L + l]
                ln[D_Y * L + l] = ux * ln[B_X * L + l] + uy * ln[B_Y * L + l] + uz * ln[B_Z * L + l]

    @numba.njit
    def all_lanes(ln, coeffs, n):
        for _ in range(n):
            far_terms(ln, coeffs, 0.7, 0.1, False, 0.0, 0)

    @numba.njit
    def in_groups(ln, groups, coeffs, n):
        for _ in range(n):
            grouped(ln, groups, coeffs, 0.7, 0.1, False, 0.0, 0)

    rng = np.random.default_rng(0)
    ln = lane_block()
    ln[:] = rng.random(ln.shape)
    coeffs = node_term_coefficients(rng.random((4, 9)), rng.random((4, 3)), 1)
    a, b = ln.copy(), ln.copy()
    all_lanes(a, coeffs, 1)
    in_groups(b, np.int64(15), coeffs, 1)
    assert np.array_equal(a, b)
    n = 200000
    t = time.perf_counter()
    all_lanes(a, coeffs, n)
    out = [f"16 lanes: {(time.perf_counter() - t) / n * 1e9:.0f} ns"]
    for groups in (15, 7, 3, 1):
        t = time.perf_counter()
        in_groups(b, np.int64(groups), coeffs, n)
        out.append(f"{bin(groups).count('1')} groups {(time.perf_counter() - t) / n * 1e9:.0f} ns")
    print("far_terms, " + "; ".join(out))


if __name__ == "__main__":
    lane_shares(*sys.argv[1:2])
    far_terms_in_groups()
