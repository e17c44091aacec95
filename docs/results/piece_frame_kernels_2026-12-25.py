"""The piece frame's numpy against its compiled loops (session 14): the
rigid fit of a frame (``fit_pieces``) and the kept covers' saturated sum
(``occlusion_with_kept``), on the elephant clip, one piece (2727 vertices),
50 repeats, medians. The old copy: ``git archive 0fa52d1 objao | tar -x -C
/tmp/ab4 && mv /tmp/ab4/objao /tmp/ab4/objao_h``. Printed on 2026-12-25:

    fit old: 0.972 ms
    fit new: 0.232 ms
    sum old: 1.003 ms
    sum new: 0.321 ms
    fit agree [0.0, 0.0, 0.0]
    sum agree 6.66e-16

(Both sums include a copy of the (V, 72) float32 covers.) Whole frames,
interleaved, 40 frames: skinned 1.000 (0.968-1.017), pieces found 0.992
(0.975-1.014), AO within one float32 step (3e-8) of the old code.
"""
import sys, time, numpy as np
sys.path.insert(0, "/tmp/ab4")
from objao_h.rigid_motion import fit_pieces as fit_old
from objao.rigid_motion import fit_pieces as fit_new
from objao.solver.pieces import occlusion_with_kept
from objao.kernels import cell_capacity
import objao
from objao.skinning import skin
clip = np.load("/work/shared/meshes/elephant-anim.npz")
rest, faces, W, B = clip["rest_vertices"], clip["faces"], clip["weights"], clip["bone_matrices"]
frames = np.stack([skin(rest, W, b) for b in B[::20]])
lab = objao.find_rigid_pieces(rest, frames)
rng = np.random.default_rng(0)
cap = cell_capacity(6, 12)
cover = (rng.random((6034, 72)) * cap).astype(np.float32); kept = (rng.random((6034, 72)) * cap).astype(np.float32)
reused = lab >= 0
def old_sum():
    c = cover.copy(); c[reused] += kept[reused]; return np.minimum(c, cap).sum(axis=1)
def new_sum():
    c = cover.copy(); return occlusion_with_kept(c, kept, reused, cap)
fit_new(rest, frames[3], lab, lab.max() + 1); new_sum()
T = {k: [] for k in ("fit old", "fit new", "sum old", "sum new")}
for i in range(50):
    for k, fn in (("fit old", lambda: fit_old(rest, frames[i % len(frames)], lab, lab.max() + 1)), ("fit new", lambda: fit_new(rest, frames[i % len(frames)], lab, lab.max() + 1)), ("sum old", old_sum), ("sum new", new_sum)):
        t0 = time.perf_counter(); fn(); T[k].append(time.perf_counter() - t0)
for k, v in T.items(): print(f"{k}: {1e3*np.median(v):.3f} ms")
a = fit_old(rest, frames[2], lab, lab.max() + 1); b = fit_new(rest, frames[2], lab, lab.max() + 1)
print("fit agree", [float(np.abs(x - y).max()) for x, y in zip(a, b)])
print("sum agree", float(np.abs(old_sum() - new_sum()).max()))
