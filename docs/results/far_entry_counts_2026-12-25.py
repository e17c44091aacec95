"""Far-field log entries per receiver, by kind (2026-12-25, session 12): the
packet walk run in Python (``NUMBA_DISABLE_JIT=1``) on three clusters of 48
neighbouring vertices, ``log_far`` and ``log_exact`` wrapped to count lanes:
zero lanes, one-cell entries, one ring of points, wider. Slow (about 20 s).

    python docs/results/far_entry_counts_2026-12-25.py elephant.obj
"""
import os
os.environ["NUMBA_DISABLE_JIT"] = "1"
import numpy as np, trimesh, sys, collections
import objao.solver.walk as W
import objao.solver.deposits as D
from objao.hierarchical import HierarchicalAO
from objao.solver.lanes import VALUE, SPREAD
from objao.solver.packets import LANES
from objao.kernels.cells import _ONE_CELL, tiny_value, one_ring_limit
name = sys.argv[1] if len(sys.argv) > 1 else "elephant.obj"
m = trimesh.load(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "meshes", name), process=False)
v = np.asarray(m.vertices, float); f = np.asarray(m.faces)
s = HierarchicalAO(v, f)
stat = collections.Counter()
orig_log = W.log_far
def log_far(ln, mm, cov, far, counts, cells, rings, sectors, cell_size, *a):
    stat["calls"] += 1; stat["lane_slots"] += mm
    for l in range(mm):
        val = ln[VALUE*LANES + l]
        if val <= 0: stat["zero_lanes"] += 1; continue
        sp = ln[SPREAD*LANES+l]
        if sp <= _ONE_CELL*cell_size or val <= tiny_value(cell_size): stat["single"] += 1
        elif sp <= one_ring_limit(cell_size): stat["ring1"] += 1
        else: stat["wide"] += 1
    return orig_log(ln, mm, cov, far, counts, cells, rings, sectors, cell_size, *a)
W.log_far = log_far
orig_ex = W.log_exact
def log_exact(ln, mm, *a):
    stat["exact_calls"] += 1
    for l in range(mm):
        if ln[VALUE*LANES+l] > 0: stat["exact_lanes"] += 1
    return orig_ex(ln, mm, *a)
W.log_exact = log_exact
rng = np.random.default_rng(0)
from scipy.spatial import cKDTree
kd = cKDTree(v)
seeds = rng.choice(len(v), 3, replace=False)
sub = np.unique(np.concatenate([kd.query(v[s_], 48)[1] for s_ in seeds]))
# walk a subset: call the hierarchy walk directly on the receivers of the solve
from objao.solver import walk as _w
orig_h = HierarchicalAO._walk
def walk(self, points, normals, tangents, vis, data, **kw):
    kw.pop("order", None)
    return orig_h(self, points[sub], normals[sub], tangents[sub], vis, data, **kw)
HierarchicalAO._walk = walk
try:
    s.solve()
except Exception as e:
    print("stopped:", type(e).__name__, e)
n = len(sub)
print(name, s.cell_layout, {k: round(c / n, 1) for k, c in stat.items()}, "per receiver")
