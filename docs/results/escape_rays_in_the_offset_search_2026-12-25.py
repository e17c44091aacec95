"""The offset search with the inside test's escape rays cast in the same walk
(session 14), against the code before it, in one process: the elephant clip's
frames 61-178, every third, whole frames interleaved (old, new; new, old), and
the two searches alone against the combined one on the new copy's tree.

The old copy: ``git archive 2deb88e objao | tar -x -C /tmp/ab2 && mv
/tmp/ab2/objao /tmp/ab2/objao_p``. Printed on 2026-12-25 (a slow spell):

    old frame  median 105.72 ms
    new frame  median 105.27 ms
    two walks  median 10.90 ms
    one walk   median 7.66 ms
    frame new/old median of ratios 1.005 searches one/two 0.718
"""
import sys, time, numpy as np
sys.path.insert(0, "/tmp/ab2")
import objao_p as old
import objao as new
from objao.skinning import skin
clip = np.load("/work/shared/meshes/elephant-anim.npz")
rest, faces, W, B = clip["rest_vertices"], clip["faces"], clip["weights"], clip["bone_matrices"]
frames = np.stack([skin(rest, W, b) for b in B])
so, sn = old.HierarchicalAO(rest, faces), new.HierarchicalAO(rest, faces)
so.solve(frames[1]); sn.solve(frames[1])
# the two searches alone, on the new copy's refitted tree
from objao.solver.segments import surface_above, rays_escape
from objao.solver.winding import escape_reach
from objao.solver.packets import morton_order
from objao.geometry import vertex_normals, offset_floor, offset_search_start, clamp_offsets, bounding_diagonal
from objao.hierarchy import refit
h = sn.hierarchy
T = {"old frame": [], "new frame": [], "two walks": [], "one walk": []}
for k, f in enumerate(range(61, 181, 3)):
    pair = [("old frame", lambda: so.solve(frames[f])), ("new frame", lambda: sn.solve(frames[f]))]
    for name, fn in (pair if k % 2 == 0 else pair[::-1]):
        t0 = time.perf_counter(); fn(); T[name].append(time.perf_counter() - t0)
    v = frames[f]; d = refit(h, v); n = vertex_normals(v, faces); order = morton_order(v)
    off = np.full(len(v), 2e-3 * bounding_diagonal(v)); floor = offset_floor(v, v); start = offset_search_start(off.max(), floor)
    R = escape_reach(h, d)
    def two():
        hit = surface_above(h, d, v, n, start, 2 * off, order=order)
        lifted = clamp_offsets(off, hit, floor)
        rays_escape(h, d, v + lifted[:, None] * n, n, R, order=order)
    def one():
        surface_above(h, d, v, n, start, 2 * off, order=order, escape_reach=R)
    pair = [("two walks", two), ("one walk", one)]
    for name, fn in (pair if k % 2 == 0 else pair[::-1]):
        t0 = time.perf_counter(); fn(); T[name].append(time.perf_counter() - t0)
for k, v in T.items():
    print(f"{k:10s} median {1e3*np.median(v):.2f} ms")
print("frame new/old median of ratios", np.median(np.array(T["new frame"]) / np.array(T["old frame"])),
      "searches one/two", np.median(np.array(T["one walk"]) / np.array(T["two walks"])))
