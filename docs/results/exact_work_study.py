"""Which triangles a receiver takes exactly, and how many of them face away.

    python docs/results/exact_work_study.py gearbox assembly-60 rocker-arm stanford-bunny

The walk's opening rule for an opened cluster's triangles replayed in numpy at
the leaf level (``d^2 < 0.9 element_eps max(A, R^2)``, the blend zone's inner
edge, eps 8; no tree: every triangle is tested), on 400 random receivers
pushed out by 1e-4 of the diagonal (seed 1). For the pairs inside that
distance with a corner above the receiver's tangent plane it prints how many
are thin (longest edge squared over area above 20) and how many belong to
another part than the receiver's; for all pairs inside it, how many face away
from the receiver (its one-sided kernels give them 0) and how many lie wholly
below its tangent plane. Counts of the rule, not of the kernel: the walk's own
count of exact triangles is ``HierarchicalAO.last_exact``.
"""
import sys

import numpy as np

from objao.bench.common import load_case_mesh
from objao.geometry import mesh_parts, vertex_normals
from objao.kernels import auto_element_eps


def exact_work(name, receivers=400, seed=1):
    _, mesh, _ = load_case_mesh(name)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    n = vertex_normals(v, f)
    face_part, _ = mesh_parts(v, f)
    vertex_part = np.full(len(v), -1)
    vertex_part[f[:, 0]] = face_part
    tri = v[f]
    centre = tri.mean(axis=1)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal /= np.maximum(2 * area, 1e-300)[:, None]
    r2 = ((tri - centre[:, None]) ** 2).sum(axis=2).max(axis=1)
    longest2 = np.max([((tri[:, i] - tri[:, (i + 1) % 3]) ** 2).sum(axis=1) for i in range(3)],
                      axis=0)
    thin = longest2 > 20 * np.maximum(area, 1e-300)
    eps = 0.9 * auto_element_eps(8.0)
    offset = 1e-4 * np.linalg.norm(v.max(axis=0) - v.min(axis=0))
    sel = np.random.default_rng(seed).choice(len(v), min(receivers, len(v)), replace=False)
    c = dict(exact=0, thin=0, other=0, near=0, behind=0, below=0)
    for r in sel:
        p = v[r] + offset * n[r]
        d2 = ((centre - p) ** 2).sum(axis=1)
        near = (d2 < eps * np.maximum(area, r2)) & (area > 0)
        above = (((tri - p) @ n[r]) > 0).any(axis=1)
        behind = ((centre - p) * normal).sum(axis=1) > 0
        exact = near & above
        c["exact"] += exact.sum()
        c["thin"] += (exact & thin).sum()
        c["other"] += (exact & (face_part != vertex_part[r])).sum()
        c["near"] += near.sum()
        c["behind"] += (near & behind).sum()
        c["below"] += (near & ~above).sum()
    k = len(sel)
    print(f"{name:16s} faces thin {thin.mean() * 100:4.0f} %; per receiver: exact by the rule "
          f"{c['exact'] / k:6.1f} (thin {c['thin'] / c['exact'] * 100:3.0f} %, another part's "
          f"{c['other'] / c['exact'] * 100:3.0f} %); inside the exact distance {c['near'] / k:6.1f} "
          f"(facing away {c['behind'] / c['near'] * 100:3.0f} %, wholly below the tangent plane "
          f"{c['below'] / c['near'] * 100:3.0f} %)")


if __name__ == "__main__":
    for name in sys.argv[1:] or ["gearbox", "assembly-60", "rocker-arm", "stanford-bunny"]:
        exact_work(name)
