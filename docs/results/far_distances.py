"""How far from its packet a far-field term lies (2026-12-25, session 9).

A far field shared by a packet's receivers (each far node evaluated once at
the packet's centre instead of once per lane) is accurate only where the node
lies many packet radii away: the parallax of a lane is about the packet's
radius over the node's distance. This counts, on the elephant clip's frame 61,
the lanes' far-node evaluations (and point-kernel triangles) by the node's
distance from its packet's centre in packet radii (bins of half an octave),
and how many of them had every lane of the packet at full weight and taking
the node whole (the case a shared term could take without weights per lane).

It needs the walk instrumented: apply ``far_distances.patch`` to a worktree
(``git worktree add /tmp/fd HEAD && git -C /tmp/fd apply
$PWD/docs/results/far_distances.patch``), then
``NUMBA_CACHE_DIR=/tmp/fd_cache python docs/results/far_distances.py /tmp/fd``.
Writes far_distances_2026-12-25.csv beside this file.
"""
import os
import sys

sys.path.insert(0, sys.argv[1])
import numpy as np  # noqa: E402

import objao.solver.walk as W  # noqa: E402
from objao.bench.animation import load_clip  # noqa: E402
from objao.bench.common import write_rows  # noqa: E402
from objao.hierarchical import HierarchicalAO  # noqa: E402
from objao.skinning import skin  # noqa: E402

rest, faces, weights, bones, _ = load_clip()
v = skin(rest, weights, bones[61])
rows = []
for eps, cells in ((8.0, None), (4.0, (4, 12))):
    kw = {"opening_eps": eps} if cells is None else {"opening_eps": eps, "cell_layout": cells}
    solver = HierarchicalAO(rest, faces, **kw)
    solver.solve(v)
    del W.HIST[1:]
    solver.solve(v + 1e-9)  # not the held pose: a walk
    h = sum(x.sum(axis=0) for x in W.HIST[1:])
    far, point = h[:, 0].sum(), h[:, 3].sum()
    print(f"eps {eps} cells {cells or 'auto'}: per receiver {far / len(v):.1f} far-node lane "
          f"evaluations, {point / len(v):.1f} point-kernel triangles")
    for b in range(31, -1, -1):
        if h[b:, 0].sum() + h[b:, 3].sum() == 0:
            continue
        rows.append({"opening_eps": eps, "cells": "x".join(map(str, cells)) if cells else "auto",
                     "at_least_packet_radii": round(2 ** (b / 2), 2),
                     "far_share_beyond": round(h[b:, 0].sum() / far, 4),
                     "far_share_beyond_all_lanes_whole": round(h[b:, 1].sum() / far, 4),
                     "point_share_beyond": round(h[b:, 3].sum() / max(point, 1), 4)})
        print("  " + ", ".join(f"{k} {rows[-1][k]}" for k in list(rows[-1])[2:]))
write_rows(rows, os.path.join(os.path.dirname(os.path.abspath(__file__)),
                              "far_distances_2026-12-25.csv"))
