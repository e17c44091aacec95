"""Frames given as positions with rigid pieces found in them (session 14),
interleaved in one process with a plain solve and the skinned solve: the
elephant clip's frames 61-118, every third. ``fit-wlabels`` gives the skinning
weights' pieces (dominant weight 0.99) as ``pieces=``. Printed on 2026-12-25:

    plain        median   78.3 ms  ratio to plain 1.000
    fit1e-4      median   79.7 ms  ratio to plain 0.977  reuse 0.463
    fit1e-3      median   83.7 ms  ratio to plain 1.058  reuse 0.520
    fit-wlabels  median   78.1 ms  ratio to plain 0.945  reuse 0.529
    skinned      median   76.4 ms  ratio to plain 0.944  reuse 0.529
"""
import numpy as np, time
import objao
from objao.skinning import skin
from objao.solver.pieces import rigid_pieces
clip = np.load("/work/shared/meshes/elephant-anim.npz")
rest, faces, W, B = clip["rest_vertices"], clip["faces"], clip["weights"], clip["bone_matrices"]
frames = np.stack([skin(rest, W, b) for b in B])
lab4 = objao.find_rigid_pieces(rest, frames)
lab3 = objao.find_rigid_pieces(rest, frames, tolerance=1e-3)
labw, _ = rigid_pieces(W, 0.99)
S = {"plain": objao.HierarchicalAO(rest, faces),
     "fit1e-4": objao.HierarchicalAO(rest, faces, pieces=lab4),
     "fit1e-3": objao.HierarchicalAO(rest, faces, pieces=lab3, rigid_tolerance=1e-3),
     "fit-wlabels": objao.HierarchicalAO(rest, faces, pieces=labw, rigid_tolerance=1e-2),
     "skinned": objao.HierarchicalAO(rest, faces, weights=W)}
for k, s in S.items():
    s.solve(bone_matrices=B[1]) if k == "skinned" else s.solve(frames[1])
T = {k: [] for k in S}
walk = {k: [] for k in S}
import objao.hierarchical as H
for f in range(61, 121, 3):
    for k, s in S.items():
        t0 = time.perf_counter()
        s.solve(bone_matrices=B[f]) if k == "skinned" else s.solve(frames[f])
        T[k].append(time.perf_counter() - t0)
for k in S:
    r = np.array(T[k]) / np.array(T["plain"])
    print(f"{k:12s} median {1e3*np.median(T[k]):6.1f} ms  ratio to plain {np.median(r):.3f}  reuse {S[k].last_reuse}")
