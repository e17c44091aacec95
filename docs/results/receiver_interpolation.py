"""Fewer receivers, the rest interpolated: what it costs in accuracy (2026-12-24, session 8).

A greedy maximal independent set of the vertex graph (in vertex order) is solved; every other
vertex takes the inverse-distance mean of its solved one-ring neighbours. Here the full AO is
computed and then overwritten at the unselected vertices, so only the accuracy is measured.
Run from the repository root with ../shared beside it: python docs/results/receiver_interpolation.py
"""
import numpy as np
from objao.bench.animation import load_clip
from objao.bench.common import error_stats, load_case
from objao.hierarchical import HierarchicalAO
from objao.skinning import skin
import objao

def edges_of(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    return np.unique(e, axis=0)

def mis(n, edges, order):
    nbr = [[] for _ in range(n)]
    for a, b in edges:
        nbr[a].append(b); nbr[b].append(a)
    state = np.zeros(n, np.int8)  # 0 free, 1 in, 2 out
    for v in order:
        if state[v] == 0:
            state[v] = 1
            for u in nbr[v]:
                if state[u] == 0: state[u] = 2
    return state == 1, nbr

def interp(ao, sel, nbr, V):
    out = ao.copy()
    for v in np.flatnonzero(~sel):
        us = [u for u in nbr[v] if sel[u]]
        d = np.array([np.linalg.norm(V[u] - V[v]) for u in us])
        w = 1.0 / np.maximum(d, 1e-12)
        out[v] = (w * ao[us]).sum() / w.sum()
    return out

rest, faces, weights, bones, frames = load_clip()
E = edges_of(faces)
sel, nbr = mis(len(rest), E, np.arange(len(rest)))
print("selected share", sel.mean())
s = HierarchicalAO(rest, faces)
full, inter = [], []
for key in [k for k in frames if k.startswith("frame_")]:
    f = int(key.split("_")[1]); V = skin(rest, weights, bones[f])
    ao = s.solve(V)
    full.append(error_stats(ao, frames[key])[0]); inter.append(error_stats(interp(ao, sel, nbr, V), frames[key])[0])
print("elephant clip MAE full %.5f, interpolated %.5f" % (np.mean(full), np.mean(inter)))
for name in ["fandisk", "rocker-arm", "stanford-bunny"]:
    _, m, ref = load_case(name)  # the shared meshes carry their references
    V, F = np.asarray(m.vertices, float), np.asarray(m.faces)
    ao = objao.ambient_occlusion(V, F)
    sel2, nbr2 = mis(len(V), edges_of(F), np.arange(len(V)))
    print(name, "share %.3f" % sel2.mean(), "MAE full %.5f interp %.5f" % (error_stats(ao, ref)[0], error_stats(interp(ao, sel2, nbr2, V), ref)[0]))
