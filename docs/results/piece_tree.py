"""A tree built piece by piece for the skinned solver (2026-12-25, session 9).

``HierarchicalAO(rest, faces, weights=W)`` keeps each rigid piece's own cover
and walks only the other occluders per frame; in the mesh's tree a node that
holds both kinds must be opened. ``piece_tree.patch`` builds the tree with the
rigid pieces (and the triangles riding none) as separate groups up to their
roots (decimated one by one, joined by the median split above them), under
``PIECE_TREE=1``, so that no node below a piece's root mixes pieces. This
times both solvers on the elephant clip, positions and skinned frames
interleaved (walk alone and whole frame, medians), and gives the MAE on the
nine reference frames.

``git worktree add /tmp/pt HEAD && git -C /tmp/pt apply $PWD/docs/results/piece_tree.patch``,
then ``NUMBA_CACHE_DIR=/tmp/pt_cache python docs/results/piece_tree.py /tmp/pt 4 4x12``.
"""
import os
import sys
import time

sys.path.insert(0, sys.argv[1])
import numpy as np  # noqa: E402

import objao.solver.walk as W  # noqa: E402
from objao.api import HierarchicalAO  # noqa: E402
from objao.bench.animation import load_clip  # noqa: E402
from objao.skinning import skin  # noqa: E402

rest, faces, weights, bones, frames = load_clip()
eps, cells = float(sys.argv[2]), tuple(int(x) for x in sys.argv[3].split("x"))
os.environ.pop("PIECE_TREE", None)
mesh_tree = HierarchicalAO(rest, faces, opening_eps=eps, cell_layout=cells, weights=weights)
os.environ["PIECE_TREE"] = "1"
piece_tree = HierarchicalAO(rest, faces, opening_eps=eps, cell_layout=cells, weights=weights)
print("mesh's tree", mesh_tree.hierarchy, "\npiece tree ", piece_tree.hierarchy)
solvers = {"mesh_tree": mesh_tree, "piece_tree": piece_tree}
fr = list(range(61, 121, 3))
vs = [skin(rest, weights, bones[f]) for f in fr]
for s in solvers.values():
    s.solve(vs[0])
    s.solve(bone_matrices=bones[fr[0]])
walk = W._walk_for(0)
spent = []


def timed_walk(*args):
    t = time.perf_counter()
    walk(*args)
    spent.append(time.perf_counter() - t)


W._walk_kernel[(0, False)] = timed_walk
times = {}
for rnd in range(2):
    for k, f in enumerate(fr):
        for name, s in solvers.items():
            for path, call in (("positions", lambda: s.solve(vs[k] + 1e-9 * (rnd + 1))),
                               ("skinned", lambda: s.solve(bone_matrices=bones[f] * (1 + 1e-12 * (rnd + 1))))):
                spent.clear()
                t = time.perf_counter()
                call()
                times.setdefault((name, path), []).append((time.perf_counter() - t, sum(spent)))
for (name, path), x in times.items():
    x = np.array(x)
    mae = np.mean([np.abs((solvers[name].solve(skin(rest, weights, bones[int(key[6:])]))
                           if path == "positions" else
                           solvers[name].solve(bone_matrices=bones[int(key[6:])]))
                          - frames[key]).mean() for key in sorted(frames)])
    print(f"{name:10s} {path:9s} frame {1e3 * np.median(x[:, 0]):6.1f} ms, walk "
          f"{1e3 * np.median(x[:, 1]):6.1f} ms, MAE {mae:.5f}")
