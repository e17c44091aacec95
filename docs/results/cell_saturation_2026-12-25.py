"""How many of a mesh's receivers have a hemisphere cell that fills (2026-12-25,
session 12): the default solve's unsaturated covers (``cells_out``) against the
cells' capacities, and the same for receivers whose plain sum stays below a bound.

    python docs/results/cell_saturation_2026-12-25.py elephant.obj
"""
import os
import numpy as np, trimesh, sys
from objao.hierarchical import HierarchicalAO
from objao.kernels import cell_capacity
from objao.solver.common import VIS_CELLS
name = sys.argv[1] if len(sys.argv) > 1 else "elephant.obj"
m = trimesh.load(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "meshes", name), process=False)
v = np.asarray(m.vertices, float); f = np.asarray(m.faces)
s = HierarchicalAO(v, f)
cap = cell_capacity(*s.cell_layout)
got = {}
orig = HierarchicalAO._walk
def walk(self, points, normals, tangents, vis, data, bent=None, cells_out=None, **kw):
    if vis == VIS_CELLS and cells_out is None:
        cells_out = np.zeros((len(points), len(cap)), np.float32)
        got["cov"] = cells_out
    occ = orig(self, points, normals, tangents, vis, data, bent=bent, cells_out=cells_out, **kw)
    got["occ"] = occ
    return occ
HierarchicalAO._walk = walk
ao = s.solve()
cov = got["cov"].astype(float); occ = got["occ"]
total = cov.sum(1)
excess = np.maximum(cov - cap, 0).sum(1)
print(name, "layout", s.cell_layout, "V", len(v))
print("receivers with a saturated cell:", (excess > 0).mean())
print("excess > 1e-3:", (excess > 1e-3).mean(), " >1e-2:", (excess > 1e-2).mean())
print("mean excess", excess.mean(), "max", excess.max())
ratio = (cov / cap).max(1)
for q in (0.3, 0.5, 0.7, 1.0):
    print(f"max cell fill < {q}: {(ratio < q).mean():.3f}")
for t in (0.1, 0.2, 0.3, 0.4, 0.5):
    sel = total < t
    print(f"total<{t}: share {sel.mean():.3f}, of them saturated {(excess[sel]>1e-4).mean():.3f}, max excess {excess[sel].max() if sel.any() else 0:.4f}")
